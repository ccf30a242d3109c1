"""The tail: a chain of five joints and an end; a positive bend raises it."""
from .base import PartType, UP, WidgetSpec

_POINTS = ((0.0, 0.55, -0.32), (0.0, 0.535, -0.39), (0.0, 0.515, -0.46),
           (0.0, 0.49, -0.53), (0.0, 0.46, -0.595), (0.0, 0.425, -0.655))
_NAMES = ("tail_01", "tail_02", "tail_03", "tail_04", "tail_05", "tail_end")

_QUADRUPED = tuple(
    WidgetSpec(name, point, parent=_NAMES[i - 1] if i else None, bend=UP, deform=name != "tail_end")
    for i, (name, point) in enumerate(zip(_NAMES, _POINTS))
)

def _rig(ctx) -> None:
    """FK controls (with curl and wave as an attribute layer under them) and a spline IK
    through base, middle and tip controls, blended by the settings control's ikFk."""
    joints = sorted(ctx.joints().values(), key=lambda j: ctx.builder.plan.index(j.name))
    roles = [j.role for j in joints if j.deform]
    space = ctx.space("tail_space", ["ctl_hips_C"], rest=ctx.upright(ctx.position(roles[0])))
    settings = ctx.control("settings_tail", "settings", ctx.upright(ctx.position(roles[0]) + ctx.up * 0.08 * ctx.scale),
                           0.02, (), space)
    ikfk = ctx.attr(settings, "ikFk", 0.0, 0.0, 1.0, doc="Spline tail (1) or FK tail (0); between: a blend.")
    stretch = ctx.attr(settings, "stretch", 0.0, 0.0, 1.0,
                       doc="0: the spline tail keeps its rest lengths; 1: it spans the curve to the tip control.")
    volume = ctx.attr(settings, "volume", 1.0, 0.0, 1.0,
                      doc="Share of its volume a stretched tail keeps (girth by length ratio^(-volume/2)).")
    curl = ctx.attr(settings, "curl", 0.0, doc="Curls the FK tail upward: 100 raises every joint 25 degrees.")
    wave = ctx.attr(settings, "wave", 0.0, mirror_sign=-1.0,
                    doc="Waves the FK tail sideways: 100 turns the joints 20 degrees about Z, alternating.")
    parent, previous = space, space
    for i, role in enumerate(roles):
        parent = ctx.control(f"fk_{role}", "fk_tail", ctx.bind(role), 0.04, ("rotate",), parent, driven=True)
        driven = parent.GetParentPath()
        ctx.driven_key(f"curl_{role}", curl, driven, "rotateX", [(0, 0), (100, 25)])
        ctx.driven_key(f"wave_{role}", wave, driven, "rotateZ", [(0, 0), (100, 20 if i % 2 else -20)])
        ctx.fk(role, parent, control_space=previous)
        previous = parent
    base = ctx.control("ctl_tail_base", "spline", ctx.upright(ctx.position(roles[0])), 0.06,
                       ("translate", "rotate"), space)
    tip = ctx.control("ctl_tail_tip", "spline", ctx.upright(ctx.position(joints[-1].role)), 0.05,
                      ("translate", "rotate"), base)
    mid = ctx.control("ctl_tail_mid", "spline_mid", ctx.upright(ctx.position(roles[len(roles) // 2])), 0.04,
                      ("translate",), base)
    ctx.spline([j.role for j in joints], base, tip, mid, influence_attr=ikfk, stretch_attr=stretch,
               volume_attr=volume)


PART = PartType(
    type_name="tail",
    sided=False,
    layouts={"quadruped": _QUADRUPED},
    attach={"quadruped": "pelvis", "biped": "hips"},
    display_radius=0.01,
    description="tail chain (five joints and an end)",
    rig=_rig,
)
