"""Bind speed: the shared meshes, and CesiumMan subdivided to about 10k, 40k and 150k points.

    python benchmarks/bench_bind.py

Each case runs `usdrig bind` as a whole command in a fresh process (start, imports and all:
its wall time and peak memory are its own; the best of RUNS after one untimed run), and, in another process on the same machine,
the baseline: building the robust mesh Laplacian of the same mesh alone (the ratio), and
Blender's automatic weights on the same skeleton where bpy can be had (tests/externals.py
installs it into the test cache; USDRIG_BPY_PYTHON names another; the operator's own time). Targets: about
3k points under 0.6 s, 10k under 1 s, 100k under 5 s with a peak under 1 GB.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _characters import DATA, blender_python, fitted_rig
from _process import child_env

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
lap = float("inf")
for _ in range(int(sys.argv[3])):  # the best of RUNS, as for the command
    t = time.perf_counter(); laplacian(data.merged, data.faces); lap = min(lap, time.perf_counter() - t)
print(json.dumps({"points": len(data.points), "merged": len(data.merged), "laplacian_s": lap}))
'''
TARGETS = ((5000, 0.6), (20000, 1.0), (200000, 5.0))  # (up to this many points, seconds)
RUNS = 3  # timed runs of each command (the best is shown: the machine's load only adds)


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
    """(wall seconds of `python -m usdrig bind ...` from its start to its exit, its peak
    MiB, the command's last line), the best of RUNS runs after one untimed (bytecode
    written). Its peak is read from the child's own resource usage (wait4), not from a
    wrapper inside it: bind ends its process without the interpreter's teardown."""
    argv = [sys.executable, "-m", "usdrig", "bind", str(rig), "--mesh", str(mesh), "-o", str(out), "--quiet"]
    best = None
    for run in range(RUNS + 1):
        with tempfile.TemporaryFile("w+") as stdout, tempfile.TemporaryFile("w+") as stderr:
            start = time.perf_counter()
            child = subprocess.Popen(argv, stdout=stdout, stderr=stderr, env=child_env())
            _, status, usage = os.wait4(child.pid, 0)
            wall = time.perf_counter() - start
            child.returncode = os.waitstatus_to_exitcode(status)
            stdout.seek(0)
            stderr.seek(0)
            if child.returncode:
                raise RuntimeError(f"{' '.join(argv)} failed ({child.returncode}): {stderr.read()}")
            line = stdout.read().splitlines()[-1]
        if run and (best is None or wall < best[0]):
            best = (wall, usage.ru_maxrss / 1024, line)
    return best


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
            base = json.loads(subprocess.run([sys.executable, "-c", BASELINE, str(rig), str(mesh), str(RUNS)],
                                             capture_output=True, text=True, check=True, env=child_env()).stdout.splitlines()[-1])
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
