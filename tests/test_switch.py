"""`usdrig switch`: space and follow attributes changed without a pop, on both templates."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from pxr import Gf, Sdf, Usd, UsdGeom

from conftest import run_ok
from rigtools import shot_over_copy
from usdrig.rekey import PoseError
from usdrig.solve import Evaluator
from usdrig.switch import switch

FRAMES = (1.0, 24.0)


def random_shot(rig_folder: Path, folder: Path, seed: int) -> Path:
    """A shot over a copy of the rig: every control keyed at frames 1, 12 and 24 with seeded
    random rotations (+-25 degrees), translations (+-5 cm) and blend attributes (0..1:
    every follow weight and ikFk, so IK and FK both count)."""
    layer = Sdf.Layer.FindOrOpen(str(shot_over_copy(rig_folder, folder, start=FRAMES[0], end=FRAMES[1])))
    stage = Usd.Stage.Open(layer)
    rng = np.random.default_rng(seed)
    for prim in stage.Traverse():
        if "UsdrigControlAPI" not in prim.GetAppliedSchemas() or prim.GetName().startswith("ctl_world"):
            continue
        for t in (1, 12, 24):
            for op in UsdGeom.Xformable(prim).GetOrderedXformOps():
                if op.GetOpType().name.startswith("TypeRotate"):
                    op.Set(Gf.Vec3f(*rng.uniform(-25, 25, 3)), t)
                elif op.GetName() == "xformOp:translate":
                    op.Set(Gf.Vec3d(*rng.uniform(-0.05, 0.05, 3)), t)
            for attr in prim.GetAttributes():
                short = attr.GetName().removeprefix("usdrig:attr:")
                if short.startswith(("follow", "ikFk", "poleFollow", "autoClavicle")):
                    attr.Set(float(rng.uniform(0.0, 1.0)), t)
    layer.Save()
    return folder / "shot.usda"


def space_attributes(stage: Usd.Stage) -> list[tuple[str, str]]:
    """(control name, attribute) of every space or follow attribute: whatever a
    UsdrigConstraint's usdrig:weightAttrs or usdrig:influenceAttr names (autoClavicle), but
    ikFk (it weights the auto-clavicle's IK hand target, yet it is match's switch)."""
    found = []
    for prim in stage.Traverse():
        if prim.GetTypeName() == "UsdrigConstraint":
            for path in [t for name in ("usdrig:weightAttrs", "usdrig:influenceAttr")
                         if (rel := prim.GetRelationship(name)) for t in rel.GetTargets()]:
                entry = (path.GetPrimPath().name, path.name.removeprefix("usdrig:attr:"))
                if entry not in found and entry[1] != "ikFk":
                    found.append(entry)
    return found


def worlds(path: Path, times) -> np.ndarray:
    return Evaluator(Usd.Stage.Open(str(path))).evaluate(list(times)).world


@pytest.mark.parametrize("plan,count", [("biped", 18), ("quadruped", 7)])
def test_every_space_switch_keeps_every_joint(default_rigs, tmp_path, plan, count):
    shot = random_shot(default_rigs[plan], tmp_path, seed=11)
    stage = Usd.Stage.Open(str(shot))
    attributes = space_attributes(stage)
    assert len(attributes) == count  # neck, head, clavicles (and autoClavicle), IK hands, feet, knee poles, eyes, paws
    frames = np.arange(1.0, 25.0)
    before = worlds(shot, frames)
    every = np.arange(before.shape[1])
    for control, attr in attributes:
        prim = next(p for p in stage.Traverse() if p.GetName() == control)
        current = prim.GetAttribute(f"usdrig:attr:{attr}").Get(7.0)
        to = 0.0 if current > 0.5 else 1.0
        for name, where in (("one.usda", dict(time=7.0)), ("range.usda", dict(frames=(1.0, 24.0)))):
            result = switch(shot, control, attr, to, tmp_path / name, **where)
            after = worlds(tmp_path / name, frames)
            keyed = [7.0] if "time" in where else list(frames)
            written = Usd.Stage.Open(str(tmp_path / name))
            switched = written.GetPrimAtPath(prim.GetPath())
            assert all(switched.GetAttribute(f"usdrig:attr:{attr}").Get(t) == to for t in keyed)
            for t in keyed:
                k = int(t) - 1
                error = PoseError(every, before[k], 1.0)
                assert error.distances(after[k]).max() < 1e-6, (control, attr, name, t)
                assert error.angles(after[k]).max() < 1e-3, (control, attr, name, t)
            assert result.controls and max(r for _, r in result.residuals) < 1e-6
            if "time" in where:  # the frame before keeps the old values: nothing moved up to it
                assert switched.GetAttribute(f"usdrig:attr:{attr}").Get(6.0) == pytest.approx(
                    prim.GetAttribute(f"usdrig:attr:{attr}").Get(6.0))
                assert np.abs(after[:6, :, 3, :3] - before[:6, :, 3, :3]).max() < 1e-6  # to float keys


def test_switch_command_and_its_errors(default_rigs, tmp_path, cli):
    shot = random_shot(default_rigs["biped"], tmp_path, seed=3)
    result = run_ok(cli, "switch", shot, "--control", "ctl_head_C", "--attr", "followNeck", "--to", "0",
                    "--keys", "-o", tmp_path / "out.usda")
    assert "ctl_head_C re-keyed at 3 time(s)" in result.out and not result.err
    before, after = worlds(shot, (1, 12, 24)), worlds(tmp_path / "out.usda", (1, 12, 24))
    assert np.abs(after[:, :, 3, :3] - before[:, :, 3, :3]).max() < 1e-6
    for args, message in (
        (("--control", "ctl_head_C", "--attr", "neckStretch", "--to", "1", "--time", "3"),
         "not a space or follow attribute"),
        (("--control", "settings_arm_L", "--attr", "ikFk", "--to", "1", "--time", "3"), "`usdrig match`"),
        (("--control", "nobody", "--attr", "followNeck", "--to", "1", "--time", "3"), "no control 'nobody'"),
        (("--control", "ctl_head_C", "--attr", "followNeck", "--to", "2", "--time", "3"), "outside followNeck's range"),
        (("--control", "ctl_head_C", "--attr", "followNeck", "--to", "1"), "give --time T, --frames S:E or --keys"),
        (("--control", "ctl_head_C", "--attr", "followNeck", "--to", "1", "--frames", "9:3"), "the end comes before"),
    ):
        out = tmp_path / "refused.usda"
        failed = cli("switch", shot, *args, "-o", out)
        assert failed.code == 2 and message in failed.err and len(failed.err.strip().splitlines()) == 1, failed.err
        assert not out.exists()
