"""What every output carries: the rig's stage metadata, guide purpose for what must never
render, extents that hold the character, and asset paths that resolve without warnings."""
from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from pxr import Gf, Sdf, Usd, UsdGeom, UsdSkel

from conftest import data_file, run_ok

README = Path(__file__).resolve().parents[1] / "README.md"
FITS = Path(__file__).resolve().parent / "fits"
RIG_KEYS = ("upAxis", "metersPerUnit", "timeCodesPerSecond")


def readme_shot(folder: Path, rig: str = "rig.usda") -> Path:
    """The README's shot example without its stage metadata (as a DCC or a hand-written shot
    may leave it: the README's own carries them)."""
    block = re.search(r"```usda\n(.*?)```", README.read_text(), re.S).group(1)
    assert "upAxis" in block and "metersPerUnit" in block
    block = "\n".join(line for line in block.splitlines()
                      if not re.match(r"\s*(upAxis|metersPerUnit|timeCodesPerSecond|defaultPrim) =", line)) + "\n"
    (folder / "shot.usda").write_text(block.replace("./rig.usda", f"./{rig}"))
    return folder / "shot.usda"


def authored(path: Path) -> dict:
    layer = Sdf.Layer.FindOrOpen(str(path))  # held: a spec outlives no layer
    return {k: layer.pseudoRoot.GetInfo(k) for k in RIG_KEYS if layer.pseudoRoot.HasInfo(k)}


@pytest.fixture(scope="module")
def zup_cm(tmp_path_factory):
    """A Z-up, centimetre biped rig with a README-style shot over it."""
    from usdrig.cli import main

    folder = tmp_path_factory.mktemp("zup")
    for args in (["init", "--biped", "--up-axis", "Z", "--meters-per-unit", "0.01", "-o", folder / "w.usda"],
                 ["build", folder / "w.usda", "-o", folder / "rig.usda"]):
        try:
            main([str(a) for a in args])
        except SystemExit as exc:
            assert exc.code in (0, None)
    readme_shot(folder)
    return folder


def test_every_layer_of_a_rig_says_its_units_and_up_axis(zup_cm):
    stage = Usd.Stage.Open(str(zup_cm / "rig.usda"))
    layers = [layer for layer in stage.GetLayerStack(includeSessionLayers=False)]
    assert len(layers) >= 4
    for layer in layers:
        assert authored(Path(layer.realPath)) == {"upAxis": "Z", "metersPerUnit": 0.01, "timeCodesPerSecond": 24.0}, \
            layer.realPath


def test_bake_of_a_readme_shot_carries_the_rigs_metadata(zup_cm, cli, tmp_path):
    run_ok(cli, "bake", zup_cm / "shot.usda", "-o", tmp_path / "shot.anim.usda", "--quiet")
    meta = authored(tmp_path / "shot.anim.usda")
    assert meta["upAxis"] == "Z" and meta["metersPerUnit"] == 0.01 and meta["timeCodesPerSecond"] == 24
    stage = Usd.Stage.Open(str(tmp_path / "shot.anim.usda"))  # as any USD application reads it
    assert UsdGeom.GetStageUpAxis(stage) == "Z" and UsdGeom.GetStageMetersPerUnit(stage) == 0.01
    # The baked character stands up in Z at full size: the head about 180 cm above the feet.
    skel = next(UsdSkel.Skeleton(p) for p in stage.Traverse() if p.IsA(UsdSkel.Skeleton))
    query = UsdSkel.Cache().GetSkelQuery(skel)
    heads = np.array([m.ExtractTranslation() for m in query.ComputeJointWorldTransforms(UsdGeom.XformCache(1), False)])
    assert 150 < np.ptp(heads[:, 2]) < 200 and np.ptp(heads[:, 1]) < 60


def test_pose_and_match_outputs_carry_the_rigs_metadata(zup_cm, cli, tmp_path):
    shot = zup_cm / "shot.usda"
    run_ok(cli, "pose", "save", shot, "--time", 24, "-o", tmp_path / "pose.usda")
    run_ok(cli, "pose", "mirror", tmp_path / "pose.usda", "-o", tmp_path / "mirrored.usda")
    run_ok(cli, "pose", "apply", tmp_path / "pose.usda", "--to", shot, "--time", 5, "-o", tmp_path / "posed.usda")
    run_ok(cli, "match", shot, "--part", "leg_L", "--to", "fk", "--time", 24, "-o", tmp_path / "matched.usda")
    for name in ("pose.usda", "mirrored.usda", "posed.usda", "matched.usda"):
        meta = authored(tmp_path / name)
        assert meta["upAxis"] == "Z" and meta["metersPerUnit"] == 0.01, (name, meta)


def test_control_shapes_and_widget_display_never_render(default_rigs):
    for plan in ("biped", "quadruped"):
        rig = Usd.Stage.Open(str(default_rigs[plan] / "rig.usda"))
        widgets = Usd.Stage.Open(str(default_rigs[plan] / "w.usda"))
        gprims = [p for stage in (rig, widgets) for p in stage.Traverse() if p.IsA(UsdGeom.Gprim)]
        shapes = [p for p in gprims if p.IsA(UsdGeom.BasisCurves) or p.IsA(UsdGeom.Sphere)]
        assert len(shapes) > 100 and len(shapes) == len(gprims)  # the rig and widgets hold no other geometry
        for prim in shapes:
            assert UsdGeom.Imageable(prim).ComputePurpose() == UsdGeom.Tokens.guide, prim.GetPath()
        render = UsdGeom.BBoxCache(Usd.TimeCode.Default(), [UsdGeom.Tokens.default_, UsdGeom.Tokens.render])
        guide = UsdGeom.BBoxCache(Usd.TimeCode.Default(), [UsdGeom.Tokens.guide])
        for stage in (rig, widgets):
            controls = stage.GetPrimAtPath(f"{stage.GetDefaultPrim().GetPath()}/Rig") or stage.GetDefaultPrim()
            assert render.ComputeWorldBound(controls).GetRange().IsEmpty()
            assert not guide.ComputeWorldBound(controls).GetRange().IsEmpty()


@pytest.fixture(scope="module")
def cesiumman(tmp_path_factory):
    """CesiumMan fitted (tests/fits), built and bound."""
    from usdrig.bind import bind
    from usdrig.cli import main

    folder = tmp_path_factory.mktemp("cesiumman")
    for args in (["init", "--biped", "--height", "1.507", "-o", folder / "w.usda"],
                 ["widgets", "set", folder / "w.usda", "--from-json", FITS / "cesiumman.json"],
                 ["build", folder / "w.usda", "-o", folder / "rig.usda"]):
        try:
            main([str(a) for a in args])
        except SystemExit as exc:
            assert exc.code in (0, None)
    bind(folder / "rig.usda", data_file("cesiumman_body.usda"), folder / "character.usda")
    return folder


def skinned_points(path: Path, times) -> dict[float, np.ndarray]:
    """UsdSkel.BakeSkinning of a flattened copy: the mesh's world points at each time."""
    flat = path.with_name(path.stem + ".flat.usda")
    Usd.Stage.Open(str(path)).Export(str(flat))
    stage = Usd.Stage.Open(str(flat))
    assert UsdSkel.BakeSkinning(stage.Traverse())  # over the stage's time range
    mesh = UsdGeom.Mesh(next(p for p in stage.Traverse() if p.IsA(UsdGeom.Mesh)))
    return {t: np.array(mesh.GetPointsAttr().Get(t), float) @ np.array(
        mesh.ComputeLocalToWorldTransform(t))[:3, :3] + np.array(mesh.ComputeLocalToWorldTransform(t))[3, :3]
        for t in times}


def inside(points: np.ndarray, extent) -> bool:
    lo, hi = (np.array(c, float) for c in extent)
    return bool(np.all(points >= lo) and np.all(points <= hi))


def test_extent_holds_the_bound_mesh_at_rest_and_in_a_baked_shot(cesiumman, cli, tmp_path):
    stage = Usd.Stage.Open(str(cesiumman / "character.usda"))
    root = UsdGeom.Boundable(stage.GetDefaultPrim())
    mesh = UsdGeom.Mesh(next(p for p in stage.Traverse() if p.IsA(UsdGeom.Mesh)))
    world = np.array(mesh.ComputeLocalToWorldTransform(0))
    rest = np.array(mesh.GetPointsAttr().Get(), float) @ world[:3, :3] + world[3, :3]
    assert inside(rest, root.GetExtentAttr().Get())

    rng = np.random.default_rng(7)
    for f in cesiumman.glob("*.usda"):
        shutil.copy(f, tmp_path / f.name)
    shot = Sdf.Layer.CreateNew(str(tmp_path / "shot.usda"))
    shot.subLayerPaths.append("./character.usda")
    shot.startTimeCode, shot.endTimeCode = 1, 12
    shot.Save()
    posed = Usd.Stage.Open(str(tmp_path / "shot.usda"))
    for prim in posed.Traverse():
        if "UsdrigControlAPI" not in prim.GetAppliedSchemas():
            continue
        for op in UsdGeom.Xformable(prim).GetOrderedXformOps():
            if op.GetOpType().name.startswith("TypeRotate"):
                for t in (1, 6, 12):
                    op.Set(Gf.Vec3f(*rng.uniform(-40, 40, 3)), t)
            elif op.GetOpType() == UsdGeom.XformOp.TypeTranslate and "ik" in prim.GetName():
                for t in (1, 6, 12):
                    op.Set(Gf.Vec3d(*rng.uniform(-0.3, 0.3, 3)), t)
    posed.GetRootLayer().Save()
    run_ok(cli, "bake", tmp_path / "shot.usda", "-o", tmp_path / "shot.anim.usda", "--quiet")
    anim = Usd.Stage.Open(str(tmp_path / "shot.anim.usda"))
    extent = UsdGeom.Boundable(anim.GetDefaultPrim()).GetExtentAttr()
    times = list(range(1, 13))
    points = skinned_points(tmp_path / "shot.anim.usda", times)
    skel = next(UsdSkel.Skeleton(p) for p in anim.Traverse() if p.IsA(UsdSkel.Skeleton))
    query = UsdSkel.Cache().GetSkelQuery(skel)
    moved = 0.0
    for t in times:
        assert inside(points[t], extent.Get(t)), t
        joints = np.array([m.ExtractTranslation() for m in query.ComputeJointWorldTransforms(UsdGeom.XformCache(t))])
        held = np.concatenate([points[t], joints])
        # exactly the posed character's box: nothing cut off, nothing to spare
        assert np.abs(np.array(extent.Get(t), float) - [held.min(0), held.max(0)]).max() < 1e-5, t
        moved = max(moved, float(np.abs(points[t] - rest).max()))
    assert moved > 0.2  # the shot really moved the mesh


def test_no_stray_usd_warnings_from_another_folder(default_rigs, tmp_path):
    """Outputs in one folder, the command run from another: relative paths in layers composed
    in memory resolve against the output's folder, so USD has nothing to warn about."""
    out = tmp_path / "out"
    out.mkdir()
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    for f in default_rigs["biped"].glob("rig*.usda"):
        shutil.copy(f, out / f.name)
    shutil.copy(data_file("cesiumman_body.usda"), out / "body.usda")
    readme_shot(out)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}

    def usdrig(*args):
        run = subprocess.run([sys.executable, "-m", "usdrig", *map(str, args)], cwd=elsewhere, env=env,
                             capture_output=True, text=True)
        assert run.returncode == 0, run.stderr
        assert "Could not open" not in run.stderr and "Warning" not in run.stderr, run.stderr
        return run

    usdrig("pose", "save", out / "shot.usda", "--time", 24, "-o", out / "pose.usda")
    usdrig("pose", "apply", out / "pose.usda", "--to", out / "shot.usda", "--time", 3, "-o", out / "posed.usda")
    usdrig("match", out / "shot.usda", "--part", "leg_L", "--to", "fk", "--time", 24, "-o", out / "matched.usda")
    usdrig("bind", out / "rig.usda", "--mesh", out / "body.usda", "-o", out / "character.usda", "--quiet",
           "--method", "nearest")
    for name in ("posed.usda", "matched.usda", "character.usda"):
        stage = Usd.Stage.Open(str(out / name))
        assert stage.GetPrimAtPath("/Biped/Skeleton"), name
    assert json.loads(json.dumps(authored(out / "character.usda")))["metersPerUnit"] == 1.0
