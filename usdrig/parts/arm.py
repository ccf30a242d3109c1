"""The biped arm: clavicle, upper arm, forearm (elbow) and hand (wrist), in an A-pose.

The upper arm and forearm bend in the plane of shoulder, elbow and wrist, so FK
flexion and the IK solution share one plane; a positive bend moves the arm forward.
Two twist joints are generated on the upper arm and two on the forearm.
"""
from .base import DOWN, FORWARD, PartType, WidgetSpec
from .limbs import fk_chain, settings, two_bone

_BIPED = (
    WidgetSpec("clavicle", (0.02, 1.48, 0.03), bend=FORWARD),
    WidgetSpec("upperarm", (0.18, 1.47, -0.01), parent="clavicle", bend=FORWARD, twist=2),
    WidgetSpec("forearm", (0.402, 1.284, -0.056), parent="upperarm", bend=FORWARD, twist=2),
    WidgetSpec("hand", (0.601, 1.117, 0.0), parent="forearm", bend=DOWN),
)

def _rig(ctx) -> None:
    """IK hand (translates along the world's axes, turns about the hand joint's) with a space
    switch (world/body/chest), one settings control (ikFk, stretch, lock, autoClavicle),
    clavicle (orient switch spine/body, then autoClavicle: an aim, faded in by that
    attribute, at a point a third of the way from the wrist's rest to the IK hand, by ikFk),
    FK chain, two-bone IK with pole, twist joints."""
    space = ctx.space("arm_space", ["chest_follow_C"], rest=ctx.upright(ctx.position("clavicle")))
    ik_space = ctx.space("arm_ik_space", ["ctl_cog_C", "chest_follow_C"], rest=ctx.upright(ctx.position("hand")))
    ik_hand = ctx.control("ik_hand", "ik_goal", ctx.upright(ctx.position("hand")), 0.05, ("translate", "rotate"),
                          ik_space, axes=ctx.bind("hand"))
    ctx.bind_weights(ik_space, [
        ctx.attr(ik_hand, "followBody", 0.0, 0.0, 1.0, doc="The IK hand follows the body control (both 0: world)."),
        ctx.attr(ik_hand, "followChest", 0.0, 0.0, 1.0, doc="The IK hand follows the chest.")])
    switches = settings(ctx, "settings_arm", ctx.position("hand") + ctx.up * 0.08 * ctx.scale, space, 0.0)
    auto = ctx.attr(switches[0].GetPrimPath(), "autoClavicle", 0.0, 0.0, 1.0,
                    doc="The clavicle turns toward the IK hand (a third of its reach): it rises with the hand overhead.")
    clav_space = ctx.space("clavicle_space", ["chest_follow_C", "ctl_cog_C"], kind="orient", parent=space,
                           rest=ctx.upright(ctx.position("clavicle")))
    reach = ctx.pivot("clavicle_reach", ctx.bind("hand"), clav_space)  # the wrist's rest, as the clavicle's space moves
    auto_space = ctx.space("clavicle_auto", [ik_hand, reach], [1.0, 2.0],
                           kind="aim", parent=clav_space, rest=ctx.bind("clavicle"), influence_attr=auto)
    ctx.bind_weights(auto_space, [switches[0], None])  # the IK hand counts as far as the arm is in IK
    clav = ctx.control("ctl_clavicle", "clavicle", ctx.bind("clavicle"), 0.07, ("rotate",), auto_space)
    ctx.bind_weights(clav_space, [
        ctx.attr(clav, "followSpine", 1.0, 0.0, 1.0, doc="Shoulder orientation follows the chest (both 0: world)."),
        ctx.attr(clav, "followBody", 0.0, 0.0, 1.0, doc="Shoulder orientation follows the body control.")])
    ctx.fk("clavicle", clav, control_space=space)  # the orient switch counts, the chest is not counted twice
    fk_chain(ctx, (("upperarm", 0.07), ("forearm", 0.06), ("hand", 0.05)), clav)
    two_bone(ctx, ("upperarm", "forearm", "hand"), ik_hand, "pole_arm", 0.03, ik_space, switches)
    ctx.twist("forearm", ctx.joint("hand").token, counter=False)
    ctx.twist("upperarm", ctx.joint("clavicle").token, counter=True)


PART = PartType(
    type_name="arm",
    sided=True,
    layouts={"biped": _BIPED},
    attach={"biped": "chest"},
    planes=(("upperarm", "forearm", "hand"),),
    display_radius=0.015,
    description="clavicle, upper arm, forearm and hand (wrist) with twist joints",
    rig=_rig,
)
