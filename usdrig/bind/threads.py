"""Bind's own threads: work whose pieces are independent and spend their time in code that
lets go of the GIL (SuperLU's factorisations, numpy's array loops) runs side by side.

USDRIG_THREADS (as the evaluator reads it) sets how many, else the cores, at most
MAX_THREADS. Each piece writes its own part of the result, so the result is the same on
any number of threads.
"""
from __future__ import annotations

import os

from ..errors import UsdrigError

MAX_THREADS = 4  # pieces at once (memory: a factorisation in flight holds its factors)


def count() -> int:
    """USDRIG_THREADS, else the cores, at most MAX_THREADS."""
    value = os.environ.get("USDRIG_THREADS", "").strip()
    if value:
        if not value.isdigit() or int(value) < 1:
            raise UsdrigError(f"USDRIG_THREADS: '{value}' is not a positive whole number")
        return int(value)
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    return max(1, min(cores, MAX_THREADS))


def each(fn, items) -> list:
    """[fn(item) for item in items], in up to count() threads (items handed out in order:
    put the largest first)."""
    items = list(items)
    threads = min(len(items), count())
    if threads <= 1:
        return [fn(item) for item in items]
    from concurrent.futures import ThreadPoolExecutor

    with ThreadPoolExecutor(threads) as pool:
        return list(pool.map(fn, items))
