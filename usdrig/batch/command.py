"""`usdrig batch` and the several-inputs forms of `bake` and `build`: what the CLI calls.

Each returns what to print and the exit code, so cli.py stays parsing only: 0 when every
job succeeded (or was up to date), 1 when any failed or was skipped; a bad manifest or
bad arguments are a one-line UsdrigError (exit 2) before anything runs. One job alone
(`--job N`, a farm task) runs in this process and exits with that job's own code.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

from ..atomic import shown
from ..errors import UsdrigError
from . import graph, manifest, report, runner, worker
from .executors import DaskCluster, InProcess, LocalPool, cores
from .kinds import KINDS


@dataclass
class Result:
    code: int = 0
    out: list[str] = field(default_factory=list)
    err: list[str] = field(default_factory=list)


def _executor(workers: int | None, scheduler: str | None, jobs: int):
    """Dask when asked; else the pool, sized to the jobs that will run; one job runs here."""
    if scheduler is not None:
        if workers is not None:
            raise UsdrigError("--workers is for the local pool; a Dask cluster has its own workers")
        return DaskCluster(scheduler)
    if workers is not None and workers < 1:
        raise UsdrigError(f"--workers must be at least 1, not {workers}")
    count = min(workers or cores(), jobs)
    return InProcess() if count <= 1 and workers is None else LocalPool(max(count, 1))


def execute(plan: graph.Plan, base: Path, source: str, label: str, *, workers=None, scheduler=None, force=False,
            report_file=None, quiet=False, protected=()) -> Result:
    """Run a plan and account for it: the progress bar, the report file, the summary, the failures."""
    from ..progress import Progress

    began = time.perf_counter()
    runs = graph.stale(plan, force)
    executor = _executor(workers, scheduler, sum(runs))
    bar = Progress(f"{label}: 0/{len(plan.jobs)} done, 0 failed", len(plan.jobs), quiet)
    try:
        outcomes = runner.run(plan, executor, runs,
                              lambda done, failed: bar.advance(done, f"{label}: {done}/{len(plan.jobs)} done, "
                                                                     f"{failed} failed"))
    finally:
        bar.close()
    return _account(plan, outcomes, base, source, executor.description, began, report_file, protected, label)


def _account(plan, outcomes, base, source, executor, began, report_file, protected, label) -> Result:
    data = report.document(plan, outcomes, base, source, executor, time.perf_counter() - began)
    if report_file is not None:
        report.write(report_file, data, list(protected))
    out, err = report.lines(data, label)
    return Result(0 if data["ok"] else 1, out, err)


def batch(manifest_file, workers=None, scheduler=None, dry_run=False, report_file=None, force=False,
          emit_openjd=None, job=None, quiet=False) -> Result:
    source = shown(manifest_file)
    modes = [name for name, on in (("--dry-run", dry_run), ("--emit-openjd", emit_openjd is not None),
                                   ("--job", job is not None), ("--scheduler", scheduler is not None)) if on]
    if len(modes) > 1:
        raise UsdrigError(f"choose one of {', '.join(modes)}")
    plan = graph.plan(manifest.read(manifest_file), source)
    base = Path(manifest_file).absolute().parent
    if emit_openjd is not None:
        from .openjd import template, yaml_text

        report.write_text(emit_openjd, yaml_text(template(plan, manifest_file, emit_openjd, force)), [manifest_file])
        return Result(0, [f"wrote {shown(emit_openjd)} ({len(plan.jobs)} tasks)"])
    if dry_run:
        runs = graph.stale(plan, force)
        return Result(0, [_planned(plan, i, runs[i]) for i in plan.order])
    if job is not None:
        return _one(plan, _chosen(plan, job, source), base, source, force, report_file, manifest_file)
    return execute(plan, base, source, "batch", workers=workers, scheduler=scheduler, force=force,
                   report_file=report_file, quiet=quiet, protected=[manifest_file])


def _planned(plan: graph.Plan, i: int, runs: bool) -> str:
    job = plan.jobs[i]
    after = [shown(plan.jobs[n].name) for n in plan.needs[i]]
    target = "" if job.target is None else f" -> {shown(job.target)}"
    return (f"{i:>4}  {job.kind:<9} {shown(job.shown)}{target}{'  after ' + ', '.join(after) if after else ''}"
            f"{'' if runs else '  (up to date)'}")


def _chosen(plan: graph.Plan, name: str, source: str) -> int:
    for job in plan.jobs:
        if (str(job.index) == name) if name.isdigit() else job.name == name:
            return job.index
    raise UsdrigError(f"{source}: no job {'at position' if name.isdigit() else 'named'} '{shown(name)}'")


def _one(plan: graph.Plan, i: int, base: Path, source: str, force: bool, report_file, manifest_file) -> Result:
    """One job alone, here, the jobs it runs after taken as done (a farm ran them first)."""
    began = time.perf_counter()
    job = plan.jobs[i]
    if not force and graph.Freshness().up_to_date(job, plan.upstream(i)):
        result = worker.outcome("up-to-date", outputs=[job.output])
    else:
        result = InProcess().submit(job).result
    account = _account(plan, {i: result}, base, source, InProcess.description, began, report_file,
                       [manifest_file], "batch")
    account.code = result["exit_code"] or 0
    return account


def many(kind: str, inputs: list[Path], folder: Path, options: dict, quiet: bool) -> Result:
    """`usdrig bake shots/*.usda -o anim/`: one job per input, always run, each output named
    in the folder (bake: s01.usda -> anim/s01.anim.usda; build: hero.widgets.usda -> rigs/hero.usda)."""
    label = f"usdrig {kind}"
    rename = KINDS[kind].into_folder
    jobs = [manifest.make_job(i, {"kind": kind, "input": str(p), "output": str(folder / rename(p.name)), **options},
                              Path.cwd(), shown(p)) for i, p in enumerate(inputs)]
    plan = graph.plan(manifest.unique(jobs, label), label)
    return execute(plan, Path.cwd(), label, label, force=True, quiet=quiet)
