"""FK stretch: the `length` channel of the FK limb controls (the length rides on the child
joint's translation, the girth follows the limb's volume, as in IK)."""
from __future__ import annotations

import numpy as np
import pytest
from pxr import Gf, Sdf, Usd, UsdSkel

from conftest import run_ok
from rigtools import M, Posed, shot_over_copy

STRETCHY = {"biped": ["fk_upperarm", "fk_forearm", "fk_thigh", "fk_knee"],
            "quadruped": ["fk_upperarm", "fk_forearm", "fk_thigh", "fk_shin"]}


def half(x: float) -> float:
    """x rounded to the nearest half-precision float."""
    return float(np.float16(x))


@pytest.mark.parametrize("plan", ["biped", "quadruped"])
def test_the_fk_controls_of_the_stretching_bones_have_a_length(default_rigs, plan):
    posed = Posed(default_rigs[plan] / "rig.usda")
    with_length = sorted(n for n, p in posed.controls.items() if p.GetAttribute("usdrig:attr:length"))
    assert with_length == sorted(f"{n}_{s}" for n in STRETCHY[plan] for s in "LR")
    for name in with_length:
        attr = posed.control(name).GetAttribute("usdrig:attr:length")
        limits = attr.GetHardLimits()
        assert attr.Get() == 0.0 and (limits.GetMinimum(), limits.GetMaximum()) == (-180.0, 180.0)
        assert "usdrig:attr:length" in posed.control(name).GetAttribute("usdrig:control:channels").Get()


def test_length_stretches_the_bone_with_its_girth_and_the_next_control_follows(biped):
    names = biped.names
    rest = {n: biped.evaluator.rig.bind_world[i] for i, n in enumerate(names)}

    def bone(w, a, b):
        return np.linalg.norm(w[b][3, :3] - w[a][3, :3])

    for side in "LR":
        biped.set(f"fk_upperarm_{side}", "length", 30.0)
        biped.set(f"fk_forearm_{side}", "length", -20.0)
        biped.rotate(f"fk_forearm_{side}", (40, 10, 0))
    w = biped.world()
    scale = {n: np.linalg.norm(w[n][0, :3]) for n in names}
    assert bone(w, "upperarm_L", "forearm_L") / bone(rest, "upperarm_L", "forearm_L") == pytest.approx(1.3, abs=1e-9)
    assert bone(w, "forearm_L", "hand_L") / bone(rest, "forearm_L", "hand_L") == pytest.approx(0.8, abs=1e-9)
    g1 = half(1.3 ** -0.5)
    assert scale["upperarm_L"] == pytest.approx(g1, abs=1e-12)  # volume 1: the girth keeps the volume
    assert scale["forearm_L"] == pytest.approx(g1 * half(0.8 ** -0.5 / g1), abs=1e-12)
    assert abs(scale["hand_L"] - 1.0) < 1e-3 and scale["upperarm_twist_01_L"] == pytest.approx(g1, abs=1e-12)
    for control, joint in (("fk_forearm_L", "forearm_L"), ("fk_hand_L", "hand_L")):  # the controls stay on
        assert np.linalg.norm(biped.control_world(control)[3, :3] - w[joint][3, :3]) < 1e-8
    p = biped.pos()
    for n in names:  # the same values on both sides mirror
        partner = n[:-2] + {"_L": "_R", "_R": "_L", "_C": "_C"}[n[-2:]]
        assert np.allclose(p[partner], M @ p[n], atol=1e-9), n
    biped.set("settings_arm_L", "volume", 0.0)  # volume 0: the girth stays
    assert np.linalg.norm(biped.world()["upperarm_L"][0, :3]) == pytest.approx(1.0, abs=1e-12)
    biped.set("settings_arm_L", "ikFk", 1.0)  # in IK the FK length has no say
    assert bone(biped.world(), "upperarm_L", "forearm_L") == pytest.approx(bone(rest, "upperarm_L", "forearm_L"),
                                                                              abs=1e-9)


def test_an_fk_stretched_shot_bakes_to_what_the_evaluator_gives(default_rigs, tmp_path, cli):
    layer = Sdf.Layer.FindOrOpen(str(shot_over_copy(default_rigs["quadruped"], tmp_path, end=12)))
    stage = Usd.Stage.Open(layer)
    ctl = {p.GetName(): p for p in stage.Traverse() if "UsdrigControlAPI" in p.GetAppliedSchemas()}
    for side in "LR":
        ctl[f"settings_front_leg_{side}"].GetAttribute("usdrig:attr:ikFk").Set(0.0)
        ctl[f"settings_hind_leg_{side}"].GetAttribute("usdrig:attr:ikFk").Set(0.0)
        for name, value in (("fk_upperarm", 35.0), ("fk_forearm", -25.0), ("fk_thigh", 50.0), ("fk_shin", 20.0)):
            attr = ctl[f"{name}_{side}"].GetAttribute("usdrig:attr:length")
            attr.Set(0.0, 1)
            attr.Set(value, 12)
        ctl[f"fk_shin_{side}"].GetAttribute("xformOp:rotateYZX").Set(Gf.Vec3f(30, 0, 0), 12)
    layer.Save()
    run_ok(cli, "bake", tmp_path / "shot.usda", "-o", tmp_path / "shot.anim.usda", "--quiet")
    times = np.arange(1.0, 13.0)
    evaluated = Posed(tmp_path / "shot.usda").evaluator.evaluate(times).world
    anim = Usd.Stage.Open(str(tmp_path / "shot.anim.usda"))
    query = UsdSkel.Cache().GetSkelQuery(next(UsdSkel.Skeleton(p) for p in anim.Traverse() if p.IsA(UsdSkel.Skeleton)))
    for f, t in enumerate(times):
        baked = np.array([np.array(m) for m in query.ComputeJointSkelTransforms(Usd.TimeCode(t))])
        assert np.abs(baked[:, 3, :3] - evaluated[f, :, 3, :3]).max() < 1e-6, t
