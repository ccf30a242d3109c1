"""The public evaluator (usdrig.Evaluator) and `usdrig eval`: spaces against pxr, control
worlds, the note for a skeleton without a rig, and the world control's uniform scale."""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from pxr import Gf, Sdf, Usd, UsdGeom, UsdSkel

import usdrig
from conftest import run_ok
from rigtools import Posed
from usdrig.errors import UsdrigError
from usdrig.solve import Evaluator as Solver

ROOT = Path(__file__).resolve().parents[1]
PLACE_T, PLACE_R = (2.0, 0.0, 3.0), (10.0, 35.0, -5.0)  # the SkelRoot's placement in the shots


def copy_rig(default_rigs, plan: str, folder: Path) -> Path:
    for f in default_rigs[plan].glob("rig*.usda"):
        shutil.copy(f, folder / f.name)
    return folder / "rig.usda"


def placed_shot(default_rigs, folder: Path, animated: bool = False) -> Path:
    """A shot over the biped that places its SkelRoot with translate + rotate (the
    translate animated from time 1 to 10 when asked)."""
    copy_rig(default_rigs, "biped", folder)
    stage = Usd.Stage.CreateNew(str(folder / "shot.usda"))
    stage.GetRootLayer().subLayerPaths.append("./rig.usda")
    root = UsdGeom.Xformable(stage.GetPrimAtPath("/Biped"))
    translate = root.AddTranslateOp()
    if animated:
        translate.Set(Gf.Vec3d(*PLACE_T), 1.0)
        translate.Set(Gf.Vec3d(-1.0, 0.5, 4.0), 10.0)
    else:
        translate.Set(Gf.Vec3d(*PLACE_T))
    root.AddRotateXYZOp().Set(Gf.Vec3f(*PLACE_R))
    stage.GetRootLayer().Save()
    return folder / "shot.usda"


def key_random_pose(shot: Path, time: float, seed: int) -> None:
    """Every FK and settings control keyed at `time` to a random rotation (+-30 deg)."""
    stage = Usd.Stage.Open(str(shot))
    rng = np.random.default_rng(seed)
    for prim in stage.Traverse():
        if "UsdrigControlAPI" not in prim.GetAppliedSchemas() or not prim.GetName().startswith(("fk_", "ctl_")):
            continue
        for op in UsdGeom.Xformable(prim).GetOrderedXformOps():
            if op.GetOpType().name.startswith("TypeRotate"):
                op.Set(Gf.Vec3f(*map(float, rng.uniform(-30, 30, 3))), time)
    stage.GetRootLayer().Save()


def eval_json(cli, *args) -> dict:
    return json.loads(run_ok(cli, "eval", *args).out)


def matrices(values: dict) -> np.ndarray:
    return np.array(list(values.values()), float)


def pxr_joints(file: Path, time: float):
    """(skeleton tokens, world transforms, skeleton-space transforms, the Skeleton's world) by pxr:
    UsdSkel.SkeletonQuery with an XformCache (no animation source: the rest pose)."""
    stage = Usd.Stage.Open(str(file))
    skel = next(UsdSkel.Skeleton(p) for p in stage.Traverse() if p.IsA(UsdSkel.Skeleton))
    query = UsdSkel.Cache().GetSkelQuery(skel)
    cache = UsdGeom.XformCache(Usd.TimeCode(time))
    world = np.array([np.array(m) for m in query.ComputeJointWorldTransforms(cache)])
    local = np.array([np.array(m) for m in query.ComputeJointSkelTransforms(Usd.TimeCode(time))])
    skel_world = np.array(cache.GetLocalToWorldTransform(skel.GetPrim()))
    return [str(t) for t in query.GetJointOrder()], world, local, skel_world


# --------------------------------------------------------------------------- the Python API

def test_importing_usdrig_loads_no_evaluator():
    """`import usdrig` stays light; usdrig.Evaluator loads the solver (and numba) on first use."""
    code = ("import sys, usdrig; assert 'numba' not in sys.modules and 'usdrig.solve' not in sys.modules; "
            "usdrig.Evaluator, usdrig.Poses; assert 'numba' in sys.modules; print('ok')")
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, check=False)
    assert result.stdout.strip() == "ok", result.stderr


def test_evaluator_loads_once_and_follows_edits(default_rigs):
    """usdrig.Evaluator gives the compiled evaluator's results with names, re-reads values
    after an edit, and its control paths are exactly the stage's controls."""
    stage = Usd.Stage.Open(str(default_rigs["biped"] / "rig.usda"))
    stage.SetEditTarget(stage.GetSessionLayer())
    evaluator = usdrig.Evaluator(stage)
    skel = UsdSkel.Skeleton(stage.GetPrimAtPath(evaluator.skeleton))
    assert list(evaluator.joints) == [str(t) for t in skel.GetJointsAttr().Get()]
    assert evaluator.names == tuple(t.rsplit("/", 1)[-1] for t in evaluator.joints)
    assert set(evaluator.controls) == {str(p.GetPath()) for p in stage.Traverse()
                                       if "UsdrigControlAPI" in p.GetAppliedSchemas()}
    assert evaluator.has_rig
    forearm = next(p for p in stage.Traverse() if p.GetName() == "fk_forearm_L")
    op = next(o for o in UsdGeom.Xformable(forearm).GetOrderedXformOps() if o.GetOpType().name.startswith("TypeRotate"))
    before = evaluator.evaluate([1.0, 2.0])
    op.Set(Gf.Vec3f(40.0, 0.0, 0.0))
    after = evaluator.evaluate([1.0, 2.0])
    reference = Solver(stage).evaluate([1.0, 2.0])  # loaded afresh, after the edit
    hand = evaluator.names.index("hand_L")
    assert np.linalg.norm(after.joint_worlds()[0, hand, 3, :3] - before.joint_worlds()[0, hand, 3, :3]) > 0.05
    assert np.array_equal(after.local, reference.local)
    assert np.array_equal(after.joint_worlds("skeleton"), reference.world)
    assert np.array_equal(after.joint_worlds("world"), reference.world)  # an unplaced SkelRoot
    rows = [reference.controls[Sdf.Path(p)] for p in after.controls]
    assert np.array_equal(after.control_worlds(), np.stack(rows, axis=1))
    assert after.times.tolist() == [1.0, 2.0] and after.local.shape == (2, len(evaluator.joints), 4, 4)
    joints_only = evaluator.evaluate(3.0, controls=False)
    assert joints_only.controls == () and joints_only.local.shape[0] == 1
    with pytest.raises(UsdrigError, match="controls=False"):
        joints_only.control_worlds()
    with pytest.raises(UsdrigError, match="space"):
        after.joint_worlds("character")


def test_evaluator_opens_a_file_and_follows_an_animated_placement(default_rigs, tmp_path):
    shot = placed_shot(default_rigs, tmp_path, animated=True)
    evaluator = usdrig.Evaluator(shot)
    poses = evaluator.evaluate([1.0, 5.5, 10.0])
    skel = evaluator.stage.GetPrimAtPath(evaluator.skeleton)
    for k, time in enumerate(poses.times):
        cache = UsdGeom.XformCache(Usd.TimeCode(time))
        skel_world = np.array(cache.GetLocalToWorldTransform(skel))
        assert np.abs(poses.joint_worlds()[k] - poses.joint_worlds("skeleton")[k] @ skel_world).max() < 1e-12
        for path, world in zip(poses.controls, poses.control_worlds()[k]):
            expected = np.array(cache.GetLocalToWorldTransform(evaluator.stage.GetPrimAtPath(path)))
            assert np.abs(world - expected).max() < 1e-9, (time, path)
    moved = poses.joint_worlds()[2, 0, 3, :3] - poses.joint_worlds()[0, 0, 3, :3]
    assert np.linalg.norm(moved - np.subtract((-1.0, 0.5, 4.0), PLACE_T)) < 1e-9


def test_a_placement_with_one_time_sample_is_held(default_rigs, tmp_path):
    """A SkelRoot translate with a single time sample (no default): USD holds it at every time."""
    shot = placed_shot(default_rigs, tmp_path)
    layer = Sdf.Layer.FindOrOpen(str(shot))
    path = Sdf.Path("/Biped.xformOp:translate")
    layer.GetAttributeAtPath(path).ClearDefaultValue()
    layer.SetTimeSample(path, 7.0, Gf.Vec3d(-3.0, 1.0, 2.0))
    layer.Save()
    _, world, _, _ = pxr_joints(shot, 0.0)
    assert np.abs(world[0, 3, :3] - (-3.0, 1.0, 2.0)).max() < 1e-12  # pxr holds the sample
    poses = usdrig.Evaluator(shot).evaluate([0.0, 20.0])
    assert np.abs(poses.joint_worlds() - world).max() < 1e-9


# --------------------------------------------------------------------------- usdrig eval

def test_eval_world_space_is_pxrs_world_at_rest(default_rigs, tmp_path, cli):
    """`eval --space world` (the default) equals pxr's world joint transforms for a SkelRoot
    placed with translate + rotate; `--space skeleton` its skeleton-space ones."""
    shot = placed_shot(default_rigs, tmp_path)
    tokens, world, skeleton, skel_world = pxr_joints(shot, 0.0)
    assert np.abs(world - skeleton @ skel_world).max() < 1e-12  # pxr's world is skeleton x skeleton world
    data = eval_json(cli, shot, "--matrices")
    assert (data["space"], data["time"]) == ("world", 0.0) and list(data["joints"]) == tokens
    assert np.abs(matrices(data["joints"]) - world).max() < 1e-9
    positions = eval_json(cli, shot)["joints"]
    assert np.abs(matrices(positions) - world[:, 3, :3]).max() < 1e-9
    local = eval_json(cli, shot, "--matrices", "--space", "skeleton")
    assert local["space"] == "skeleton"
    assert np.abs(matrices(local["joints"]) - skeleton).max() < 1e-9
    assert np.linalg.norm(world[:, 3, :3] - skeleton[:, 3, :3], axis=1).min() > 1.0  # the placement is in


def test_eval_world_space_in_a_posed_shot(default_rigs, tmp_path, cli):
    """Posed: world = skeleton space x the Skeleton's local-to-world, at the evaluated time."""
    shot = placed_shot(default_rigs, tmp_path, animated=True)
    key_random_pose(shot, 5.0, seed=4)
    _, rest_world, _, skel_world = pxr_joints(shot, 5.0)
    world = matrices(eval_json(cli, shot, "--time", "5", "--matrices")["joints"])
    skeleton = matrices(eval_json(cli, shot, "--time", "5", "--matrices", "--space", "skeleton")["joints"])
    assert np.abs(world - skeleton @ skel_world).max() < 1e-9
    assert np.linalg.norm(world[:, 3, :3] - rest_world[:, 3, :3], axis=1).max() > 0.1  # the pose is on


def test_eval_controls_are_pxrs_xform_worlds_at_rest(default_rigs, tmp_path, cli):
    shot = placed_shot(default_rigs, tmp_path)
    stage = Usd.Stage.Open(str(shot))
    cache = UsdGeom.XformCache(Usd.TimeCode(0.0))
    controls = [p for p in stage.Traverse() if "UsdrigControlAPI" in p.GetAppliedSchemas()]
    data = eval_json(cli, shot, "--controls")
    assert sorted(data["controls"]) == sorted(str(p.GetPath()) for p in controls) and len(controls) > 50
    skel = stage.GetPrimAtPath("/Biped/Skeleton")
    to_skeleton = np.linalg.inv(np.array(cache.GetLocalToWorldTransform(skel)))
    in_skeleton = eval_json(cli, shot, "--controls", "--space", "skeleton")["controls"]
    for prim in controls:
        expected = np.array(cache.GetLocalToWorldTransform(prim))
        assert np.abs(np.array(data["controls"][str(prim.GetPath())]) - expected).max() < 1e-9, prim.GetPath()
        assert np.abs(np.array(in_skeleton[str(prim.GetPath())]) - expected @ to_skeleton).max() < 1e-9
    text = run_ok(cli, "eval", shot, "--controls", "--format", "text").out.splitlines()
    assert len(text) == len(data["joints"]) + len(controls)


def test_control_worlds_with_a_control_that_resets_the_transform_stack(default_rigs, tmp_path):
    """A control authored with '!resetXformStack!' ignores its parents (and the SkelRoot's
    placement): its world is its own ops, the others still hang from the placed SkelRoot."""
    shot = placed_shot(default_rigs, tmp_path)
    stage = Usd.Stage.Open(str(shot))
    reset = next(p for p in stage.Traverse() if p.GetName() == "ik_hand_L")
    UsdGeom.Xformable(reset).SetResetXformStack(True)
    stage.GetRootLayer().Save()
    poses = usdrig.Evaluator(shot).evaluate([0.0])
    cache = UsdGeom.XformCache(Usd.TimeCode(0.0))
    to_skeleton = np.linalg.inv(np.array(cache.GetLocalToWorldTransform(stage.GetPrimAtPath("/Biped/Skeleton"))))
    for path, world, in_skeleton in zip(poses.controls, poses.control_worlds()[0], poses.control_worlds("skeleton")[0]):
        expected = np.array(cache.GetLocalToWorldTransform(stage.GetPrimAtPath(path)))
        assert np.abs(world - expected).max() < 1e-9, path
        assert np.abs(in_skeleton - expected @ to_skeleton).max() < 1e-9, path
    assert np.allclose(poses.control_worlds()[0, poses.controls.index(str(reset.GetPath()))], np.eye(4))


def test_eval_notes_a_skeleton_without_a_rig(default_rigs, tmp_path, cli):
    """The skeleton layer alone (a plain export of the skeleton): exit 0, its rest pose, and
    one line on stderr saying there is no rig; a rig gets no such line."""
    from usdrig.layerstack import layers_of_build

    rig = copy_rig(default_rigs, "biped", tmp_path)
    skeleton = layers_of_build(rig)["skeleton"]
    result = run_ok(cli, "eval", skeleton, "--matrices")
    notes = [line for line in result.err.splitlines() if "no rig" in line]
    assert len(notes) == 1 and notes[0].startswith("usdrig: note: ") and "/Biped/Skeleton" in notes[0], result.err
    assert "0 controls, 0 joint operators" in notes[0]
    _, world, _, _ = pxr_joints(skeleton, 0.0)
    assert np.abs(matrices(json.loads(result.out)["joints"]) - world).max() < 1e-9
    assert "no rig" not in run_ok(cli, "eval", rig).err


# --------------------------------------------------------------------------- world scale

def random_pose(posed: Posed, rng) -> None:
    """Every control but the world control: rotations +-30 deg, translations +-0.1, ikFk 0..1."""
    for name, prim in posed.controls.items():
        if name == "ctl_world_C":
            continue
        for op in UsdGeom.Xformable(prim).GetOrderedXformOps():
            if op.IsInverseOp():
                continue
            if op.GetOpType().name.startswith("TypeRotate"):
                op.Set(Gf.Vec3f(*map(float, rng.uniform(-30, 30, 3))))
            elif op.GetOpType() == UsdGeom.XformOp.TypeTranslate:
                op.Set(Gf.Vec3d(*map(float, rng.uniform(-0.1, 0.1, 3))))
        attr = prim.GetAttribute("usdrig:attr:ikFk")
        if attr:
            attr.Set(float(rng.uniform(0.0, 1.0)))


@pytest.mark.parametrize("plan", ["biped", "quadruped"])
def test_uniform_world_scale_carries_every_joint_rigidly(default_rigs, plan):
    """A uniform world scale in 0.5..3 over a random pose: every joint's world is the
    unscaled pose's times the world control's similarity (its world before to after)."""
    posed = Posed(default_rigs[plan] / "rig.usda")
    rng = np.random.default_rng(11)
    scale = posed.control("ctl_world_C").GetAttribute("xformOp:scale")
    for _ in range(4):
        random_pose(posed, rng)
        posed.rotate("ctl_world_C", rng.uniform(-90, 90, 3))
        posed.translate("ctl_world_C", rng.uniform(-1, 1, 3))
        scale.Set(Gf.Vec3f(1, 1, 1))
        unscaled, world_1 = posed.evaluator.evaluate([0.0]).world[0], posed.control_world("ctl_world_C")
        s = float(rng.uniform(0.5, 3.0))
        scale.Set(Gf.Vec3f(s, s, s))
        scaled, world_s = posed.evaluator.evaluate([0.0]).world[0], posed.control_world("ctl_world_C")
        expected = unscaled @ np.linalg.inv(world_1) @ world_s
        assert np.abs(scaled[:, 3, :3] - expected[:, 3, :3]).max() < 1e-9, s
        assert np.abs(scaled[:, :3, :3] - expected[:, :3, :3]).max() < 1e-9, s


def scaled_shot(default_rigs, folder: Path, value, time: float | None = 3.0) -> Path:
    """A biped shot whose world control's scale is authored `value` (at `time`, or as the default)."""
    copy_rig(default_rigs, "biped", folder)
    layer = Sdf.Layer.CreateNew(str(folder / "shot.usda"))
    layer.subLayerPaths.append("./rig.usda")
    layer.startTimeCode, layer.endTimeCode = 1, 6
    layer.Save()
    stage = Usd.Stage.Open(str(folder / "shot.usda"))
    attr = next(p for p in stage.Traverse() if p.GetName() == "ctl_world_C").GetAttribute("xformOp:scale")
    if time is None:
        attr.Set(Gf.Vec3f(*value))
    else:
        attr.Set(Gf.Vec3f(1, 1, 1), 1.0)
        attr.Set(Gf.Vec3f(*value), time)
    stage.GetRootLayer().Save()
    return folder / "shot.usda"


@pytest.mark.parametrize("value,time,why", [((1, 1.01, 1), 3.0, "(1, 1.01, 1) at time 3 is not uniform"),
                                            ((1, 2, 1), None, "(1, 2, 1) is not uniform"),
                                            ((-1, -1, -1), 4.0, "(-1, -1, -1) at time 4 is not positive"),
                                            ((2, 2, -2), None, "is not positive")])
def test_non_uniform_or_negative_world_scale_is_refused(default_rigs, tmp_path, cli, value, time, why):
    """eval and bake: exit 2 and one line naming the control; validate: a finding on it;
    the Python API: the same error."""
    shot = scaled_shot(default_rigs, tmp_path, value, time)
    control = "/Biped/Rig/root_C/root_C_controls/ctl_world_C_offset/ctl_world_C"
    for args in (["eval", shot], ["eval", shot, "--time", "1"], ["bake", shot, "-o", tmp_path / "a.usda"]):
        result = cli(*args)
        lines = [line for line in result.err.splitlines() if line.strip() and "compiling" not in line]
        assert result.code == 2 and result.out == "", (args, result.err)
        assert len(lines) == 1 and lines[0].startswith(f"usdrig: error: {shot}:{control}: xformOp:scale "), lines
        assert why in lines[0] and "Traceback" not in result.err
    assert not (tmp_path / "a.usda").exists()
    with pytest.raises(UsdrigError, match="uniform positive factor"):
        usdrig.Evaluator(shot)
    result = cli("validate", shot, "--format", "json", "--rules", "control.uniform-scale,rig.rest")
    assert result.code == 1, result.err
    findings = [f for f in json.loads(result.out)["findings"] if f["rule"] == "control.uniform-scale"]
    assert [f["prim"] for f in findings] == [control], findings  # (rig.rest ran too: no exit 2)
    assert why in findings[0]["message"]


def test_a_uniform_scale_evaluates_and_validates(default_rigs, tmp_path, cli):
    shot = scaled_shot(default_rigs, tmp_path, (1.7, 1.7, 1.7))
    hips = eval_json(cli, shot, "--time", "3")["joints"]["root_C/hips_C"]
    assert hips == pytest.approx([0.0, 1.7, 0.0], abs=1e-6)  # 1 m above the world control, scaled
    result = cli("validate", shot, "--format", "json", "--rules", "control.uniform-scale")
    assert result.code == 0 and json.loads(result.out)["findings"] == [], result.out


def test_readme_python_example_runs(default_rigs, tmp_path, monkeypatch):
    """The README's Python API block, run as written beside a shot."""
    import re

    block = re.search(r"## Python API\n\n```python\n(.*?)```", (ROOT / "README.md").read_text(), re.S).group(1)
    copy_rig(default_rigs, "biped", tmp_path)
    layer = Sdf.Layer.CreateNew(str(tmp_path / "shot.usda"))
    layer.subLayerPaths.append("./rig.usda")
    layer.Save()
    monkeypatch.chdir(tmp_path)
    names: dict = {}
    exec(compile(block, "README.md", "exec"), names)  # noqa: S102 (the documentation's own code)
    poses = names["poses"]
    assert poses.local.shape == (48, 94, 4, 4) and poses.control_worlds().shape == (48, len(poses.controls), 4, 4)
