"""Hands and fingers, quadruped legs, tail and ears: the evaluator with tolerances."""
from __future__ import annotations

import numpy as np
import pytest

from rigtools import M, Posed, assert_blended, rest_positions
from usdrig.parts.hand import hand_poses
from usdrig.solve import mathx


def local_delta(posed: Posed, name: str) -> np.ndarray:
    """Rotation (row form) of a joint's local transform relative to its rest local."""
    j = posed.names.index(name)
    local = posed.evaluator.evaluate([0.0]).local[0, j]
    rest = posed.evaluator.rig.rest_local[j]
    return local[:3, :3] @ rest[:3, :3].T


def angle_about(delta: np.ndarray, axis: int) -> float:
    q = mathx.quat_from_rows(delta[None])[0]
    return float(np.degrees(2 * np.arctan2(q[axis], q[3])))


FINGERS = [f"{f}_{k}" for f in ("index", "middle", "ring", "pinky") for k in ("01", "02", "03")]


def test_curl_bends_every_phalanx_by_its_keyed_angle(biped):
    keyed = {role: deg for role, channel, deg in hand_poses()["curl"]}
    for value in (100.0, 50.0):
        biped.set("settings_hand_L", "curl", value)
        for role in FINGERS:
            delta = local_delta(biped, f"{role}_L")
            assert angle_about(delta, 0) == pytest.approx(keyed[role] * value / 100.0, abs=1e-6), role
            assert np.allclose(delta, mathx.axis_rotation(0, keyed[role] * value / 100.0), atol=1e-9)
    # positive curl closes the hand: every fingertip comes nearer the wrist
    rest = rest_positions(biped)
    p = biped.pos()
    for f in ("index", "middle", "ring", "pinky"):
        assert np.linalg.norm(p[f"{f}_end_L"] - p["hand_L"]) < np.linalg.norm(rest[f"{f}_end_L"] - rest["hand_L"]) - 0.03


def test_fk_finger_controls_combine_with_attributes(biped):
    biped.set("settings_hand_L", "curl", 50.0)
    biped.rotate("fk_index_02_L", (10, 0, 0))
    keyed = {role: deg for role, _, deg in hand_poses()["curl"]}
    assert angle_about(local_delta(biped, "index_02_L"), 0) == pytest.approx(keyed["index_02"] / 2 + 10, abs=1e-6)


def test_spread_fans_symmetrically_about_the_middle_finger(biped):
    rest = rest_positions(biped)

    def direction(p, f):
        return mathx.unit(p[f"{f}_end_L"] - p[f"{f}_01_L"])

    def angle(a, b):
        return np.degrees(np.arccos(np.clip(np.dot(a, b), -1, 1)))

    biped.set("settings_hand_L", "spread", 100.0)
    p = biped.pos()
    assert np.allclose(direction(p, "middle"), direction(rest, "middle"), atol=1e-9)
    index_opening = angle(direction(p, "index"), direction(p, "middle")) - angle(direction(rest, "index"), direction(rest, "middle"))
    ring_opening = angle(direction(p, "ring"), direction(p, "middle")) - angle(direction(rest, "ring"), direction(rest, "middle"))
    assert index_opening == pytest.approx(15.0, abs=1.0)
    assert ring_opening == pytest.approx(15.0, abs=1.0)


@pytest.mark.parametrize("attr", ["thumbCurl", "thumbScrunch", "thumbSpread"])
def test_thumb_attributes_move_only_the_thumb(biped, attr):
    rest = rest_positions(biped)
    biped.set("settings_hand_L", attr, 100.0)
    p = biped.pos()
    moved = {n for n in p if np.linalg.norm(p[n] - rest[n]) > 1e-9}
    assert moved and all(n.startswith("thumb_") and n.endswith("_L") for n in moved), moved


def test_every_hand_attribute_does_something_and_mirrors(biped):
    rest = rest_positions(biped)
    for attr in hand_poses():
        for side in "LR":
            biped.set(f"settings_hand_{side}", attr, 60.0)
        p = biped.pos()
        assert any(np.linalg.norm(p[n] - rest[n]) > 1e-4 for n in p if n.endswith("_L")), attr
        for n in p:
            if n.endswith("_L"):
                assert np.allclose(p[n[:-2] + "_R"], M @ p[n], atol=1e-6), (attr, n)
        for side in "LR":
            biped.set(f"settings_hand_{side}", attr, 0.0)


def test_fingers_follow_the_hand_in_ik(biped):
    biped.set("settings_arm_L", "ikFk", 1.0)
    biped.translate("ik_hand_L", (0.0, -0.1, 0.05))
    biped.rotate("ik_hand_L", (20, 0, 10))
    w = biped.world()
    hand = w["hand_L"]
    rest = {n: biped.evaluator.rig.bind_world[i] for i, n in enumerate(biped.names)}
    for f in ("index_01_L", "thumb_03_L", "pinky_end_L"):
        expected = rest[f] @ np.linalg.inv(rest["hand_L"]) @ hand
        assert np.allclose(w[f], expected, atol=1e-6), f


def test_hind_leg_ik_reaches_goal_and_holds_metatarsus(quadruped):
    rest = rest_positions(quadruped)
    shank = rest["hind_toe_L"] - rest["metatarsus_L"]
    quadruped.translate("ik_hind_paw_L", (0.0, 0.06, 0.05))
    p = quadruped.pos()
    goal = quadruped.control_world("ik_hind_paw_L")[3, :3]
    assert np.linalg.norm(p["hind_toe_L"] - goal) < 1e-5
    assert np.allclose(p["hind_toe_L"] - p["metatarsus_L"], shank, atol=1e-9)  # held parallel
    quadruped.set("ik_hind_paw_L", "hockAngle", 20.0)
    p = quadruped.pos()
    assert np.linalg.norm(p["hind_toe_L"] - goal) < 1e-5
    cosine = np.dot(mathx.unit(p["hind_toe_L"] - p["metatarsus_L"]), mathx.unit(shank))
    assert np.degrees(np.arccos(np.clip(cosine, -1, 1))) == pytest.approx(20.0, abs=1e-6)


def test_front_leg_ik_and_paw_roll(quadruped):
    rest = rest_positions(quadruped)
    quadruped.translate("ik_front_paw_L", (0.0, 0.04, 0.03))
    p = quadruped.pos()
    assert np.linalg.norm(p["carpus_L"] - quadruped.control_world("ik_front_paw_L")[3, :3]) < 1e-5
    quadruped.translate("ik_front_paw_L", (0.0, 0.0, 0.0))
    quadruped.set("ik_front_paw_L", "roll", 20.0)
    p = quadruped.pos()
    assert p["carpus_L"][1] > rest["carpus_L"][1]


def test_tail_fk_and_ik_blend(quadruped):
    quadruped.rotate("fk_tail_02_C", (0, 0, 25))
    fk = quadruped.evaluator.evaluate([0.0]).local[0].copy()
    quadruped.translate("ctl_tail_tip_C", (0.1, 0.1, 0.0))
    quadruped.set("settings_tail_C", "ikFk", 1.0)
    quadruped.set("settings_tail_C", "stretch", 1.0)  # the tip joint on its control (0: at rest lengths)
    ik = quadruped.evaluator.evaluate([0.0]).local[0].copy()
    assert np.allclose(quadruped.pos()["tail_end_C"], quadruped.control_world("ctl_tail_tip_C")[3, :3], atol=1e-9)
    quadruped.set("settings_tail_C", "ikFk", 0.5)
    half = quadruped.evaluator.evaluate([0.0]).local[0]
    for name in ("tail_02_C", "tail_04_C"):
        j = quadruped.names.index(name)
        assert_blended(half[j], fk[j], ik[j], 0.5, name)


def test_tail_curl_and_wave(quadruped):
    rest = rest_positions(quadruped)
    quadruped.set("settings_tail_C", "curl", 100.0)
    p = quadruped.pos()
    assert p["tail_end_C"][1] > rest["tail_end_C"][1] + 0.05  # positive curl raises the tail
    quadruped.set("settings_tail_C", "curl", 0.0)
    quadruped.set("settings_tail_C", "wave", 100.0)
    p = quadruped.pos()
    assert abs(p["tail_03_C"][0]) > 1e-3


def test_quadruped_mirror_symmetry(quadruped):
    for side in "LR":
        quadruped.rotate(f"fk_ear_01_{side}", (20, 10, -15))
        quadruped.translate(f"ik_hind_paw_{side}", (0.02, 0.05, 0.04))
        quadruped.set(f"ik_hind_paw_{side}", "bank", 10.0)
        quadruped.translate(f"ik_front_paw_{side}", (0.01, 0.03, 0.02))
        quadruped.rotate(f"ctl_scapula_{side}", (5, 5, 5))
        quadruped.set(f"settings_front_leg_{side}", "ikFk", 0.5)
        quadruped.rotate(f"fk_forearm_{side}", (20, 0, 0))
    p = quadruped.pos()
    for name in p:
        if name.endswith("_L"):
            assert np.allclose(p[name[:-2] + "_R"], M @ p[name], atol=1e-6), name


@pytest.mark.parametrize("part", ["tail_C", "ear_L", "front_leg_R", "hind_leg_L", "neck_C", "jaw_C", "spine_C"])
def test_each_quadruped_part_can_be_removed(default_rigs, part):
    full = Posed(default_rigs["quadruped"] / "rig.usda")
    cut = Posed(default_rigs["quadruped"] / "rig.usda")
    for posed in (full, cut):
        posed.rotate("fk_ear_02_R", (30, 0, 0))
        posed.translate("ik_front_paw_L", (0.0, 0.03, 0.0))
    cut.deactivate(f"/Quadruped/Rig/{part}")
    p_full, p_cut = full.pos(), cut.pos()
    assert all(np.all(np.isfinite(v)) for v in p_cut.values())
    keep = {"tail_C": ["carpus_L", "ear_02_R"], "ear_L": ["carpus_L", "ear_02_R"],
            "front_leg_R": ["carpus_L", "ear_02_R"], "hind_leg_L": ["carpus_L", "ear_02_R"],
            "neck_C": ["carpus_L"], "jaw_C": ["carpus_L", "ear_02_R"], "spine_C": []}[part]
    for name in keep:
        assert np.allclose(p_cut[name], p_full[name], atol=1e-9), name


def validation_errors(stage) -> list[str]:
    from pxr import UsdValidation

    registry = UsdValidation.ValidationRegistry()
    validators = [registry.GetOrLoadValidatorByName(m.name) for m in registry.GetAllValidatorMetadata()]
    return [str(e.GetMessage()) for e in UsdValidation.ValidationContext(validators).Validate(stage)]


@pytest.mark.parametrize("part", ["tail_C", "front_leg_L", "hind_leg_R", "ear_R"])
def test_quadruped_without_a_part_still_validates(default_rigs, part):
    cut = Posed(default_rigs["quadruped"] / "rig.usda")
    cut.deactivate(f"/Quadruped/Rig/{part}")
    assert validation_errors(cut.stage) == []
    world = cut.evaluator.evaluate([0.0]).world[0]
    assert np.abs(world - cut.evaluator.rig.bind_world).max() < 1e-6


def test_unorthodox_biped_with_tail_and_four_arms(fresh, cli):
    from conftest import run_ok

    folder = fresh("biped")
    run_ok(cli, "widgets", "add", folder / "w.usda", "tail", "--parent", "hips_C")
    run_ok(cli, "widgets", "add", folder / "w.usda", "arm", "--side", "L", "--parent", "chest_C")
    run_ok(cli, "widgets", "set", folder / "w.usda", "arm2_clavicle_L", 0.02, 1.36, 0.03)
    run_ok(cli, "widgets", "add", folder / "w.usda", "hand", "--side", "L", "--parent", "arm2_hand_L")
    run_ok(cli, "build", folder / "w.usda", "-o", folder / "rig.usda")
    posed = Posed(folder / "rig.usda")
    assert {"arm2_fk_upperarm_L", "arm2_ik_hand_R", "arm2_settings_arm_L", "fk_tail_03_C",
            "hand2_settings_hand_L"} <= set(posed.controls)
    world = posed.evaluator.evaluate([0.0]).world[0]
    assert np.abs(world - posed.evaluator.rig.bind_world).max() < 1e-6
    rest = rest_positions(posed)
    for side in "LR":
        posed.set(f"arm2_settings_arm_{side}", "ikFk", 1.0)
        posed.translate(f"arm2_ik_hand_{side}", (-0.1, 0.05, 0.05))  # world axes, toward the shoulder
        posed.set(f"hand2_settings_hand_{side}", "curl", 100.0)
    posed.set("settings_tail_C", "curl", 100.0)
    p = posed.pos()
    assert np.linalg.norm(p["arm2_hand_L"] - posed.control_world("arm2_ik_hand_L")[3, :3]) < 1e-5
    assert np.allclose(p["arm2_hand_R"], M @ p["arm2_hand_L"], atol=1e-6)
    assert np.allclose(p["hand_L"], rest["hand_L"], atol=1e-9)  # the first arms are untouched
    assert p["tail_end_C"][1] > rest["tail_end_C"][1]
    assert np.linalg.norm(p["hand2_index_end_L"] - p["arm2_hand_L"]) < \
        np.linalg.norm(rest["hand2_index_end_L"] - rest["arm2_hand_L"])
    assert validation_errors(posed.stage) == []


def test_biped_without_legs_rigs(tmp_path, cli):
    from conftest import run_ok

    run_ok(cli, "init", "--biped", "--parts", "root,spine,neck,jaw,arm,hand", "-o", tmp_path / "w.usda")
    run_ok(cli, "build", tmp_path / "w.usda", "-o", tmp_path / "rig.usda")
    posed = Posed(tmp_path / "rig.usda")
    assert "ik_foot_L" not in posed.controls and "settings_hand_R" in posed.controls
    posed.rotate("ctl_chest_C", (20, 0, 0))
    assert all(np.all(np.isfinite(v)) for v in posed.pos().values())


def test_finger_controls_follow_the_hand_in_fk_and_ik(biped):
    """The hand space is weighted 1 - ikFk to the FK hand and ikFk to the IK hand (one attribute,
    two targets)."""
    rest = biped.control_world("fk_index_01_L").copy()
    biped.set("settings_arm_L", "ikFk", 1.0)
    biped.translate("ik_hand_L", (0.0, -0.1, 0.05))
    ik = biped.control_world("fk_index_01_L")
    hand = biped.world()["hand_L"]
    bind = biped.evaluator.rig.bind_world[biped.names.index("hand_L")]
    expected = rest @ np.linalg.inv(bind) @ hand
    assert np.allclose(ik[3, :3], expected[3, :3], atol=1e-6)
    biped.set("settings_arm_L", "ikFk", 0.0)
    biped.rotate("fk_forearm_L", (30, 0, 0))
    fk = biped.control_world("fk_index_01_L")
    hand = biped.world()["hand_L"]
    assert np.allclose(fk[3, :3], (rest @ np.linalg.inv(bind) @ hand)[3, :3], atol=1e-6)
