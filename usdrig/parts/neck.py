"""Neck and head: the neck continues the spine; the head ends in a head-end joint."""
from .base import DOWN, PartType, WidgetSpec

_BIPED = (
    WidgetSpec("neck_01", (0.0, 1.52, -0.01)),
    WidgetSpec("neck_02", (0.0, 1.58, 0.0), parent="neck_01"),
    WidgetSpec("head", (0.0, 1.645, 0.01), parent="neck_02"),
    WidgetSpec("head_end", (0.0, 1.80, 0.01), parent="head", deform=False),
)

_QUADRUPED = (
    WidgetSpec("neck_01", (0.0, 0.60, 0.24), bend=DOWN),
    WidgetSpec("neck_02", (0.0, 0.66, 0.30), parent="neck_01", bend=DOWN),
    WidgetSpec("head", (0.0, 0.72, 0.35), parent="neck_02", bend=DOWN),
    WidgetSpec("head_end", (0.0, 0.69, 0.55), parent="head", bend=DOWN, deform=False),
)

PART = PartType(
    type_name="neck",
    sided=False,
    layouts={"biped": _BIPED, "quadruped": _QUADRUPED},
    attach={"biped": "chest", "quadruped": "chest"},
    continues_parent=("neck_01",),
    display_radius=0.015,
    description="neck chain, head and head end",
)
