"""The quadruped hind leg: thigh, shin (stifle), metatarsus (hock), toe, with paw pivots.

Three segments bend in the leg plane: a positive thigh bend swings the leg forward,
the stifle flexes backward and the hock forward (closing each joint's angle).
"""
from .base import BACKWARD, DOWN, FORWARD, PartType, WidgetSpec

_QUADRUPED = (
    WidgetSpec("thigh", (0.07, 0.52, -0.25), bend=FORWARD),
    WidgetSpec("shin", (0.085, 0.33, -0.17), parent="thigh", bend=BACKWARD),
    WidgetSpec("metatarsus", (0.085, 0.15, -0.28), parent="shin", bend=FORWARD),
    WidgetSpec("hind_toe", (0.085, 0.025, -0.235), parent="metatarsus", bend=DOWN),
    WidgetSpec("hind_toe_end", (0.085, 0.0, -0.19), parent="hind_toe", bend=DOWN, deform=False),
    WidgetSpec("hind_heel", (0.085, 0.0, -0.27), parent="metatarsus", kind="pivot"),
    WidgetSpec("hind_bank_in", (0.055, 0.0, -0.225), parent="metatarsus", kind="pivot"),
    WidgetSpec("hind_bank_out", (0.115, 0.0, -0.225), parent="metatarsus", kind="pivot"),
)

PART = PartType(
    type_name="hind_leg",
    sided=True,
    layouts={"quadruped": _QUADRUPED},
    attach={"quadruped": "pelvis"},
    planes=(("thigh", "shin", "metatarsus"), ("shin", "metatarsus", "hind_toe")),
    display_radius=0.01,
    description="thigh, shin (stifle), metatarsus (hock) and toe with paw pivots",
)
