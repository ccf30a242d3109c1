"""Mesh input for binding: every Mesh prim of the files, as world-space triangles in the
rig's units, coincident points merged.

Seam-split meshes (a point per UV island) and triangle soups (a point per corner) are
merged first, so the Laplacian sees one connected surface where the artist made one.
Points are merged within a mesh only: two meshes that touch stay two pieces.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pxr import Usd, UsdGeom

from ..errors import UsdrigError
from ..layers import Conventions


@dataclass
class MeshData:
    file: str  # the file the mesh was read from, as given
    prim_path: str  # the mesh prim inside its file
    points: np.ndarray  # (n, 3) original points, in rig space and units
    merged: np.ndarray  # (k, 3) unique positions
    inverse: np.ndarray  # (n,) index of each original point in merged
    faces: np.ndarray  # (f, 3) triangles over merged
    bind_matrix: np.ndarray  # the mesh prim's world transform in rig space (geomBindTransform)
    conversion: np.ndarray  # mesh stage -> rig stage (units and up axis), 4x4 row vectors


def find_meshes(stage: Usd.Stage, file: str) -> list[Usd.Prim]:
    """Every Mesh prim of the stage (active, defined), in namespace order."""
    meshes = [p for p in stage.Traverse() if p.IsA(UsdGeom.Mesh)]
    if not meshes:
        raise UsdrigError(f"{file}: no Mesh to bind")
    return meshes


def mesh_arrays(prim: Usd.Prim, file: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A Mesh's points (n, 3), face vertex counts and indices, checked (bind and render read
    meshes from anywhere): finite points, counts that are not negative and add up to the
    indices, indices within the points."""
    mesh = UsdGeom.Mesh(prim)
    where = f"{file}:{prim.GetPath()}"
    points = np.array(mesh.GetPointsAttr().Get() or [], float).reshape(-1, 3)
    counts = np.array(mesh.GetFaceVertexCountsAttr().Get() or [], np.int64)
    indices = np.array(mesh.GetFaceVertexIndicesAttr().Get() or [], np.int64)
    if not np.all(np.isfinite(points)):
        raise UsdrigError(f"{where}: mesh points are not finite")
    if len(counts) and counts.min() < 0:
        raise UsdrigError(f"{where}: faceVertexCounts has a negative count ({int(counts.min())})")
    if counts.sum() != len(indices) or (len(indices) and (indices.min() < 0 or indices.max() >= len(points))):
        raise UsdrigError(f"{where}: faceVertexCounts/Indices do not match the points")
    return points, counts, indices


def fan_triangles(counts: np.ndarray, indices: np.ndarray) -> np.ndarray:
    """(k, 3) point indices: each face fanned from its first vertex, faces in order; a face
    of one or two vertices (a point, a line) gives none."""
    fans = np.maximum(counts - 2, 0)
    first = np.repeat(np.cumsum(counts) - counts, fans)  # each triangle's face start in indices
    k = np.arange(int(fans.sum())) - np.repeat(np.cumsum(fans) - fans, fans) + 1
    return np.stack([indices[first], indices[first + k], indices[first + k + 1]], axis=1).reshape(-1, 3)


def world_transform(prim: Usd.Prim, file: str) -> np.ndarray:
    """The prim's world transform (row vectors), which must be finite."""
    world = np.array(UsdGeom.Xformable(prim).ComputeLocalToWorldTransform(Usd.TimeCode.Default()), float)
    if not np.all(np.isfinite(world)):
        raise UsdrigError(f"{file}:{prim.GetPath()}: the mesh's world transform is not finite")
    return world


def read_meshes(stage: Usd.Stage, file: str, rig_conv: Conventions) -> list[MeshData]:
    """Every mesh of a file, in namespace order."""
    return [read_mesh(prim, stage, file, rig_conv) for prim in find_meshes(stage, file)]


def read_mesh(prim: Usd.Prim, stage: Usd.Stage, file: str, rig_conv: Conventions) -> MeshData:
    points, counts, indices = mesh_arrays(prim, file)
    if len(points) == 0 or len(counts) == 0:
        raise UsdrigError(f"{file}:{prim.GetPath()}: mesh has no points or faces")
    triangles = fan_triangles(counts, indices)
    if len(triangles) == 0:
        raise UsdrigError(f"{file}:{prim.GetPath()}: mesh has no faces of three or more vertices (only points "
                          f"or lines)")
    mesh_conv = Conventions.of_stage(stage, file)
    world = world_transform(prim, file)
    with np.errstate(all="ignore"):  # overflow is checked below, as one line
        # mesh stage -> canonical metres -> rig stage
        to_rig = rig_conv.canonical_to_stage @ mesh_conv.canonical_to_stage.T * (
            mesh_conv.meters_per_unit / rig_conv.meters_per_unit)
        convert = np.eye(4)
        convert[:3, :3] = to_rig.T
        bind_matrix = world @ convert
        rig_points = (np.concatenate([points, np.ones((len(points), 1))], axis=1) @ bind_matrix)[:, :3]
    if not (np.all(np.isfinite(rig_points)) and np.all(np.isfinite(bind_matrix))):
        raise UsdrigError(f"{file}:{prim.GetPath()}: mesh points are beyond float range in the rig's units")
    size = float(np.ptp(rig_points, axis=0).max()) or 1.0
    keys = np.round(rig_points / (size * 1e-6)).astype(np.int64)
    _, first, inverse = np.unique(keys, axis=0, return_index=True, return_inverse=True)
    merged = rig_points[first]
    faces = inverse.reshape(-1)[triangles]
    faces = faces[(faces[:, 0] != faces[:, 1]) & (faces[:, 1] != faces[:, 2]) & (faces[:, 0] != faces[:, 2])]
    if len(faces) == 0:
        raise UsdrigError(f"{file}:{prim.GetPath()}: mesh has no non-degenerate triangles")
    return MeshData(file, str(prim.GetPath()), rig_points, merged, inverse.reshape(-1), faces, bind_matrix, convert)
