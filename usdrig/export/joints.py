"""The exported joints and their glTF transforms: deform joints only, one root, worlds kept.

The exported set is the skeleton's deforming joints (`usdrig:deform`), less its twist joints
with merge_twist. Each exported joint hangs from its nearest exported ancestor; the
transforms of the joints left out between them are folded into the child's local
(the product of the locals along the way), so every exported joint's world is the
USD joint's world. The top joint's local is its whole world: the joints above it, the
Skeleton's placement and the conversion to glTF's space (metres, +Y up, facing +Z):
W' = S^-1 W C with C the stage -> glTF rotation and scale and S the unit scale, which
keeps every joint's own frame a rotation (locals: S^-1 L S, translations in metres).

root_motion adds a root node above the top joint (named after the skeleton's root joint
where that one does not deform): it carries the top joint's ground-plane (glTF X, Z)
displacement from bind, and the top joint keeps the rest of its motion.

Scales: "keep" writes them; "refuse" requires every exported local scale to be 1;
"strip" drops them and moves each translation by its parent's world scale instead, so
every joint keeps its world position and rotation and only the girth is lost.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pxr import Gf, UsdSkel, Vt

from ..errors import UsdrigError
from .character import Skeleton
from .shots import Poses

SCALE_TOLERANCE = 1e-5  # girth lies on the half-float grid (steps of 1e-3 near 1): anything closer is rounding


@dataclass
class Node:
    name: str
    joint: int | None  # skeleton index; None for an added root
    parent: int  # node index, -1 for the root
    fold: tuple[int, ...]  # skeleton joints between it and its parent node (folded into its local)


@dataclass
class Hierarchy:
    nodes: list[Node]
    of_joint: np.ndarray  # (n,) node of each skeleton joint: itself or its nearest exported ancestor; -1: none
    motion_root: bool
    top: int  # node index of the top exported joint


@dataclass
class TRS:
    translation: np.ndarray  # (T, nodes, 3)
    rotation: np.ndarray  # (T, nodes, 4) x y z w
    scale: np.ndarray  # (T, nodes, 3)


def hierarchy(skeleton: Skeleton, merge_twist: bool, root_motion: bool, file: str) -> Hierarchy:
    keep = skeleton.deform & ~(skeleton.twist if merge_twist else False)
    where = f"{file}:{skeleton.prim.GetPath()}"
    if not keep.any():
        raise UsdrigError(f"{where}: no deforming joints to export")
    node_of = np.full(len(keep), -1)
    nodes: list[Node] = []
    if root_motion:
        root = int(np.flatnonzero(skeleton.parents < 0)[0])
        nodes.append(Node("root" if keep[root] else skeleton.names[root], None, -1, ()))
    for j in range(len(keep)):  # skeleton order is parent before child
        if not keep[j]:
            continue
        fold, p = [], skeleton.parents[j]
        while p >= 0 and not keep[p]:
            fold.append(int(p))
            p = skeleton.parents[p]
        parent = int(node_of[p]) if p >= 0 else (0 if root_motion else -1)
        node_of[j] = len(nodes)
        nodes.append(Node(skeleton.names[j], j, parent, tuple(fold) if p >= 0 else ()))
    tops = [k for k, n in enumerate(nodes) if n.parent == (0 if root_motion else -1) and n.joint is not None]
    if len(tops) != 1:
        raise UsdrigError(f"{where}: the exported joints have {len(tops)} roots "
                          f"({', '.join(nodes[k].name for k in tops[:4])}); glTF engines need one")
    of_joint = np.full(len(keep), -1)
    for j in range(len(keep)):
        a = j
        while a >= 0 and node_of[a] < 0:
            a = skeleton.parents[a]
        of_joint[j] = node_of[a] if a >= 0 else -1
    return Hierarchy(nodes, of_joint, root_motion, tops[0])


def conversion(up_axis: str, meters_per_unit: float) -> tuple[np.ndarray, float]:
    """(C, s): the stage -> glTF row-vector matrix (rotation and scale) and the unit scale."""
    rotation = np.eye(3) if up_axis == "Y" else np.array([[1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0]])  # z up -> y up
    c = np.eye(4)
    c[:3, :3] = rotation * meters_per_unit
    return c, float(meters_per_unit)


def _skeleton_space(poses: Poses, skeleton: Skeleton) -> np.ndarray:
    """(T, n, 4, 4) every joint in skeleton space (UsdSkel.ConcatJointTransforms)."""
    return np.array([np.array(UsdSkel.ConcatJointTransforms(skeleton.topology, Vt.Matrix4dArray.FromNumpy(local)),
                              float) for local in poses.local]).reshape(poses.local.shape)


def bind_world(skeleton: Skeleton, joint: int, c: np.ndarray, s: float) -> np.ndarray:
    """A joint's bind world in glTF space (4, 4)."""
    return _unit(s) @ skeleton.bind[joint] @ skeleton.placement @ c


def _unit(s: float) -> np.ndarray:
    return np.diag([1.0 / s, 1.0 / s, 1.0 / s, 1.0])


def _decompose(matrices: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Similarity matrices (m, 4, 4) -> translations, unit quaternions (x y z w), scales (Gf.Transform)."""
    t, q, s = np.empty((len(matrices), 3)), np.empty((len(matrices), 4)), np.empty((len(matrices), 3))
    for i, m in enumerate(matrices):
        xf = Gf.Transform(Gf.Matrix4d(*m.reshape(-1).tolist()))
        quat = xf.GetRotation().GetQuat()
        t[i], s[i] = xf.GetTranslation(), xf.GetScale()
        q[i, :3], q[i, 3] = quat.GetImaginary(), quat.GetReal()
    return t, q / np.linalg.norm(q, axis=1, keepdims=True), s


def transforms(h: Hierarchy, skeleton: Skeleton, poses: Poses, c: np.ndarray, s: float) -> TRS:
    """Every node's local TRS at every pose, worlds kept (module doc)."""
    count, frames = len(h.nodes), len(poses.local)
    out = TRS(np.zeros((frames, count, 3)), np.tile([0.0, 0.0, 0.0, 1.0], (frames, count, 1)),
              np.ones((frames, count, 3)))
    unit = _unit(s)
    skel = _skeleton_space(poses, skeleton)
    for k, node in enumerate(h.nodes):
        if node.joint is None:
            continue
        if k == h.top:
            world = unit @ skel[:, node.joint] @ poses.placement @ c
            if h.motion_root:
                ground = world[:, 3, :3] - bind_world(skeleton, node.joint, c, s)[3, :3]
                ground[:, 1] = 0.0
                out.translation[:, 0] = ground
                world = world.copy()
                world[:, 3, :3] -= ground
            out.translation[:, k], out.rotation[:, k], out.scale[:, k] = _decompose(world)
        elif not node.fold:  # the USD local itself: its exact components
            out.translation[:, k] = poses.translations[:, node.joint] * s
            out.rotation[:, k] = poses.rotations[:, node.joint]
            out.scale[:, k] = poses.scales[:, node.joint]
        else:  # the joints between it and its parent folded in
            local = skel[:, node.joint] @ np.linalg.inv(skel[:, h.nodes[node.parent].joint])
            out.translation[:, k], out.rotation[:, k], out.scale[:, k] = _decompose(unit @ local @ np.linalg.inv(unit))
    return out


def check_scales(trs: TRS, h: Hierarchy, frames: np.ndarray, where: str) -> None:
    """--no-scale refuse: every exported local scale must be 1."""
    off = np.abs(trs.scale - 1.0).max(axis=2) > SCALE_TOLERANCE  # (T, nodes)
    if off.any():
        f, k = np.argwhere(off)[0]
        raise UsdrigError(f"{where}: joint {h.nodes[k].name} scales by {trs.scale[f, k, 0]:.4g} at frame "
                          f"{frames[f]:g}; --no-scale refuses scales (use --no-scale strip to drop them)")


def strip_scales(trs: TRS, h: Hierarchy) -> None:
    """Scales to 1, each translation moved by its parent's world scale (worlds' positions and
    rotations stay; module doc)."""
    world_scale = np.ones(trs.scale.shape)
    for k, node in enumerate(h.nodes):
        if node.parent >= 0:
            trs.translation[:, k] *= world_scale[:, node.parent]
            world_scale[:, k] = world_scale[:, node.parent] * trs.scale[:, k]
        else:
            world_scale[:, k] = trs.scale[:, k]
    trs.scale[:] = 1.0


def continuous(rotations: np.ndarray) -> np.ndarray:
    """Quaternions (T, nodes, 4) with each frame's sign chosen nearest the previous frame's,
    so that glTF's linear (slerp) interpolation never takes the long way round."""
    out = rotations.copy()
    for f in range(1, len(out)):
        flip = np.einsum("ij,ij->i", out[f], out[f - 1]) < 0
        out[f, flip] *= -1
    return out
