"""Bone segments of the deforming joints, from the skeleton's bind pose.

A joint with a child along its +Y owns the segment to the nearest such child; twist joints
split their bone into consecutive pieces. A deforming joint with no child along its axis
owns a short segment along +Y (a quarter of its parent's bone).
"""
from __future__ import annotations

import numpy as np
from pxr import UsdSkel

from ..skeleton import DEFORM_ATTR


def deforming(skel: UsdSkel.Skeleton, count: int, parents: np.ndarray) -> np.ndarray:
    attr = skel.GetPrim().GetAttribute(DEFORM_ATTR)
    flags = attr.Get() if attr else None
    if flags is not None and len(flags) == count:
        return np.array(flags, bool)
    children = np.bincount(parents[parents >= 0], minlength=count)
    return (children > 0) & (parents >= 0)  # no flags: every joint with children, but the root


def segments(bind: np.ndarray, parents: np.ndarray, deform: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(joint indices, (b, 2, 3) segments) for the deforming joints."""
    pos, yaxis = bind[:, 3, :3], bind[:, 1, :3] / np.linalg.norm(bind[:, 1, :3], axis=1, keepdims=True)
    kids: dict[int, list[int]] = {}
    for i, p in enumerate(parents):
        if p >= 0:
            kids.setdefault(int(p), []).append(i)
    joints, segs = [], []
    for j in np.nonzero(deform)[0]:
        along = []
        for k in kids.get(int(j), []):
            d = pos[k] - pos[j]
            length = np.linalg.norm(d)
            if length > 0 and np.dot(d / length, yaxis[j]) > 0.999:
                along.append((length, k))
        parent = parents[j]
        if along:
            end = pos[min(along)[1]]
        elif parent >= 0 and np.dot(pos[j] - pos[parent], yaxis[parent]) > 0 and \
                np.linalg.norm(np.cross(pos[j] - pos[parent], yaxis[parent])) < 1e-9 * (1 + np.linalg.norm(pos[j])):
            # a twist joint: its piece runs to the next twist joint or the bone's end
            sibling_ends = [pos[k] for k in kids.get(int(parent), []) if k != j and
                            np.dot(pos[k] - pos[j], yaxis[parent]) > 0 and
                            np.linalg.norm(np.cross(pos[k] - pos[parent], yaxis[parent])) < 1e-9 * (1 + np.linalg.norm(pos[k]))]
            end = min(sibling_ends, key=lambda e: np.linalg.norm(e - pos[j])) if sibling_ends else \
                pos[j] + yaxis[j] * 0.25 * np.linalg.norm(pos[j] - pos[parent])
        else:
            length = 0.25 * np.linalg.norm(pos[j] - pos[parent]) if parent >= 0 else 0.05
            end = pos[j] + yaxis[j] * length
        joints.append(int(j))
        segs.append((pos[j], end))
    return np.array(joints), np.array(segs)


def closest_points(points: np.ndarray, segs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Distances (n, b) from points to segments and the closest points (n, b, 3)."""
    a, b = segs[:, 0], segs[:, 1]
    ab = b - a
    denom = np.maximum(np.sum(ab * ab, axis=1), 1e-300)
    t = np.clip(np.einsum("nbk,bk->nb", points[:, None, :] - a[None], ab) / denom, 0.0, 1.0)
    closest = a[None] + t[..., None] * ab[None]
    return np.linalg.norm(points[:, None, :] - closest, axis=-1), closest
