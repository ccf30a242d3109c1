"""The jaw: hinge below the ear to the chin; a positive bend opens the mouth."""
from .base import DOWN, PartType, WidgetSpec

def _rig(ctx) -> None:
    """A jaw control following the head; a positive X rotation opens the mouth."""
    space = ctx.space("jaw_space", ["ctl_head_C"], rest=ctx.upright(ctx.position("jaw")))
    # parent space: the head joint is placed later in the stack (neck spline, head FK)
    ctx.fk("jaw", ctx.control("ctl_jaw", "jaw", ctx.bind("jaw"), 0.05, ("rotate",), space), control_space=space)



PART = PartType(
    type_name="jaw",
    sided=False,
    layouts={
        "biped": (
            WidgetSpec("jaw", (0.0, 1.665, 0.035), bend=DOWN),
            WidgetSpec("jaw_end", (0.0, 1.585, 0.115), parent="jaw", bend=DOWN, deform=False),
        ),
        "quadruped": (
            WidgetSpec("jaw", (0.0, 0.69, 0.37), bend=DOWN),
            WidgetSpec("jaw_end", (0.0, 0.65, 0.52), parent="jaw", bend=DOWN, deform=False),
        ),
    },
    attach={"biped": "head", "quadruped": "head"},
    display_radius=0.01,
    description="jaw hinge and chin",
    rig=_rig,
)
