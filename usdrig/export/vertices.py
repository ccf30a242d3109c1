"""glTF vertices from a USD mesh: one per distinct (point, normal, uv) of the face corners.

glTF has one index per vertex for every attribute, USD a point index per corner plus
per-corner (faceVarying) or per-face (uniform) primvars. Where no attribute varies per
corner, the vertices are the mesh's points, in their order (every point kept); otherwise
each distinct combination becomes a vertex, in the order of its first corner.
"""
from __future__ import annotations

import numpy as np

from .character import Mesh


def _per_corner(attribute, mesh: Mesh) -> np.ndarray | None:
    if attribute is None:
        return None
    interpolation, values = attribute
    if interpolation == "vertex":
        return values[mesh.corners]
    if interpolation == "uniform":
        return values[mesh.faces]
    if interpolation == "constant":
        return np.repeat(values[:1], len(mesh.corners), axis=0)
    return values  # faceVarying


def vertices(mesh: Mesh) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None, np.ndarray]:
    """(point of each vertex, normals, uvs, (t, 3) vertex triangles)."""
    attributes = [a for a in (mesh.normals, mesh.uvs) if a is not None]
    if all(a[0] in ("vertex", "constant") for a in attributes):
        def per_point(attribute):
            if attribute is None:
                return None
            return attribute[1] if attribute[0] == "vertex" else np.repeat(attribute[1][:1], len(mesh.points), 0)

        return np.arange(len(mesh.points)), per_point(mesh.normals), per_point(mesh.uvs), \
            mesh.corners[mesh.triangles]
    normals, uvs = _per_corner(mesh.normals, mesh), _per_corner(mesh.uvs, mesh)
    used = np.unique(mesh.triangles)  # corners of faces that are drawn
    keys = np.concatenate([mesh.corners[used, None].astype(float)] +
                          [a[used] for a in (normals, uvs) if a is not None], axis=1)
    _, first, inverse = np.unique(keys, axis=0, return_index=True, return_inverse=True)
    order = np.argsort(first, kind="stable")  # vertices in the order of their first corner
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    vertex_of_corner = np.full(len(mesh.corners), -1)
    vertex_of_corner[used] = rank[inverse.reshape(-1)]
    corners = used[first[order]]
    return mesh.corners[corners], None if normals is None else normals[corners], \
        None if uvs is None else uvs[corners], vertex_of_corner[mesh.triangles]
