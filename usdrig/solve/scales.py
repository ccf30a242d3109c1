"""A control's scale channel is one uniform, positive factor (docs/rig.md, the world control).

USD stores xformOp:scale as three components, and a DCC will key them apart; but a
non-uniform or negative scale on a control shears the rotated frames below it, which the
solvers' rest lengths, the slerp blends and UsdSkel's translate/rotate/scale animation
cannot follow: (1, 1.01, 1) on the world control moved the head 7 cm. So the evaluator
refuses such a value wherever it is authored (the default or any time sample; USD's
linear interpolation between uniform positive samples stays uniform and positive), and
`validate` reports it.
"""
from __future__ import annotations

import numpy as np

# components equal to within float precision: a DCC that writes a uniform scale through a
# matrix decomposition may leave a few float ulps between them
RELATIVE_TOLERANCE = 1e-6


def _row_problem(value: np.ndarray) -> str | None:
    if not np.all(value > 0):
        return "is not positive"
    if value.max() - value.min() > RELATIVE_TOLERANCE * value.max():
        return "is not uniform"
    return None


def scale_problem(track) -> str | None:
    """What is wrong with a scale channel's authored values (a values.Track), or None:
    '(1, 2, 1) at time 24 is not uniform'."""
    rows = track.values if track.animated else track.constant.reshape(1, -1)
    for k, value in enumerate(rows):
        why = _row_problem(value)
        if why is not None:
            where = f" at time {track.times[k]:g}" if track.animated else ""
            shown = ", ".join(f"{v:g}" for v in value)
            return f"({shown}){where} {why}"
    return None
