"""The rig frozen at one time, with some of its slots varied: many trial poses in one pass.

Tools that solve for control values (`usdrig switch`, `usdrig match`) ask the evaluator
the same question many times: the pose at time t if these few channels had those values.
Writing each trial into USD and evaluating again would cost a change notice and a re-read
per trial. A Probe samples every slot at t once, then runs the compiled frame loop over K
"frames" that are K variants of that instant: the varied slots take one value per variant
(as time samples at 0, 1, ..., K-1), every other slot is a constant. The result is
exactly what the evaluator gives for those values at t (the same compiled code), so the
evaluator stays the ground truth of every solution.
"""
from __future__ import annotations

import numpy as np
from pxr import Usd

from . import program as P
from .evaluator import Evaluator
from .mathx import slerp
from .vm import run

_NO_ROWS = np.zeros(0, np.int64)


def sampled(slots: P.Slots, time: float) -> np.ndarray:
    """Every slot's value at `time`: linear between samples, held outside them, orient
    values slerped on the shorter arc (USD's interpolation, as the frame loop samples)."""
    values = slots.constant.copy()
    for s in slots.animated:
        a, b = slots.first[s], slots.first[s + 1]
        values[s] = np.interp(time, slots.times[a:b], slots.values[a:b])
    for s in slots.quaternions:
        a, b = slots.first[s], slots.first[s + 1]
        times = slots.times[a:b]
        if time <= times[0] or time >= times[-1]:
            continue
        lo = int(np.searchsorted(times, time, side="right")) - 1
        w = (time - times[lo]) / (times[lo + 1] - times[lo])
        q = [np.array([slots.values[slots.first[s + c] + lo + k] for c in range(4)]) for k in (0, 1)]
        q = [x / np.linalg.norm(x) for x in q]
        values[s:s + 4] = slerp(q[0], q[1], w)
    return values


class Probe:
    """The rig at one time; evaluate() runs variants of a few slots in one compiled pass."""

    def __init__(self, evaluator: Evaluator, time: float):
        self.evaluator, self.time = evaluator, float(time)
        self.program = evaluator.program
        self.base = sampled(evaluator.slots.arrays(), self.time)

    def slots_of(self, attr: Usd.Attribute) -> tuple[int, int] | None:
        """(first slot, size) of an attribute the rig reads; None for one it never reads."""
        return self.evaluator.slots.slot_of(attr)

    def value(self, slot: int) -> float:
        return float(self.base[slot])

    def evaluate(self, slots, values, controls: bool = True) -> tuple[np.ndarray, np.ndarray | None]:
        """Joint worlds (K, joints, 4, 4) in skeleton space and the worlds of every
        control-rig Xform (K, Xforms, 4, 4; rows in evaluator.index; None unless controls)
        with slots[m] set to values[k, m] in variant k; every other slot keeps its value at
        the probe's time."""
        slots = np.asarray(slots, np.int64)
        values = np.atleast_2d(np.asarray(values, float))
        count = values.shape[0]
        order = np.argsort(slots, kind="stable")
        counts = np.zeros(len(self.base), np.int64)
        counts[slots] = count
        frozen = P.Slots(P.floats(self.base), P.ints(np.concatenate([[0], np.cumsum(counts)])),
                         P.floats(np.tile(np.arange(count, dtype=float), len(slots))),
                         P.floats(values[:, order].T.reshape(-1)), P.ints(np.sort(slots)), _NO_ROWS)
        program = self.program._replace(slots=frozen)
        joints, xforms = len(self.evaluator.rig.tokens), len(self.evaluator.index)
        worlds = np.empty((count if controls else 1, xforms, 4, 4))  # else one scratch for every variant
        local, world = np.empty((count, joints, 4, 4)), np.empty((count, joints, 4, 4))
        run(program, np.arange(count, dtype=float), P.work_for(program), worlds, _NO_ROWS,
            np.empty((count, 0, 4, 4)), local, world, False)
        return world, worlds if controls else None
