"""The root: the character's world placement, on the ground below the hips."""
from .base import FORWARD, PartType, WidgetSpec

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
)
