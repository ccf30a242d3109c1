"""Binding quality measures (used by the tests and the benchmark; documented in docs/bind.md).

- vertex jump: bend one joint, skin by linear blending, and measure for every vertex how far
  it lands from the segment between its two rigid placements (carried by the bent joint, or
  left with its parent), as a fraction of the bent bone's length; the worst vertex is the
  figure. Blending the two bones keeps a vertex on that segment; a vertex that jumps (bound
  to a far or wrong bone) lands away from it.
- edge stretch: the largest lengthening of a mesh edge over the bone length (reported; on a
  low-poly mesh, long edges across a bent joint stretch by nature).
- dominant joint: the fraction of vertices whose strongest influence is the bone they are
  nearest to and can see.
"""
from __future__ import annotations

import numpy as np


def skin(points: np.ndarray, indices: np.ndarray, weights: np.ndarray, bind: np.ndarray,
         posed: np.ndarray) -> np.ndarray:
    """Linear blend skinning: points (n, 3) in skeleton space, bind/posed world (j, 4, 4)."""
    skinning = np.linalg.inv(bind) @ posed  # (j, 4, 4), row vectors
    homog = np.concatenate([points, np.ones((len(points), 1))], axis=1)
    out = np.zeros((len(points), 3))
    for k in range(indices.shape[1]):
        m = skinning[indices[:, k]]
        out += weights[:, k:k + 1] * np.einsum("ni,nij->nj", homog, m)[:, :3]
    return out


def vertex_jump(rest: np.ndarray, posed: np.ndarray, bind: np.ndarray, world: np.ndarray, joint: int,
                parent: int, bone_length: float) -> float:
    """Worst distance from a skinned vertex to the blends of its two rigid placements, / bone.

    Bending `joint`, a vertex carried rigidly by the joint lands at A, one left with the parent
    at B; every linear blend of the two lies on the segment AB. Smooth, right weights keep the
    skinned vertex on (or near) it; a vertex that jumps lands away from it.
    """
    homog = np.concatenate([rest, np.ones((len(rest), 1))], axis=1)
    a = (homog @ (np.linalg.inv(bind[joint]) @ world[joint]))[:, :3]
    b = (homog @ (np.linalg.inv(bind[parent]) @ world[parent]))[:, :3]
    ab = b - a
    t = np.clip(np.sum((posed - a) * ab, axis=1) / np.maximum(np.sum(ab * ab, axis=1), 1e-300), 0.0, 1.0)
    gap = np.linalg.norm(posed - (a + t[:, None] * ab), axis=1)
    return float(gap.max() / bone_length)


def edges(faces: np.ndarray) -> np.ndarray:
    e = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    return np.unique(np.sort(e, axis=1), axis=0)


def edge_jump(rest: np.ndarray, posed: np.ndarray, edge_list: np.ndarray, bone_length: float) -> float:
    """The largest edge elongation, as a fraction of the bone length."""
    a, b = edge_list[:, 0], edge_list[:, 1]
    grow = np.linalg.norm(posed[a] - posed[b], axis=1) - np.linalg.norm(rest[a] - rest[b], axis=1)
    return float(grow.max() / bone_length)


def dominant_is_nearest(indices: np.ndarray, weights: np.ndarray, nearest_joint: np.ndarray) -> float:
    dominant = indices[np.arange(len(indices)), np.argmax(weights, axis=1)]
    return float(np.mean(dominant == nearest_joint))
