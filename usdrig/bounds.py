"""Extents that hold what they bound: corners stored as float3, rounded outward.

USD extents are float3; rounding a float64 corner to the nearest float could cut a point
that lies exactly on the box (a foot on the ground, a mesh's extreme point) out of it.
"""
from __future__ import annotations

import numpy as np
from pxr import Gf, Vt


def corners(points: np.ndarray, axis=-2) -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper corners (float32, rounded outward) over `axis` of a points array."""
    points = np.asarray(points, float)
    lo, hi = points.min(axis=axis), points.max(axis=axis)
    lo32, hi32 = lo.astype(np.float32), hi.astype(np.float32)
    lo32 = np.where(lo32 > lo, np.nextafter(lo32, np.float32(-np.inf)), lo32)
    hi32 = np.where(hi32 < hi, np.nextafter(hi32, np.float32(np.inf)), hi32)
    return lo32, hi32


def extent(points: np.ndarray) -> Vt.Vec3fArray:
    """The extent attribute value of a (n, 3) points array."""
    lo, hi = corners(points)
    return Vt.Vec3fArray([Gf.Vec3f(*map(float, lo)), Gf.Vec3f(*map(float, hi))])
