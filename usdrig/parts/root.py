"""The root: the character's world placement, on the ground below the hips."""
from .base import FORWARD, PartType, WidgetSpec

def _rig(ctx) -> None:
    """World control (drives the root joint) and the body (COG) control with a movable pivot."""
    root = ctx.joint("root")
    world = ctx.control("ctl_world", "world", ctx.upright(root.position), 0.45, ("translate", "rotate", "scale"))
    ctx.fk("root", world, "transform")
    child = ctx.child_of("root")
    cog_at = child.position if child is not None else root.position
    ctx.control("ctl_cog", "cog", ctx.upright(cog_at), 0.3, ("translate", "pivot", "rotate"), parent=world)



PART = PartType(
    type_name="root",
    sided=False,
    layouts={
        "biped": (WidgetSpec("root", (0.0, 0.0, 0.0), bend=FORWARD),),
        "quadruped": (WidgetSpec("root", (0.0, 0.0, 0.0), bend=FORWARD),),
    },
    attach={"biped": None, "quadruped": None},
    display_radius=0.03,
    description="world/root placement of the character",
    rig=_rig,
)
