"""Build time of both templates, and of a whole `usdrig build` command, against the cost
of importing pxr.Usd, in one run.

    python benchmarks/bench_build.py [--runs 7]

The baseline, measured in the same run, is the median time of `import pxr.Usd` in a fresh
interpreter. Printed: the median in-process build time per template (init once, build N
times; target: the biped under 0.3 s beyond the baseline), and the median time of a whole
biped `usdrig build` command in a fresh process (interpreter, imports, build, writing),
taking turns with the baseline. Target: the whole command at most 2.5 x the baseline (a
CLI step in a pipeline is a whole process).
"""
from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

from _process import PXR_IMPORT, interleaved_medians, usdrig_command

COMMAND_TARGET = 2.5  # whole command / pxr.Usd import


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--runs", type=int, default=7)
    runs = parser.parse_args().runs
    import usdrig  # noqa: F401  (registers the schema first)
    from usdrig.build import build
    from usdrig.widgets import init

    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        for plan in ("biped", "quadruped"):
            init(folder / f"{plan}.usda", plan)
        medians = interleaved_medians({
            "baseline": PXR_IMPORT,
            "command": usdrig_command("build", str(folder / "biped.usda"), "-o", str(folder / "cmd.usda"))}, runs)
        baseline, command = medians["baseline"], medians["command"]
        print(f"baseline: import pxr.Usd in a fresh interpreter  {baseline * 1e3:8.1f} ms (median of {runs})")
        for plan in ("biped", "quadruped"):
            build(folder / f"{plan}.usda", folder / f"{plan}.rig.usda")  # warm caches
            times = []
            for _ in range(runs):
                start = time.perf_counter()
                result = build(folder / f"{plan}.usda", folder / f"{plan}.rig.usda")
                times.append(time.perf_counter() - start)
            median = statistics.median(times)
            print(f"{plan:9s} build (in-process, {len(result.plan.joints)} joints)  {median * 1e3:8.1f} ms"
                  f"  = {median / baseline:5.2f} x baseline")
    print(f"biped `usdrig build` command (fresh process)  {command * 1e3:8.1f} ms"
          f"  = {command / baseline:5.2f} x baseline (target <= {COMMAND_TARGET} x); "
          f"beyond the import: {(command - baseline) * 1e3:.1f} ms")
    print("target: biped build under 300 ms beyond the pxr.Usd import")


if __name__ == "__main__":
    main()
