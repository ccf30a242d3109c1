"""The tail: a chain of five joints and an end; a positive bend raises it."""
from .base import PartType, UP, WidgetSpec

_POINTS = ((0.0, 0.55, -0.32), (0.0, 0.535, -0.39), (0.0, 0.515, -0.46),
           (0.0, 0.49, -0.53), (0.0, 0.46, -0.595), (0.0, 0.425, -0.655))
_NAMES = ("tail_01", "tail_02", "tail_03", "tail_04", "tail_05", "tail_end")

_QUADRUPED = tuple(
    WidgetSpec(name, point, parent=_NAMES[i - 1] if i else None, bend=UP, deform=name != "tail_end")
    for i, (name, point) in enumerate(zip(_NAMES, _POINTS))
)

PART = PartType(
    type_name="tail",
    sided=False,
    layouts={"quadruped": _QUADRUPED},
    attach={"quadruped": "pelvis", "biped": "hips"},
    display_radius=0.01,
    description="tail chain (five joints and an end)",
)
