"""The control rig and the reference evaluator: geometry with tolerances."""
from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
from pxr import Gf, Usd, UsdGeom

import usdrig
from rigtools import M, Posed, assert_blended, rest_positions
from usdrig.errors import UsdrigError
from usdrig.solve import Evaluator, jit, mathx
from usdrig.solve.evaluator import thread_count


@pytest.mark.parametrize("plan", ["biped", "quadruped"])
def test_rest_pose_is_bind_pose(default_rigs, plan):
    posed = Posed(default_rigs[plan] / "rig.usda")
    world = posed.evaluator.evaluate([0.0]).world[0]
    assert np.abs(world - posed.evaluator.rig.bind_world).max() < 1e-6
    local = usdrig.evaluate(posed.stage, [0.0, 5.0])  # the package-level API
    assert local.shape == (2, len(posed.tokens), 4, 4)
    assert np.abs(local - posed.evaluator.rig.rest_local).max() < 1e-6


def test_xform_ops_match_pxr(biped):
    """The compiled op composer agrees with UsdGeom for every op stack the rig uses."""
    rng = np.random.default_rng(3)
    for name in ("ctl_cog_C", "fk_forearm_L", "ik_foot_R", "ctl_world_C", "pole_arm_L"):
        prim = biped.control(name)
        for op in UsdGeom.Xformable(prim).GetOrderedXformOps():
            if op.IsInverseOp():
                continue
            value = op.Get()
            if isinstance(value, Gf.Vec3f):
                op.Set(Gf.Vec3f(*map(float, rng.uniform(-60, 60, 3))))
            elif isinstance(value, Gf.Vec3d):
                op.Set(Gf.Vec3d(*map(float, rng.uniform(-0.3, 0.3, 3))))
    biped.control("ctl_world_C").GetAttribute("xformOp:scale").Set(Gf.Vec3f(1.2, 1.2, 1.2))
    evaluation = biped.evaluator.evaluate([0.0])
    for path, world in evaluation.controls.items():
        prim = biped.stage.GetPrimAtPath(path)
        expected = np.array(UsdGeom.Xformable(prim).ComputeLocalToWorldTransform(0), float)
        if path not in biped.evaluator.rig.constraints and not any(
                p in biped.evaluator.rig.constraints for p in path.GetPrefixes()):
            assert np.allclose(world[0], expected, atol=1e-9), path


# --------------------------------------------------------------------------- two-bone IK

def arm_ik(posed: Posed, side="L", offset=(0.0, 0.0, 0.0), stretch=0.0, lock=0.0, softness=0.0):
    """The arm in IK (plain IK unless softness is given: the default eases near full reach)."""
    posed.set(f"settings_arm_{side}", "ikFk", 1.0)
    posed.set(f"settings_arm_{side}", "softness", softness)
    posed.set(f"settings_arm_{side}", "stretch", stretch)
    posed.set(f"settings_arm_{side}", "lock", lock)
    posed.translate(f"ik_hand_{side}", offset)


def test_ik_reaches_goal_with_elbow_in_pole_plane(biped):
    rest = rest_positions(biped)
    arm_ik(biped, offset=(-0.1, -0.05, 0.15))  # world axes (the IK hand is world-aligned)
    p = biped.pos()
    goal = biped.control_world("ik_hand_L")[3, :3]
    pole = biped.control_world("pole_arm_L")[3, :3]
    assert np.linalg.norm(p["hand_L"] - goal) < 1e-5
    a = p["upperarm_L"]
    normal = mathx.unit(np.cross(goal - a, pole - a))
    assert abs(np.dot(p["forearm_L"] - a, normal)) < 1e-6
    # bone lengths kept (no stretch)
    for x, y in (("upperarm_L", "forearm_L"), ("forearm_L", "hand_L")):
        assert np.linalg.norm(p[y] - p[x]) == pytest.approx(np.linalg.norm(rest[y] - rest[x]), abs=1e-9)
    # the elbow bends toward the pole side
    mid_line = a + np.dot(p["forearm_L"] - a, mathx.unit(goal - a)) * mathx.unit(goal - a)
    assert np.dot(p["forearm_L"] - mid_line, pole - mid_line) > 0


def test_ik_out_of_reach_is_straight_and_stretch_reaches(biped):
    rest = rest_positions(biped)
    l1 = np.linalg.norm(rest["forearm_L"] - rest["upperarm_L"])
    l2 = np.linalg.norm(rest["hand_L"] - rest["forearm_L"])
    arm_ik(biped, offset=(0.3, 0.0, 0.0))
    p = biped.pos()
    goal = biped.control_world("ik_hand_L")[3, :3]
    a = p["upperarm_L"]
    d = np.linalg.norm(goal - a)
    assert d > l1 + l2
    direction = mathx.unit(goal - a)
    assert np.allclose(p["hand_L"], a + (l1 + l2) * direction, atol=1e-6)
    assert np.linalg.norm(np.cross(p["forearm_L"] - a, direction)) < 1e-6  # straight
    biped.set("settings_arm_L", "stretch", 1.0)
    p = biped.pos()
    world = biped.world()
    assert np.linalg.norm(p["hand_L"] - goal) < 1e-5
    k = d / (l1 + l2)
    assert np.linalg.norm(p["forearm_L"] - p["upperarm_L"]) == pytest.approx(k * l1, rel=1e-9)
    assert np.linalg.norm(p["hand_L"] - p["forearm_L"]) == pytest.approx(k * l2, rel=1e-9)
    # length rides on the translations; the segments' scale is their girth, keeping the volume
    assert np.linalg.norm(world["upperarm_L"][0, :3]) == pytest.approx(k ** -0.5, rel=1e-3)
    assert np.linalg.norm(world["hand_L"][0, :3]) == pytest.approx(1.0, rel=1e-3)


def test_soft_ik_eases_into_full_extension(biped):
    """Softness: no snap at full reach; the end falls short smoothly; stretch 1 still reaches."""
    rest = rest_positions(biped)
    reach = np.linalg.norm(rest["forearm_L"] - rest["upperarm_L"]) + np.linalg.norm(rest["hand_L"] - rest["forearm_L"])
    arm_ik(biped)
    biped.set("settings_arm_L", "softness", 20.0)
    shoulder = biped.pos()["upperarm_L"]
    hand0 = biped.control_world("ik_hand_L")[3, :3]
    away = mathx.unit(hand0 - shoulder)
    solved, goals = [], np.linspace(0.6, 1.2, 61) * reach
    for d in goals:  # pull the goal straight out through full reach
        place_at(biped, "ik_hand_L", shoulder + away * d)
        p = biped.pos()
        solved.append(np.linalg.norm(p["hand_L"] - p["upperarm_L"]))
    # the soft zone: 20 % of the reach, but starting no nearer than the rest extension
    start = max(0.8 * reach, np.linalg.norm(rest["hand_L"] - rest["upperarm_L"]))
    solved, w = np.array(solved), reach - start
    eased = np.where(goals <= start, goals, start + w * (1 - np.exp(-(goals - start) / w)))
    assert np.allclose(solved, eased, atol=1e-6)  # the schema's formula
    steps = np.diff(solved)
    assert np.all(steps >= -1e-12) and steps.max() < 1.001 * (0.6 * reach / 60)  # monotone, never a jump
    assert solved[-1] < reach
    biped.set("settings_arm_L", "stretch", 1.0)
    assert np.linalg.norm(biped.pos()["hand_L"] - biped.control_world("ik_hand_L")[3, :3]) < 1e-5


def test_ik_elbow_lock_pins_elbow_to_pole(biped):
    arm_ik(biped, offset=(-0.1, -0.05, 0.1), lock=1.0)
    p = biped.pos()
    assert np.allclose(p["forearm_L"], biped.control_world("pole_arm_L")[3, :3], atol=1e-6)
    assert np.allclose(p["hand_L"], biped.control_world("ik_hand_L")[3, :3], atol=1e-6)


def test_ik_lock_fades_out_near_the_shoulder(biped):
    """A lock target on the root joint would collapse the upper arm: the lock fades out as
    the target nears it, continuously (no jump beside the root)."""
    arm_ik(biped, offset=(-0.1, -0.05, 0.15))
    shoulder = biped.pos()["upperarm_L"]
    place_at(biped, "pole_arm_L", shoulder)
    free = biped.pos()["forearm_L"]
    biped.set("settings_arm_L", "lock", 1.0)
    assert np.allclose(biped.pos()["forearm_L"], free, atol=1e-9)
    toward = mathx.unit(free - shoulder)  # in the bend plane, so only the lock changes
    elbows = []
    for offset in np.linspace(0.0, 0.01, 201):  # the target leaves the shoulder, 0.05 mm a step
        place_at(biped, "pole_arm_L", shoulder + toward * offset)
        elbows.append(biped.pos()["forearm_L"])
    jumps = np.linalg.norm(np.diff(elbows, axis=0), axis=1)
    assert np.all(np.isfinite(elbows)) and jumps.max() < 0.01
    assert np.linalg.norm(elbows[-1] - (shoulder + toward * 0.01)) < 1e-6  # fully locked beyond 1 %


def test_ikfk_blend(biped):
    biped.rotate("fk_upperarm_L", (30, 10, -20))
    biped.rotate("fk_forearm_L", (50, 0, 0))
    fk = biped.evaluator.evaluate([0.0]).local[0].copy()
    arm_ik(biped, offset=(-0.1, -0.05, 0.15))
    biped.set("settings_arm_L", "ikFk", 0.0)
    assert np.allclose(biped.evaluator.evaluate([0.0]).local[0], fk, atol=1e-12)
    biped.set("settings_arm_L", "ikFk", 1.0)
    ik = biped.evaluator.evaluate([0.0]).local[0].copy()
    biped.set("settings_arm_L", "ikFk", 0.5)
    half = biped.evaluator.evaluate([0.0]).local[0]
    j = biped.names.index("forearm_L")
    assert_blended(half[j], fk[j], ik[j], 0.5, "forearm_L")
    assert not np.allclose(half[j], fk[j], atol=1e-4) and not np.allclose(half[j], ik[j], atol=1e-4)


def test_fk_rotation_positive_bends_forward(biped):
    rest = rest_positions(biped)
    biped.rotate("fk_forearm_L", (40, 0, 0))
    biped.rotate("fk_forearm_R", (40, 0, 0))
    biped.rotate("fk_knee_L", (40, 0, 0))
    biped.set("settings_leg_L", "ikFk", 0.0)
    p = biped.pos()
    for side in "LR":
        assert p[f"hand_{side}"][2] > rest[f"hand_{side}"][2] + 0.05  # the hand comes forward
    assert p["ankle_L"][2] < rest["ankle_L"][2] - 0.05  # the knee flexes, the foot goes back


def place_at(posed: Posed, name: str, world_position) -> None:
    """Translate a control so that its world position is world_position."""
    parent = posed.control_world(posed.control(name).GetParent().GetName())
    local = (np.append(world_position, 1.0) @ np.linalg.inv(parent))[:3]
    posed.translate(name, local)


def test_ik_pole_on_the_line_bends_in_the_rest_plane_carried_by_the_parent(biped):
    """Pole on the shoulder-goal line: the rest bend plane, turned with the character."""
    arm_ik(biped, offset=(-0.1, -0.05, 0.15))
    elbows = []
    for turn in (0.0, 180.0, 90.0):
        biped.rotate("ctl_world_C", (0.0, turn, 0.0))
        p = biped.pos()
        place_at(biped, "pole_arm_L", p["upperarm_L"] + 0.5 * (p["hand_L"] - p["upperarm_L"]))
        p = biped.pos()
        assert np.linalg.norm(p["hand_L"] - biped.control_world("ik_hand_L")[3, :3]) < 1e-5
        world = biped.control_world("ctl_world_C")
        elbows.append((p["forearm_L"] - world[3, :3]) @ world[:3, :3].T)  # in the world control's frame
    assert np.allclose(elbows[1], elbows[0], atol=1e-6) and np.allclose(elbows[2], elbows[0], atol=1e-6)
    rest = rest_positions(biped)
    bend = biped.pos()["forearm_L"] - biped.pos()["upperarm_L"]
    assert np.linalg.norm(bend) == pytest.approx(np.linalg.norm(rest["forearm_L"] - rest["upperarm_L"]), abs=1e-6)


# --------------------------------------------------------------------------- spline IK

def test_spline_chest_control_moves_last_joint(biped):
    """Stretch 1: the chest joint sits on its control; stretch 0: the bones keep their rest
    lengths and the chest falls short of a control pulled away."""
    biped.translate("ctl_chest_C", (0.05, 0.03, 0.08))
    biped.set("settings_spine_C", "stretch", 1.0)
    p = biped.pos()
    chest_ctl = biped.control_world("ctl_chest_C")
    assert np.allclose(p["chest_C"], chest_ctl[3, :3], atol=1e-9)
    assert np.allclose(p["spine_01_C"], rest_positions(biped)["spine_01_C"], atol=1e-9)  # hips unmoved
    biped.set("settings_spine_C", "stretch", 0.0)
    p, rest = biped.pos(), rest_positions(biped)
    names = ["hips_C", "spine_01_C", "spine_02_C", "spine_03_C", "chest_C"]
    for a, b in zip(names, names[1:]):
        assert np.linalg.norm(p[b] - p[a]) == pytest.approx(np.linalg.norm(rest[b] - rest[a]), rel=1e-9)
    assert np.linalg.norm(p["chest_C"] - chest_ctl[3, :3]) > 0.01


def test_spline_stretch_scales_joints_by_arc_length(biped):

    biped.translate("ctl_chest_C", (0.0, 0.12, 0.0))
    biped.set("settings_spine_C", "stretch", 1.0)
    w = biped.world()
    rest = rest_positions(biped)
    names = ["spine_01_C", "spine_02_C", "spine_03_C", "chest_C"]
    rest_len = sum(np.linalg.norm(rest[b] - rest[a]) for a, b in zip(names, names[1:]))
    posed_len = sum(np.linalg.norm(w[b][3, :3] - w[a][3, :3]) for a, b in zip(names, names[1:]))
    assert posed_len / rest_len > 1.05
    for a, b in zip(names, names[1:]):  # every bone by arc length over rest length (near straight: chords)
        ratio = np.linalg.norm(w[b][3, :3] - w[a][3, :3]) / np.linalg.norm(rest[b] - rest[a])
        assert ratio == pytest.approx(posed_len / rest_len, rel=2e-3)
        # girth keeps the volume: the cross-section scales by ratio^(-1/2) (volume 1)
        assert np.linalg.norm(w[a][0, :3]) == pytest.approx(ratio ** -0.5, rel=2e-3)
    assert np.linalg.norm(w["chest_C"][0, :3]) == pytest.approx(1.0, rel=1e-3)


def test_spline_twist_is_distributed(biped):
    biped.rotate("ctl_chest_C", (0, 60, 0))
    w = biped.world()
    bind = {n: biped.evaluator.rig.bind_world[i] for i, n in enumerate(biped.names)}
    angles = []
    for name in ("spine_01_C", "spine_02_C", "spine_03_C", "chest_C"):
        x0, x = bind[name][0, :3], w[name][0, :3] / np.linalg.norm(w[name][0, :3])
        angles.append(np.degrees(np.arccos(np.clip(np.dot(x0, x), -1, 1))))
    assert angles[0] < 5.0 and angles[-1] == pytest.approx(60.0, abs=1.0)
    assert all(a < b for a, b in zip(angles, angles[1:]))


# --------------------------------------------------------------------------- foot roll

def test_foot_roll_pivots(biped):
    rest = rest_positions(biped)
    heel = biped.control_world("piv_foot_heel_L")[3, :3]
    biped.set("ik_foot_L", "roll", 20.0)
    p = biped.pos()
    assert np.allclose(p["ball_L"], rest["ball_L"], atol=1e-6)  # about the ball
    assert p["ankle_L"][1] > rest["ankle_L"][1] + 0.01  # heel up
    biped.set("ik_foot_L", "roll", 80.0)
    p = biped.pos()
    assert np.allclose(p["toe_L"], rest["toe_L"], atol=1e-6)  # about the toe tip
    assert p["ball_L"][1] > rest["ball_L"][1] + 0.01
    biped.set("ik_foot_L", "roll", -20.0)
    p = biped.pos()
    assert p["toe_L"][1] > rest["toe_L"][1] + 0.02  # back on the heel, toes up
    assert np.linalg.norm(p["ankle_L"] - heel) == pytest.approx(np.linalg.norm(rest["ankle_L"] - heel), abs=1e-9)


def angle_between(u, v) -> float:
    return float(np.degrees(np.arccos(np.clip(np.dot(u, v) / np.linalg.norm(u) / np.linalg.norm(v), -1, 1))))


def turned_about_vertical(point, centre, degrees):
    """point turned about the vertical line through centre (+ turns +Z toward +X)."""
    rel = np.asarray(point, float) - centre
    a = np.radians(degrees)
    return centre + np.array([rel[0] * np.cos(a) + rel[2] * np.sin(a), rel[1], -rel[0] * np.sin(a) + rel[2] * np.cos(a)])


def test_turning_the_ik_foot_about_x_turns_the_whole_foot_about_the_ankle(biped):
    """What ankleRoll did (it was a duplicate of this): the control's own rotation, toes included."""
    rest = rest_positions(biped)
    biped.rotate("ik_foot_L", (30.0, 0.0, 0.0))
    p = biped.pos()
    assert np.allclose(p["ankle_L"], rest["ankle_L"], atol=1e-6)
    assert angle_between(p["toe_L"] - p["ankle_L"], rest["toe_L"] - rest["ankle_L"]) == pytest.approx(30.0, abs=0.5)
    biped.rotate("ik_foot_L", (0.0, 0.0, 0.0))
    biped.set("ik_foot_L", "ballLift", 30.0)  # the heel about the ball, the toes stay
    p = biped.pos()
    assert np.allclose(p["ball_L"], rest["ball_L"], atol=1e-6) and np.allclose(p["toe_L"], rest["toe_L"], atol=1e-6)
    assert p["ankle_L"][1] > rest["ankle_L"][1] + 0.01


@pytest.mark.parametrize("attr, pivot", [("heelSwivel", "piv_foot_heel_L"), ("toeSwivel", "piv_foot_ball_swivel_L")])
def test_heel_and_toe_swivel_turn_the_foot_about_a_vertical_axis(biped, attr, pivot):
    """heelSwivel turns the whole foot about the vertical through the heel, toeSwivel about
    the vertical through the ball; > 0 turns the toes outward, on both sides."""
    rest = rest_positions(biped)
    centre = biped.control_world(pivot)[3, :3]
    for side in "LR":
        biped.set(f"ik_foot_{side}", attr, 25.0)
    p = biped.pos()
    for goal in ("goal_foot_ankle_L", "goal_foot_ball_L"):  # what the leg's IK reaches
        rest_at = biped.evaluator.rest_world(next(x for x in biped.evaluator.rig.xforms if x.name == goal))[3, :3]
        assert np.allclose(biped.control_world(goal)[3, :3], turned_about_vertical(rest_at, centre, 25.0),
                           atol=1e-9), goal
    assert np.linalg.norm(p["ankle_L"] - biped.control_world("goal_foot_ankle_L")[3, :3]) < 1e-4  # soft IK's ease
    assert p["toe_L"][0] > rest["toe_L"][0] + 0.01  # outward: +X on the left
    for joint in ("ankle", "ball", "toe", "knee"):
        assert np.allclose(p[f"{joint}_R"], M @ p[f"{joint}_L"], atol=1e-6), joint


def test_paw_attributes_are_not_redundant(quadruped, biped):
    """The hind paw's ankle is its ball: no ballLift or toeSwivel beside hockAngle; no foot
    has ankleRoll (rotating the control about X does that)."""
    hind = {a.GetName() for a in quadruped.control("ik_hind_paw_L").GetAttributes()}
    front = {a.GetName() for a in quadruped.control("ik_front_paw_L").GetAttributes()}
    foot = {a.GetName() for a in biped.control("ik_foot_L").GetAttributes()}
    assert {"usdrig:attr:hockAngle", "usdrig:attr:roll", "usdrig:attr:toeLift", "usdrig:attr:heelSwivel"} <= hind
    assert not {"usdrig:attr:ankleRoll", "usdrig:attr:ballLift", "usdrig:attr:toeSwivel"} & hind
    for attrs in (front, foot):
        assert {"usdrig:attr:ballLift", "usdrig:attr:heelSwivel", "usdrig:attr:toeSwivel"} <= attrs
        assert "usdrig:attr:ankleRoll" not in attrs


def test_bank_tilts_about_outer_then_inner_pivot(biped):
    rest = rest_positions(biped)
    outer = biped.control_world("piv_foot_bank_out_L")[3, :3]
    inner = biped.control_world("piv_foot_bank_in_L")[3, :3]
    biped.set("ik_foot_L", "bank", 15.0)
    p = biped.pos()
    assert np.linalg.norm(p["ball_L"] - outer) == pytest.approx(np.linalg.norm(rest["ball_L"] - outer), abs=1e-9)
    assert p["ball_L"][0] > rest["ball_L"][0]  # rolls outward (+X on the left)
    biped.set("ik_foot_L", "bank", -15.0)
    p = biped.pos()
    assert np.linalg.norm(p["ball_L"] - inner) == pytest.approx(np.linalg.norm(rest["ball_L"] - inner), abs=1e-9)
    assert p["ball_L"][0] < rest["ball_L"][0]


def test_foot_roll_is_positive_forward_on_both_sides(biped):
    rest = rest_positions(biped)
    for side in "LR":
        biped.set(f"ik_foot_{side}", "roll", 25.0)
        biped.set(f"ik_foot_{side}", "toeLift", 30.0)
    p = biped.pos()
    for side in "LR":
        assert p[f"ankle_{side}"][1] > rest[f"ankle_{side}"][1]
    assert np.allclose(p["ankle_R"], M @ p["ankle_L"], atol=1e-9)
    assert np.allclose(p["toe_R"], M @ p["toe_L"], atol=1e-9)
    assert p["toe_L"][1] > rest["toe_L"][1]  # toe lift lifts


# --------------------------------------------------------------------------- spaces

def test_head_space_switch_world_keeps_orientation(biped):
    def head_rotation():
        return biped.world()["head_C"][:3, :3]

    rest = head_rotation().copy()
    biped.rotate("ctl_chest_C", (25, 0, 0))
    following = head_rotation().copy()
    assert not np.allclose(following, rest, atol=1e-3)
    biped.set("ctl_head_C", "followNeck", 0.0)
    biped.set("ctl_head_C", "followBody", 0.0)
    assert np.allclose(head_rotation(), rest, atol=1e-9)  # world: orientation held
    biped.set("ctl_head_C", "followNeck", 0.5)
    half = head_rotation()
    angle = lambda a, b: np.degrees(np.arccos(np.clip((np.trace(a @ b.T) - 1) / 2, -1, 1)))  # noqa: E731
    assert angle(half, rest) == pytest.approx(angle(following, rest) / 2, abs=0.5)


def test_ik_hand_space_follows_chest_when_asked(biped):
    arm_ik(biped, offset=(-0.12, 0.1, 0.0))  # toward the shoulder (world axes): well within reach
    before = biped.pos()["hand_L"].copy()
    biped.rotate("ctl_chest_C", (0, 10, 0))
    assert np.allclose(biped.pos()["hand_L"], before, atol=1e-9)  # world space by default
    biped.set("ik_hand_L", "followChest", 1.0)
    assert not np.allclose(biped.pos()["hand_L"], before, atol=1e-3)


# --------------------------------------------------------------------------- symmetry, isolation

def test_equal_values_give_mirror_poses(biped):
    for side in "LR":
        biped.rotate(f"fk_upperarm_{side}", (20, 15, -30))
        biped.rotate(f"fk_forearm_{side}", (45, -10, 5))
        biped.rotate(f"ctl_clavicle_{side}", (5, 10, 15))
        biped.translate(f"ik_foot_{side}", (0.05, 0.1, 0.1))
        biped.rotate(f"ik_foot_{side}", (10, 20, 5))
        biped.set(f"ik_foot_{side}", "bank", 10.0)
        biped.translate(f"pole_leg_{side}", (0.1, 0.0, 0.0))
    p = biped.pos()
    pairs = [n for n in p if n.endswith("_L")]
    for name in pairs:
        assert np.allclose(p[name[:-2] + "_R"], M @ p[name], atol=1e-6), name


@pytest.mark.parametrize("part", ["arm_L", "leg_R", "neck_C", "spine_C", "root_C", "jaw_C"])
def test_deactivating_a_part_leaves_the_rest_working(default_rigs, part):
    full = Posed(default_rigs["biped"] / "rig.usda")
    cut = Posed(default_rigs["biped"] / "rig.usda")
    for posed in (full, cut):
        posed.rotate("fk_forearm_R", (30, 0, 0))
        posed.set("settings_arm_R", "ikFk", 0.0)
        posed.set("ik_foot_L", "roll", 20.0)
        posed.rotate("ctl_jaw_C", (15, 0, 0))
    cut.deactivate(f"/Biped/Rig/{part}")
    p_full, p_cut = full.pos(), cut.pos()
    assert all(np.all(np.isfinite(v)) for v in p_cut.values())
    joints = full.evaluator.rig
    owner = {}
    stage = full.stage
    for prim in stage.GetPrimAtPath("/Biped/Rig").GetChildren():
        for t in prim.GetAttribute("usdrig:part:joints").Get():
            owner[t.rsplit("/", 1)[-1]] = prim.GetName()
    independent = {"arm_L": ["forearm_R", "ankle_L", "jaw_C"], "leg_R": ["forearm_R", "ankle_L", "jaw_C"],
                   "neck_C": ["forearm_R", "ankle_L"], "jaw_C": ["forearm_R", "ankle_L", "head_C"],
                   "spine_C": ["ankle_L"], "root_C": ["jaw_C"]}[part]
    for name in independent:
        assert np.allclose(p_cut[name], p_full[name], atol=1e-9), name
    del joints


# --------------------------------------------------------------------------- conventions

def test_controls_zero_at_rest_and_purposes_unique(biped):
    seen = {}
    for name, prim in biped.controls.items():
        xformable = UsdGeom.Xformable(prim)
        assert np.allclose(np.array(xformable.GetLocalTransformation(0)), np.eye(4), atol=1e-12), name
        pivots = {op.GetName() for op in xformable.GetOrderedXformOps() if op.IsInverseOp()}  # fixed pivots
        for op in xformable.GetOrderedXformOps():
            if op.GetName() in pivots:  # fixed pivots and rotate axes: pairs that cancel
                continue
            value = np.array(op.Get(), float)
            expected = 1.0 if op.GetOpType() == UsdGeom.XformOp.TypeScale else 0.0
            assert np.allclose(value, expected), (name, op.GetName())
        parent = prim.GetParent()
        if parent.GetName() == f"{name}_driven":  # an attribute layer between offset and control
            parent = parent.GetParent()
        assert parent.GetName() == f"{name}_offset" and parent.GetTypeName() == "Xform"
        shape = prim.GetChild(f"{name}_shape")
        assert shape.GetTypeName() == "BasisCurves"
        colour = tuple(np.round(np.array(shape.GetAttribute("primvars:displayColor").Get()[0]), 3))
        purpose = prim.GetAttribute("usdrig:control:role").Get()
        key = (prim.GetAttribute("usdrig:control:shape").Get(), colour)
        assert seen.setdefault(key, purpose) == purpose, (name, key)


def test_no_redundant_drivers_and_attribute_ranges(biped):
    slots = set()
    for prim in biped.stage.Traverse():
        if prim.GetTypeName() == "UsdrigFkDriver":
            key = (prim.GetAttribute("usdrig:joint").Get(), prim.GetAttribute("usdrig:order").Get())
            assert key not in slots, key
            slots.add(key)
    assert len(slots) > 20
    from usdrig.validate import BLEND_PREFIXES as blend
    for name, prim in biped.controls.items():
        for attr in prim.GetAttributes():
            if not attr.GetName().startswith("usdrig:attr:"):
                continue
            short = attr.GetName().split(":")[-1]
            limits = attr.GetHardLimits()
            expected = (0.0, 1.0) if short.startswith(blend) else (-180.0, 180.0)
            assert (limits.GetMinimum(), limits.GetMaximum()) == expected, (name, short)
            assert attr.IsCustom()


def test_right_offsets_mirror_left(biped):
    for name, prim in biped.controls.items():
        if not name.endswith("_L"):
            continue
        left = np.array(UsdGeom.Xformable(prim).ComputeLocalToWorldTransform(0))
        right = np.array(UsdGeom.Xformable(biped.controls[name[:-2] + "_R"]).ComputeLocalToWorldTransform(0))
        assert np.allclose(right, left @ np.diag([-1.0, 1, 1, 1]), atol=1e-9), name
        assert prim.GetRelationship("usdrig:control:mirror").GetTargets()[0].name == name[:-2] + "_R"


# --------------------------------------------------------------------------- schema details

@pytest.mark.parametrize("plan", ["biped", "quadruped"])
def test_the_neck_stays_on_the_chest(default_rigs, plan):
    """Whatever the neck's orientation space and the spine's IK/FK blend, neck_01 stays where
    the chest joint carries it (rooted spline), and followChest 0 turns it to world."""
    posed = Posed(default_rigs[plan] / "rig.usda")
    posed.translate("ctl_cog_C", (0.1, -0.05, 0.2))
    posed.rotate("ctl_cog_C", (20.0, 35.0, -15.0))
    posed.rotate("ctl_chest_C", (25.0, -30.0, 10.0))
    posed.rotate("ctl_hips_C", (-10.0, 15.0, 5.0))
    posed.rotate("fk_chest_C", (15.0, 20.0, 5.0))
    posed.rotate("ctl_neck_C", (20.0, 10.0, -10.0))
    rest = rest_positions(posed)
    gap = np.linalg.norm(rest["neck_01_C"] - rest["chest_C"])
    settings = next(n for n in posed.controls if n.startswith("settings_spine"))
    orientations = {}
    for follow, ikfk in ((1.0, 1.0), (0.5, 1.0), (0.0, 1.0), (1.0, 0.5), (1.0, 0.0)):
        posed.set("ctl_neck_C", "followChest", follow)
        posed.set(settings, "ikFk", ikfk)
        world = posed.world()
        assert np.linalg.norm(world["neck_01_C"][3, :3] - world["chest_C"][3, :3]) == pytest.approx(gap, abs=1e-6)
        orientations[(follow, ikfk)] = posed.control_world("ctl_neck_C")[:3, :3]
    assert not np.allclose(orientations[(0.0, 1.0)], orientations[(1.0, 1.0)], atol=1e-3)
    posed.set(settings, "ikFk", 1.0)
    posed.set("ctl_neck_C", "followChest", 0.0)
    posed.rotate("ctl_cog_C", (-25.0, 5.0, 30.0))  # the body turns: a world-oriented neck does not
    assert np.allclose(posed.control_world("ctl_neck_C")[:3, :3], orientations[(0.0, 1.0)], atol=1e-9)
    posed.set("ctl_neck_C", "followChest", 1.0)
    assert not np.allclose(posed.control_world("ctl_neck_C")[:3, :3], orientations[(1.0, 1.0)], atol=1e-3)


@pytest.mark.parametrize("plan", ["biped", "quadruped"])
@pytest.mark.parametrize("ik", [0.0, 1.0])
def test_the_world_control_carries_the_whole_character(default_rigs, plan, ik):
    """Moving, turning and scaling the world control moves every joint rigidly, IK limbs,
    splines and 'world'-space controls included (world space follows the world control)."""
    posed = Posed(default_rigs[plan] / "rig.usda")
    for name in posed.controls:
        if name.startswith("settings_") and posed.control(name).GetAttribute("usdrig:attr:ikFk"):
            posed.set(name, "ikFk", ik)
    posed.rotate("ctl_world_C", (10.0, 70.0, -5.0))
    posed.translate("ctl_world_C", (0.3, 0.1, -0.2))
    posed.control("ctl_world_C").GetAttribute("xformOp:scale").Set(Gf.Vec3f(1.3, 1.3, 1.3))
    world = posed.control_world("ctl_world_C")
    joints = posed.evaluator.evaluate([0.0]).world[0]
    assert np.abs(joints - posed.evaluator.rig.bind_world @ world).max() < 1e-6
    hand = next(n for n in posed.controls if n.startswith("ik_") and n.endswith("_L"))
    path = posed.control(hand).GetPath()
    assert np.allclose(posed.control_world(hand), posed.evaluator.rest_world(path) @ world, atol=1e-9)


def test_constraint_influence_blends_over_the_hierarchy(biped):
    """A constraint's influence blends its result over the constrained Xform's own world."""
    biped.rotate("ctl_head_C", (30.0, 20.0, 0.0))
    constraint = next(p for p in biped.stage.Traverse() if p.GetName() == "jaw_space_C_constraint")
    space = next(p for p in biped.stage.Traverse() if p.GetName() == "jaw_space_C")
    worlds = {}
    for weight in (0.0, 0.5, 1.0):
        constraint.GetAttribute("usdrig:influence").Set(weight)
        worlds[weight] = biped.control_world("jaw_space_C")
    hierarchy = np.array(UsdGeom.Xformable(space).ComputeLocalToWorldTransform(0), float)
    assert np.allclose(worlds[0.0], hierarchy, atol=1e-9)
    assert not np.allclose(worlds[1.0], hierarchy, atol=1e-3)
    assert np.allclose(worlds[0.5][3, :3], (worlds[0.0][3, :3] + worlds[1.0][3, :3]) / 2, atol=1e-9)
    full = np.degrees(np.arccos((np.trace(worlds[1.0][:3, :3] @ worlds[0.0][:3, :3].T) - 1) / 2))
    half = np.degrees(np.arccos((np.trace(worlds[0.5][:3, :3] @ worlds[0.0][:3, :3].T) - 1) / 2))
    assert half == pytest.approx(full / 2, abs=1e-6)


def test_driven_key_influence_scales_its_output(biped):
    keys = [p for p in biped.stage.Traverse() if p.GetName().startswith("dk_curl_index_01_L")]
    assert keys
    biped.set("settings_hand_L", "curl", 100.0)
    j = biped.names.index("index_01_L")

    def curl_angle():
        local = biped.evaluator.evaluate([0.0]).local[0, j]
        delta = local[:3, :3] @ biped.evaluator.rig.rest_local[j, :3, :3].T
        return np.degrees(np.arctan2(delta[1, 2], delta[1, 1]))

    full = curl_angle()
    for weight, expected in ((0.5, full / 2), (0.0, 0.0)):
        for key in keys:
            key.GetAttribute("usdrig:influence").Set(weight)
        assert curl_angle() == pytest.approx(expected, abs=1e-6)
    assert abs(full) > 30.0


def test_orient_samples_interpolate_as_usd_does(biped):
    """Quaternion samples slerp on the shorter arc, as UsdGeom computes them."""
    prim = biped.control("ctl_cog_C")
    xformable = UsdGeom.Xformable(prim)
    order = list(xformable.GetXformOpOrderAttr().Get())
    orient = xformable.AddOrientOp(opSuffix="extra")
    orient.Set(Gf.Quatf(0.9, Gf.Vec3f(0.3, 0.2, 0.1)).GetNormalized(), 0.0)
    orient.Set(Gf.Quatf(-0.5, Gf.Vec3f(-0.1, 0.7, -0.4)).GetNormalized(), 10.0)  # the far hemisphere
    xformable.GetXformOpOrderAttr().Set(order + ["xformOp:orient:extra"])
    evaluator = Evaluator(biped.stage, "<test>")
    for t in (-2.0, 0.0, 3.0, 5.0, 7.5, 10.0, 12.0):
        world = evaluator.evaluate([t]).controls[prim.GetPath()][0]
        expected = np.array(xformable.ComputeLocalToWorldTransform(t), float)
        assert np.allclose(world, expected, atol=1e-6), t


@pytest.mark.parametrize("times", [[float("nan")], [[1.0, 2.0]], ["soon"], [float("inf")]])
def test_bad_times_are_refused(biped, times):
    with pytest.raises(UsdrigError, match="times must"):
        biped.evaluator.evaluate(times)


def test_read_only_times_evaluate_alike(biped):
    biped.rotate("fk_forearm_L", (0.0, 0.0, 30.0), time=10.0)
    biped.rotate("fk_forearm_L", (0.0, 0.0, 0.0), time=0.0)
    times = np.linspace(0.0, 10.0, 5)
    expected = biped.evaluator.evaluate(times).world
    times.flags.writeable = False
    assert np.array_equal(biped.evaluator.evaluate(times).world, expected)


def test_similarity_inverse_may_overwrite_its_input():
    from usdrig.solve import linalg

    m = np.eye(4)
    m[:3, :3] = mathx.axis_rotation(2, np.array([40.0]))[0] * 1.5
    m[3, :3] = (0.2, -0.4, 1.0)
    expected = np.linalg.inv(m)
    linalg.similarity_inverse(m, m)
    assert np.allclose(m, expected, atol=1e-12)


# --------------------------------------------------------------------------- batches, errors

def test_batch_equals_single_frames(biped):
    for t, angle in ((1.0, 0.0), (10.0, 40.0), (20.0, -30.0)):
        biped.rotate("fk_upperarm_L", (angle, angle / 2, 0), time=t)
        biped.set("ik_foot_R", "roll", angle, time=t)
        biped.translate("ctl_chest_C", (0.0, angle / 400, 0.0), time=t)
    times = np.array([1.0, 4.0, 10.0, 15.5, 20.0])
    batch = biped.evaluator.evaluate(times).local
    for i, t in enumerate(times):
        assert np.allclose(batch[i], biped.evaluator.evaluate([t]).local[0], atol=1e-12)
    assert not np.allclose(batch[0], batch[2])


def test_threaded_batch_is_bit_identical(biped, monkeypatch):
    """Long batches are cut into chunks run by several threads: same bits as one thread."""
    for t, angle in ((0.0, -20.0), (300.0, 35.0)):
        biped.rotate("fk_upperarm_L", (angle, 0.0, angle / 3), time=t)
        biped.set("settings_arm_L", "ikFk", abs(angle) / 40, time=t)
        biped.set("ik_foot_R", "roll", angle, time=t)
    times = np.linspace(0.0, 300.0, 301)
    monkeypatch.setenv("USDRIG_THREADS", "1")
    serial = biped.evaluator.evaluate(times)
    monkeypatch.setenv("USDRIG_THREADS", "3")
    threaded = biped.evaluator.evaluate(times)
    joints_only = biped.evaluator.evaluate(times, controls=False)
    assert np.array_equal(serial.local, threaded.local) and np.array_equal(serial.world, threaded.world)
    assert np.array_equal(serial.controls.array, threaded.controls.array)
    assert np.array_equal(joints_only.world, serial.world) and joints_only.controls is None
    hand = biped.names.index("hand_L")
    assert np.linalg.norm(serial.world[0, hand, 3, :3] - serial.world[-1, hand, 3, :3]) > 0.05


def test_thread_count_comes_from_the_environment(monkeypatch):
    monkeypatch.setenv("USDRIG_THREADS", "2")
    assert thread_count() == 2
    for bad in ("0", "two", "-1"):
        monkeypatch.setenv("USDRIG_THREADS", bad)
        with pytest.raises(UsdrigError, match="USDRIG_THREADS"):
            thread_count()


def test_kernel_cache_stamp_covers_every_kernel_source():
    """numba stamps a cached function with its own file only; usdrig stamps every kernel
    with all kernel sources, which must list each module a kernel is compiled from."""
    solve = Path(jit.__file__).parent
    compiled = {p.name for p in solve.glob("*.py") if "@kernel" in p.read_text()}
    read = {f"{m}.py" for name in compiled
            for m in re.findall(r"^from \.(\w+) import", (solve / name).read_text(), re.M)}
    assert {"vm.py", "linalg.py"} <= compiled
    assert compiled | read <= set(jit.KERNEL_SOURCES)


def test_constraint_cycle_is_rejected(default_rigs):
    stage = Usd.Stage.Open(str(default_rigs["biped"] / "rig.usda"))
    stage.SetEditTarget(stage.GetSessionLayer())
    chest_space = stage.GetPrimAtPath("/Biped/Rig/spine_C/spine_C_operators/spine_space_C_constraint")
    head = [p for p in stage.Traverse() if p.GetName() == "ctl_head_C"][0]
    chest_space.GetRelationship("usdrig:targets").SetTargets([head.GetPath()])
    with pytest.raises(UsdrigError, match="dependency cycle"):
        Evaluator(stage, "shot.usda")


def test_eval_cli_json(default_rigs, cli):
    import json

    result = cli("eval", default_rigs["quadruped"] / "rig.usda", "--time", "3")
    assert result.code == 0, result.err
    data = json.loads(result.out)
    assert (data["time"], data["space"]) == (3.0, "world")
    assert data["joints"]["root_C/pelvis_C"] == pytest.approx([0.0, 0.55, -0.25])
    result = cli("eval", default_rigs["quadruped"] / "rig.usda", "--matrices")
    assert len(json.loads(result.out)["joints"]["root_C"]) == 4


def test_spine_in_fk_carries_neck_and_arms(biped):
    """With the spine switched to FK, the neck and the arms follow the FK chest."""
    biped.set("settings_spine_C", "ikFk", 0.0)
    biped.rotate("fk_spine_02_C", (20, 10, 0))
    w = biped.world()
    bind = {n: biped.evaluator.rig.bind_world[i] for i, n in enumerate(biped.names)}
    chest_motion = np.linalg.inv(bind["chest_C"]) @ w["chest_C"]
    assert not np.allclose(chest_motion, np.eye(4), atol=1e-3)
    for name in ("neck_01_C", "clavicle_L", "hand_L", "index_03_R", "head_end_C"):
        assert np.allclose(w[name][3, :3], (bind[name] @ chest_motion)[3, :3], atol=1e-6), name
    biped.set("settings_spine_C", "ikFk", 1.0)  # back to the spline: they follow its chest control
    biped.rotate("ctl_chest_C", (0, 15, 0))
    w = biped.world()
    chest_motion = np.linalg.inv(bind["chest_C"]) @ w["chest_C"]
    assert np.allclose(w["hand_L"][3, :3], (bind["hand_L"] @ chest_motion)[3, :3], atol=1e-3)


def test_weighted_spaces_blend_as_an_ordered_stack(biped):
    """Two partial weights (the IK hand's followBody 0.3 and followChest 0.4): from the base
    (the world control, weight 0.3), each target blends in by its share of the weight so far,
    rotations by slerp and the space's origin linearly - what a DCC's constraint stack does."""
    from scipy.spatial.transform import Rotation, Slerp

    biped.rotate("ctl_world_C", (0.0, 25.0, 0.0))
    biped.translate("ctl_cog_C", (0.1, -0.05, 0.1))
    biped.rotate("ctl_cog_C", (10.0, 40.0, -5.0))
    biped.rotate("ctl_chest_C", (-20.0, -35.0, 15.0))
    biped.set("ik_hand_L", "followBody", 0.3)
    biped.set("ik_hand_L", "followChest", 0.4)
    ev = biped.evaluator
    path = next(p for p in ev.rig.xforms if p.name == "arm_ik_space_L")
    controls = ev.evaluate([0.0]).controls

    def motion(name):
        p = next(x for x in ev.rig.xforms if x.name == name)
        return np.linalg.inv(ev.rest_world(p)) @ controls[p][0]

    origin = np.append(ev.rest_world(path)[3, :3], 1.0)
    rot, pos = Rotation.from_matrix(motion("ctl_world_C")[:3, :3].T), (origin @ motion("ctl_world_C"))[:3]
    body, chest = float(np.float32(0.3)), float(np.float32(0.4))  # the attributes are floats
    held = 1.0 - body - chest
    for name, w in (("ctl_cog_C", body), ("chest_follow_C", chest)):
        held += w
        m = motion(name)
        rot = Slerp([0, 1], Rotation.concatenate([rot, Rotation.from_matrix(m[:3, :3].T)]))(w / held)
        pos = pos + ((origin @ m)[:3] - pos) * w / held
    got = controls[path][0]
    want_rot = (ev.rest_world(path)[:3, :3] @ rot.as_matrix().T)
    assert np.abs(got[3, :3] - pos).max() < 1e-9
    assert np.abs(got[:3, :3] - want_rot).max() < 1e-9
