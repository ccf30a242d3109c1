"""Library front of `usdrig eval`: a rig's joints (and controls) at a time, as JSON-ready data.

The layout (docs/evaluator.md, "usdrig eval"): {"time", "space", "joints": {token: value},
"controls": {path: matrix}}, with values rounded to 12 decimals so the output is byte-identical
for the same input.
"""
from __future__ import annotations

import os
from dataclasses import dataclass

from .layers import open_stage
from .solve.api import Evaluator

DIGITS = 12  # decimals: far below any tolerance a pipeline compares with (1e-9)


@dataclass
class Query:
    data: dict  # the JSON layout above
    note: str | None  # one line for stderr (not an error), or None


def _matrix(m) -> list[list[float]]:
    return [[round(float(v), DIGITS) for v in row] for row in m]


def query(file: str | os.PathLike, time: float, space: str = "world", matrices: bool = False,
          controls: bool = False) -> Query:
    """Joint world positions (or 4x4 matrices, row-major, translation in the last row) and,
    with controls, every control's world matrix, in 'world' (the stage's) or 'skeleton' space."""
    evaluator = Evaluator(open_stage(file), str(file))
    poses = evaluator.evaluate([float(time)], controls=controls)
    joints = poses.joint_worlds(space)[0]
    data = {"time": float(time), "space": space,
            "joints": {token: _matrix(m) if matrices else [round(float(v), DIGITS) for v in m[3, :3]]
                       for token, m in zip(poses.joints, joints)}}
    if controls:
        data["controls"] = {path: _matrix(m) for path, m in zip(poses.controls, poses.control_worlds(space)[0])}
    note = None
    if not evaluator.has_rig:
        note = (f"usdrig: note: {file}:{evaluator.skeleton}: the skeleton has no rig ({len(evaluator.controls)} "
                f"controls, {len(evaluator.operators)} joint operators): its joints are at rest")
    return Query(data, note)
