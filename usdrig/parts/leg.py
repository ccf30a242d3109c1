"""The biped leg and foot: thigh, knee, ankle, ball and toe, with heel and bank pivots.

Thigh and knee bend in the plane of hip, knee and ankle: a positive thigh bend swings
the leg forward, a positive knee bend flexes the knee (foot backward). The heel and the
inner/outer bank widgets are pivots for foot roll, not joints.
"""
from .base import BACKWARD, DOWN, FORWARD, PartType, WidgetSpec
from .limbs import fk_chain, ik_foot, settings, two_bone

_BIPED = (
    WidgetSpec("thigh", (0.09, 0.95, 0.0), bend=FORWARD, twist=2),
    WidgetSpec("knee", (0.10, 0.519, 0.07), parent="thigh", bend=BACKWARD),
    WidgetSpec("ankle", (0.11, 0.09, -0.02), parent="knee", bend=DOWN),
    WidgetSpec("ball", (0.12, 0.02, 0.115), parent="ankle", bend=DOWN),
    WidgetSpec("toe", (0.125, 0.01, 0.19), parent="ball", bend=DOWN, deform=False),
    WidgetSpec("heel", (0.11, 0.0, -0.065), parent="ankle", kind="pivot"),
    WidgetSpec("bank_in", (0.07, 0.0, 0.10), parent="ankle", kind="pivot"),
    WidgetSpec("bank_out", (0.165, 0.0, 0.09), parent="ankle", kind="pivot"),
)

def _rig(ctx) -> None:
    """FK chain, two-bone IK with a knee pole (which turns with the IK foot by poleFollow),
    IK foot with foot-roll pivots (roll, toeLift, ballLift, bank, heelSwivel, toeSwivel as
    driven keys), foot space switch (world/body), one settings control (ikFk, stretch,
    lock, poleFollow) and thigh twist joints."""
    space = ctx.space("leg_space", ["ctl_hips_C"], rest=ctx.upright(ctx.position("thigh")))
    fk_chain(ctx, (("thigh", 0.09), ("knee", 0.07), ("ankle", 0.06), ("ball", 0.045)), space)
    ik_space = ctx.space("leg_ik_space", ["ctl_cog_C"], rest=ctx.upright(ctx.position("ankle")))
    foot, ankle_goal, ball_goal, _ = ik_foot(ctx, "ik_foot", "ankle", "ball", "toe", "heel", "bank_in",
                                             "bank_out", ik_space, 0.08)
    ctx.bind_weights(ik_space, [ctx.attr(foot, "followBody", 0.0, 0.0, 1.0,
                                         doc="The IK foot follows the body control (0: world).")])
    switches = settings(ctx, "settings_leg", ctx.position("ankle") - ctx.forward * 0.12 * ctx.scale, space, 1.0)
    follow = ctx.attr(switches[0].GetPrimPath(), "poleFollow", 0.0, 0.0, 1.0,
                      doc="The knee pole turns (and moves) with the IK foot (0: it stays in the leg's IK space).")
    pole_space = ctx.space("leg_pole_space", [ctx.name("leg_ik_space"), ctx.name("ik_foot")], parent=ik_space,
                           rest=ctx.upright(ctx.position("ankle")))  # the pole swings about the foot
    ctx.bind_weights(pole_space, [follow, follow], invert=[True, False])
    two_bone(ctx, ("thigh", "knee", "ankle"), ankle_goal, "pole_leg", 0.04, pole_space, switches, "ball", ball_goal,
             pole_purpose="pole_knee")
    parent_token = ctx.parent_token("thigh")
    if parent_token:
        ctx.twist("thigh", parent_token, counter=True)


PART = PartType(
    type_name="leg",
    sided=True,
    layouts={"biped": _BIPED},
    attach={"biped": "hips"},
    planes=(("thigh", "knee", "ankle"),),
    display_radius=0.015,
    description="thigh, knee, ankle, ball and toe with heel and bank pivots",
    rig=_rig,
)
