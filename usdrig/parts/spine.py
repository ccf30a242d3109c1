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
    """Hips and chest controls (spline ends), a mid control, an FK chain and an IK/FK switch.

    The hips joint follows the hips control. Spine joints follow their FK controls (stack
    100) and the spline through hips, mid and chest (stack 200, influence = ikFk). Other parts
    follow 'chest_follow_C', which blends the two chests by the same ikFk.
    """
    joints = ctx.joints()
    chain = sorted(joints.values(), key=lambda j: ctx.builder.plan.index(j.name))
    hips, spine, chest = chain[0].role, [j.role for j in chain[1:]], chain[-1].role
    space = ctx.space("spine_space", ["ctl_cog_C"])
    hips_ctl = ctx.control("ctl_hips", "spline", ctx.upright(ctx.position(hips)), 0.2, ("translate", "rotate"), space)
    chest_ctl = ctx.control("ctl_chest", "spline", ctx.upright(ctx.position(chest)), 0.2, ("translate", "rotate"), space)
    mid_role = spine[len(spine) // 2 - 1] if len(spine) > 2 else spine[0]
    mid_ctl = ctx.control("ctl_spine_mid", "spline_mid", ctx.upright(ctx.position(mid_role)), 0.1, ("translate",), space)
    settings = ctx.control("settings_spine", "settings",
                           ctx.upright(ctx.position(hips) - ctx.forward * 0.25 * ctx.scale), 0.03, (), space)
    ikfk = ctx.attr(settings, "ikFk", 1.0, 0.0, 1.0)
    stretch = ctx.attr(settings, "stretch", 0.0, 0.0, 1.0)
    ctx.fk(hips, hips_ctl, "transform")
    parent = hips_ctl
    for role in spine:
        parent = ctx.control(f"fk_{role}", "fk", ctx.bind(role), 0.15, ("rotate",), parent)
        ctx.fk(role, parent)
    ctx.spline(spine, hips_ctl, chest_ctl, mid_ctl, influence_attr=ikfk, stretch_attr=stretch)
    # What the neck and arms follow: the chest as the spine's ikFk blends it (spline chest
    # control at 1, FK chest control at 0), so switching the spine to FK carries them along.
    follow = ctx.space("chest_follow", ["ctl_chest_C", parent.name])
    ctx.bind_weights(follow, [ikfk, ikfk], invert=[False, True])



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
