"""Mesh input for binding: world-space triangles in the rig's units, coincident points merged.

Seam-split meshes (a point per UV island) and triangle soups (a point per corner) are
merged first, so the Laplacian sees one connected surface where the artist made one.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pxr import Usd, UsdGeom

from ..errors import UsdrigError
from ..layers import Conventions


@dataclass
class MeshData:
    prim_path: str  # the mesh prim inside its file
    points: np.ndarray  # (n, 3) original points, in rig space and units
    merged: np.ndarray  # (k, 3) unique positions
    inverse: np.ndarray  # (n,) index of each original point in merged
    faces: np.ndarray  # (f, 3) triangles over merged
    bind_matrix: np.ndarray  # the mesh prim's world transform in rig space (geomBindTransform)
    conversion: np.ndarray  # mesh stage -> rig stage (units and up axis), 4x4 row vectors


def find_mesh(stage: Usd.Stage, file: str) -> Usd.Prim:
    meshes = [p for p in stage.Traverse() if p.IsA(UsdGeom.Mesh)]
    if not meshes:
        raise UsdrigError(f"{file}: no Mesh to bind")
    if len(meshes) > 1:
        raise UsdrigError(f"{file}: {len(meshes)} meshes; bind takes one (combine them or pick a file with one)")
    return meshes[0]


def read_mesh(stage: Usd.Stage, file: str, rig_conv: Conventions) -> MeshData:
    prim = find_mesh(stage, file)
    mesh = UsdGeom.Mesh(prim)
    points = np.array(mesh.GetPointsAttr().Get() or [], float)
    counts = np.array(mesh.GetFaceVertexCountsAttr().Get() or [], int)
    indices = np.array(mesh.GetFaceVertexIndicesAttr().Get() or [], int)
    if len(points) == 0 or len(counts) == 0:
        raise UsdrigError(f"{file}:{prim.GetPath()}: mesh has no points or faces")
    if not np.all(np.isfinite(points)):
        raise UsdrigError(f"{file}:{prim.GetPath()}: mesh points are not finite")
    if counts.sum() != len(indices) or indices.min() < 0 or indices.max() >= len(points):
        raise UsdrigError(f"{file}:{prim.GetPath()}: faceVertexCounts/Indices do not match the points")
    mesh_conv = Conventions.of_stage(stage)
    # mesh stage -> canonical metres -> rig stage
    to_rig = rig_conv.canonical_to_stage @ mesh_conv.canonical_to_stage.T * (
        mesh_conv.meters_per_unit / rig_conv.meters_per_unit)
    world = np.array(UsdGeom.Xformable(prim).ComputeLocalToWorldTransform(Usd.TimeCode.Default()), float)
    convert = np.eye(4)
    convert[:3, :3] = to_rig.T
    bind_matrix = world @ convert
    rig_points = (np.concatenate([points, np.ones((len(points), 1))], axis=1) @ bind_matrix)[:, :3]
    size = float(np.ptp(rig_points, axis=0).max()) or 1.0
    keys = np.round(rig_points / (size * 1e-6)).astype(np.int64)
    _, first, inverse = np.unique(keys, axis=0, return_index=True, return_inverse=True)
    merged = rig_points[first]
    tris = []
    start = 0
    for n in counts:  # fan triangulation
        face = inverse[indices[start:start + n]]
        for k in range(1, n - 1):
            tris.append((face[0], face[k], face[k + 1]))
        start += n
    faces = np.array(tris, dtype=np.int64)
    faces = faces[(faces[:, 0] != faces[:, 1]) & (faces[:, 1] != faces[:, 2]) & (faces[:, 0] != faces[:, 2])]
    if len(faces) == 0:
        raise UsdrigError(f"{file}:{prim.GetPath()}: mesh has no non-degenerate triangles")
    return MeshData(str(prim.GetPath()), rig_points, merged, inverse.reshape(-1), faces, bind_matrix, convert)
