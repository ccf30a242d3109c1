"""Test helpers: pose a built rig on its session layer and read joint worlds."""
from __future__ import annotations

import numpy as np
from pxr import Gf, Usd, UsdGeom

from usdrig.solve import Evaluator

M = np.diag([-1.0, 1.0, 1.0])


class Posed:
    """A rig stage whose session layer holds the test's control values."""

    def __init__(self, path):
        self.stage = Usd.Stage.Open(str(path))
        self.stage.SetEditTarget(self.stage.GetSessionLayer())
        self.controls = {p.GetName(): p for p in self.stage.Traverse() if "UsdrigControlAPI" in p.GetAppliedSchemas()}
        self.evaluator = Evaluator(self.stage, str(path))
        self.tokens = self.evaluator.rig.tokens
        self.names = [t.rsplit("/", 1)[-1] for t in self.tokens]

    def control(self, name: str) -> Usd.Prim:
        return self.controls[name]

    def rotate(self, name: str, xyz, time=None) -> None:
        op = next(o for o in UsdGeom.Xformable(self.control(name)).GetOrderedXformOps()
                  if o.GetOpType().name.startswith("TypeRotate"))
        op.Set(Gf.Vec3f(*map(float, xyz)), Usd.TimeCode.Default() if time is None else time)

    def translate(self, name: str, xyz, time=None) -> None:
        op = next(o for o in UsdGeom.Xformable(self.control(name)).GetOrderedXformOps()
                  if o.GetOpType() == UsdGeom.XformOp.TypeTranslate and not o.IsInverseOp()
                  and "pivot" not in o.GetName())
        op.Set(Gf.Vec3d(*map(float, xyz)), Usd.TimeCode.Default() if time is None else time)

    def set(self, name: str, attr: str, value: float, time=None) -> None:
        self.control(name).GetAttribute(f"usdrig:attr:{attr}").Set(
            float(value), Usd.TimeCode.Default() if time is None else time)

    def world(self, time: float = 0.0) -> dict[str, np.ndarray]:
        w = self.evaluator.evaluate([time]).world[0]
        return {n: w[i] for i, n in enumerate(self.names)}

    def pos(self, time: float = 0.0) -> dict[str, np.ndarray]:
        return {n: m[3, :3] for n, m in self.world(time).items()}

    def control_world(self, name: str, time: float = 0.0) -> np.ndarray:
        """World transform of any control-rig Xform (control, pivot, space) by name."""
        path = next(p for p in self.evaluator.rig.xforms if p.name == name)
        return self.evaluator.evaluate([time]).controls[path][0]

    def deactivate(self, path: str) -> None:
        self.stage.GetPrimAtPath(path).SetActive(False)
        self.evaluator = Evaluator(self.stage, "<test>")


def assert_blended(blended: np.ndarray, current: np.ndarray, target: np.ndarray, weight: float, what: str) -> None:
    """A joint local blended as the evaluator blends (mathx.blend_local): rotation and
    translation to 1e-9, the scale on the half-float grid to one step of it (a blended
    scale halfway between two grid values rounds either way with the last bit of the
    arithmetic that made it)."""
    from usdrig.solve import mathx

    expected = mathx.blend_local(current[None], target[None], np.array([weight]))[0]
    s, e = np.linalg.norm(blended[0, :3]), np.linalg.norm(expected[0, :3])
    assert np.allclose(blended[:3, :3] / s, expected[:3, :3] / e, atol=1e-9), what
    assert np.allclose(blended[3], expected[3], atol=1e-9), what
    assert abs(s - e) <= 1.01 * 2.0 ** -11 * max(s, e) and abs(float(np.float16(s)) - s) < 1e-12, (what, s, e)


def rest_positions(posed: Posed) -> dict[str, np.ndarray]:
    return {n: posed.evaluator.rig.bind_world[i, 3, :3] for i, n in enumerate(posed.names)}




FIT_INIT = {"cesiumman": ["init", "--biped", "--height", "1.507"],
            "fox": ["init", "--quadruped", "--meters-per-unit", "0.01", "--height", "0.6"]}


def usdrig_steps(*steps) -> None:
    """Run usdrig commands in-process, one after another (each a list of arguments); each must succeed."""
    from usdrig.cli import main

    for args in steps:
        try:
            main([str(a) for a in args])
        except SystemExit as exc:
            assert exc.code in (0, None), args


def fitted_rig(folder, name: str):
    """The rig of a shared mesh fitted with tests/fits (init, widgets set --from-json, build)."""
    from pathlib import Path

    folder = Path(folder)
    fits = Path(__file__).resolve().parent / "fits"
    usdrig_steps(FIT_INIT[name] + ["-o", folder / "w.usda"],
                 ["widgets", "set", folder / "w.usda", "--from-json", fits / f"{name}.json"],
                 ["build", folder / "w.usda", "-o", folder / "rig.usda"])
    return folder / "rig.usda"


def shot_over_copy(rig_folder, folder, name: str = "shot.usda", start: float = 1, end: float = 24):
    """A new, empty shot layer in folder over a copy of a built rig's layers (rig*.usda):
    its path."""
    import shutil
    from pathlib import Path

    from pxr import Sdf

    for f in Path(rig_folder).glob("rig*.usda"):
        if not (Path(folder) / f.name).exists():
            shutil.copy(f, Path(folder) / f.name)
    layer = Sdf.Layer.CreateNew(str(Path(folder) / name))
    layer.subLayerPaths.append("./rig.usda")
    layer.startTimeCode, layer.endTimeCode = start, end
    layer.Save()
    return Path(folder) / name
