"""Where jobs run: this process, a local process pool, or a Dask distributed cluster.

All three take the same job objects and give back the same outcome data (worker.run's),
so the runner neither knows nor cares which one it drives: submit(job) -> handle,
wait(handles) -> the finished ones, outcome(handle), close(cancel).

The pool's processes are started with 'spawn' (a fresh interpreter each, never a fork
of a parent with threads) and live for the whole batch, so imports and numba's kernels
load once per process. Dask is optional (`pip install 'usdrig[dask]'`); its workers need
usdrig installed and the manifest's files at the same paths (shared storage).
"""
from __future__ import annotations

import concurrent.futures as cf
import contextlib
import multiprocessing
import os

from ..errors import UsdrigError
from . import worker


def cores() -> int:
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)


class _Done:
    def __init__(self, result: dict):
        self.result = result


class InProcess:
    """Jobs run here, one after another: a single job (a farm task) needs no pool to start."""

    description = "this process"

    def submit(self, job):
        return _Done(worker.run(job))

    def wait(self, handles):
        return list(handles)

    def outcome(self, handle) -> dict:
        return handle.result

    def close(self, cancel: bool = False) -> None:
        pass


class LocalPool:
    """A process pool on this machine: `workers` processes, the cores shared out among them."""

    def __init__(self, workers: int):
        self.workers = workers
        self.description = f"local pool of {workers} process(es)"
        self._threads = max(1, cores() // workers)
        self._pool = self._new_pool()

    def _new_pool(self) -> cf.ProcessPoolExecutor:
        return cf.ProcessPoolExecutor(self.workers, mp_context=multiprocessing.get_context("spawn"),
                                      initializer=worker.start, initargs=(self._threads,))

    def submit(self, job):
        try:
            return self._pool.submit(worker.run, job)
        except cf.process.BrokenProcessPool:  # a worker died (killed, out of memory): start again
            self._pool.shutdown(wait=False, cancel_futures=True)
            self._pool = self._new_pool()
            return self._pool.submit(worker.run, job)

    def wait(self, handles):
        return list(cf.wait(handles, return_when=cf.FIRST_COMPLETED).done)

    def outcome(self, handle) -> dict:
        try:
            return handle.result()
        except cf.process.BrokenProcessPool:
            return worker.outcome("failed", error=UsdrigError("the worker process running it died", exit_code=1))

    def close(self, cancel: bool = False) -> None:
        if cancel:  # Ctrl-C or SIGTERM: stop the running jobs too (their writers clean up on SIGTERM)
            for process in list(getattr(self._pool, "_processes", {}).values()):
                with contextlib.suppress(OSError):
                    process.terminate()
        self._pool.shutdown(wait=True, cancel_futures=cancel)


class DaskCluster(LocalPool):
    """A Dask distributed scheduler's workers (each keeps its imports warm between jobs),
    through Dask's concurrent.futures front, so waiting is the pool's."""

    def __init__(self, address: str):
        try:
            from distributed import Client
        except ImportError:
            raise UsdrigError("--scheduler needs Dask's distributed scheduler: pip install 'usdrig[dask]'") from None
        try:
            self._client = Client(address, timeout=30, set_as_default=False)
        except Exception as exc:  # OSError, TimeoutError, ValueError for a malformed address...
            raise UsdrigError(f"--scheduler {address}: cannot reach the Dask scheduler "
                              f"({type(exc).__name__}: {exc})") from None
        self.description = f"Dask scheduler {address}"
        self._pool = self._client.get_executor(pure=False, retries=0)

    def submit(self, job):
        return self._pool.submit(worker.run, job, 1)

    def outcome(self, handle) -> dict:
        try:
            return handle.result()
        except Exception as exc:  # the worker died (KilledWorker), or usdrig is missing there
            return worker.outcome("failed", error=UsdrigError(
                f"the Dask worker running it failed ({type(exc).__name__}: {exc})", exit_code=1))

    def close(self, cancel: bool = False) -> None:
        try:
            self._pool.shutdown(wait=not cancel)  # not waiting: cancelled
        finally:
            self._client.close()
