"""Small matrix helpers shared by the rig builder and the evaluator (row-vector 4x4)."""
from __future__ import annotations

import numpy as np

MIRROR4 = np.diag([-1.0, 1.0, 1.0, 1.0])


def unit(v) -> np.ndarray:
    v = np.asarray(v, float)
    return v / np.linalg.norm(v)


def cross3(a, b) -> np.ndarray:
    """a x b of two 3-vectors, as np.cross computes it (same products and differences, so the
    same bits) without its axis handling, which cost ~50 us a call in the rig build."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]], float)


def compose(rotation_rows: np.ndarray, position) -> np.ndarray:
    m = np.eye(4)
    m[:3, :3] = rotation_rows
    m[3, :3] = position
    return m


def aim_frame(position, y_axis, z_hint) -> np.ndarray:
    """Rows X, Y, Z: +Y along y_axis, +Z toward z_hint (orthogonalised), X = Y x Z."""
    y = unit(y_axis)
    z = np.asarray(z_hint, float) - np.dot(z_hint, y) * y
    z = unit(z)
    x = cross3(y, z)
    return compose(np.array([x, y, z]), position)


def mirrored_rest(rest: np.ndarray, side: str) -> np.ndarray:
    """Right-side control placements: a frame built from mirrored data has X_R = -M X_L;
    negating its X row makes it the exact mirror image (M X_L, M Y_L, M Z_L): a reflection,
    so equal control values on both sides give mirror-symmetric motion."""
    if side != "R":
        return rest
    out = rest.copy()
    out[0, :3] *= -1.0
    return out
