"""Shared set-up of the benchmarks: a default biped rig, and keys on its rotation channels."""
from __future__ import annotations

from pathlib import Path


def default_biped(folder: Path) -> Path:
    """init + build the default biped in a folder; returns the rig's root layer."""
    import usdrig  # noqa: F401  (registers the schema first)
    from usdrig.build import build
    from usdrig.widgets import init

    init(folder / "w.usda", "biped")
    build(folder / "w.usda", folder / "rig.usda")
    return folder / "rig.usda"


def key_rotations(stage, times, value) -> int:
    """Key every control's rotate op at `times` with value(t) -> (x, y, z); returns the count."""
    from pxr import Gf, UsdGeom

    keyed = 0
    for prim in stage.Traverse():
        if "UsdrigControlAPI" not in prim.GetAppliedSchemas():
            continue
        for op in UsdGeom.Xformable(prim).GetOrderedXformOps():
            if op.GetOpType().name.startswith("TypeRotate"):
                for t in times:
                    op.Set(Gf.Vec3f(*map(float, value(t))), float(t))
                keyed += 1
    return keyed



def new_shot(path: Path, over: str, start: float, end: float):
    """An empty shot layer over `over` (a relative asset path) with its frame range; returns
    its stage, to key and save."""
    from pxr import Sdf, Usd

    shot = Sdf.Layer.CreateNew(str(path))
    shot.subLayerPaths.append(over)
    shot.startTimeCode, shot.endTimeCode = start, end
    shot.Save()
    return Usd.Stage.Open(str(path))
