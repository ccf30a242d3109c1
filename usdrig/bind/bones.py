"""Bone segments of the deforming joints, from the skeleton's bind pose, and what the heat
needs to know of them: whose they are, which side, and how to split a joint's corner.

A joint with a child along its +Y owns the segment to the nearest such child; twist joints
split their bone into consecutive pieces. A deforming joint with no child along its axis
owns a short segment along +Y (a quarter of its parent's bone). A joint also owns the
segments to its other children (a fan): the pelvis reaches the hip sockets and the tail's
root, the chest the clavicles, the hand the finger roots, so the body between a branching
joint and its limbs is that joint's, as artists weight it, rather than the nearest limb's.

Where a child's segment starts at the end of its parent's, a point beyond both ends (in
the outer corner of the joint: a heel, a paw's pad) is as far from either; it is the
child's, through a bias of CORNER of the distance to segments seen from behind their start.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pxr import UsdSkel

from ..skeleton import DEFORM_ATTR, PIECES_ATTR

CORNER = 0.01  # the corner bias, as a fraction of the distance (it only breaks ties)
# the mid-line band's half-width, a part of the size: joints nearer the mirror plane are centre
# joints, points nearer it may take weight from either side (sources.py, weights.keep_sides)
MIDLINE = 0.005


def deforming(skel: UsdSkel.Skeleton, count: int, parents: np.ndarray) -> np.ndarray:
    attr = skel.GetPrim().GetAttribute(DEFORM_ATTR)
    flags = attr.Get() if attr else None
    if flags is not None and len(flags) == count:
        return np.array(flags, bool)
    children = np.bincount(parents[parents >= 0], minlength=count)
    return (children > 0) & (parents >= 0)  # no flags: every joint with children, but the root


def pieces_only(skel: UsdSkel.Skeleton, count: int) -> np.ndarray:
    """(j,) the joints that deform only the rigid pieces they dominate (the eyes: eyeballs),
    never skin (`usdrig:deformPieces`; none without it)."""
    attr = skel.GetPrim().GetAttribute(PIECES_ATTR)
    flags = attr.Get() if attr else None
    return np.array(flags, bool) if flags is not None and len(flags) == count else np.zeros(count, bool)


@dataclass
class Bones:
    joints: np.ndarray  # (b,) skeleton joint of each segment
    segs: np.ndarray  # (b, 2, 3) start and end
    child: np.ndarray  # (b,) whether the segment starts where its parent's ends (a main segment)
    twist_of: np.ndarray  # (j,) the joint whose bone a twist joint splits (itself otherwise)
    sides: np.ndarray  # (j,) +1 left (+X), -1 right, 0 centre, from the bind positions

    def owners(self) -> np.ndarray:
        """The deforming joints that own segments, in skeleton order."""
        return np.unique(self.joints)

    def without(self, joints: np.ndarray) -> "Bones":
        """The same bones less the segments of `joints` ((j,) bool)."""
        keep = ~joints[self.joints]
        return Bones(self.joints[keep], self.segs[keep], self.child[keep], self.twist_of, self.sides)


def _unit(v: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(v)
    return v / n if n > 0 else v * 0.0


def _on_axis(pos, yaxis, parent: int, k: int) -> bool:
    """Whether joint k lies on its parent's +Y axis, beyond it (a twist joint or the bone's end)."""
    d = pos[k] - pos[parent]
    return bool(np.dot(d, yaxis[parent]) > 0 and
                np.linalg.norm(np.cross(d, yaxis[parent])) < 1e-9 * (1 + np.linalg.norm(pos[k])))


def bones(bind: np.ndarray, parents: np.ndarray, deform: np.ndarray, mirror_x: float = 0.0,
          tolerance: float = 1e-6) -> Bones:
    """The segments of the deforming joints (bind: (j, 4, 4) world bind transforms)."""
    count = len(parents)
    pos, yaxis = bind[:, 3, :3], bind[:, 1, :3] / np.linalg.norm(bind[:, 1, :3], axis=1, keepdims=True)
    kids: dict[int, list[int]] = {}
    for i, p in enumerate(parents):
        if p >= 0:
            kids.setdefault(int(p), []).append(i)
    twist_of = np.arange(count)
    main_end = {}  # joint -> the end of its main segment
    for j in range(count):
        parent = parents[j]
        along = []
        for k in kids.get(j, []):
            d = pos[k] - pos[j]
            length = np.linalg.norm(d)
            if length > 0 and np.dot(d / length, yaxis[j]) > 0.999:
                along.append((length, k))
        if along:
            main_end[j] = pos[min(along)[1]]
        elif parent >= 0 and _on_axis(pos, yaxis, parent, j):
            # a twist joint: its piece runs to the next twist joint or the bone's end
            twist_of[j] = parent
            ends = [pos[k] for k in kids.get(int(parent), []) if k != j and
                    np.dot(pos[k] - pos[j], yaxis[parent]) > 0 and _on_axis(pos, yaxis, parent, k)]
            main_end[j] = min(ends, key=lambda e: np.linalg.norm(e - pos[j])) if ends else \
                pos[j] + yaxis[j] * 0.25 * np.linalg.norm(pos[j] - pos[parent])
        else:
            length = 0.25 * np.linalg.norm(pos[j] - pos[parent]) if parent >= 0 else 0.05
            main_end[j] = pos[j] + yaxis[j] * length
    joints, segs, main = [], [], []
    for j in np.nonzero(deform)[0]:
        j = int(j)
        joints.append(j)
        segs.append((pos[j], main_end[j]))
        main.append(True)
        for k in kids.get(j, []):  # the fan: segments to the children off the bone's axis
            d = pos[k] - pos[j]
            if np.linalg.norm(d) <= tolerance or np.dot(_unit(d), yaxis[j]) > 0.999 or twist_of[k] == j:
                continue
            joints.append(j)
            segs.append((pos[j], pos[k]))
            main.append(False)
    segs = np.array(segs, float).reshape(-1, 2, 3)
    joints = np.array(joints, int)
    child = np.array([main[b] and parents[j] >= 0 and deform[parents[j]] and twist_of[j] == j
                      for b, j in enumerate(joints)], bool)
    lateral = pos[:, 0] - mirror_x
    # a joint within MIDLINE of the skeleton's size of the mirror plane is a centre joint: a
    # spine a few millimetres off the plane (an artist's, placed by hand) is not a side's
    scale = max(float(np.ptp(pos, axis=0).max()), 1e-12)
    sides = np.where(lateral > MIDLINE * scale, 1, np.where(lateral < -MIDLINE * scale, -1, 0))
    return Bones(joints, segs, child, twist_of, sides)


def closest_points(points: np.ndarray, segs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Distances (n, b) from points to segments and where on each segment the closest point
    falls (n, b), 0 at the start; (n, b) arrays only, through matrix products."""
    a, ab = segs[:, 0], segs[:, 1] - segs[:, 0]
    length2 = np.maximum(np.einsum("bk,bk->b", ab, ab), 1e-300)
    pa_ab = points @ ab.T - np.einsum("bk,bk->b", a, ab)[None]  # (p - a) . ab
    t = np.clip(pa_ab / length2[None], 0.0, 1.0)
    pa2 = np.einsum("nk,nk->n", points, points)[:, None] - 2.0 * (points @ a.T) + np.einsum("bk,bk->b", a, a)[None]
    d2 = pa2 - 2.0 * t * pa_ab + t * t * length2[None]
    return np.sqrt(np.maximum(d2, 0.0)), t


def segment_points(segs: np.ndarray, which: np.ndarray, t: np.ndarray) -> np.ndarray:
    """The points at t along the segments `which` (any shape; t the same)."""
    return segs[which, 0] + t[..., None] * (segs[which, 1] - segs[which, 0])


def ranked(bones_: Bones, distance: np.ndarray, t: np.ndarray) -> np.ndarray:
    """The distances to rank segments by: the corner bias for points behind a child's start."""
    return np.where((t <= 0.0) & bones_.child[None], distance * (1.0 - CORNER), distance)


def tree_distances(parents: np.ndarray) -> np.ndarray:
    """(j, j) the number of bones between two joints of a skeleton (parents before children)."""
    count = len(parents)
    depth = np.zeros(count, int)
    ancestor = np.eye(count, dtype=bool)  # ancestor[j, a]: a is j or above it
    for j in range(count):
        p = int(parents[j])
        if p >= 0:
            depth[j] = depth[p] + 1
            ancestor[j] |= ancestor[p]
    # the deepest common ancestor's depth is the number of shared ancestors, less one
    shared = ancestor.astype(np.int64) @ ancestor.T.astype(np.int64)
    return np.where(shared > 0, depth[:, None] + depth[None, :] - 2 * (shared - 1),
                    depth[:, None] + depth[None, :] + 2)
