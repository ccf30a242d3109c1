"""The limb details animators expect: predictable control axes, readable poles, and the
conveniences (auto-clavicle, knee pole follow, spring hind leg, eyes), with tolerances."""
from __future__ import annotations

import numpy as np
import pytest
from pxr import Usd

from conftest import run_ok
from rigtools import M, Posed, rest_positions
from usdrig.rekey import ORDERS
from usdrig.solve import mathx

WORLD_ALIGNED = {"biped": ("ik_hand", "ik_foot", "ctl_neck"), "quadruped": ("ik_front_paw", "ik_hind_paw", "ctl_scapula",
                                                                  "ctl_neck")}


def angle(u, v) -> float:
    return float(np.degrees(np.arccos(np.clip(np.dot(u, v) / np.linalg.norm(u) / np.linalg.norm(v), -1, 1))))


def euler_rows(degrees, order: str) -> np.ndarray:
    """The row-vector rotation of a USD rotate op of that order (first axis applied first)."""
    out = np.eye(3)
    for axis in ORDERS[order]:
        out = out @ mathx.axis_rotation(axis, degrees[axis])
    return out


def horizontal(v) -> np.ndarray:
    return np.array([v[0], 0.0, v[2]])


# --------------------------------------------------------------------------- directions

@pytest.mark.parametrize("plan", ["biped", "quadruped"])
def test_goals_and_scapulae_translate_along_world_axes(default_rigs, plan):
    """+X the character's left (its mirror on the right: outward), +Y up, +Z forward."""
    posed = Posed(default_rigs[plan] / "rig.usda")
    for short in WORLD_ALIGNED[plan]:
        for side, frame in (("L", np.eye(3)), ("R", M)) if short != "ctl_neck" else (("C", np.eye(3)),):
            name = f"{short}_{side}"
            rest = posed.control_world(name)
            assert np.allclose(rest[:3, :3], frame, atol=1e-12), name
            posed.translate(name, (0.01, 0.02, -0.03))
            moved = posed.control_world(name)[3, :3] - rest[3, :3]
            assert np.allclose(moved, frame @ np.array([0.01, 0.02, -0.03]), atol=1e-12), name
            posed.translate(name, (0.0, 0.0, 0.0))


def test_scapula_slides_along_world_axes_and_turns_about_its_joint(quadruped):
    rest = quadruped.world()["scapula_L"]
    quadruped.translate("ctl_scapula_L", (0.0, 0.01, 0.0))
    assert np.allclose(quadruped.world()["scapula_L"][3, :3] - rest[3, :3], (0.0, 0.01, 0.0), atol=1e-12)
    quadruped.translate("ctl_scapula_L", (0.0, 0.0, 0.0))
    quadruped.rotate("ctl_scapula_L", (10.0, 0.0, 0.0))  # about the scapula joint's own X
    turned = quadruped.world()["scapula_L"]
    assert np.allclose(turned[:3, :3], mathx.axis_rotation(0, 10.0) @ rest[:3, :3], atol=1e-12)


def test_ik_hand_translates_along_world_axes_and_turns_about_the_hand_joint(biped):
    """World-aligned translation; its rotate channel turns the hand joint about the joint's
    own axes, as before (the FK/IK match keeps exact)."""
    for side in "LR":
        biped.set(f"settings_arm_{side}", "ikFk", 1.0)
        biped.set(f"settings_arm_{side}", "softness", 0.0)
    rest = biped.world()
    degrees = (20.0, -15.0, 30.0)
    for side in "LR":
        biped.translate(f"ik_hand_{side}", (-0.05, 0.04, 0.03))
        biped.rotate(f"ik_hand_{side}", degrees)
    w = biped.world()
    assert np.allclose(w["hand_L"][3, :3] - rest["hand_L"][3, :3], (-0.05, 0.04, 0.03), atol=1e-12)
    assert np.allclose(w["hand_L"][:3, :3], euler_rows(degrees, "ZXY") @ rest["hand_L"][:3, :3], atol=1e-12)
    for name in ("forearm", "hand", "index_end", "thumb_end"):
        assert np.allclose(w[f"{name}_R"][3, :3], M @ w[f"{name}_L"][3, :3], atol=1e-9), name


def test_thumb_spread_opens_the_thumb_away_from_the_index(biped):
    rest = rest_positions(biped)

    def gap(p, side):
        return np.linalg.norm(p[f"thumb_end_{side}"] - p[f"index_end_{side}"])

    for side in "LR":
        biped.set(f"settings_hand_{side}", "thumbSpread", 50.0)
        biped.set(f"settings_hand_{side}", "spread", 50.0)
    p = biped.pos()
    assert gap(p, "L") > gap(rest, "L") + 0.01
    for name in ("thumb_end", "thumb_03", "index_end", "pinky_end"):  # both mirror between the hands
        assert np.allclose(p[f"{name}_R"], M @ p[f"{name}_L"], atol=1e-9), name


# --------------------------------------------------------------------------- poles

def pole_cases(posed: Posed):
    """(pole control, root, mid, end joint names) of every two-bone IK."""
    out = []
    for prim in posed.stage.Traverse():
        if prim.GetTypeName() == "UsdrigTwoBoneIk":
            joints = [str(t).rsplit("/", 1)[-1] for t in prim.GetAttribute("usdrig:joints").Get()]
            pole = prim.GetRelationship("usdrig:pole").GetTargets()[0].name
            out.append((pole, *joints))
    return out


@pytest.mark.parametrize("plan", ["biped", "quadruped"])
def test_poles_sit_on_the_bend_side_in_the_limb_plane_far_enough_to_read(default_rigs, plan):
    """The placement rule: in the limb's plane, out from the mid joint the way it bends, at
    least 0.45 upper segments from it and 0.1 m from any other pole; on a quadruped the
    front pole stays ahead of the hind pole of its side (behind the elbow, before the
    stifle: not crossed), and the two look different."""
    posed = Posed(default_rigs[plan] / "rig.usda")
    rest = rest_positions(posed)
    poles = {}
    for pole, root, mid, end in pole_cases(posed):
        a, m, e = rest[root], rest[mid], rest[end]
        p = posed.control_world(pole)[3, :3]
        normal = mathx.unit(np.cross(m - a, e - a))
        assert abs(np.dot(p - a, normal)) < 1e-9, pole
        line = mathx.unit(e - a)
        bend = (m - a) - np.dot(m - a, line) * line
        assert np.dot(p - m, bend) > 0.0, pole
        assert np.linalg.norm(p - m) >= 0.45 * np.linalg.norm(m - a), pole
        poles[pole] = p
    assert len(poles) == 4
    for a_name, a in poles.items():
        for b_name, b in poles.items():
            assert a_name == b_name or np.linalg.norm(a - b) > 0.1, (a_name, b_name)
    if plan == "quadruped":
        for side in "LR":
            front, hind = poles[f"pole_front_leg_{side}"], poles[f"pole_hind_leg_{side}"]
            assert front[2] > hind[2] + 0.1
            assert front[2] < rest[f"forearm_{side}"][2] and hind[2] > rest[f"shin_{side}"][2]
            looks = [(posed.control(n).GetAttribute("usdrig:control:role").Get(),
                      tuple(posed.control(n).GetChild(f"{n}_shape").GetAttribute("primvars:displayColor").Get()[0]))
                     for n in (f"pole_front_leg_{side}", f"pole_hind_leg_{side}")]
            assert looks[0][0] != looks[1][0] and looks[0][1] != looks[1][1]


# --------------------------------------------------------------------------- conveniences

def test_auto_clavicle_raises_the_clavicle_with_the_ik_hand(biped):
    """autoClavicle turns the clavicle by the smallest rotation toward a point a third of the
    way from the wrist's rest to the IK hand (by ikFk); 0 leaves it, as does FK."""
    rest = rest_positions(biped)
    biped.set("settings_arm_L", "ikFk", 1.0)
    biped.translate("ik_hand_L", (0.0, 0.3, 0.0))
    p = biped.pos()
    assert np.allclose(p["upperarm_L"], rest["upperarm_L"], atol=1e-12)  # autoClavicle 0
    biped.set("settings_arm_L", "autoClavicle", 1.0)
    p = biped.pos()
    assert p["upperarm_L"][1] > rest["upperarm_L"][1] + 0.015
    hand = biped.control_world("ik_hand_L")[3, :3]
    assert np.linalg.norm(p["hand_L"] - hand) < 1e-9  # the IK still reaches its goal
    aim = (hand + 2.0 * rest["hand_L"]) / 3.0  # the wrist's rest: the chest has not moved
    expected = angle(aim - rest["clavicle_L"], rest["hand_L"] - rest["clavicle_L"])
    assert angle(p["upperarm_L"] - p["clavicle_L"], rest["upperarm_L"] - rest["clavicle_L"]) == \
        pytest.approx(expected, abs=0.3)  # the bone turns as the aim does (nearly about its normal)
    biped.set("settings_arm_L", "ikFk", 0.0)
    assert np.allclose(biped.pos()["upperarm_L"], rest["upperarm_L"], atol=1e-12)


@pytest.mark.parametrize("auto", [0.3, 0.5, 1.0])
def test_auto_clavicle_mirrors_at_any_strength(biped, auto):
    """Equal values on both sides give mirror-image clavicles and arms, a partial
    autoClavicle too, with the chest turned: it blends the right side's mirrored
    (reflected) frames as their mirror image, where a quaternion blend of a reflection
    threw the right hand 0.8 m at autoClavicle 0.01; and a little autoClavicle moves a
    hand a little."""
    biped.rotate("ctl_chest_C", (20.0, 0.0, 0.0))
    for side in "LR":
        biped.set(f"settings_arm_{side}", "ikFk", 1.0)
        biped.translate(f"ik_hand_{side}", (0.1, 0.35, 0.05))
    before = biped.pos()
    for side in "LR":
        biped.set(f"settings_arm_{side}", "autoClavicle", 0.01)
    for side in "LR":
        assert np.linalg.norm(biped.pos()[f"hand_{side}"] - before[f"hand_{side}"]) < 1e-3, side
    for side in "LR":
        biped.set(f"settings_arm_{side}", "ikFk", 1.0)
        biped.set(f"settings_arm_{side}", "autoClavicle", auto)
        biped.translate(f"ik_hand_{side}", (0.1, 0.35, 0.05))
    p = biped.pos()
    for name in ("clavicle", "upperarm", "forearm", "hand"):
        assert np.allclose(p[f"{name}_R"], M @ p[f"{name}_L"], atol=1e-9), name
    assert p["upperarm_L"][1] > rest_positions(biped)["upperarm_L"][1] + 0.005 * auto


def test_pole_follow_turns_the_knee_with_the_foot(biped):
    def knee_and_toe(p, side):
        a, m, e = p[f"thigh_{side}"], p[f"knee_{side}"], p[f"ankle_{side}"]
        line = mathx.unit(e - a)
        return horizontal((m - a) - np.dot(m - a, line) * line), horizontal(p[f"toe_{side}"] - e)

    rest = biped.pos()
    knee0, _ = knee_and_toe(rest, "L")
    for side in "LR":
        biped.rotate(f"ik_foot_{side}", (0.0, 60.0, 0.0))
    knee, toe = knee_and_toe(biped.pos(), "L")
    assert angle(knee, toe) > 50.0  # poleFollow 0: the knee stays
    for side in "LR":
        biped.set(f"settings_leg_{side}", "poleFollow", 1.0)
    p = biped.pos()
    knee, toe = knee_and_toe(p, "L")
    assert angle(knee, toe) < 5.0
    assert angle(knee, knee0) == pytest.approx(60.0, abs=2.0)
    for name in ("knee", "ankle", "toe"):
        assert np.allclose(p[f"{name}_R"], M @ p[f"{name}_L"], atol=1e-9), name


def test_spring_blend_folds_the_hock_as_the_body_lowers(quadruped):
    """springBlend 1: the hock follows the three-bone spring solution, thigh and metatarsus
    keeping (nearly: in the IK's own bend plane) their rest angle; 0: the metatarsus stays
    parallel to the paw."""
    rest = rest_positions(quadruped)

    def metatarsus(p, side="L"):
        return p[f"hind_toe_{side}"] - p[f"metatarsus_{side}"]

    def thigh(p, side="L"):
        return p[f"shin_{side}"] - p[f"thigh_{side}"]

    for side in "LR":
        quadruped.set(f"settings_hind_leg_{side}", "springBlend", 1.0)
    world = quadruped.evaluator.evaluate([0.0]).world[0]
    assert np.abs(world - quadruped.evaluator.rig.bind_world).max() < 1e-9  # rest is still the bind pose
    quadruped.translate("ctl_cog_C", (0.0, -0.15, 0.0))
    p = quadruped.pos()
    assert angle(metatarsus(p), metatarsus(rest)) > 10.0
    assert abs(angle(metatarsus(p), thigh(p)) - angle(metatarsus(rest), thigh(rest))) < 2.0
    assert np.linalg.norm(p["hind_toe_L"] - rest["hind_toe_L"]) < 1e-9  # the paw stays on its goal
    for name in ("shin", "metatarsus", "hind_toe_end"):
        assert np.allclose(p[f"{name}_R"], M @ p[f"{name}_L"], atol=1e-9), name
    quadruped.set("ik_hind_paw_L", "hockAngle", 15.0)  # still swings the hock, on top of the spring
    swung = quadruped.pos()
    assert angle(metatarsus(swung), metatarsus(p)) > 5.0
    assert np.linalg.norm(swung["hind_toe_L"] - rest["hind_toe_L"]) < 1e-9
    quadruped.set("ik_hind_paw_L", "hockAngle", 0.0)
    for side in "LR":
        quadruped.set(f"settings_hind_leg_{side}", "springBlend", 0.0)
    assert angle(metatarsus(quadruped.pos()), metatarsus(rest)) < 1e-6


# --------------------------------------------------------------------------- eyes

def gaze(w, side):
    return mathx.unit(w[f"eye_{side}"][1, :3])


def test_eye_widgets_sit_in_the_default_head(default_rigs):
    posed = Posed(default_rigs["biped"] / "rig.usda")
    rest = rest_positions(posed)
    left, right = rest["eye_L"], rest["eye_R"]
    assert np.allclose(right, M @ left, atol=1e-12)
    assert 0.055 < left[0] - right[0] < 0.075  # the distance between the pupils
    assert rest["jaw_end_C"][1] < left[1] < rest["head_end_C"][1]
    assert rest["jaw_C"][1] < left[1] and left[2] > rest["head_C"][2] + 0.04  # above the jaw hinge, in front
    assert left[2] < rest["jaw_end_C"][2]  # behind the chin: inside the face
    w = posed.world()
    assert np.allclose(gaze(w, "L"), (0.0, 0.0, 1.0), atol=1e-12)  # looking ahead, +X bends down


def test_eyes_look_at_their_targets(biped):
    biped.translate("ctl_eyes_C", (0.2, 0.1, -0.1))
    w = biped.world()
    for side in "LR":
        target = biped.control_world(f"aim_eye_{side}")[3, :3]
        assert angle(gaze(w, side), target - w[f"eye_{side}"][3, :3]) < 1e-9, side
    biped.translate("ctl_eyes_C", (0.0, 0.0, 0.0))
    biped.translate("aim_eye_L", (0.03, 0.0, 0.0))  # one eye alone: toward the other (mirrored axes)
    biped.translate("aim_eye_R", (0.03, 0.0, 0.0))
    p = biped.pos()
    assert p["eye_end_L"][0] > rest_positions(biped)["eye_end_L"][0]
    assert np.allclose(p["eye_end_R"], M @ p["eye_end_L"], atol=1e-12)


def test_eye_aim_follows_the_head_or_the_world(biped):
    rest = biped.world()
    biped.rotate("ctl_head_C", (0.0, 30.0, 0.0))
    w = biped.world()
    for side in "LR":  # followHead 1: the eyes turn with the head
        carried = rest[f"eye_{side}"] @ np.linalg.inv(rest["head_C"]) @ w["head_C"]
        assert np.allclose(w[f"eye_{side}"], carried, atol=1e-9), side
    biped.set("ctl_eyes_C", "followHead", 0.0)
    w = biped.world()
    for side in "LR":  # world: they keep looking at the targets where they were
        assert angle(gaze(w, side), biped.control_world(f"aim_eye_{side}")[3, :3] - w[f"eye_{side}"][3, :3]) < 1e-9
        assert np.allclose(biped.control_world(f"aim_eye_{side}")[3, :3],
                           rest_positions(biped)[f"eye_{side}"] + (0.0, 0.0, 0.35), atol=1e-12)


def test_eyes_can_be_added_and_removed(tmp_path, cli, default_rigs):
    run_ok(cli, "init", "--biped", "--parts", "root,spine,neck,jaw", "-o", tmp_path / "w.usda")
    result = run_ok(cli, "widgets", "add", tmp_path / "w.usda", "eyes", "--parent", "head_C")
    assert "eye_L" in result.out and "eye_end_R" in result.out
    run_ok(cli, "build", tmp_path / "w.usda", "-o", tmp_path / "rig.usda")
    posed = Posed(tmp_path / "rig.usda")
    assert {"ctl_eyes_C", "aim_eye_L", "aim_eye_R"} <= set(posed.controls)
    assert np.abs(posed.evaluator.evaluate([0.0]).world[0] - posed.evaluator.rig.bind_world).max() < 1e-9
    full = Posed(default_rigs["biped"] / "rig.usda")
    cut = Posed(default_rigs["biped"] / "rig.usda")
    for p in (full, cut):
        p.rotate("ctl_head_C", (10.0, 20.0, 0.0))
        p.translate("ctl_eyes_C", (0.1, 0.0, 0.0))
    cut.deactivate("/Biped/Rig/eyes_C")
    a, b = full.world(), cut.world()
    bind = {n: full.evaluator.rig.bind_world[i] for i, n in enumerate(full.names)}
    assert np.allclose(b["eye_L"], bind["eye_L"] @ np.linalg.inv(bind["head_C"]) @ b["head_C"], atol=1e-9)
    assert all(np.allclose(a[n], b[n], atol=1e-12) for n in a if "eye" not in n)
    stage = Usd.Stage.Open(str(tmp_path / "rig.usda"))
    assert stage.GetPrimAtPath("/Biped/Rig/eyes_C")


def test_an_aim_straight_behind_turns_half_a_circle_about_a_defined_axis(biped):
    """The aim kind's one singular case: a target exactly opposite the rest aim turns the eye
    by 180 degrees about d0 crossed with the world axis least aligned with it (here +Y)."""
    rest = biped.world()
    biped.translate("aim_eye_L", (0.0, 0.0, -0.7))  # from 0.35 in front of the eye to 0.35 behind it
    w = biped.world()
    assert np.allclose(w["eye_L"][:3, :3], rest["eye_L"][:3, :3] @ mathx.axis_rotation(1, 180.0), atol=1e-12)
    assert np.allclose(gaze(w, "L"), (0.0, 0.0, -1.0), atol=1e-12)
