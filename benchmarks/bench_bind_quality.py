"""Bind quality against the artists' weights, with Blender 5.0's automatic weights as the
baseline in the same run (docs/bind.md, "Quality").

    python benchmarks/bench_bind_quality.py

Per character in tests/data, twice: fitted with tests/fits (`usdrig widgets set --from-json`)
and by `usdrig fit` from the mesh alone. usdrig binds it; Blender (bpy in its own venv from tests/externals.py, or USDRIG_BPY_PYTHON;
never in this process) imports the bound character and binds the same meshes again with
`parent_set(type='ARMATURE_AUTO')` on the same skeleton, its weights cut to the strongest 4
as usdrig's and the artists' are. Both are measured by usdrig.bind.artist.compare: the
strongest joint's agreement by region, the mean L1 distance, the share of points with more
than 1 % from the other side's joints (beside the artist's own share) or from a joint 3 or
more joints from the artist's influences, unweighted points, and time (usdrig: the bind call
in this process; Blender: its operator alone). "usdrig, no side rule" is the same bind
without the rule that keeps weight on its side of the mirror plane.
"""
from __future__ import annotations

import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from _characters import CHARACTERS, DATA, auto_fitted_rig, blender_python, fitted_rig

HERE = Path(__file__).resolve().parent


def skeleton(rig: Path):
    from pxr import Usd, UsdSkel

    stage = Usd.Stage.Open(str(rig))
    skel = next(UsdSkel.Skeleton(p) for p in stage.Traverse() if p.IsA(UsdSkel.Skeleton))
    tokens = [str(t) for t in skel.GetJointsAttr().Get()]
    topology = UsdSkel.Topology(tokens)
    deform = skel.GetPrim().GetAttribute("usdrig:deform").Get()
    return ([t.rsplit("/", 1)[-1] for t in tokens], np.array([topology.GetParent(i) for i in range(len(tokens))]),
            np.array(deform, bool))


def mesh_points(file: Path) -> np.ndarray:
    from pxr import Usd, UsdGeom

    stage = Usd.Stage.Open(str(file))
    return np.array(UsdGeom.Mesh(next(p for p in stage.Traverse() if p.IsA(UsdGeom.Mesh))).GetPointsAttr().Get())


def blender(bpy: str | None, character: Path, names, deform, folder: Path):
    if bpy is None:
        return None, None
    run = subprocess.run([bpy, str(HERE.parent / "tests" / "blender_script.py"), "auto", str(character),
                          str(folder / "blender.json"), "--no-deform",
                          ",".join(n for n, d in zip(names, deform) if not d)], capture_output=True, text=True)
    if run.returncode != 0:
        print(f"blender failed: {run.stderr.strip().splitlines()[-1:]}", file=sys.stderr)
        return None, None
    report = json.loads((folder / "blender.json").read_text())
    per_vertex = report["meshes"][0]["weights"]
    dense = np.zeros((len(per_vertex), len(names)))
    index = {n: i for i, n in enumerate(names)}
    for i, groups in enumerate(per_vertex):
        for bone, w in groups.items():
            dense[i, index[bone]] = w
    return dense, report["seconds"]


def row(character: str, method: str, m: dict, seconds: float | None, regions: list[str]) -> str:
    cells = " ".join(f"{100 * m['regions'].get(r, float('nan')):6.1f}" for r in regions)
    time_cell = f"{seconds:7.3f}" if seconds is not None else "      -"
    return (f"{character:24} {method:22} {100 * m['agreement']:6.1f} {cells} {m['l1']:5.3f} "
            f"{100 * m['wrong_side']:5.1f} ({100 * m['artist_wrong_side']:3.1f}) {100 * m['far']:5.2f} "
            f"{100 * m['unweighted']:5.1f} {time_cell}")


def measure(name: str, body: str, fit_name: str, rig: Path, folder: Path, bpy, regions: list[str]) -> None:
    """The rows of one character on one fit: usdrig, usdrig without the side rule, Blender."""
    import usdrig.bind.command as command
    from usdrig.bind import bind
    from usdrig.bind.artist import Artist, compare, strongest

    names, parents, deform = skeleton(rig)
    points = mesh_points(DATA / body)
    artist = Artist.load(DATA / f"{name}_truth.json", DATA / f"{name}_roles.json")
    start = time.perf_counter()
    result = bind(rig, DATA / body, folder / "character.usda")
    seconds = time.perf_counter() - start
    ours = compare(points, result.joint_indices, result.joint_weights, names, parents, artist)
    label = f"{name} ({fit_name})"
    print(row(label, "usdrig", ours, seconds, regions))
    keep = command.keep_sides
    command.keep_sides = lambda weights, *args: weights
    try:
        plain = bind(rig, DATA / body, folder / "plain.usda")
    finally:
        command.keep_sides = keep
    print(row(label, "usdrig, no side rule",
              compare(points, plain.joint_indices, plain.joint_weights, names, parents, artist), None, regions))
    dense, blender_seconds = blender(bpy, folder / "character.usda", names, deform, folder)
    if dense is not None:
        indices, weights = strongest(dense)
        print(row(label, "Blender ARMATURE_AUTO", compare(points, indices, weights, names, parents, artist),
                  blender_seconds, regions))
    rigid = ", ".join(f"{m} #{i} -> {j} ({why})" for m, i, j, why in result.rigid) or "none"
    print(f"{'':24} rigid pieces: {rigid}; warnings: {len(result.warnings)}")


def main() -> None:
    regions = ["torso", "head", "arm", "hand", "leg", "foot", "tail"]
    print(f"{'character (fit)':24} {'method':22} {'all %':>6} " + " ".join(f"{r:>6}" for r in regions) +
          "    L1 wrong (artist)  far % unw %  time s")
    with tempfile.TemporaryDirectory() as tmp:
        bpy = blender_python()
        for name, (body, _, _) in CHARACTERS.items():
            for fit_name, fitted in (("tests/fits", fitted_rig), ("usdrig fit", auto_fitted_rig)):
                folder = Path(tmp) / name / fit_name.replace("/", "_").replace(" ", "_")
                folder.mkdir(parents=True)
                measure(name, body, fit_name, fitted(folder, name), folder, bpy, regions)
    print("%: strongest joint agrees with the artist's (by region of the artist's strongest joint); L1: mean "
          "sum of |weight differences| on the artist's joints; wrong: points beyond the mid-line band with > 1 % "
          "from the other side (the artist's own share); far: > 1 % from a joint >= 3 from the artist's "
          "influences; unw: points with no weight")


if __name__ == "__main__":
    main()
