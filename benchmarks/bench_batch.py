"""Batch speed: 100 bakes of 100 frames each, `usdrig batch` on the local pool against 100
separate `usdrig bake` processes, in the same run.

    python benchmarks/bench_batch.py [--shots 100] [--runs 3]

The baseline is how a pipeline runs them without batch: one `usdrig bake` process after
another (each pays the interpreter, the imports and numba's kernel load before its 0.1 s
of work). For fairness it is also timed with as many processes at a time as the pool has
workers (xargs -P). The pool is the whole `usdrig batch` command in a fresh process, its
start-up included, with --force so every run bakes every shot. Every output of the pool is
checked to be byte-identical to the separate command's. Target: the pool at least 5x
faster than the processes one after another, on a 2-core machine.

The CPU seconds of each (user + system of the child processes, the pool's workers
included) are printed too: on a machine other work keeps busy the wall-clock ratio sinks
toward the CPU ratio (the pool's two workers get no more of the cores than one process
does), while the CPU ratio is the work the pool saves whatever else runs.
"""
from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

from _process import child_env, usdrig_command

TARGET = 5.0


def _shots(folder: Path, count: int) -> list[str]:
    from _biped import default_biped, key_rotations
    from pxr import Sdf, Usd

    default_biped(folder)
    names = []
    for i in range(count):
        name = f"shots/s{i:03d}.usda"
        layer = Sdf.Layer.CreateNew(str(folder / name))
        layer.subLayerPaths.append("../rig.usda")
        layer.startTimeCode, layer.endTimeCode = 1, 100
        layer.Save()
        stage = Usd.Stage.Open(str(folder / name))
        key_rotations(stage, (1, 50, 100), lambda t, a=5.0 + i % 20: (a * (t / 100.0), 0.3 * a, 0.0))
        stage.GetRootLayer().Save()
        names.append(name)
    return names


def _cpu() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def _seconds(commands: list[list[str]], at_once: int, cwd: Path) -> tuple[float, float]:
    """Wall-clock and CPU seconds (the children's, once they have been waited for)."""
    env = child_env()
    start, cpu = time.perf_counter(), _cpu()
    with ThreadPoolExecutor(at_once) as threads:
        for run in threads.map(lambda c: subprocess.run(c, cwd=cwd, env=env, capture_output=True), commands):
            if run.returncode:
                raise SystemExit(f"{' '.join(run.args)} failed:\n{run.stderr.decode()}")
    return time.perf_counter() - start, _cpu() - cpu


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--shots", type=int, default=100)
    parser.add_argument("--runs", type=int, default=3, help="timed runs of the pool (median)")
    args = parser.parse_args()
    cores = len(os.sched_getaffinity(0))
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        (folder / "shots").mkdir()
        shots = _shots(folder, args.shots)
        jobs = [{"kind": "bake", "input": s, "output": f"pool/{Path(s).stem}.anim.usda"} for s in shots]
        (folder / "jobs.json").write_text(json.dumps({"jobs": jobs}))
        batch = usdrig_command("batch", "jobs.json", "--quiet", "--force")
        separate = [usdrig_command("bake", s, "-o", f"single/{Path(s).stem}.anim.usda", "--quiet") for s in shots]
        _seconds([batch, separate[0]], 1, folder)  # bytecode written, numba's kernel cache loaded
        pools = [_seconds([batch], 1, folder) for _ in range(args.runs)]
        pool, pool_cpu = statistics.median(w for w, _ in pools), statistics.median(c for _, c in pools)
        one_by_one, one_cpu = _seconds(separate, 1, folder)
        side_by_side, _ = _seconds(separate, cores, folder)
        same = all((folder / "pool" / p.name).read_bytes() == p.read_bytes() for p in (folder / "single").iterdir())
        assert same and len(list((folder / "single").iterdir())) == args.shots, "outputs differ"
    n = args.shots
    print(f"{n} bakes of 100 frames (default biped), {cores} cores; outputs byte-identical: {same}")
    print(f"baseline: {n} `usdrig bake` processes, one after another   {one_by_one:7.2f} s "
          f"({one_by_one / n * 1e3:6.1f} ms a bake)")
    print(f"          ... {cores} processes at a time                       {side_by_side:7.2f} s "
          f"({side_by_side / n * 1e3:6.1f} ms a bake)")
    print(f"`usdrig batch` on the local pool (median of {args.runs})          {pool:7.2f} s "
          f"({pool / n * 1e3:6.1f} ms a bake) = {one_by_one / pool:5.2f} x faster than one after another "
          f"(target >= {TARGET:g} x), {side_by_side / pool:5.2f} x faster than {cores} at a time")
    print(f"CPU seconds: {n} processes {one_cpu:7.2f} s, the pool {pool_cpu:7.2f} s = {one_cpu / pool_cpu:5.2f} x "
          f"less; load average at the end {os.getloadavg()[0]:.1f} on {cores} cores")


if __name__ == "__main__":
    main()
