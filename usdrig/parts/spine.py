"""The spine: hips (pelvis) to chest. Bends forward (biped) or down (quadruped) positively."""
from .base import DOWN, PartType, WidgetSpec

_BIPED = (
    WidgetSpec("hips", (0.0, 1.00, 0.0)),
    WidgetSpec("spine_01", (0.0, 1.09, 0.005), parent="hips"),
    WidgetSpec("spine_02", (0.0, 1.19, 0.012), parent="spine_01"),
    WidgetSpec("spine_03", (0.0, 1.29, 0.010), parent="spine_02"),
    WidgetSpec("chest", (0.0, 1.39, 0.0), parent="spine_03"),
)

_QUADRUPED = (
    WidgetSpec("pelvis", (0.0, 0.55, -0.25), bend=DOWN),
    WidgetSpec("spine_01", (0.0, 0.565, -0.15), parent="pelvis", bend=DOWN),
    WidgetSpec("spine_02", (0.0, 0.575, -0.05), parent="spine_01", bend=DOWN),
    WidgetSpec("spine_03", (0.0, 0.575, 0.05), parent="spine_02", bend=DOWN),
    WidgetSpec("chest", (0.0, 0.565, 0.15), parent="spine_03", bend=DOWN),
)

def _rig(ctx) -> None:
    """Hips and chest controls (spline ends), a mid control (following both half and half),
    an FK chain and an IK/FK switch.

    The hips joint follows the hips control. Spine joints follow their FK controls (stack
    100), which hang from the body (cog) space, so the hips turn alone in FK as in spline
    mode, and the spline through hips, mid and chest (stack 200, influence = ikFk). Other
    parts follow 'chest_follow_C', which rides on the chest joint whatever the blend.
    """
    joints = ctx.joints()
    chain = sorted(joints.values(), key=lambda j: ctx.builder.plan.index(j.name))
    hips, spine, chest = chain[0].role, [j.role for j in chain[1:]], chain[-1].role
    space = ctx.space("spine_space", ["ctl_cog_C"], rest=ctx.upright(ctx.position(hips)))
    # The hips turn about the base of the spine, as a pelvis does, so the spine (and all above
    # it) stays put; the chest turns about the middle of the spine, so turning it bends the
    # spine the same way all along (about its own origin the curve would have to S-bend).
    hips_ctl = ctx.control("ctl_hips", "spline", ctx.upright(ctx.position(hips)), 0.2, ("translate", "rotate"), space,
                           pivot=ctx.position(spine[0]))
    middle = 0.5 * (ctx.position(spine[0]) + ctx.position(chest))
    chest_ctl = ctx.control("ctl_chest", "spline", ctx.upright(ctx.position(chest)), 0.2, ("translate", "rotate"), space,
                            pivot=middle)
    mid_role = spine[len(spine) // 2 - 1] if len(spine) > 2 else spine[0]
    # the middle follows hips and chest half and half (as Rigify's torso middle does), about itself
    mid_space = ctx.space("spine_mid_space", [hips_ctl, chest_ctl], [0.5, 0.5], parent=space,
                          rest=ctx.upright(ctx.position(mid_role)))
    mid_ctl = ctx.control("ctl_spine_mid", "spline_mid", ctx.upright(ctx.position(mid_role)), 0.1, ("translate",),
                          mid_space)
    settings = ctx.control("settings_spine", "settings",
                           ctx.upright(ctx.position(hips) - ctx.forward * 0.25 * ctx.scale), 0.03, (), space)
    ikfk = ctx.attr(settings, "ikFk", 1.0, 0.0, 1.0, doc="Spline spine (1) or FK spine (0); between: a blend.")
    stretch = ctx.attr(settings, "stretch", 0.0, 0.0, 1.0,
                       doc="0: the spine keeps its rest lengths along the curve; 1: it spans the curve to the chest "
                           "control.")
    volume = ctx.attr(settings, "volume", 1.0, 0.0, 1.0,
                      doc="Share of its volume a stretched spine keeps (girth by length ratio^(-volume/2)).")
    ctx.fk(hips, hips_ctl, "transform")
    parent = space
    for role in spine:
        parent = ctx.control(f"fk_{role}", "fk", ctx.bind(role), 0.15, ("rotate",), parent)
        ctx.fk(role, parent)
    ctx.spline(spine, hips_ctl, chest_ctl, mid_ctl, influence_attr=ikfk, stretch_attr=stretch, volume_attr=volume)
    # What the neck and arms follow: the chest joint itself, as the spine's ikFk blends it.
    ctx.joint_space("chest_follow", ctx.joint(chest))



PART = PartType(
    type_name="spine",
    sided=False,
    layouts={"biped": _BIPED, "quadruped": _QUADRUPED},
    attach={"biped": "root", "quadruped": "root"},
    continues_parent=("hips", "pelvis"),
    display_radius=0.02,
    description="hips/pelvis, spine and chest",
    rig=_rig,
)
