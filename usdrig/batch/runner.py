"""Driving a plan through an executor: each job once its dependencies are done, failures contained.

A job is handed to the executor as soon as every job it runs after has finished; a job
whose dependency failed (or was itself skipped) is skipped and says which, and jobs that
do not depend on a failure run on. Jobs found up to date before the run (graph.stale)
are reported so and not handed out. Ctrl-C or SIGTERM stops the workers (their atomic
writers remove their temporaries) and then takes its usual course.
"""
from __future__ import annotations

import contextlib
import signal
import threading
from collections import deque
from typing import Callable

from ..atomic import shown
from .graph import Plan
from .worker import outcome

PASSED = ("ok", "up-to-date")


class _Stopped(BaseException):
    pass


@contextlib.contextmanager
def _sigterm_unwinds():
    """SIGTERM raises here (so the workers are stopped), then acts as it would have."""
    if threading.current_thread() is not threading.main_thread() or \
            signal.getsignal(signal.SIGTERM) is not signal.SIG_DFL:
        yield
        return

    def stop(signum, frame):
        raise _Stopped()

    signal.signal(signal.SIGTERM, stop)
    try:
        yield
    except _Stopped:
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
        signal.raise_signal(signal.SIGTERM)
        raise
    finally:
        signal.signal(signal.SIGTERM, signal.SIG_DFL)


def _skipped(name: str, status: str) -> dict:
    because = "failed" if status == "failed" else "was skipped"
    return {**outcome("skipped"), "exit_code": None, "error": f"not run: it runs after '{shown(name)}', which {because}"}


def run(plan: Plan, executor, runs: list[bool], progress: Callable[[int, int], None]) -> dict[int, dict]:
    """Every job's outcome (worker.outcome data) by its index; `runs`: graph.stale's verdict
    (the others are up to date)."""
    outcomes: list[dict | None] = [None] * len(plan.jobs)
    dependents = plan.dependents()
    left = [len(n) for n in plan.needs]
    ready = deque(i for i in plan.order if left[i] == 0)
    running: dict = {}  # executor handle -> job index
    done = failed = 0

    def finish(i: int, result: dict) -> None:
        nonlocal done, failed
        outcomes[i] = result
        done += 1
        failed += result["status"] == "failed"
        progress(done, failed)
        for d in dependents[i]:
            left[d] -= 1
            if left[d] == 0:
                ready.append(d)

    with _sigterm_unwinds():
        try:
            while ready or running:
                while ready:
                    i = ready.popleft()
                    job = plan.jobs[i]
                    blocked = [n for n in plan.needs[i] if outcomes[n]["status"] not in PASSED]
                    if blocked:
                        finish(i, _skipped(plan.jobs[blocked[0]].name, outcomes[blocked[0]]["status"]))
                    elif not runs[i]:
                        finish(i, outcome("up-to-date", outputs=[job.output]))
                    else:
                        running[executor.submit(job)] = i
                if running:
                    for handle in executor.wait(list(running)):
                        finish(running.pop(handle), executor.outcome(handle))
        except BaseException:
            executor.close(cancel=True)
            raise
    executor.close()
    return dict(enumerate(outcomes))
