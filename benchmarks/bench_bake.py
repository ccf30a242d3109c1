"""Bake speed: 1,000 frames of the full biped, split into evaluation and writing, and a
whole `usdrig bake` command.

    python benchmarks/bench_bake.py [--runs 5]

Baselines, in the same run: the evaluator alone on the same 1,000 frames (in-process),
and `import pxr.Usd` in a fresh interpreter (taking turns with the command). Targets: the
bake under 1 s, writing no more than 3x the evaluation, and the whole command, a fresh
process (interpreter, imports, numba's cached kernels, the bake) at most 5.8 x the pxr.Usd
import: 0.8 s on the machine where that import takes 137 ms.
"""
from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np
from _process import PXR_IMPORT, interleaved_medians, usdrig_command

COMMAND_TARGET = 5.8  # whole command / pxr.Usd import (0.8 s / 0.137 s)


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--runs", type=int, default=5)
    runs = parser.parse_args().runs
    from _biped import default_biped, key_rotations
    from pxr import Sdf, Usd
    from usdrig.bake import bake
    from usdrig.solve import Evaluator

    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        default_biped(folder)
        shot = Sdf.Layer.CreateNew(str(folder / "shot.usda"))
        shot.subLayerPaths.append("./rig.usda")
        shot.startTimeCode, shot.endTimeCode = 1, 1000
        shot.Save()
        stage = Usd.Stage.Open(str(folder / "shot.usda"))  # every rotation channel keyed every 50 frames
        key_rotations(stage, range(1, 1001, 50), lambda t: (15 * np.sin(t / 80.0), 5 * np.cos(t / 50.0), 0.0))
        stage.GetRootLayer().Save()
        frames = np.arange(1, 1001, dtype=float)
        evaluator = Evaluator(Usd.Stage.Open(str(folder / "shot.usda")))
        evaluator.evaluate(frames[:10])
        baseline = []
        for _ in range(runs):
            start = time.perf_counter()
            evaluator.evaluate(frames)
            baseline.append(time.perf_counter() - start)
        totals, evals, writes = [], [], []
        for i in range(runs):
            start = time.perf_counter()
            result = bake(folder / "shot.usda", folder / f"anim{i}.usda", quiet=True)
            totals.append(time.perf_counter() - start)
            evals.append(result.evaluate_seconds)
            writes.append(result.write_seconds)
        command = usdrig_command("bake", str(folder / "shot.usda"), "-o", str(folder / "cmd.usda"), "--quiet")
        medians = interleaved_medians({"pxr": PXR_IMPORT, "command": command}, runs)
    base, total = statistics.median(baseline), statistics.median(totals)
    ev, wr = statistics.median(evals), statistics.median(writes)
    print(f"baseline: evaluator alone, 1000 frames   {base * 1e3:8.1f} ms")
    print(f"bake 1000 frames (median of {runs})          {total * 1e3:8.1f} ms  = {total / base:5.2f} x baseline"
          f"   (target < 1000 ms)")
    print(f"  evaluation (load + solve)              {ev * 1e3:8.1f} ms")
    print(f"  writing the SkelAnimation layer        {wr * 1e3:8.1f} ms  = {wr / ev:5.2f} x evaluation (target <= 3)")
    pxr, command = medians["pxr"], medians["command"]
    print(f"baseline: import pxr.Usd in a fresh interpreter {pxr * 1e3:8.1f} ms (median of {runs})")
    print(f"`usdrig bake` command, 1000 frames (fresh process) {command * 1e3:8.1f} ms  = {command / pxr:5.2f} x "
          f"the pxr.Usd import (target <= {COMMAND_TARGET} x) = {command / total:5.2f} x the bake in-process")


if __name__ == "__main__":
    main()
