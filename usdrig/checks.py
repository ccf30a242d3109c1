"""Numbers from untrusted input (files, JSON, the command line), checked in one place.

A value that reaches numpy unchecked turns into a RuntimeWarning, an OverflowError or a
silently wrong output; every reader that takes a number from outside goes through
`number()` so each gets the same one-line refusal naming where the value came from.
"""
from __future__ import annotations

import math
import numbers

from .errors import UsdrigError


def _shown(value) -> str:
    text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


def number(value, what: str, *, positive: bool = False, limit: float | None = None) -> float:
    """`value` as a finite float (> 0 when `positive`, |value| <= `limit` when given), or a
    UsdrigError naming `what` (an option, or 'FILE:PRIM: field'). Booleans are not numbers."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise UsdrigError(f"{what} must be a number, not {_shown(value)}")
    try:
        v = float(value)
    except OverflowError:  # an integer beyond the double range
        raise UsdrigError(f"{what} is too large (beyond the range of a double)") from None
    if not math.isfinite(v):
        raise UsdrigError(f"{what} must be a finite number, not {v}")
    if positive and v <= 0.0:
        raise UsdrigError(f"{what} must be positive, not {v:g}")
    if limit is not None and abs(v) > limit:
        raise UsdrigError(f"{what} is too large ({v:g}; at most {limit:g})")
    return v


def numbers_of(values, what: str, count: int | None = None, limit: float | None = None) -> tuple[float, ...]:
    """A sequence of `count` checked numbers (any length when count is None)."""
    try:
        items = list(values)
    except TypeError:
        items = [values]
    if count is not None and len(items) != count:
        raise UsdrigError(f"{what} must be {count} numbers, not {_shown(values)}")
    return tuple(number(v, what, limit=limit) for v in items)


def frame_times(start, end, step, most: int, where: str, step_name: str) -> list[float]:
    """start, start + step, ... up to end (inclusive within 1e-9 of a step): at most `most`
    times. `where` names the range's source (a file, an option), `step_name` the step's."""
    step = number(step, step_name, positive=True)
    start, end = number(start, f"{where}: start time"), number(end, f"{where}: end time")
    if end < start:
        raise UsdrigError(f"{where}: bad time range {start:g}..{end:g}")
    span = (end - start) / step  # inf only where the range overflows a double
    count = math.floor(span + 1e-9) + 1 if math.isfinite(span) else None
    if count is None or count > most:
        shown = "too many" if count is None else str(count) if count < 10**12 else f"{count:.3g}"
        raise UsdrigError(f"{where}: {start:g}..{end:g} step {step:g} is {shown} frames, more than {most}")
    return [start + step * i for i in range(count)]
