"""Library front of `usdrig eval`: joint world positions or matrices of a rig at a time."""
from __future__ import annotations

import os

from .layers import open_stage
from .solve import Evaluator


def joint_world(file: str | os.PathLike, time: float, matrices: bool = False) -> dict:
    """{joint token: [x, y, z]} (or a row-major 4x4 list) in the character's space."""
    evaluator = Evaluator(open_stage(file), str(file))
    world = evaluator.evaluate([float(time)]).world[0]
    out = {}
    for token, m in zip(evaluator.rig.tokens, world):
        out[token] = ([[round(float(v), 9) for v in row] for row in m] if matrices
                      else [round(float(v), 9) for v in m[3, :3]])
    return out
