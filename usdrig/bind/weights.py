"""Automatic weights: bone heat diffusion (Baran & Popovic 2007) on a robust Laplacian.

Each point is heated by its source bone (sources.py) with heat H = c / d^2 (c = HEAT); the
weights of all joints solve (L + M H) W = M H P, with L and M the robust cotangent Laplacian
and mass matrix of `robust_laplacian` (intrinsic Delaunay over a tufted cover:
non-manifold and multi-piece meshes work) and P each point's source indicator.

A point takes weight only from joints within REACH of its own source along the skeleton
(twist pieces counted as their bone): heat that crosses a long belly or a neck from a far
bone is a trace of diffusion, not an influence. So each joint is solved only on the points
whose source is that near it, with weight 0 beyond (a Dirichlet boundary, so the weight
fades to 0 there rather than being cut), and a bone's twist pieces share its domain: one
sparse factorisation per domain (CHOLMOD when scikit-sparse is installed, else scipy's
SuperLU in symmetric mode with a minimum degree ordering), a domain almost inside a larger
one solved in that one, the factorisations side by side in threads (SuperLU releases the
GIL; USDRIG_THREADS=1 keeps it to one). The many small domains (a finger's, a toe's) cost
little; solving every joint on the whole mesh cost 75 solves of the largest factorisation.
"""
from __future__ import annotations

import functools

import numpy as np

from .threads import each

HEAT = 4.0  # c in H = c / d^2: Baran & Popovic use 1; larger keeps weights nearer their bone
REACH = 2  # the farthest joint (in joints along the skeleton) a point takes weight from
SHARE = 0.9  # a domain this much inside a factored one, and as large, is solved in it


def laplacian(points: np.ndarray, faces: np.ndarray):
    import robust_laplacian

    return robust_laplacian.mesh_laplacian(points, faces)


@functools.cache
def _cholmod():
    """scikit-sparse's CHOLMOD Cholesky, or None where it is not installed: looked up once
    (a failed import searches the whole path again, and a bind factors dozens of domains)."""
    try:
        from sksparse.cholmod import cholesky
    except ImportError:
        return None
    return cholesky


def factorize(matrix):
    """A solver of a symmetric positive definite sparse matrix, and its name: CHOLMOD where
    scikit-sparse is installed, else SuperLU."""
    cholesky = _cholmod()
    if cholesky is not None:
        return cholesky(matrix.tocsc()), "CHOLMOD (scikit-sparse)"
    from scipy.sparse.linalg import splu

    # panels of 4 columns: 15 % less time than SuperLU's default on the largest domain of 150k
    # points (0.72 s against 0.85), the same factors to rounding
    lu = splu(matrix.tocsc(), permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0, panel_size=4,
              options={"SymmetricMode": True})
    return lu.solve, "SuperLU (scipy)"


def heat_weights(points: np.ndarray, faces: np.ndarray, column: np.ndarray, distance: np.ndarray,
                 groups: np.ndarray, near: np.ndarray, free: np.ndarray) -> tuple[np.ndarray, str]:
    """(n, columns) weights of the `free` points (the others stay 0) heated by source
    `column` at `distance`. Column k is solved on the free points whose source is `near`
    (a (columns, columns) bool matrix) its group `groups[k]` (the column of the bone a twist
    piece splits, itself otherwise), and is 0 beyond (see the module's docstring)."""
    import scipy.sparse as sp

    n, count = len(points), len(groups)
    size = float(np.ptp(points, axis=0).max()) or 1.0
    L, M = laplacian(points, faces)
    d = np.maximum(distance, 1e-3 * size)
    heat = np.asarray(M.diagonal()) * HEAT / d ** 2
    A = (L + sp.diags(heat)).tocsr()
    weights = np.zeros((n, count))
    solver = "none"
    domains = {}
    for g in np.unique(groups):
        if np.any(np.isin(column, np.nonzero(groups == g)[0]) & free):
            domains[int(g)] = free & near[g][column]
    # a domain almost all inside a larger one (the jaw's in the head's) is solved in that one
    # and cut back to its own points: one factorisation for both
    hosts: list[np.ndarray] = []
    guests: list[list[int]] = []
    for g in sorted(domains, key=lambda g: (-int(domains[g].sum()), g)):
        size = int(domains[g].sum())
        at = next((h for h, mask in enumerate(hosts) if SHARE * mask.sum() <= size and
                   np.count_nonzero(mask & domains[g]) >= SHARE * size), None)
        if at is None:
            hosts.append(domains[g])
            guests.append([])
            at = len(hosts) - 1
        guests[at].append(g)

    def run(h: int) -> str:  # one factorisation and its groups' columns (no two hosts share a column)
        rows = np.nonzero(hosts[h])[0]
        solve, name = factorize(A[rows][:, rows])
        sources, hot = column[rows], heat[rows]
        for g in guests[h]:
            keep = domains[g][rows]
            for k in np.nonzero(groups == g)[0]:
                rhs = np.where(sources == k, hot, 0.0)
                if rhs.any():
                    weights[rows, k] = np.where(keep, solve(rhs), 0.0)
        return name

    names = each(run, range(len(hosts)))  # SuperLU lets go of the GIL: side by side, the largest first
    solver = names[0] if names else solver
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


def strongest(weights: np.ndarray, count: int) -> np.ndarray:
    """(n, count) each row's columns by weight, strongest first, a tie to the lower column:
    the first `count` of a stable argsort of -weights, found by `count` passes of argmax
    (which takes the first of equal maxima) instead of sorting every row (at 150k points and
    75 columns the sort was a tenth of the bind). Each pass hides its picks at -inf in
    `weights` itself (a copy costs more than the passes), put back before returning; a
    matrix with NaN or -inf (which argmax would rank otherwise) is sorted as before."""
    if count >= weights.shape[1] or not weights.min(initial=np.inf) > -np.inf:
        return np.argsort(-weights, axis=1, kind="stable")[:, :count]
    rows = np.arange(len(weights))
    order = np.empty((len(weights), count), np.intp)
    hidden = []
    try:
        for k in range(count):
            order[:, k] = np.argmax(weights, axis=1)
            hidden.append(weights[rows, order[:, k]])
            weights[rows, order[:, k]] = -np.inf
    finally:
        for k, values in enumerate(hidden):
            weights[rows, order[:, k]] = values
    return order


def limit(weights: np.ndarray, fallback: np.ndarray, count: int) -> tuple[np.ndarray, np.ndarray]:
    """The `count` strongest influences per point, normalised; never an empty point (one
    with no weight takes its `fallback` column whole)."""
    count = min(count, weights.shape[1])
    order = strongest(weights, count)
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
