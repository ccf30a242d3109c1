"""Skin influences onto the exported joints: merged, the strongest kept, summing to 1.

A weight on a joint that is not exported (a twist joint with merge_twist, or a
non-deforming joint, on which usdrig's bind never puts weight) moves to the joint's
nearest exported ancestor; weights that land on one joint add up. Each point keeps its
`count` strongest (ties: the lower joint first), renormalised so that the float32 weights
glTF stores sum to 1 as closely as float32 allows; unused slots are joint 0, weight 0
(the glTF validator warns about a zero weight on any other joint).
"""
from __future__ import annotations

import numpy as np

from ..errors import UsdrigError


def remap(joints: np.ndarray, weights: np.ndarray, of_joint: np.ndarray, count: int,
          where: str) -> tuple[np.ndarray, np.ndarray]:
    """(p, k) skeleton joints and weights -> (p, count) exported joint indices and float32
    weights; `of_joint` maps each skeleton joint to its exported joint (-1: none)."""
    target = of_joint[joints]
    used = weights > 0
    if np.any(used & (target < 0)):
        raise UsdrigError(f"{where}: a skin weight is on a joint with no exported joint above it")
    target = np.where(used, target, -1)
    weights = np.where(used, weights, 0.0)
    k = joints.shape[1]
    for a in range(k):  # merge repeated targets into the first slot that has them
        for b in range(a + 1, k):
            same = (target[:, b] == target[:, a]) & (target[:, a] >= 0)
            weights[same, a] += weights[same, b]
            weights[same, b] = 0.0
            target[same, b] = -1
    if k < count:
        target = np.pad(target, ((0, 0), (0, count - k)), constant_values=-1)
        weights = np.pad(weights, ((0, 0), (0, count - k)))
    order = np.lexsort((np.where(target < 0, np.iinfo(np.int64).max, target), -weights), axis=-1)[:, :count]
    target = np.take_along_axis(target, order, axis=1)
    weights = np.take_along_axis(weights, order, axis=1)
    total = weights.sum(axis=1)
    if np.any(total <= 0):
        raise UsdrigError(f"{where}: point {int(np.flatnonzero(total <= 0)[0])} has no skin weight")
    out = (weights / total[:, None]).astype(np.float32)
    out[:, 0] = np.float32(1.0) - out[:, 1:].sum(axis=1, dtype=np.float32)  # the strongest absorbs the rounding
    target = np.where(out > 0, target, 0)
    return target.astype(np.int64), np.where(target >= 0, out, 0).astype(np.float32)
