"""Property-based tests: plausible random characters and control values stay sound."""
from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rigtools import Posed
from usdrig import widgets as widget_api
from usdrig.build import build
from usdrig.solve import mathx
from usdrig.validate import validate

FAST_RULES = ["usd.validation", "skel.topology", "skel.leaf-names", "skel.rest-bind", "schema.targets",
              "schema.cycle", "control.zero", "control.unique-look", "control.redundant", "rig.rest"]
SETTINGS = settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])


@pytest.fixture(scope="module")
def base_widgets(tmp_path_factory, default_rigs):
    return {plan: {w["name"]: np.array(w["position"]) for w in widget_api.listing(default_rigs[plan] / "w.usda")}
            for plan in ("biped", "quadruped")}


def rotation_y(degrees: float) -> np.ndarray:
    return mathx.axis_rotation(1, np.array([degrees]))[0]


@SETTINGS
@given(plan=st.sampled_from(["biped", "quadruped"]), scale=st.floats(0.5, 2.0), turn=st.floats(-180, 180),
       seed=st.integers(0, 2 ** 16), jitter=st.floats(0.0, 0.008))
def test_perturbed_characters_build_validate_and_evaluate(fresh, base_widgets, plan, scale, turn, seed, jitter):
    folder = fresh(plan)
    rng = np.random.default_rng(seed)
    rot = rotation_y(turn)
    targets = {}
    for name, p in base_widgets[plan].items():
        offset = rng.uniform(-jitter, jitter, 3) if not name.startswith("root") else np.zeros(3)
        targets[name] = ((p * scale) @ rot + offset).tolist()  # rotated about the up axis, asymmetric
    widget_api.set_positions(folder / "w.usda", targets)
    build(folder / "w.usda", folder / "rig.usda", keep_asymmetry=True)
    report = validate(folder / "rig.usda", FAST_RULES)
    assert [f for f in report.findings if f.severity == "error"] == []
    posed = Posed(folder / "rig.usda")
    world = posed.evaluator.evaluate([0.0]).world[0]
    assert np.all(np.isfinite(world))
    positions = {n: world[i, 3, :3] for i, n in enumerate(posed.names)}
    for name, target in targets.items():
        if name in positions:
            assert np.allclose(positions[name], target, atol=1e-6 * max(1.0, scale)), name


def _control_values(draw_floats, posed: Posed, rng):
    """Random channel values within the controls' ranges."""
    for name, prim in posed.controls.items():
        for attr in prim.GetAttributes():
            if attr.GetName().startswith("usdrig:attr:"):
                limits = attr.GetHardLimits()
                attr.Set(float(rng.uniform(limits.GetMinimum(), limits.GetMaximum())))
        if rng.random() < 0.6:
            try:
                posed.rotate(name, rng.uniform(-90, 90, 3))
            except StopIteration:
                pass
        if rng.random() < 0.3:
            try:
                posed.translate(name, rng.uniform(-0.2, 0.2, 3))
            except StopIteration:
                pass


@SETTINGS
@given(plan=st.sampled_from(["biped", "quadruped"]), seed=st.integers(0, 2 ** 16))
def test_random_control_values_evaluate_finite(default_rigs, plan, seed):
    posed = Posed(default_rigs[plan] / "rig.usda")
    rng = np.random.default_rng(seed)
    _control_values(None, posed, rng)
    evaluation = posed.evaluator.evaluate([0.0])
    assert np.all(np.isfinite(evaluation.world)) and np.all(np.isfinite(evaluation.local))
    scales = np.linalg.norm(evaluation.world[0, :, 0, :3], axis=-1)
    assert np.all(scales > 0.0)


@SETTINGS
@given(offset=st.tuples(*[st.floats(-0.6, 0.6)] * 3), stretch=st.sampled_from([0.0, 1.0]),
       side=st.sampled_from("LR"))
def test_ik_within_reach_tolerance(biped, offset, stretch, side):
    biped.set(f"settings_arm_{side}", "ikFk", 1.0)
    biped.set(f"settings_arm_{side}", "softness", 0.0)  # plain IK: reaches exactly
    biped.set(f"settings_arm_{side}", "stretch", stretch)
    biped.translate(f"ik_hand_{side}", offset)
    p = biped.pos()
    rest = {n: biped.evaluator.rig.bind_world[i, 3, :3] for i, n in enumerate(biped.names)}
    l1 = np.linalg.norm(rest[f"forearm_{side}"] - rest[f"upperarm_{side}"])
    l2 = np.linalg.norm(rest[f"hand_{side}"] - rest[f"forearm_{side}"])
    goal = biped.control_world(f"ik_hand_{side}")[3, :3]
    a = p[f"upperarm_{side}"]
    d = np.linalg.norm(goal - a)
    assert all(np.all(np.isfinite(v)) for v in p.values())
    if stretch == 1.0 or abs(l1 - l2) + 1e-6 < d < l1 + l2 - 1e-6:
        assert np.linalg.norm(p[f"hand_{side}"] - goal) < 1e-5
    elif d >= l1 + l2:
        assert np.linalg.norm(p[f"hand_{side}"] - a) == pytest.approx(l1 + l2, abs=1e-6)


def test_singular_ik_cases_are_stable(biped):
    """Goal at the shoulder, pole on the root-goal line, goal exactly at reach: no NaN."""
    biped.set("settings_arm_L", "ikFk", 1.0)
    biped.set("settings_arm_L", "softness", 0.0)
    rest = {n: biped.evaluator.rig.bind_world[i, 3, :3] for i, n in enumerate(biped.names)}
    hand_rest = biped.control_world("ik_hand_L")
    # 1. goal at the shoulder: the chain folds along its rest direction, finite.
    shoulder_in_hand = (np.append(rest["upperarm_L"], 1.0) @ np.linalg.inv(hand_rest))[:3]
    biped.translate("ik_hand_L", shoulder_in_hand)
    p = biped.pos()
    assert all(np.all(np.isfinite(v)) for v in p.values())
    # 2. pole exactly on the root-goal line: the rest bend plane is used.
    biped.translate("ik_hand_L", (0.0, 0.0, 0.0))
    pole = biped.control_world("pole_arm_L")
    mid_line = (rest["upperarm_L"] + rest["hand_L"]) / 2.0
    biped.translate("pole_arm_L", mid_line - pole[3, :3])
    p = biped.pos()
    assert all(np.all(np.isfinite(v)) for v in p.values())
    assert np.linalg.norm(p["hand_L"] - rest["hand_L"]) < 1e-5
    # 3. goal exactly at full reach: straight and exact.
    biped.translate("pole_arm_L", (0.0, 0.0, 0.0))
    l1 = np.linalg.norm(rest["forearm_L"] - rest["upperarm_L"])
    l2 = np.linalg.norm(rest["hand_L"] - rest["forearm_L"])
    direction = mathx.unit(rest["hand_L"] - rest["upperarm_L"])
    target = rest["upperarm_L"] + (l1 + l2) * direction
    biped.translate("ik_hand_L", (np.append(target, 1.0) @ np.linalg.inv(hand_rest))[:3])
    p = biped.pos()
    assert np.linalg.norm(p["hand_L"] - target) < 1e-5
    assert np.linalg.norm(np.cross(p["forearm_L"] - p["upperarm_L"], direction)) < 1e-5
