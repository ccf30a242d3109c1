"""Bind speed: the shared meshes, and CesiumMan subdivided to about 10k, 40k and 150k points.

    python benchmarks/bench_bind.py

Each case runs in a fresh process (so its peak memory is its own) and prints the bind time
and, measured in the same process, the time of building the robust mesh Laplacian alone
(the baseline ratio). Targets: 10k points under 1 s, 100k under 10 s; peak memory reported.
"""
from __future__ import annotations

import json
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
DATA = HERE.parent / "tests" / "data"  # the repository's copies of the shared meshes

CASE = r'''
import json, resource, sys, time
from pathlib import Path
import numpy as np
import usdrig
from pxr import Usd, UsdGeom
from usdrig.bind import bind
from usdrig.bind.mesh import read_mesh
from usdrig.bind.weights import laplacian
from usdrig.layers import Conventions, open_stage

rig, mesh, out = sys.argv[1:4]
stage = open_stage(rig)
data = read_mesh(open_stage(mesh), mesh, Conventions.of_stage(stage))
t = time.perf_counter(); laplacian(data.merged, data.faces); lap = time.perf_counter() - t
t = time.perf_counter(); result = bind(rig, mesh, out); total = time.perf_counter() - t
print(json.dumps({"points": result.vertices, "merged": len(data.merged), "bind_s": total, "laplacian_s": lap,
                  "solver": result.solver, "visibility": result.visibility,
                  "peak_mib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}))
'''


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


def main() -> None:
    from usdrig.build import build
    from usdrig.widgets import init, set_positions

    fits = HERE.parent / "tests" / "fits"
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        rigs = {}
        for name, plan, options in (("cesiumman", "biped", {"height": 1.507}),
                                    ("fox", "quadruped", {"height": 0.6, "meters_per_unit": 0.01})):
            init(folder / f"{name}.usda", plan, **options)
            set_positions(folder / f"{name}.usda", json.loads((fits / f"{name}.json").read_text()))
            build(folder / f"{name}.usda", folder / f"{name}.rig.usda")
            rigs[name] = folder / f"{name}.rig.usda"
        cases = [("cesiumman", rigs["cesiumman"], DATA / "cesiumman_body.usda"),
                 ("fox", rigs["fox"], DATA / "fox_body.usda"),
                 ("cesiumman x4 (~10k)", rigs["cesiumman"], subdivided(DATA / "cesiumman_body.usda", 1, folder / "c10k.usda")),
                 ("cesiumman x16 (~40k)", rigs["cesiumman"], subdivided(DATA / "cesiumman_body.usda", 2, folder / "c40k.usda")),
                 ("cesiumman x64 (~150k)", rigs["cesiumman"], subdivided(DATA / "cesiumman_body.usda", 3, folder / "c150k.usda"))]
        print(f"{'mesh':24} {'points':>8} {'bind s':>8} {'laplacian s':>12} {'ratio':>7} {'peak MiB':>9}  solver / visibility")
        for name, rig, mesh in cases:
            run = subprocess.run([sys.executable, "-c", CASE, str(rig), str(mesh), str(folder / "out.usda")],
                                 capture_output=True, text=True, check=True)
            r = json.loads(run.stdout.strip().splitlines()[-1])
            print(f"{name:24} {r['points']:8d} {r['bind_s']:8.2f} {r['laplacian_s']:12.3f} "
                  f"{r['bind_s'] / max(r['laplacian_s'], 1e-9):7.1f} {r['peak_mib']:9.0f}  {r['solver']} / {r['visibility']}")
    print("targets: ~10k points under 1 s, ~100k under 10 s (the ~150k case is above that size)")


if __name__ == "__main__":
    main()
