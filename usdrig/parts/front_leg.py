"""The quadruped front leg: scapula, upper arm, forearm (elbow), carpus, metacarpus, toe.

The upper arm and forearm bend in the leg plane; positive bends swing the leg and the
forearm forward, the carpus folds the paw back. Heel and bank widgets are paw-roll pivots.
"""
from .base import BACKWARD, DOWN, FORWARD, PartType, WidgetSpec
from .limbs import fk_chain, ik_foot, settings, two_bone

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

def _rig(ctx) -> None:
    """Scapula control (slides along the world's axes and turns about the scapula joint's,
    on the ribcage), FK chain, IK paw with roll pivots, two-bone IK (upper arm, forearm,
    carpus) with an elbow pole behind the elbow (half an upper arm out, so it stays clear
    of the hind leg's), paw space switch (world/body), one settings control (ikFk,
    stretch, elbow lock)."""
    space = ctx.space("front_leg_space", ["chest_follow_C"], rest=ctx.upright(ctx.position("scapula")))
    scapula = ctx.control("ctl_scapula", "clavicle", ctx.upright(ctx.position("scapula")), 0.06,
                          ("translate", "rotate"), space, axes=ctx.bind("scapula"))
    ctx.fk("scapula", scapula, "transform", control_space=space)  # the chest moves later (spline)
    fk_chain(ctx, (("upperarm", 0.05), ("forearm", 0.045), ("carpus", 0.035), ("metacarpus", 0.03),
                   ("front_toe", 0.025)), scapula)
    ik_space = ctx.space("front_leg_ik_space", ["ctl_cog_C"], rest=ctx.upright(ctx.position("carpus")))
    paw, carpus_goal, toe_goal, _ = ik_foot(ctx, "ik_front_paw", "carpus", "metacarpus", "front_toe_end",
                                            "front_heel", "front_bank_in", "front_bank_out", ik_space, 0.05,
                                            toe_role="metacarpus")
    ctx.bind_weights(ik_space, [ctx.attr(paw, "followBody", 0.0, 0.0, 1.0,
                                         doc="The IK paw follows the body control (0: world).")])
    switches = settings(ctx, "settings_front_leg", ctx.position("carpus") + ctx.up * 0.1 * ctx.scale, space, 1.0)
    two_bone(ctx, ("upperarm", "forearm", "carpus"), carpus_goal, "pole_front_leg", 0.025, ik_space, switches,
             "metacarpus", toe_goal, pole_distance=0.5)


PART = PartType(
    type_name="front_leg",
    sided=True,
    layouts={"quadruped": _QUADRUPED},
    attach={"quadruped": "chest"},
    planes=(("upperarm", "forearm", "carpus"),),
    display_radius=0.01,
    description="scapula, upper arm, forearm, carpus, metacarpus and toe with paw pivots",
    rig=_rig,
)
