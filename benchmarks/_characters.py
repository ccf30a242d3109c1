"""The shared meshes' characters for the bind benchmarks: their rigs fitted with tests/fits
or by `usdrig fit`,
and Blender's Python (bpy in its own venv, from tests/externals.py: installed into the test
cache on first use, or $USDRIG_BPY_PYTHON) for the baseline."""
from __future__ import annotations

import sys
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
DATA, FITS = REPO / "tests" / "data", REPO / "tests" / "fits"
# name -> (mesh in tests/data, plan, init options)
CHARACTERS = {"cesiumman": ("cesiumman_body.usda", "biped", {"height": 1.507}),
              "fox": ("fox_body.usda", "quadruped", {"height": 0.6, "meters_per_unit": 0.01})}


def fitted_rig(folder: Path, name: str) -> Path:
    """Init, set the widgets from tests/fits/<name>.json, build: the rig's path."""
    from usdrig.build import build
    from usdrig.widgets import init, read_positions, set_positions

    _, plan, options = CHARACTERS[name]
    init(folder / f"{name}.usda", plan, **options)
    set_positions(folder / f"{name}.usda", read_positions(FITS / f"{name}.json"))
    build(folder / f"{name}.usda", folder / f"{name}.rig.usda")
    return folder / f"{name}.rig.usda"


def auto_fitted_rig(folder: Path, name: str) -> Path:
    """Init, place the widgets with `usdrig fit` from the mesh alone, build: the rig's path."""
    from usdrig.build import build
    from usdrig.fit import fit
    from usdrig.widgets import init

    body, plan, options = CHARACTERS[name]
    init(folder / f"{name}.usda", plan, **options)
    fit(folder / f"{name}.usda", DATA / body)
    build(folder / f"{name}.usda", folder / f"{name}.rig.usda")
    return folder / f"{name}.rig.usda"


def blender_python() -> str | None:
    """The interpreter that imports bpy, or None (with the reason on stderr) where it cannot be had."""
    sys.path.insert(0, str(REPO / "tests"))
    try:
        import externals

        return str(externals.bpy_python())
    except externals.Unavailable as exc:
        print(f"no Blender baseline: {exc}", file=sys.stderr)
        return None
    finally:
        sys.path.remove(str(REPO / "tests"))
