"""The biped leg and foot: thigh, knee, ankle, ball and toe, with heel and bank pivots.

Thigh and knee bend in the plane of hip, knee and ankle: a positive thigh bend swings
the leg forward, a positive knee bend flexes the knee (foot backward). The heel and the
inner/outer bank widgets are pivots for foot roll, not joints.
"""
from .base import BACKWARD, DOWN, FORWARD, PartType, WidgetSpec

_BIPED = (
    WidgetSpec("thigh", (0.09, 0.95, 0.0), bend=FORWARD, twist=2),
    WidgetSpec("knee", (0.10, 0.52, 0.025), parent="thigh", bend=BACKWARD),
    WidgetSpec("ankle", (0.11, 0.09, -0.02), parent="knee", bend=DOWN),
    WidgetSpec("ball", (0.12, 0.02, 0.115), parent="ankle", bend=DOWN),
    WidgetSpec("toe", (0.125, 0.01, 0.19), parent="ball", bend=DOWN, deform=False),
    WidgetSpec("heel", (0.11, 0.0, -0.065), parent="ankle", kind="pivot"),
    WidgetSpec("bank_in", (0.07, 0.0, 0.10), parent="ankle", kind="pivot"),
    WidgetSpec("bank_out", (0.165, 0.0, 0.09), parent="ankle", kind="pivot"),
)

PART = PartType(
    type_name="leg",
    sided=True,
    layouts={"biped": _BIPED},
    attach={"biped": "hips"},
    planes=(("thigh", "knee", "ankle"),),
    display_radius=0.015,
    description="thigh, knee, ankle, ball and toe with heel and bank pivots",
)
