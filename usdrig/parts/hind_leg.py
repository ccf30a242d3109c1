"""The quadruped hind leg: thigh, shin (stifle), metatarsus (hock), toe, with paw pivots.

Three segments bend in the leg plane: a positive thigh bend swings the leg forward,
the stifle flexes backward and the hock forward (closing each joint's angle).
"""
from .base import BACKWARD, DOWN, FORWARD, PartType, WidgetSpec
from .limbs import fk_chain, ik_foot, settings, two_bone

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

def _rig(ctx) -> None:
    """FK chain; a three-segment IK: the paw control carries roll pivots, and a hock pivot at
    the toe swings the hock goal (metatarsus held parallel to the paw, by hockAngle degrees
    when overridden), then a two-bone IK of thigh and shin reaches the hock; springBlend
    turns that goal toward the spring solution (thigh and metatarsus keep their rest angle,
    so the hock folds as the body lowers); stifle pole in front of the stifle (half a thigh
    out, clear of the front leg's), paw space switch, one settings control (ikFk, stretch,
    stifle lock, springBlend)."""
    space = ctx.space("hind_leg_space", ["ctl_hips_C"], rest=ctx.upright(ctx.position("thigh")))
    fk_chain(ctx, (("thigh", 0.06), ("shin", 0.05), ("metatarsus", 0.04), ("hind_toe", 0.03)), space)
    ik_space = ctx.space("hind_leg_ik_space", ["ctl_cog_C"], rest=ctx.upright(ctx.position("hind_toe")))
    paw, paw_goal, toe_goal, _ = ik_foot(ctx, "ik_hind_paw", "hind_toe", "hind_toe", "hind_toe_end",
                                         "hind_heel", "hind_bank_in", "hind_bank_out", ik_space, 0.05)
    ctx.bind_weights(ik_space, [ctx.attr(paw, "followBody", 0.0, 0.0, 1.0,
                                         doc="The IK paw follows the body control (0: world).")])
    held = paw_goal.GetParentPath()  # the ball pivot: the paw and its roll, without the hock's swing
    hock = ctx.pivot("piv_hind_paw_hock", ctx.bind("hind_toe"), held)
    hock_goal = ctx.pivot("goal_hind_paw_hock", ctx.bind("metatarsus"), hock)
    hock_angle = ctx.attr(paw, "hockAngle", 0.0, doc="Swings the hock about the paw (degrees, about the paw's X).")
    ctx.driven_key("hock_angle", hock_angle, hock, "rotateX", [(0, 0), (90, 90)])
    switches = settings(ctx, "settings_hind_leg", ctx.position("metatarsus") + ctx.up * 0.1 * ctx.scale,
                        space, 1.0)
    spring = ctx.attr(switches[0].GetPrimPath(), "springBlend", 0.0, 0.0, 1.0,
                      doc="The hock follows the three-bone spring solution (0: the metatarsus stays parallel to the paw).")
    two_bone(ctx, ("thigh", "shin", "metatarsus"), hock_goal, "pole_hind_leg", 0.025, ik_space, switches,
             "hind_toe", toe_goal, pole_purpose="pole_knee", pole_distance=0.5, spring_end=held, spring_attr=spring)


PART = PartType(
    type_name="hind_leg",
    sided=True,
    layouts={"quadruped": _QUADRUPED},
    attach={"quadruped": "pelvis"},
    planes=(("thigh", "shin", "metatarsus"), ("shin", "metatarsus", "hind_toe")),
    display_radius=0.01,
    description="thigh, shin (stifle), metatarsus (hock) and toe with paw pivots",
    rig=_rig,
)
