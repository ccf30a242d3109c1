"""Rotation maths in numpy over leading axes (row-vector 4x4, as USD): for work done once,
at load, in match and in tests; the per-frame maths is compiled (linalg.py, frame_*.py, vm.py)."""
from __future__ import annotations

import numpy as np


def axis_rotation(axis: int, degrees: np.ndarray) -> np.ndarray:
    """(..., 3, 3) row-vector rotations about X (0), Y (1) or Z (2)."""
    a = np.radians(np.asarray(degrees, float))
    c, s = np.cos(a), np.sin(a)
    out = np.zeros(a.shape + (3, 3))
    i, j = (axis + 1) % 3, (axis + 2) % 3
    out[..., axis, axis] = 1.0
    out[..., i, i] = c
    out[..., i, j] = s
    out[..., j, i] = -s
    out[..., j, j] = c
    return out


def to4(rot: np.ndarray, translation: np.ndarray | None = None) -> np.ndarray:
    out = np.zeros(rot.shape[:-2] + (4, 4))
    out[..., :3, :3] = rot
    out[..., 3, 3] = 1.0
    if translation is not None:
        out[..., 3, :3] = translation
    return out


def quat_from_rows(m: np.ndarray) -> np.ndarray:
    """Quaternions (..., 4) as (x, y, z, w) of row-vector rotation matrices (..., 3, 3).

    Shepperd's method: each quaternion is computed from its largest component, so
    rotations near 180 degrees (where w is near 0) keep their components' signs.
    """
    r = np.swapaxes(m, -1, -2)  # column-vector form
    r00, r11, r22 = r[..., 0, 0], r[..., 1, 1], r[..., 2, 2]
    candidates = np.stack([1.0 + r00 - r11 - r22, 1.0 - r00 + r11 - r22, 1.0 - r00 - r11 + r22,
                           1.0 + r00 + r11 + r22], axis=-1)
    best = np.argmax(candidates, axis=-1)
    q = np.empty(m.shape[:-2] + (4,))
    for k in range(4):
        sel = best == k
        if not np.any(sel):
            continue
        rs = r[sel]
        t = np.sqrt(np.maximum(candidates[sel][:, k], 1e-300)) * 2.0  # 4 * |component|
        if k == 0:
            qk = [t / 4, (rs[:, 0, 1] + rs[:, 1, 0]) / t, (rs[:, 0, 2] + rs[:, 2, 0]) / t, (rs[:, 2, 1] - rs[:, 1, 2]) / t]
        elif k == 1:
            qk = [(rs[:, 0, 1] + rs[:, 1, 0]) / t, t / 4, (rs[:, 1, 2] + rs[:, 2, 1]) / t, (rs[:, 0, 2] - rs[:, 2, 0]) / t]
        elif k == 2:
            qk = [(rs[:, 0, 2] + rs[:, 2, 0]) / t, (rs[:, 1, 2] + rs[:, 2, 1]) / t, t / 4, (rs[:, 1, 0] - rs[:, 0, 1]) / t]
        else:
            qk = [(rs[:, 2, 1] - rs[:, 1, 2]) / t, (rs[:, 0, 2] - rs[:, 2, 0]) / t, (rs[:, 1, 0] - rs[:, 0, 1]) / t, t / 4]
        q[sel] = np.stack(qk, axis=-1)
    q = np.where(q[..., 3:4] < 0, -q, q)  # w >= 0
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def rows_from_quat(q: np.ndarray) -> np.ndarray:
    x, y, z, w = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    r = np.empty(q.shape[:-1] + (3, 3))
    r[..., 0, 0] = 1 - 2 * (y * y + z * z)
    r[..., 0, 1] = 2 * (x * y - z * w)
    r[..., 0, 2] = 2 * (x * z + y * w)
    r[..., 1, 0] = 2 * (x * y + z * w)
    r[..., 1, 1] = 1 - 2 * (x * x + z * z)
    r[..., 1, 2] = 2 * (y * z - x * w)
    r[..., 2, 0] = 2 * (x * z - y * w)
    r[..., 2, 1] = 2 * (y * z + x * w)
    r[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return np.swapaxes(r, -1, -2)


def slerp(q0: np.ndarray, q1: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Spherical interpolation (..., 4) with t broadcast over the leading axes."""
    t = np.asarray(t, float)[..., None]
    dot = np.sum(q0 * q1, axis=-1, keepdims=True)
    q1 = np.where(dot < 0, -q1, q1)
    dot = np.abs(dot)
    theta = np.arccos(np.clip(dot, -1.0, 1.0))
    sin = np.sin(theta)
    small = sin < 1e-9
    a = np.where(small, 1.0 - t, np.sin((1.0 - t) * theta) / np.where(small, 1.0, sin))
    b = np.where(small, t, np.sin(t * theta) / np.where(small, 1.0, sin))
    out = a * q0 + b * q1
    return out / np.linalg.norm(out, axis=-1, keepdims=True)


def decompose(m: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(uniform scale (...), rotation rows (..., 3, 3), translation (..., 3)) of rigid+scale matrices."""
    rot = m[..., :3, :3]
    scale = np.linalg.norm(rot[..., 0, :], axis=-1)
    return scale, rot / scale[..., None, None], m[..., 3, :3]


def blend_local(current: np.ndarray, target: np.ndarray, weight: np.ndarray) -> np.ndarray:
    """Blend two joint locals as the evaluator's joint operators do (frame_joints.blend_local):
    translation and scale linearly, rotation by slerp, and a partial blend's scale rounded
    to the nearest half float (the grid a SkelAnimation stores)."""
    w = np.clip(np.asarray(weight, float), 0.0, 1.0)
    if np.all(w >= 1.0):
        return target
    if np.all(w <= 0.0):
        return current
    s0, r0, t0 = decompose(current)
    s1, r1, t1 = decompose(target)
    q = slerp(quat_from_rows(r0), quat_from_rows(r1), w)
    s = s0 + (s1 - s0) * w
    s = np.where((w > 0.0) & (w < 1.0), s.astype(np.float16).astype(float), s)
    t = t0 + (t1 - t0) * w[..., None]
    return to4(rows_from_quat(q) * s[..., None, None], t)


def unit(v: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.where(n < 1e-300, 1.0, n)


def degenerate(m: np.ndarray) -> np.ndarray:
    """(..., 4, 4) -> (...) True where a transform is not finite or its 3x3 part is singular
    (scaled to zero): nothing placed by it has a defined world, and it cannot be inverted."""
    m = np.asarray(m, float)
    finite = np.isfinite(m).all(axis=(-1, -2))
    with np.errstate(all="ignore"):  # a huge but finite matrix overflows its determinant: not singular
        det = np.linalg.det(np.where(finite[..., None, None], m, 0.0)[..., :3, :3])
    return ~finite | (np.abs(det) < 1e-12)
