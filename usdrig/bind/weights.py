"""Automatic weights: bone heat diffusion (Baran & Popovic 2007) on a robust Laplacian.

Each vertex is heated by its nearest *visible* bone (the segment from the vertex to the
bone's closest point does not pass through the mesh; an Embree ray cast through trimesh),
with heat H = c / d^2 (c = HEAT); the weights of all bones then solve one sparse system,
(L + M H) W = M H P, with L and M the robust cotangent Laplacian and mass matrix of
`robust_laplacian` (intrinsic Delaunay over a tufted cover: non-manifold and multi-piece
meshes work). The matrix is factorised once (CHOLMOD when scikit-sparse is installed,
scipy's SuperLU otherwise) and solved for every bone. Every piece of a multi-piece mesh
is heated by its own nearest bones, so no vertex is left without weight.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .bones import closest_points

CANDIDATES = 4  # nearest bones tried for visibility, per vertex
HEAT = 4.0  # c in H = c / d^2: Baran & Popovic use 1; larger keeps weights nearer their bone
CHUNK = 20000


@dataclass
class Weights:
    weights: np.ndarray  # (k, b) over merged vertices
    nearest: np.ndarray  # (k,) index of each vertex's nearest visible bone
    visible: np.ndarray  # (k,) whether that bone was visible
    solver: str
    visibility: str


def nearest_bones(points: np.ndarray, segs: np.ndarray, faces: np.ndarray, size: float):
    """Each vertex's nearest visible bone (falls back to the nearest one), and its distance."""
    n = len(points)
    order = np.empty((n, min(CANDIDATES, len(segs))), int)
    dist = np.empty_like(order, dtype=float)
    targets = np.empty(order.shape + (3,))
    for s in range(0, n, CHUNK):
        d, c = closest_points(points[s:s + CHUNK], segs)
        o = np.argsort(d, axis=1)[:, :order.shape[1]]
        order[s:s + CHUNK] = o
        dist[s:s + CHUNK] = np.take_along_axis(d, o, axis=1)
        targets[s:s + CHUNK] = np.take_along_axis(c, o[..., None], axis=1)
    visible, how = _visibility(points, faces, targets, dist, size)
    first_visible = np.where(visible.any(axis=1), visible.argmax(axis=1), 0)
    rows = np.arange(n)
    return order[rows, first_visible], dist[rows, first_visible], visible[rows, first_visible], how


def _visibility(points, faces, targets, dist, size):
    try:
        import trimesh
        from trimesh.ray.ray_pyembree import RayMeshIntersector
    except ImportError:  # no ray caster: every bone counts as visible (nearest bone)
        return np.ones(dist.shape, bool), "none (trimesh/embreex not installed)"
    mesh = trimesh.Trimesh(points, faces, process=False)
    caster = RayMeshIntersector(mesh)
    eps = 1e-4 * size
    n, c = dist.shape
    origins = np.repeat(points, c, axis=0)
    direction = (targets - points[:, None, :]).reshape(-1, 3)
    length = dist.reshape(-1)
    ok = length > eps
    unit = np.zeros_like(direction)
    unit[ok] = direction[ok] / length[ok, None]
    visible = np.ones(n * c, bool)
    idx = np.nonzero(ok)[0]
    if len(idx):
        start = origins[idx] + unit[idx] * eps
        locations, rays, _ = caster.intersects_location(start, unit[idx], multiple_hits=False)
        hit_dist = np.linalg.norm(locations - start[rays], axis=1)
        blocked = rays[hit_dist < length[idx][rays] - 2 * eps]
        visible[idx[blocked]] = False
    return visible.reshape(n, c), "embree ray casts (trimesh)"


def _factorize(matrix):
    try:
        from sksparse.cholmod import cholesky

        factor = cholesky(matrix.tocsc())
        return factor, "CHOLMOD (scikit-sparse)"
    except ImportError:
        from scipy.sparse.linalg import splu

        lu = splu(matrix.tocsc())
        return lu.solve, "SuperLU (scipy)"


def laplacian(points: np.ndarray, faces: np.ndarray):
    import robust_laplacian

    return robust_laplacian.mesh_laplacian(points, faces)


def heat_weights(points: np.ndarray, faces: np.ndarray, segs: np.ndarray, progress=None,
                 heat_strength: float = HEAT) -> Weights:
    import scipy.sparse as sp

    size = float(np.ptp(points, axis=0).max()) or 1.0
    nearest, dist, visible, how = nearest_bones(points, segs, faces, size)
    L, M = laplacian(points, faces)
    d = np.maximum(dist, 1e-3 * size)
    heat = heat_strength / d ** 2
    mass = np.asarray(M.diagonal())
    A = (L + sp.diags(mass * heat)).tocsc()
    solve, solver = _factorize(A)
    n, b = len(points), len(segs)
    weights = np.zeros((n, b))
    rhs_scale = mass * heat
    for k in range(b):
        rhs = np.where(nearest == k, rhs_scale, 0.0)
        if rhs.any():
            weights[:, k] = solve(rhs)
        if progress is not None:
            progress(k + 1, b)
    return Weights(np.clip(weights, 0.0, None), nearest, visible, solver, how)


def limit(weights: np.ndarray, nearest: np.ndarray, count: int) -> tuple[np.ndarray, np.ndarray]:
    """The `count` strongest influences per vertex, normalised; never an empty vertex."""
    count = min(count, weights.shape[1])
    order = np.argsort(-weights, axis=1, kind="stable")[:, :count]
    values = np.take_along_axis(weights, order, axis=1)
    empty = values.sum(axis=1) <= 1e-12
    if np.any(empty):
        order[empty, 0] = nearest[empty]
        values[empty] = 0.0
        values[empty, 0] = 1.0
    values = values / values.sum(axis=1, keepdims=True)
    # sort by joint index within each vertex for a stable, diff-friendly layout
    by_joint = np.argsort(order, axis=1, kind="stable")
    return np.take_along_axis(order, by_joint, axis=1), np.take_along_axis(values, by_joint, axis=1)
