"""Shared build stages of limbs (biped legs, quadruped front and hind legs).

A limb part calls these from its own rig hook: an FK chain, an IK foot or paw with roll
pivots, and a two-bone IK with pole and settings. Each part still says in its own module
which joints and pivots it has.
"""
from __future__ import annotations

import numpy as np

from ..frames import aim_frame
from ..stack import IK_ORDER


SOFTNESS = 2.0  # the default soft-IK zone, % of the reach (it starts no nearer than the rest pose)


def fk_chain(ctx, roles_and_sizes, parent):
    """FK controls nested down the chain, each driving its joint in parent space (its motion
    relative to the control above it), so a parent joint moved later in the stack (by a
    spline or IK) carries the chain instead of being counted twice; returns the controls.
    The first is the limb's ball joint (shoulder, hip: purpose fk_ball, its own rotation
    order), the others hinges and the wrist or ankle (fk)."""
    out = []
    for role, size in roles_and_sizes:
        purpose = "fk" if out else "fk_ball"
        control = ctx.control(f"fk_{role}", purpose, ctx.bind(role), size, ("rotate",), parent)
        ctx.fk(role, control, control_space=parent)
        out.append(control)
        parent = control
    return out


def fk_stretch(ctx, roles, volume) -> None:
    """FK stretch: a `length` attribute (% of the rest length added: 0 rest, 100 twice as
    long) on the FK controls of the two bones the IK stretches, so FK matches a stretched
    or locked IK limb. The length rides on the child joint's translation and the girth
    follows the limb's volume, as in IK; a driven key slides the next FK control along the
    bone so it stays on its joint."""
    for role, child in zip(roles[:2], roles[1:3]):
        control = ctx.find(ctx.name(f"fk_{role}"))
        length = ctx.attr(control, "length", 0.0, doc="FK stretch: % of the bone's rest length added "
                          "(0 rest, 100 twice as long); the girth follows the limb's volume.")
        ctx.fk_length(role, length, volume)
        child_control = ctx.find(ctx.name(f"fk_{child}"))
        offset = ctx.rest_of(child_control) @ np.linalg.inv(ctx.rest_of(control))  # in this control's frame
        along = offset[3, :3] @ np.linalg.inv(offset[:3, :3])  # the bone, in the offset's own frame
        offset = ctx.offset_driven_translate(child_control)
        for axis, value in zip("XYZ", along):
            if abs(value) > 1e-9 * ctx.scale:
                ctx.driven_key(f"length_{role}_{axis.lower()}", length, offset, f"translate{axis}",
                               [(0.0, 0.0), (100.0, float(value))])


def pole_position(ctx, root: str, mid: str, end: str, distance: float = 1.0) -> np.ndarray:
    """In the limb plane, out from the mid joint (the way it bends) by `distance` times the
    upper segment's length."""
    a, m, e = (ctx.position(r) for r in (root, mid, end))
    along = np.dot(m - a, e - a) / np.dot(e - a, e - a)
    out = m - (a + along * (e - a))
    return m + out / np.linalg.norm(out) * np.linalg.norm(m - a) * distance


def settings(ctx, name: str, at, space, ik_default: float):
    """The limb's one switch control: ikFk, stretch, lock, volume (blend weights, 0..1) and
    softness (soft IK: 0 off to 100, the whole reach; a curl-style attribute in the usual
    +-180 range)."""
    ctl = ctx.control(name, "settings", ctx.upright(at), 0.025, (), space)
    return (ctx.attr(ctl, "ikFk", ik_default, 0.0, 1.0, doc="IK (1) or FK (0) limb; between: a blend."),
            ctx.attr(ctl, "stretch", 0.0, 0.0, 1.0,
                     doc="IK stretch: 1 lengthens the limb to reach a goal beyond its length."),
            ctx.attr(ctl, "lock", 0.0, 0.0, 1.0, doc="Pins the elbow (knee) to the pole control."),
            ctx.attr(ctl, "softness", SOFTNESS,
                     doc="Soft IK: the % of the reach (0..100) over which the limb eases into full extension."),
            ctx.attr(ctl, "volume", 1.0, 0.0, 1.0,
                     doc="Share of its volume a stretched segment keeps (girth by length ratio^(-volume/2))."))


FOOT_DOCS = {  # the foot (paw) roll attributes, degrees (+-180)
    "roll": "> 0 lifts the heel about the ball up to 30, then rolls onto the toe tip; < 0 rocks back on the heel.",
    "toeLift": "> 0 lifts the toes about the ball.",
    "ballLift": "Lifts the heel about the ball, the toes staying down.",
    "bank": "> 0 rolls onto the outer edge of the foot, < 0 onto the inner edge.",
    "heelSwivel": "Turns the whole foot about the vertical through the heel (> 0: toes outward).",
    "toeSwivel": "Turns the whole foot about the vertical through the ball (> 0: toes outward).",
}


def ik_foot(ctx, goal_name: str, ankle: str, ball: str, toe: str, heel: str, bank_in: str, bank_out: str,
            space, size: float, toe_role: str | None = None):
    """IK foot or paw control with roll pivots and the driven keys of foot roll.

    The control translates along the world's axes and turns in the foot's ground frame (+Y
    up, +Z toward the toes). Pivot chain (outer to inner): heel (roll back, heelSwivel
    about the vertical) > toe tip > outer bank > inner bank > ball swivel (toeSwivel: the
    whole foot about the ball's vertical), and under it the ball pivot, carrying the ankle
    goal (roll and ballLift raise the heel about the ball), beside the toe-lift pivot at
    the ball, carrying the ball joint's IK goal. Turning the whole foot about the ankle is
    the control's own rotation (no ankleRoll). A paw whose ankle is its ball (the hind paw)
    has no ballLift or toeSwivel either: both would turn the control's own point about its
    own axes (the hind leg's hockAngle swings the hock instead). Returns (control, ankle
    goal, ball goal, attributes).
    """
    a_pos, t_pos = ctx.position(ankle), ctx.position(toe)
    ahead = (t_pos - a_pos) - np.dot(t_pos - a_pos, ctx.up) * ctx.up

    def frame(role):
        return aim_frame(ctx.position(role), ctx.up, ahead)

    control = ctx.control(goal_name, "ik_goal", ctx.upright(a_pos), size, ("translate", "rotate"), space,
                          axes=frame(ankle))
    names = [n for n in FOOT_DOCS if ankle != ball or n not in ("ballLift", "toeSwivel")]
    attrs = {name: ctx.attr(control, name, 0.0, doc=FOOT_DOCS[name]) for name in names}
    tag = goal_name.removeprefix("ik_")  # pivot names stay unique per limb: piv_foot_heel_L

    def pivot(kind, rest, parent):
        return ctx.pivot(f"piv_{tag}_{kind}", rest, parent)

    heel_p = pivot("heel", frame(heel), control)
    toe_p = pivot("toe", frame(toe), heel_p)
    out_p = pivot("bank_out", frame(bank_out), toe_p)
    in_p = pivot("bank_in", frame(bank_in), out_p)
    swivel_p = pivot("ball_swivel", frame(ball), in_p)
    ball_p = pivot("ball", frame(ball), swivel_p)
    ankle_goal = ctx.pivot(f"goal_{tag}_ankle", ctx.bind(ankle), ball_p)
    lift_p = pivot("toe_lift", frame(ball), swivel_p)
    ball_goal = ctx.pivot(f"goal_{tag}_ball", ctx.bind(toe_role or ball), lift_p)
    # Roll: back on the heel below 0, onto the ball up to 30, then onto the toe tip. Swivels
    # turn about a pivot's +Y, the vertical (applied after its roll: the vertical of the ground).
    for name, attr, target, channel, keys in (
        ("roll_heel", "roll", heel_p, "rotateX", [(-90, -90), (0, 0), (90, 0)]),
        ("roll_ball", "roll", ball_p, "rotateX", [(-90, 0), (0, 0), (30, 30), (60, 0), (90, 0)]),
        ("roll_toe", "roll", toe_p, "rotateX", [(-90, 0), (30, 0), (90, 60)]),
        ("ball_lift", "ballLift", ball_p, "rotateX", [(0, 0), (90, 90)]),
        ("toe_lift", "toeLift", lift_p, "rotateX", [(0, 0), (90, -90)]),
        ("bank_out", "bank", out_p, "rotateZ", [(-90, 0), (0, 0), (90, -90)]),
        ("bank_in", "bank", in_p, "rotateZ", [(-90, 90), (0, 0), (90, 0)]),
        ("heel_swivel", "heelSwivel", heel_p, "rotateY", [(0, 0), (90, 90)]),
        ("toe_swivel", "toeSwivel", swivel_p, "rotateY", [(0, 0), (90, 90)]),
    ):
        if attr in attrs:
            ctx.driven_key(f"{tag}_{name}", attrs[attr], target, channel, keys)
    return control, ankle_goal, ball_goal, attrs


def two_bone(ctx, roles, goal, pole_name: str, pole_size: float, ik_space, switches, ball_role=None,
             ball_goal=None, pole_purpose: str = "pole", pole_distance: float = 1.0, **ik_options):
    """Pole control (in ik_space, `pole_distance` upper segments out from the mid joint), the
    two-bone IK operator (ik_options: its spring inputs) and, for feet, the ball joint's IK
    orientation."""
    pole = ctx.control(pole_name, pole_purpose, ctx.upright(pole_position(ctx, *roles, pole_distance)), pole_size,
                       ("translate",), ik_space)
    ikfk, stretch, lock, softness, volume = switches
    ctx.two_bone_ik(roles, goal, pole, ikfk, stretch, lock, softness_attr=softness, volume_attr=volume,
                    **ik_options)
    fk_stretch(ctx, roles, volume)
    if ball_role is not None:
        ctx.fk(ball_role, ball_goal, order=IK_ORDER, influence_attr=ikfk, name=f"drive_ik_{ctx.joint(ball_role).name}")
    return pole
