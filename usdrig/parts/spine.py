"""The spine: hips (pelvis) to chest. Bends forward (biped) or down (quadruped) positively."""
from .base import DOWN, PartType, WidgetSpec

_BIPED = (
    WidgetSpec("hips", (0.0, 1.00, 0.0)),
    WidgetSpec("spine_01", (0.0, 1.09, 0.005), parent="hips"),
    WidgetSpec("spine_02", (0.0, 1.19, 0.012), parent="spine_01"),
    WidgetSpec("spine_03", (0.0, 1.29, 0.010), parent="spine_02"),
    WidgetSpec("chest", (0.0, 1.39, 0.0), parent="spine_03"),
)

_QUADRUPED = (
    WidgetSpec("pelvis", (0.0, 0.55, -0.25), bend=DOWN),
    WidgetSpec("spine_01", (0.0, 0.565, -0.15), parent="pelvis", bend=DOWN),
    WidgetSpec("spine_02", (0.0, 0.575, -0.05), parent="spine_01", bend=DOWN),
    WidgetSpec("spine_03", (0.0, 0.575, 0.05), parent="spine_02", bend=DOWN),
    WidgetSpec("chest", (0.0, 0.565, 0.15), parent="spine_03", bend=DOWN),
)

PART = PartType(
    type_name="spine",
    sided=False,
    layouts={"biped": _BIPED, "quadruped": _QUADRUPED},
    attach={"biped": "root", "quadruped": "root"},
    continues_parent=("hips", "pelvis"),
    display_radius=0.02,
    description="hips/pelvis, spine and chest",
)
