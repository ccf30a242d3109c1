"""The biped arm: clavicle, upper arm, forearm (elbow) and hand (wrist), in an A-pose.

The upper arm and forearm bend in the plane of shoulder, elbow and wrist, so FK
flexion and the IK solution share one plane; a positive bend moves the arm forward.
Two twist joints are generated on the upper arm and two on the forearm.
"""
from .base import DOWN, FORWARD, PartType, WidgetSpec

_BIPED = (
    WidgetSpec("clavicle", (0.02, 1.48, 0.03), bend=FORWARD),
    WidgetSpec("upperarm", (0.18, 1.47, -0.01), parent="clavicle", bend=FORWARD, twist=2),
    WidgetSpec("forearm", (0.402, 1.284, -0.035), parent="upperarm", bend=FORWARD, twist=2),
    WidgetSpec("hand", (0.601, 1.117, 0.0), parent="forearm", bend=DOWN),
)

PART = PartType(
    type_name="arm",
    sided=True,
    layouts={"biped": _BIPED},
    attach={"biped": "chest"},
    planes=(("upperarm", "forearm", "hand"),),
    display_radius=0.015,
    description="clavicle, upper arm, forearm and hand (wrist) with twist joints",
)
