"""Binding quality measures (used by the tests and the benchmark; documented in docs/bind.md).

- vertex jump: bend one joint by 90 degrees, skin by linear blending, and for every vertex
  farther than one bone length (`reach`) from that joint measure how far it lands from where its
  own side would carry it rigidly (the bent joint's side if its nearest bone is in the joint's
  subtree, else the parent's), as a fraction of the bone length; the worst vertex is the
  figure. Local, smooth weights keep it small; weights leaking along the limb, or a vertex
  bound to the wrong side, make it jump.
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
                parent: int, bone_length: float, nearest_joint: np.ndarray, parents: np.ndarray,
                reach: float = 1.0) -> float:
    """Worst drift of a vertex far from the bent joint from its own side's rigid motion, / bone.

    Bending `joint`, a vertex more than `reach` bone lengths from it should move rigidly: with
    the joint if its nearest bone is in the joint's subtree, else with the parent. Smooth but
    local weights keep that drift small; weights that leak along the limb (or a vertex bound
    to the wrong side) make it jump.
    """
    subtree = np.zeros(len(parents), bool)
    subtree[joint] = True
    for i, p in enumerate(parents):  # parents come before children
        if p >= 0 and subtree[p]:
            subtree[i] = True
    homog = np.concatenate([rest, np.ones((len(rest), 1))], axis=1)
    a = (homog @ (np.linalg.inv(bind[joint]) @ world[joint]))[:, :3]
    b = (homog @ (np.linalg.inv(bind[parent]) @ world[parent]))[:, :3]
    expected = np.where(subtree[nearest_joint][:, None], a, b)
    far = np.linalg.norm(rest - bind[joint, 3, :3], axis=1) > reach * bone_length
    if not np.any(far):
        return 0.0
    return float(np.linalg.norm(posed - expected, axis=1)[far].max() / bone_length)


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
