"""The batch's account of itself: the --report JSON and the lines a terminal shows.

The report lists every job in manifest order with its status (ok, failed, skipped,
up-to-date), exit code, one-line error, seconds and the files it wrote, paths relative
to the manifest's folder where they lie under it. It is written atomically like every
output, also when jobs failed (that is when it is read).
"""
from __future__ import annotations

import json
import os
from pathlib import Path

from ..atomic import AtomicWriter, shown
from .graph import Plan

STATUSES = ("ok", "failed", "skipped", "up-to-date")


def _relative(path, base: Path) -> str:
    path = Path(path)
    try:
        return Path(os.path.relpath(path, base)).as_posix() if path.is_relative_to(base.absolute()) else str(path)
    except ValueError:  # another drive
        return str(path)


def document(plan: Plan, outcomes: dict[int, dict], base: Path, source: str, executor: str, seconds: float) -> dict:
    """The report of the jobs in `outcomes` (job index -> worker.outcome data)."""
    jobs = []
    for index, result in sorted(outcomes.items()):
        job = plan.jobs[index]
        jobs.append({"name": job.name, "kind": job.kind, "input": job.shown,
                     "output": None if job.output is None else _relative(job.output, base),
                     "after": [plan.jobs[n].name for n in plan.needs[job.index]],
                     **result, "outputs": [_relative(p, base) for p in result["outputs"]]})
    counts = {s: sum(j["status"] == s for j in jobs) for s in STATUSES}
    return {"manifest": source, "executor": executor, "ok": counts["failed"] + counts["skipped"] == 0,
            "counts": counts, "seconds": round(seconds, 3), "jobs": jobs}


def write(path: str | os.PathLike, data: dict, protected: list) -> None:
    write_text(path, json.dumps(data, indent=2) + "\n", protected)


def write_text(path: str | os.PathLike, text: str, protected: list) -> None:
    with AtomicWriter(protected=protected) as writer:
        writer.add_text(path, text)


def lines(data: dict, label: str = "batch") -> tuple[list[str], list[str]]:
    """(summary for stdout, one line per job that did not run well for stderr)."""
    errors = [f"usdrig: error: {shown(j['name'])} ({j['kind']}, {j['status']}"
              f"{'' if j['exit_code'] is None else ', exit ' + str(j['exit_code'])}): {j['error']}"
              for j in data["jobs"] if j["status"] in ("failed", "skipped")]
    c = data["counts"]
    summary = (f"{label}: {c['ok']} ok, {c['failed']} failed, {c['skipped']} skipped, {c['up-to-date']} up to date "
               f"({data['seconds']:.1f} s, {data['executor']})")
    return [summary], errors
