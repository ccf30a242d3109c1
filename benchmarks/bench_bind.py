"""Bind speed: the shared meshes, and CesiumMan subdivided to about 10k, 40k and 150k points.

    python benchmarks/bench_bind.py

Each case runs `usdrig bind` as a whole command in a fresh process (start, imports and all:
its wall time and peak memory are its own), and, in another process on the same machine,
the baseline: building the robust mesh Laplacian of the same mesh alone (the ratio), and
Blender's automatic weights on the same skeleton where bpy can be had (tests/externals.py
installs it into the test cache; USDRIG_BPY_PYTHON names another; the operator's own time). Targets: about
3k points under 0.6 s, 10k under 1 s, 100k under 5 s with a peak under 1 GB.
"""
from __future__ import annotations

import json
import subprocess
import sys
import tempfile
from pathlib import Path

from _characters import DATA, blender_python, fitted_rig

HERE = Path(__file__).resolve().parent

BASELINE = r'''
import json, sys, time
import numpy as np
import usdrig
from usdrig.bind.mesh import read_meshes
from usdrig.bind.weights import laplacian
from usdrig.layers import Conventions, open_stage

rig, mesh = sys.argv[1:3]
data = read_meshes(open_stage(mesh), mesh, Conventions.of_stage(open_stage(rig)))[0]
laplacian(np.eye(3), np.array([[0, 1, 2]]))  # the library's first call
t = time.perf_counter(); laplacian(data.merged, data.faces); lap = time.perf_counter() - t
print(json.dumps({"points": len(data.points), "merged": len(data.merged), "laplacian_s": lap}))
'''
TIMED = "import resource, runpy, sys, time; t = time.perf_counter(); sys.argv = ['usdrig'] + sys.argv[1:]\n" \
        "try:\n    runpy.run_module('usdrig', run_name='__main__')\nexcept SystemExit:\n    pass\n" \
        "print('TIMED', time.perf_counter() - t, resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024)"
TARGETS = ((5000, 0.6), (20000, 1.0), (200000, 5.0))  # (up to this many points, seconds)


def subdivided(source: Path, levels: int, target: Path) -> Path:
    import numpy as np
    import trimesh
    from pxr import Usd, UsdGeom

    stage = Usd.Stage.Open(str(source))
    prim = next(p for p in stage.Traverse() if p.IsA(UsdGeom.Mesh))
    mesh = UsdGeom.Mesh(prim)
    points = np.array(mesh.GetPointsAttr().Get())
    faces = np.array(mesh.GetFaceVertexIndicesAttr().Get()).reshape(-1, 3)
    tm = trimesh.Trimesh(points, faces, process=True)  # merge seams, then split each triangle
    v, f = tm.vertices, tm.faces
    for _ in range(levels):
        v, f = trimesh.remesh.subdivide(v, f)
    out = Usd.Stage.CreateNew(str(target))
    UsdGeom.SetStageUpAxis(out, UsdGeom.GetStageUpAxis(stage))
    UsdGeom.SetStageMetersPerUnit(out, UsdGeom.GetStageMetersPerUnit(stage))
    root = UsdGeom.Xform.Define(out, "/Body")
    out.SetDefaultPrim(root.GetPrim())
    m = UsdGeom.Mesh.Define(out, "/Body/mesh")
    m.CreatePointsAttr(v.tolist())
    m.CreateFaceVertexCountsAttr([3] * len(f))
    m.CreateFaceVertexIndicesAttr(f.reshape(-1).tolist())
    out.GetRootLayer().Save()
    return target


def whole_command(rig: Path, mesh: Path, out: Path) -> tuple[float, float, str]:
    """(wall seconds from the interpreter's start, peak MiB, the command's last line)."""
    import time

    start = time.perf_counter()
    run = subprocess.run([sys.executable, "-c", TIMED, "bind", str(rig), "--mesh", str(mesh), "-o", str(out),
                          "--quiet"], capture_output=True, text=True, check=True)
    wall = time.perf_counter() - start
    timed = next(l for l in run.stdout.splitlines() if l.startswith("TIMED")).split()
    return wall, float(timed[2]), run.stdout.splitlines()[-2]


def blender_seconds(bpy: str | None, character: Path, folder: Path) -> float | None:
    if bpy is None:
        return None
    script = HERE.parent / "tests" / "blender_script.py"
    run = subprocess.run([bpy, str(script), "auto", str(character), str(folder / "blender.json"), "--no-weights"],
                         capture_output=True, text=True)
    return json.loads((folder / "blender.json").read_text())["seconds"] if run.returncode == 0 else None


def main() -> None:
    bpy = blender_python()
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        rigs = {name: fitted_rig(folder, name) for name in ("cesiumman", "fox")}
        cases = [("cesiumman", rigs["cesiumman"], DATA / "cesiumman_body.usda"),
                 ("fox", rigs["fox"], DATA / "fox_body.usda"),
                 ("cesiumman x4 (~10k)", rigs["cesiumman"], subdivided(DATA / "cesiumman_body.usda", 1, folder / "c10k.usda")),
                 ("cesiumman x16 (~40k)", rigs["cesiumman"], subdivided(DATA / "cesiumman_body.usda", 2, folder / "c40k.usda")),
                 ("cesiumman x64 (~150k)", rigs["cesiumman"], subdivided(DATA / "cesiumman_body.usda", 3, folder / "c150k.usda"))]
        print(f"{'mesh':24} {'points':>7} {'bind s':>7} {'target':>7} {'laplacian s':>11} {'ratio':>6} "
              f"{'blender s':>9} {'peak MiB':>8}  solver / visibility")
        for name, rig, mesh in cases:
            base = json.loads(subprocess.run([sys.executable, "-c", BASELINE, str(rig), str(mesh)],
                                             capture_output=True, text=True, check=True).stdout.splitlines()[-1])
            wall, peak, line = whole_command(rig, mesh, folder / "out.usda")
            blender = blender_seconds(bpy, folder / "out.usda", folder)
            target = next(t for limit, t in TARGETS if base["points"] <= limit)
            how = line.split("solver ")[-1].rsplit(";", 1)[0] if "solver " in line else "?"
            print(f"{name:24} {base['points']:7d} {wall:7.2f} {target:7.1f} {base['laplacian_s']:11.3f} "
                  f"{wall / max(base['laplacian_s'], 1e-9):6.1f} {blender if blender is not None else float('nan'):9.3f} "
                  f"{peak:8.0f}  {how}{'' if wall <= target and (base['points'] < 50000 or peak < 1024) else '  OVER'}")
    print("bind s: the whole command (interpreter start, imports, reading, solving, writing); ratio: over the "
          "Laplacian alone; blender s: bpy's ARMATURE_AUTO operator alone on the bound character")


if __name__ == "__main__":
    main()
