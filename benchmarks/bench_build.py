"""Build time of both templates against the cost of importing pxr.Usd, in one run.

    python benchmarks/bench_build.py [--runs 7]

Prints the median in-process build time per template (init once, build N times) and, as
the baseline measured in the same run, the median time of `import pxr.Usd` in a fresh
interpreter. The target is a biped build under 0.3 s beyond that import. The figure of a
whole `usdrig build` command in a fresh process (interpreter, pxr, numpy and typer imports
included) is printed too.
"""
from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def fresh_import_seconds(runs: int) -> float:
    times = []
    for _ in range(runs):
        start = time.perf_counter()
        subprocess.run([sys.executable, "-c", "import pxr.Usd"], check=True)
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def command_seconds(args: list[str], runs: int) -> float:
    times = []
    for _ in range(runs):
        start = time.perf_counter()
        subprocess.run([sys.executable, "-m", "usdrig", *args], check=True, capture_output=True)
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--runs", type=int, default=7)
    runs = parser.parse_args().runs
    import usdrig  # noqa: F401
    from usdrig.build import build
    from usdrig.widgets import init

    baseline = fresh_import_seconds(runs)
    print(f"baseline: import pxr.Usd in a fresh interpreter  {baseline * 1e3:8.1f} ms (median of {runs})")
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        for plan in ("biped", "quadruped"):
            init(folder / f"{plan}.usda", plan)
            build(folder / f"{plan}.usda", folder / f"{plan}.rig.usda")  # warm caches
            times = []
            for _ in range(runs):
                start = time.perf_counter()
                result = build(folder / f"{plan}.usda", folder / f"{plan}.rig.usda")
                times.append(time.perf_counter() - start)
            median = statistics.median(times)
            print(f"{plan:9s} build (in-process, {len(result.plan.joints)} joints)  {median * 1e3:8.1f} ms"
                  f"  = {median / baseline:5.2f} x baseline")
        cmd = command_seconds(["build", str(folder / "biped.usda"), "-o", str(folder / "cmd.usda")], runs)
        print(f"biped `usdrig build` command (fresh process)  {cmd * 1e3:8.1f} ms"
              f"  = {cmd / baseline:5.2f} x baseline; beyond the import: {(cmd - baseline) * 1e3:.1f} ms")
    print("target: biped build under 300 ms beyond the pxr.Usd import")


if __name__ == "__main__":
    main()
