"""The job graph: which jobs run after which, in what order, and which are already up to date.

A job runs after the jobs its `after` names and after any job that writes a file it
reads (a validate of `rigs/a.usda` follows the build that writes it without being told).
A cycle is refused before anything runs. A job is up to date when its output (a rig's
root layer, which its build renames in last) is newer than every file it reads and every
file those read in turn through USD composition (a shot's rig, the rig's sublayers, a
mesh a character references): a rebuilt rig makes the bakes over it stale, whoever rebuilt
it. A validate job without an output is never up to date (it is the check itself).
"""
from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

from ..atomic import shown
from ..errors import UsdrigError
from .manifest import Job, key

USD_SUFFIXES = (".usda", ".usdc", ".usd")


@dataclass(frozen=True)
class Plan:
    jobs: list[Job]
    needs: list[tuple[int, ...]]  # the jobs each job runs after (indices)
    order: list[int]  # every job after those it needs; manifest order where free

    def upstream(self, i: int) -> list[Path]:
        """The outputs of the jobs job i runs after (inputs of its up-to-date check)."""
        return [self.jobs[n].output for n in self.needs[i] if self.jobs[n].output is not None]

    def dependents(self) -> list[list[int]]:
        out: list[list[int]] = [[] for _ in self.jobs]
        for i, needs in enumerate(self.needs):
            for n in needs:
                out[n].append(i)
        return out


def plan(jobs: list[Job], source: str) -> Plan:
    """The jobs' dependencies and a run order, or a one-line error (an unknown name, a cycle)."""
    by_name = {job.name: job.index for job in jobs}
    by_output = {key(job.output): job.index for job in jobs if job.output is not None}
    needs = []
    for job in jobs:
        found = set()
        for name in job.after:
            if name not in by_name:
                raise UsdrigError(f"{source}:jobs[{job.index}]: 'after' names no job: '{shown(name)}'")
            found.add(by_name[name])
        found |= {by_output[k] for k in map(key, job.reads()) if k in by_output}
        found.discard(job.index)
        needs.append(tuple(sorted(found)))
    return Plan(jobs, needs, _order(needs, jobs, source))


def _order(needs: list[tuple[int, ...]], jobs: list[Job], source: str) -> list[int]:
    left = [len(n) for n in needs]
    dependents: list[list[int]] = [[] for _ in needs]
    for i, n in enumerate(needs):
        for d in n:
            dependents[d].append(i)
    ready = sorted(i for i, c in enumerate(left) if c == 0)
    order = []
    while ready:
        i = ready.pop(0)
        order.append(i)
        for d in dependents[i]:
            left[d] -= 1
            if left[d] == 0:
                ready.append(d)
        ready.sort()
    if len(order) < len(needs):
        stuck = next(i for i, c in enumerate(left) if c)
        path = [stuck]
        while True:  # follow unfinished needs until one repeats
            path.append(next(n for n in needs[path[-1]] if left[n]))
            if path[-1] in path[:-1]:
                cycle = path[path.index(path[-1]):]
                break
        names = " -> ".join(f"'{shown(jobs[i].name)}'" for i in reversed(cycle))
        raise UsdrigError(f"{source}: the jobs wait for one another in a cycle: {names}")
    return order


def stale(plan: Plan, force: bool) -> list[bool]:
    """Which jobs will run: those not up to date, and every job after one that runs. Exact
    before the run (unless files change meanwhile): a job whose dependencies do not run
    reads the same files then as now."""
    runs = [force] * len(plan.jobs)
    if not force:
        fresh = Freshness()
        for i in plan.order:
            runs[i] = any(runs[n] for n in plan.needs[i]) or not fresh.up_to_date(plan.jobs[i], plan.upstream(i))
    return runs


class Freshness:
    """Up-to-date checks, remembering each layer's composed files by its modification time."""

    def __init__(self):
        self._arcs: dict[tuple[str, int], list[Path]] = {}

    def up_to_date(self, job: Job, upstream: list[Path]) -> bool:
        """True when the job's output is newer than everything it reads (`upstream`: the
        outputs of the jobs it runs after)."""
        if job.output is None:
            return False
        try:
            made = os.stat(job.output).st_mtime_ns
        except OSError:
            return False
        seen: set[str] = set()
        todo = list(job.reads()) + list(upstream)
        while todo:
            path = todo.pop()
            if key(path) in seen:
                continue
            seen.add(key(path))
            try:
                changed = os.stat(path).st_mtime_ns
            except OSError:
                return False  # a missing input: the job runs and says so
            if changed >= made:
                return False
            todo += self._composed(path, changed)
        return True

    def _composed(self, path: Path, changed: int) -> list[Path]:
        """The files a USD layer names in its composition arcs (sublayers, references, payloads)."""
        if path.suffix.lower() not in USD_SUFFIXES:
            return []
        memo = (key(path), changed)
        if memo not in self._arcs:
            from pxr import Sdf, Tf

            from ..layers import captured_stderr

            layer = None
            with captured_stderr([]):
                try:
                    layer = Sdf.Layer.OpenAsAnonymous(str(path))
                except Tf.ErrorException:
                    pass
            assets = layer.GetCompositionAssetDependencies() if layer is not None else []
            self._arcs[memo] = [Path(os.path.normpath(path.parent / a)) for a in assets if a]
        return self._arcs[memo]
