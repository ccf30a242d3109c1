"""Automatic weights: bone heat diffusion (Baran & Popovic 2007) on a robust Laplacian.

Each point is heated by its source bone (sources.py) with heat H = c / d^2 (c = HEAT); the
weights of all joints solve (L + M H) W = M H P, with L and M the robust cotangent Laplacian
and mass matrix of `robust_laplacian` (intrinsic Delaunay over a tufted cover:
non-manifold and multi-piece meshes work) and P each point's source indicator.

Solved where it matters: away from where two sources meet, a joint's weight is its
indicator to within exp(-sqrt(c) g / d) (g the distance along the surface to the nearest
point of another source, d the distance to the bone: the heat's screening length is
d / sqrt(c)). So the points farther than BAND d from every such border keep their
source's indicator (exp(-6) = 0.25 % for BAND = 3), and the rest, the bands about the
borders (a ring at each joint, more where bones crowd: the hands), are solved as
separate pieces with the fixed points as their boundary, each for the few joints that
meet there. One sparse factorisation per piece (CHOLMOD when scikit-sparse is installed,
scipy's SuperLU otherwise, symmetric mode and a minimum degree ordering) serves its joints.
"""
from __future__ import annotations

import numpy as np

HEAT = 4.0  # c in H = c / d^2: Baran & Popovic use 1; larger keeps weights nearer their bone
REACH = 2  # the farthest joint (in joints along the skeleton) a point takes weight from


def laplacian(points: np.ndarray, faces: np.ndarray):
    import robust_laplacian

    return robust_laplacian.mesh_laplacian(points, faces)


def factorize(matrix):
    """A solver of a symmetric positive definite sparse matrix, and its name."""
    try:
        from sksparse.cholmod import cholesky

        return cholesky(matrix.tocsc()), "CHOLMOD (scikit-sparse)"
    except ImportError:
        from scipy.sparse.linalg import splu

        lu = splu(matrix.tocsc(), permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                  options={"SymmetricMode": True})
        return lu.solve, "SuperLU (scipy)"


def heat_weights(points: np.ndarray, faces: np.ndarray, column: np.ndarray, distance: np.ndarray,
                 groups: np.ndarray, near: np.ndarray, free: np.ndarray) -> tuple[np.ndarray, str]:
    """(n, columns) weights of the `free` points (the others stay 0) heated by source
    `column` at `distance`. Column k is solved on the free points whose source is `near`
    (a (columns, columns) bool matrix) its group `groups[k]` (the column of the bone a twist
    piece splits, itself otherwise), and is 0 beyond: one factorisation per group."""
    import scipy.sparse as sp

    n, count = len(points), len(groups)
    size = float(np.ptp(points, axis=0).max()) or 1.0
    L, M = laplacian(points, faces)
    d = np.maximum(distance, 1e-3 * size)
    heat = np.asarray(M.diagonal()) * HEAT / d ** 2
    A = (L + sp.diags(heat)).tocsr()
    weights = np.zeros((n, count))
    solver = "none"
    for g in np.unique(groups):
        members = np.nonzero(groups == g)[0]
        if not np.any(np.isin(column, members) & free):
            continue
        domain = np.nonzero(free & near[g][column])[0]
        solve, solver = factorize(A[domain][:, domain])
        for k in members:
            rhs = np.where(column[domain] == k, heat[domain], 0.0)
            if rhs.any():
                weights[domain, k] = solve(rhs)
    np.maximum(weights, 0.0, out=weights)
    return weights, solver


def keep_sides(weights: np.ndarray, column_sides: np.ndarray, lateral: np.ndarray, band: float) -> np.ndarray:
    """No weight from the other side's joints beyond `band` of the mirror plane, fading
    across the band (at the plane both sides may blend); `lateral`: (n,) signed distance
    to the plane, + left. Changes `weights` in place."""
    for side in (1, -1):
        sided = np.nonzero(column_sides == side)[0]
        factor = np.clip(1.0 + side * lateral / max(band, 1e-300), 0.0, 1.0)
        rows = np.nonzero(factor < 1.0)[0]
        weights[np.ix_(rows, sided)] *= factor[rows, None]
    return weights


def limit(weights: np.ndarray, fallback: np.ndarray, count: int) -> tuple[np.ndarray, np.ndarray]:
    """The `count` strongest influences per point, normalised; never an empty point (one
    with no weight takes its `fallback` column whole)."""
    count = min(count, weights.shape[1])
    order = np.argsort(-weights, axis=1, kind="stable")[:, :count]
    values = np.take_along_axis(weights, order, axis=1)
    empty = values.sum(axis=1) <= 1e-12
    if np.any(empty):
        order[empty, 0] = fallback[empty]
        values[empty] = 0.0
        values[empty, 0] = 1.0
        if count > 1:  # the other slots: any other columns, at weight 0
            spare = np.argsort(np.arange(weights.shape[1])[None, :] == fallback[empty, None], axis=1,
                               kind="stable")[:, :count - 1]
            order[empty, 1:] = spare
    values = values / values.sum(axis=1, keepdims=True)
    # sort by joint index within each point for a stable, diff-friendly layout
    by_joint = np.argsort(order, axis=1, kind="stable")
    return np.take_along_axis(order, by_joint, axis=1), np.take_along_axis(values, by_joint, axis=1)
