"""The eyes: a left and a right eye joint, each ending in a gaze end; both look at one aim.

A centre part holding a left/right pair (its widgets carry their own side): each eye's
+Y is its gaze, and a positive bend (about +X) looks down. Each eye joint follows an
Xform that turns toward its target with an 'aim' constraint (the smallest turn from its
rest gaze, no up vector: the eye keeps its roll, as Listing's law has it), so the eyes
are plain FK joints any application can bake or drive; the targets hang under one aim
control in front of the face, which follows the head (followHead 1) or the world (0).
The eye joints deform only the eyeballs (`usdrig bind` binds to them the closed pieces they
dominate and no skin: the face does not turn with the gaze).
"""
from .base import DOWN, PIECES, PartType, WidgetSpec

AIM_DISTANCE = 0.35  # metres in front of the eyes, for the default character

_BIPED = (
    WidgetSpec("eye_L", (0.032, 1.70, 0.085), bend=DOWN, deform=PIECES, side="L"),
    WidgetSpec("eye_end_L", (0.032, 1.70, 0.11), parent="eye_L", bend=DOWN, deform=False, side="L"),
    WidgetSpec("eye_R", (0.032, 1.70, 0.085), bend=DOWN, deform=PIECES, side="R"),
    WidgetSpec("eye_end_R", (0.032, 1.70, 0.11), parent="eye_R", bend=DOWN, deform=False, side="R"),
)

_QUADRUPED = (
    WidgetSpec("eye_L", (0.035, 0.75, 0.42), bend=DOWN, deform=PIECES, side="L"),
    WidgetSpec("eye_end_L", (0.04, 0.75, 0.445), parent="eye_L", bend=DOWN, deform=False, side="L"),
    WidgetSpec("eye_R", (0.035, 0.75, 0.42), bend=DOWN, deform=PIECES, side="R"),
    WidgetSpec("eye_end_R", (0.04, 0.75, 0.445), parent="eye_R", bend=DOWN, deform=False, side="R"),
)


def _rig(ctx) -> None:
    """An aim control in front of the eyes (on the head joint, or the world by followHead),
    a target per eye under it, and per eye an aimed Xform on the head that its joint follows."""
    head = ctx.parent_joint()  # the head, however the neck and head controls placed it
    ahead = ctx.forward * AIM_DISTANCE * ctx.scale
    eyes = [role for role in ("eye_L", "eye_R") if role in ctx.joints()]
    centre = sum(ctx.position(role) for role in eyes) / len(eyes)
    space = ctx.joint_space("eyes_space", head, rest=ctx.upright(centre + ahead))
    aim = ctx.control("ctl_eyes", "eye_aim", ctx.upright(centre + ahead), 0.04, ("translate",), space)
    ctx.bind_weights(space, [ctx.attr(aim, "followHead", 1.0, 0.0, 1.0,
                                      doc="The eye aim control moves with the head (1) or stays in the world (0).")])
    socket = ctx.joint_space("eyes_socket", head)  # where the eyes sit: on the head joint
    for role in eyes:
        side = role[-1]
        target = ctx.control("aim_eye", "eye_target", ctx.upright(ctx.position(role) + ahead), 0.012,
                             ("translate",), aim, side=side)
        look = ctx.space("eye_look", [target], kind="aim", parent=socket, rest=ctx.bind(role), side=side)
        ctx.fk(role, look, control_space=socket)


PART = PartType(
    type_name="eyes",
    sided=False,
    layouts={"biped": _BIPED, "quadruped": _QUADRUPED},
    attach={"biped": "head", "quadruped": "head"},
    display_radius=0.006,
    description="left and right eye joints (with gaze ends) looking at one aim control",
    rig=_rig,
)
