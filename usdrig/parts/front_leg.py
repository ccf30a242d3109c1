"""The quadruped front leg: scapula, upper arm, forearm (elbow), carpus, metacarpus, toe.

The upper arm and forearm bend in the leg plane; positive bends swing the leg and the
forearm forward, the carpus folds the paw back. Heel and bank widgets are paw-roll pivots.
"""
from .base import BACKWARD, DOWN, FORWARD, PartType, WidgetSpec

_QUADRUPED = (
    WidgetSpec("scapula", (0.05, 0.62, 0.17), bend=FORWARD),
    WidgetSpec("upperarm", (0.08, 0.45, 0.24), parent="scapula", bend=FORWARD),
    WidgetSpec("forearm", (0.08, 0.29, 0.16), parent="upperarm", bend=FORWARD),
    WidgetSpec("carpus", (0.08, 0.08, 0.185), parent="forearm", bend=BACKWARD),
    WidgetSpec("metacarpus", (0.08, 0.035, 0.205), parent="carpus", bend=DOWN),
    WidgetSpec("front_toe", (0.08, 0.012, 0.245), parent="metacarpus", bend=DOWN),
    WidgetSpec("front_toe_end", (0.08, 0.0, 0.285), parent="front_toe", bend=DOWN, deform=False),
    WidgetSpec("front_heel", (0.08, 0.0, 0.19), parent="carpus", kind="pivot"),
    WidgetSpec("front_bank_in", (0.05, 0.0, 0.245), parent="carpus", kind="pivot"),
    WidgetSpec("front_bank_out", (0.11, 0.0, 0.245), parent="carpus", kind="pivot"),
)

PART = PartType(
    type_name="front_leg",
    sided=True,
    layouts={"quadruped": _QUADRUPED},
    attach={"quadruped": "chest"},
    planes=(("upperarm", "forearm", "carpus"),),
    display_radius=0.01,
    description="scapula, upper arm, forearm, carpus, metacarpus and toe with paw pivots",
)
