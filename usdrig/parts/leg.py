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

def _rig(ctx) -> None:
    """FK chain, two-bone IK with knee pole, IK foot with foot-roll pivots (roll, ankleRoll,
    toeLift, ballLift, bank as driven keys), foot space switch (world/body), one settings
    control (ikFk, stretch, lock) and thigh twist joints."""
    import numpy as np

    from ..frames import aim_frame
    from ..rig import IK_ORDER

    space = ctx.space("leg_space", ["ctl_hips_C"])
    parent = space
    for role, size in (("thigh", 0.09), ("knee", 0.07), ("ankle", 0.06), ("ball", 0.045)):
        parent = ctx.control(f"fk_{role}", "fk", ctx.bind(role), size, ("rotate",), parent)
        ctx.fk(role, parent)
    ankle, toe = ctx.position("ankle"), ctx.position("toe")
    ahead = (toe - ankle) - np.dot(toe - ankle, ctx.up) * ctx.up

    def foot(role):
        return aim_frame(ctx.position(role), ctx.up, ahead)

    ik_space = ctx.space("leg_ik_space", ["ctl_cog_C"])
    ik_foot = ctx.control("ik_foot", "ik_goal", foot("ankle"), 0.08, ("translate", "rotate"), ik_space)
    ctx.bind_weights(ik_space, [ctx.attr(ik_foot, "followBody", 0.0, 0.0, 1.0)])
    attrs = {name: ctx.attr(ik_foot, name, 0.0) for name in ("roll", "ankleRoll", "toeLift", "ballLift", "bank")}
    heel = ctx.pivot("piv_heel", foot("heel"), ik_foot)
    toe_piv = ctx.pivot("piv_toe", foot("toe"), heel)
    bank_out = ctx.pivot("piv_bank_out", foot("bank_out"), toe_piv)
    bank_in = ctx.pivot("piv_bank_in", foot("bank_in"), bank_out)
    ball = ctx.pivot("piv_ball", foot("ball"), bank_in)
    ankle_piv = ctx.pivot("piv_ankle", foot("ankle"), ball)
    ankle_goal = ctx.pivot("goal_ankle", ctx.bind("ankle"), ankle_piv)
    toe_lift = ctx.pivot("piv_toe_lift", foot("ball"), bank_in)
    ball_goal = ctx.pivot("goal_ball", ctx.bind("ball"), toe_lift)
    # Foot roll: back on the heel below 0, onto the ball up to 30, then onto the toe tip.
    ctx.driven_key("roll_heel", attrs["roll"], heel, "rotateX", [(-90, -90), (0, 0), (90, 0)])
    ctx.driven_key("roll_ball", attrs["roll"], ball, "rotateX", [(-90, 0), (0, 0), (30, 30), (60, 0), (90, 0)])
    ctx.driven_key("roll_toe", attrs["roll"], toe_piv, "rotateX", [(-90, 0), (30, 0), (90, 60)])
    ctx.driven_key("ball_lift", attrs["ballLift"], ball, "rotateX", [(0, 0), (90, 90)])
    ctx.driven_key("ankle_roll", attrs["ankleRoll"], ankle_piv, "rotateX", [(0, 0), (90, 90)])
    ctx.driven_key("toe_lift", attrs["toeLift"], toe_lift, "rotateX", [(0, 0), (90, -90)])
    ctx.driven_key("bank_out", attrs["bank"], bank_out, "rotateZ", [(-90, 0), (0, 0), (90, -90)])
    ctx.driven_key("bank_in", attrs["bank"], bank_in, "rotateZ", [(-90, 90), (0, 0), (90, 0)])
    a, m, e = (ctx.position(r) for r in ("thigh", "knee", "ankle"))
    along = np.dot(m - a, e - a) / np.dot(e - a, e - a)
    out = m - (a + along * (e - a))
    pole_at = m + out / np.linalg.norm(out) * np.linalg.norm(m - a)
    pole = ctx.control("pole_leg", "pole", ctx.upright(pole_at), 0.04, ("translate",), ik_space)
    settings = ctx.control("settings_leg", "settings", ctx.upright(ankle - ctx.forward * 0.12 * ctx.scale),
                           0.025, (), space)
    ikfk = ctx.attr(settings, "ikFk", 1.0, 0.0, 1.0)
    stretch = ctx.attr(settings, "stretch", 0.0, 0.0, 1.0)
    lock = ctx.attr(settings, "lock", 0.0, 0.0, 1.0)
    ctx.two_bone_ik(("thigh", "knee", "ankle"), ankle_goal, pole, ikfk, stretch, lock)
    ctx.fk("ball", ball_goal, order=IK_ORDER, influence_attr=ikfk, name=f"ik_{ctx.joint('ball').name}")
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
