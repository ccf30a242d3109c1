"""Neck and head: the neck continues the spine; the head ends in a head-end joint."""
from ..stack import POST_IK_ORDER
from .base import DOWN, PartType, WidgetSpec

_BIPED = (
    WidgetSpec("neck_01", (0.0, 1.52, -0.01)),
    WidgetSpec("neck_02", (0.0, 1.58, 0.0), parent="neck_01"),
    WidgetSpec("head", (0.0, 1.645, 0.01), parent="neck_02"),
    WidgetSpec("head_end", (0.0, 1.80, 0.01), parent="head", deform=False),
)

_QUADRUPED = (
    WidgetSpec("neck_01", (0.0, 0.60, 0.24), bend=DOWN),
    WidgetSpec("neck_02", (0.0, 0.66, 0.30), parent="neck_01", bend=DOWN),
    WidgetSpec("head", (0.0, 0.72, 0.35), parent="neck_02", bend=DOWN),
    WidgetSpec("head_end", (0.0, 0.69, 0.55), parent="head", bend=DOWN, deform=False),
)

def _rig(ctx) -> None:
    """Neck control on the chest (translating along the world's axes at rest, turning about the
    neck joint's), its orientation following the chest (followChest; 0 = world),
    head control under it with an orient space switch (followNeck / followBody; both 0 =
    world), a neck spline rooted on the chest joint, and head FK."""
    anchor = ctx.space("neck_anchor", ["chest_follow_C"], rest=ctx.upright(ctx.position("neck_01")))  # the neck base stays on the chest
    space = ctx.space("neck_space", ["chest_follow_C"], kind="orient", parent=anchor,
                      rest=ctx.upright(ctx.position("neck_01")))
    neck = ctx.control("ctl_neck", "neck", ctx.upright(ctx.position("neck_01")), 0.1, ("translate", "rotate"), space,
                       axes=ctx.bind("neck_01"))  # slides along the world's axes, turns about the neck's
    ctx.bind_weights(space, [ctx.attr(neck, "followChest", 1.0, 0.0, 1.0,
                                      doc="Neck orientation follows the chest (0: world); its base stays on it.")])
    head_space = ctx.space("head_space", ["ctl_neck_C", "ctl_cog_C"], kind="orient", parent=neck,
                           rest=ctx.upright(ctx.position("head")))
    head = ctx.control("ctl_head", "head", ctx.upright(ctx.position("head")), 0.13, ("translate", "rotate"), head_space)
    ctx.bind_weights(head_space, [
        ctx.attr(head, "followNeck", 1.0, 0.0, 1.0, doc="Head orientation follows the neck (both 0: world)."),
        ctx.attr(head, "followBody", 0.0, 0.0, 1.0, doc="Head orientation follows the body control.")])
    stretch = ctx.attr(head, "neckStretch", 0.0, 0.0, 1.0,
                       doc="0: the neck keeps its rest lengths; 1: it spans the curve to the head control.")
    volume = ctx.attr(head, "neckVolume", 1.0, 0.0, 1.0,
                      doc="Share of its volume a stretched neck keeps (girth by length ratio^(-volume/2)).")
    ctx.spline(["neck_01", "neck_02", "head"], neck, head, stretch_attr=stretch, volume_attr=volume)
    ctx.fk("head", head, order=POST_IK_ORDER)



PART = PartType(
    type_name="neck",
    sided=False,
    layouts={"biped": _BIPED, "quadruped": _QUADRUPED},
    attach={"biped": "chest", "quadruped": "chest"},
    continues_parent=("neck_01",),
    display_radius=0.015,
    description="neck chain, head and head end",
    rig=_rig,
)
