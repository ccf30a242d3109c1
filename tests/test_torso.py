"""Torso and stretch as an animator uses them: FK/spline blends that keep the body together,
spline chains that keep their lengths, volume-preserving squash and stretch, soft IK that
leaves the rest pose alone."""
from __future__ import annotations

import numpy as np
import pytest
from pxr import Sdf, Usd, UsdGeom

from rigtools import Posed, rest_positions

SPINE = {"biped": ["hips_C", "spine_01_C", "spine_02_C", "spine_03_C", "chest_C"],
         "quadruped": ["pelvis_C", "spine_01_C", "spine_02_C", "spine_03_C", "chest_C"]}
NECK = ["chest_C", "neck_01_C", "neck_02_C", "head_C", "head_end_C"]
TAIL = ["tail_01_C", "tail_02_C", "tail_03_C", "tail_04_C", "tail_05_C", "tail_end_C"]


def lengths(pos, chain) -> np.ndarray:
    return np.array([np.linalg.norm(pos[b] - pos[a]) for a, b in zip(chain, chain[1:])])


def xform_path(posed: Posed, name: str) -> Sdf.Path:
    return next(p for p in posed.evaluator.rig.xforms if p.name == name)


CHEST_RIDERS = {"biped": ("chest_follow_C", "neck_anchor_C", "arm_space_L", "arm_space_R"),
                "quadruped": ("chest_follow_C", "neck_anchor_C", "front_leg_space_L", "front_leg_space_R")}


def riders(posed: Posed, spaces, posed_controls: set[str]) -> list[Sdf.Path]:
    """The control-rig Xforms in spaces that ride on a joint (and everything under them),
    except those below a control the test moves (they move with it, not with the joint)."""
    roots = [xform_path(posed, s) for s in spaces]
    out = []
    for path in posed.evaluator.rig.xforms:
        if any(path.HasPrefix(r) for r in roots) and not any(e in posed_controls for e in path.pathString.split("/")):
            out.append(path)
    return out


def assert_rides(posed: Posed, paths, joint: str, world) -> None:
    """Each Xform keeps its rest offset to the joint: W = R * inverse(B_joint) * W_joint."""
    ev = posed.evaluator
    j = posed.names.index(joint)
    carry = np.linalg.inv(ev.rig.bind_world[j]) @ world[joint]
    controls = ev.evaluate([0.0]).controls
    for path in paths:
        assert np.abs(controls[path][0] - ev.rest_world(path) @ carry).max() < 1e-6, (path, joint)


@pytest.mark.parametrize("plan", ["biped", "quadruped"])
def test_spine_blends_keep_the_body_together(default_rigs, plan):
    posed = Posed(default_rigs[plan] / "rig.usda")
    rest = rest_positions(posed)
    spine, neck = SPINE[plan], NECK
    rest_spine, rest_neck = lengths(rest, spine), lengths(rest, neck)
    moved = {"fk_spine_01_C", "fk_spine_02_C", "fk_spine_03_C", "ctl_neck_C", "ctl_head_C", "ctl_chest_C",
             "ctl_hips_C"}
    chest_riders = riders(posed, CHEST_RIDERS[plan], moved)
    assert len(chest_riders) > (10 if plan == "biped" else 8)
    neck01 = posed.names.index("neck_01_C")
    neck01_local = posed.evaluator.rig.rest_local[neck01]
    rng = np.random.default_rng(12)
    for _ in range(20):
        for name in moved:
            posed.rotate(name, rng.uniform(-40, 40, 3))
        for ikfk in (0.0, 0.25, 0.5, 0.75, 1.0):
            posed.set("settings_spine_C", "ikFk", ikfk)
            world = posed.world()
            pos = {n: m[3, :3] for n, m in world.items()}
            assert np.allclose(lengths(pos, spine) / rest_spine, 1.0, atol=1e-6, rtol=0), ikfk
            assert np.allclose(lengths(pos, neck) / rest_neck, 1.0, atol=1e-6, rtol=0), ikfk
            carried = (neck01_local @ world["chest_C"])[3, :3]
            assert np.linalg.norm(pos["neck_01_C"] - carried) < 1e-6
            assert_rides(posed, chest_riders, "chest_C", world)


def test_arm_blends_keep_the_hand_controls_on_the_hand(biped):
    moved = {"fk_upperarm_L", "fk_forearm_L", "fk_hand_L", "ik_hand_L", "ctl_clavicle_L"}
    hand_riders = riders(biped, ["hand_space_L"], moved)
    assert len(hand_riders) > 20  # the settings and every finger control with their offsets
    rng = np.random.default_rng(3)
    for _ in range(10):
        for name in moved:
            biped.rotate(name, rng.uniform(-40, 40, 3))
        biped.translate("ik_hand_L", rng.uniform(-0.15, 0.15, 3))
        for ikfk in (0.0, 0.5, 1.0):
            biped.set("settings_arm_L", "ikFk", ikfk)
            assert_rides(biped, hand_riders, "hand_L", biped.world())


@pytest.mark.parametrize("plan, settings, chain, end, mid", [
    ("biped", "settings_spine_C", SPINE["biped"], "ctl_chest_C", "ctl_spine_mid_C"),
    ("quadruped", "settings_spine_C", SPINE["quadruped"], "ctl_chest_C", "ctl_spine_mid_C"),
    ("quadruped", "settings_tail_C", ["pelvis_C"] + TAIL, "ctl_tail_tip_C", "ctl_tail_mid_C"),
    ("biped", None, NECK[:4], "ctl_head_C", None),
])
def test_spline_chains_keep_their_lengths_or_span_the_curve(default_rigs, plan, settings, chain, end, mid):
    posed = Posed(default_rigs[plan] / "rig.usda")
    if settings == "settings_tail_C":
        posed.set(settings, "ikFk", 1.0)
    stretch = (settings, "stretch") if settings else ("ctl_head_C", "neckStretch")
    rest = rest_positions(posed)
    rest_len = lengths(rest, chain)
    size = rest_len.sum()
    rng = np.random.default_rng(len(chain))
    end_joint = chain[-1]
    j = posed.names.index(end_joint)
    bind = posed.evaluator.rig.bind_world[j]
    for _ in range(10):
        posed.translate(end, rng.uniform(-0.15, 0.15, 3) * size / np.sqrt(3))
        posed.rotate(end, rng.uniform(-30, 30, 3))
        if mid:
            posed.translate(mid, rng.uniform(-0.15, 0.15, 3) * size / np.sqrt(3))
        posed.set(*stretch, 0.0)
        world = posed.world()
        pos = {n: m[3, :3] for n, m in world.items()}
        assert np.allclose(lengths(pos, chain) / rest_len, 1.0, atol=1e-6, rtol=0)
        control = posed.control_world(end)
        motion = np.linalg.inv(posed.evaluator.rest_world(xform_path(posed, end))) @ control
        want = (bind @ motion)[:3, :3]
        want /= np.linalg.norm(want[0])
        got = world[end_joint][:3, :3] / np.linalg.norm(world[end_joint][0, :3])
        angle = np.degrees(np.arccos(np.clip((np.trace(got @ want.T) - 1) / 2, -1, 1)))
        assert angle < 0.01, angle  # the end joint takes its control's orientation
        posed.set(*stretch, 1.0)
        pos = posed.pos()
        assert np.linalg.norm(pos[end_joint] - (bind @ motion)[3, :3]) < 1e-6  # on its control


def test_the_mid_control_does_not_turn_the_chest(biped):
    biped.translate("ctl_spine_mid_C", (0.0, 0.0, 0.08))
    biped.rotate("ctl_chest_C", (10.0, 20.0, 0.0))
    world = biped.world()
    j = biped.names.index("chest_C")
    motion = np.linalg.inv(biped.evaluator.rest_world(xform_path(biped, "ctl_chest_C"))) @ \
        biped.control_world("ctl_chest_C")
    want = (biped.evaluator.rig.bind_world[j] @ motion)[:3, :3]
    got = world["chest_C"][:3, :3] / np.linalg.norm(world["chest_C"][0, :3])
    assert np.degrees(np.arccos(np.clip((np.trace(got @ want.T) - 1) / 2, -1, 1))) < 0.01


@pytest.mark.parametrize("plan", ["biped", "quadruped"])
def test_turning_the_chest_bends_every_segment_the_same_way(default_rigs, plan):
    posed = Posed(default_rigs[plan] / "rig.usda")
    rest = rest_positions(posed)
    chain = SPINE[plan][1:]
    for angle in (30.0, -30.0):
        posed.rotate("ctl_chest_C", (angle, 0.0, 0.0))
        pos = posed.pos()
        side = np.array([1.0, 0.0, 0.0])  # the bend axis: the character's left
        turns = []
        for a, b in zip(chain, chain[1:]):
            d0, d = rest[b] - rest[a], pos[b] - pos[a]
            turns.append(np.degrees(np.arctan2(np.dot(np.cross(d0, d), side), np.dot(d0, d))))
        turns = np.array(turns)
        assert np.all(np.sign(turns) == np.sign(turns[-1])) and abs(turns[-1]) > 10, turns
        assert np.all(np.diff(np.abs(turns)) > 0), turns  # progressively, toward the chest


@pytest.mark.parametrize("plan", ["biped", "quadruped"])
def test_hips_turn_alone_in_fk_too(default_rigs, plan):
    """FK spine: the hips control turns the pelvis about the base of the spine and nothing
    above it (in spline mode it also bends the lower spine, as the curve's start)."""
    posed = Posed(default_rigs[plan] / "rig.usda")
    rest = rest_positions(posed)
    posed.set("settings_spine_C", "ikFk", 0.0)
    posed.rotate("ctl_hips_C", (20.0, 0.0, 0.0))
    pos = posed.pos()
    assert np.linalg.norm(pos["head_C"] - rest["head_C"]) < 1e-3
    hips = SPINE[plan][0]
    assert np.linalg.norm(pos[hips] - rest[hips]) > 1e-3  # the pelvis did turn


def test_soft_ik_leaves_the_rest_pose_alone(default_rigs):
    for plan in ("biped", "quadruped"):
        posed = Posed(default_rigs[plan] / "rig.usda")
        bind = posed.evaluator.rig.bind_world
        limbs = [n for n in posed.controls if n.startswith("settings_") and "leg" in n or n.startswith("settings_arm")]
        assert limbs
        for softness in (0.0, 5.0, 20.0):
            for name in limbs:
                posed.set(name, "softness", softness)
                posed.set(name, "ikFk", 1.0)
            assert np.abs(posed.evaluator.evaluate([0.0]).world[0] - bind).max() < 1e-6, (plan, softness)


def test_default_soft_ik_does_not_snap_at_full_extension(biped):
    """Pull the IK foot straight away from the hip in 2 mm steps through full extension:
    at the default settings the knee never moves more than 3 x the step."""
    rest = rest_positions(biped)
    hip, ankle = rest["thigh_L"], rest["ankle_L"]
    away = (ankle - hip) / np.linalg.norm(ankle - hip)
    parent = biped.control_world(biped.control("ik_foot_L").GetParent().GetName())
    step = 0.002
    knees = []
    for k in range(60):
        target = biped.evaluator.rest_world(xform_path(biped, "ik_foot_L"))[3, :3] + away * k * step
        biped.translate("ik_foot_L", (np.append(target, 1.0) @ np.linalg.inv(parent))[:3])
        knees.append(biped.pos()["knee_L"])
    moves = np.linalg.norm(np.diff(knees, axis=0), axis=1)
    assert moves.max() <= 3 * step, moves.max() / step
    full = np.linalg.norm(rest["knee_L"] - hip) + np.linalg.norm(ankle - rest["knee_L"])
    assert np.linalg.norm(ankle + away * 59 * step - hip) > full + 0.05  # the goal went well past full reach
