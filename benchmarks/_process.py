"""Timing whole processes: a command as a pipeline step runs it, and the pxr import baseline.

A CLI step in a pipeline is a whole process (interpreter, imports, the work, exit), so
the benchmarks time `python -m usdrig ...` in fresh interpreters against `import pxr.Usd`
in a fresh interpreter, measured in the same run. Children run with bytecode caching on,
as an installed package has its bytecode (an environment that sets
PYTHONDONTWRITEBYTECODE would otherwise compile every usdrig module in every run), and
each command is run once untimed first (bytecode written, numba's kernel cache loaded).
"""
from __future__ import annotations

import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent


def child_env() -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    env["PYTHONPATH"] = os.pathsep.join([str(REPO)] + [p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p])
    return env


def _seconds(argv: list[str], cwd=None) -> float:
    start = time.perf_counter()
    subprocess.run(argv, check=True, capture_output=True, env=child_env(), cwd=cwd)
    return time.perf_counter() - start


def interleaved_medians(commands: dict[str, list[str]], runs: int, cwd=None) -> dict[str, float]:
    """Median wall time of each command, the commands taking turns so that a change in the
    machine's load affects them alike; one untimed run of each first."""
    for argv in commands.values():
        _seconds(argv, cwd)
    times: dict[str, list[float]] = {name: [] for name in commands}
    for _ in range(runs):
        for name, argv in commands.items():
            times[name].append(_seconds(argv, cwd))
    return {name: statistics.median(values) for name, values in times.items()}


PXR_IMPORT = [sys.executable, "-c", "import pxr.Usd"]


def usdrig_command(*args: str) -> list[str]:
    return [sys.executable, "-m", "usdrig", *args]
