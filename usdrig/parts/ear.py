"""An ear: two joints and an end; a positive bend folds it back."""
from .base import BACKWARD, PartType, WidgetSpec

def _rig(ctx) -> None:
    """An FK chain following the head; a positive bend folds the ear back."""
    joints = sorted(ctx.joints().values(), key=lambda j: ctx.builder.plan.index(j.name))
    parent = ctx.space("ear_space", ["ctl_head_C"], rest=ctx.upright(joints[0].position))
    for j in joints:
        if j.deform:
            control = ctx.control(f"fk_{j.role}", "fk", ctx.bind(j.role), 0.025, ("rotate",), parent)
            ctx.fk(j.role, control, control_space=parent)  # the head joint moves later in the stack
            parent = control


PART = PartType(
    type_name="ear",
    sided=True,
    layouts={
        "quadruped": (
            WidgetSpec("ear_01", (0.035, 0.775, 0.345), bend=BACKWARD),
            WidgetSpec("ear_02", (0.05, 0.83, 0.34), parent="ear_01", bend=BACKWARD),
            WidgetSpec("ear_end", (0.06, 0.88, 0.335), parent="ear_02", bend=BACKWARD, deform=False),
        ),
    },
    attach={"quadruped": "head", "biped": "head"},
    display_radius=0.008,
    description="ear chain (two joints and an end)",
    rig=_rig,
)
