"""One job run where it lands (a pool process, a Dask worker, a farm task), its outcome as plain data.

A worker process runs job after job: its imports, numba's loaded kernels and the
evaluator's thread pool stay warm between them, which is what makes a hundred small bakes
cost little more than their work. Each job reads its inputs afresh (usdrig's stage
opening reloads cached layers from disk), so a rig rebuilt by an earlier job is seen as
it is now. Failures come back as data, never as exceptions: the batch goes on.

One job at a time per process, whatever the threads: a Dask worker started with several
threads would otherwise run two jobs side by side, and usdrig's commands capture USD's
C++ diagnostics on the process's stderr descriptor, which two jobs cannot share.
"""
from __future__ import annotations

import os
import signal
import threading
import time

from ..errors import UsdrigError

_ONE_AT_A_TIME = threading.Lock()


def start(threads: int) -> None:
    """A pool process's set-up, before numpy loads: Ctrl-C is the parent's to handle (it
    stops the workers with SIGTERM, which their atomic writers clean up after), and the
    cores are shared out between the workers unless the user chose."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    share_cores(threads)


def share_cores(threads: int) -> None:
    os.environ.setdefault("USDRIG_THREADS", str(threads))
    os.environ.setdefault("OPENBLAS_NUM_THREADS", str(threads))


def outcome(status: str, seconds: float = 0.0, error: UsdrigError | None = None, outputs=()) -> dict:
    return {"status": status, "exit_code": 0 if error is None else error.exit_code,
            "error": None if error is None else str(error), "seconds": round(seconds, 3),
            "outputs": [str(p) for p in outputs]}


def run(job, threads: int | None = None) -> dict:
    """Run one job with its command's library function; an error is the job's outcome."""
    from .kinds import KINDS

    if threads is not None:
        share_cores(threads)
    with _ONE_AT_A_TIME:
        began = time.perf_counter()
        files, error = [], None
        try:
            files, error = KINDS[job.kind].run(job)
        except UsdrigError as exc:
            error = exc
        except Exception as exc:  # a bug, not the input: still one job's failure, named
            error = UsdrigError(f"{job.shown}: internal error ({type(exc).__name__}: {exc})", exit_code=1)
        return outcome("ok" if error is None else "failed", time.perf_counter() - began, error, files)
