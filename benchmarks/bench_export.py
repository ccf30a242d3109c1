"""Export speed: the fitted, bound CesiumMan with a seeded random 48-frame shot, to .glb.

    python benchmarks/bench_export.py [--runs 5]

Baseline, in the same run: reading the stages the export reads (the character and the
baked shot, opened through usdrig's open_stage, which reloads every layer from disk).
Target: the export takes less than 1 s beyond that reading. Also printed: the whole
`usdrig export` command in a fresh process against the `import pxr.Usd` baseline.
"""
from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np
from _process import PXR_IMPORT, interleaved_medians, usdrig_command

HERE = Path(__file__).resolve().parent
DATA, FITS = HERE.parent / "tests" / "data", HERE.parent / "tests" / "fits"
TARGET = 1.0  # seconds beyond reading the stages


def character(folder: Path) -> tuple[Path, Path]:
    """CesiumMan fitted, built, bound; a 48-frame shot keyed at random (seed 1), baked."""
    import usdrig  # noqa: F401
    from _biped import key_rotations, new_shot
    from usdrig.bake import bake
    from usdrig.bind import bind
    from usdrig.build import build
    from usdrig.widgets import init, read_positions, set_positions

    init(folder / "w.usda", "biped", height=1.507)
    set_positions(folder / "w.usda", read_positions(FITS / "cesiumman.json"))
    build(folder / "w.usda", folder / "rig.usda")
    bind(folder / "rig.usda", DATA / "cesiumman_body.usda", folder / "character.usda")
    stage = new_shot(folder / "shot.usda", "./character.usda", 1, 48)
    rng = np.random.default_rng(1)
    key_rotations(stage, (1, 12, 24, 36, 48), lambda t: rng.uniform(-25, 25, 3))
    stage.GetRootLayer().Save()
    bake(folder / "shot.usda", folder / "shot.anim.usda")
    return folder / "character.usda", folder / "shot.anim.usda"


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--runs", type=int, default=5)
    runs = parser.parse_args().runs
    from usdrig.export import export
    from usdrig.layers import open_stage

    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        body, anim = character(folder)
        export(body, folder / "warm.glb", [anim])  # imports (pygltflib) and caches warm
        reads, exports = [], []
        for i in range(runs):  # taking turns, so a change in the machine's load affects both
            start = time.perf_counter()
            open_stage(body), open_stage(anim)
            reads.append(time.perf_counter() - start)
            start = time.perf_counter()
            result = export(body, folder / f"c{i}.glb", [anim])
            exports.append(time.perf_counter() - start)
        command = usdrig_command("export", str(body), "--anim", str(anim), "-o", str(folder / "cmd.glb"))
        medians = interleaved_medians({"pxr": PXR_IMPORT, "command": command}, runs)
    read, total = statistics.median(reads), statistics.median(exports)
    print(f"baseline: reading the character and the shot  {read * 1e3:8.1f} ms (median of {runs})")
    print(f"export, {result.joints} joints, {result.vertices} vertices, 48 frames  {total * 1e3:8.1f} ms  = "
          f"{total / read:5.2f} x reading; {(total - read) * 1e3:.1f} ms beyond it (target < {TARGET * 1e3:.0f} ms); "
          f"{result.size} bytes")
    pxr, whole = medians["pxr"], medians["command"]
    print(f"baseline: import pxr.Usd in a fresh interpreter {pxr * 1e3:8.1f} ms")
    print(f"`usdrig export` command (fresh process)       {whole * 1e3:8.1f} ms  = {whole / pxr:5.2f} x the pxr.Usd "
          f"import")


if __name__ == "__main__":
    main()
