"""Compiled (numba) primitives of the evaluator: 3-vectors as tuples, 4x4 row-vector
matrices written into caller-owned arrays, so the per-frame loop allocates nothing.

Conventions are USD's: points are row vectors, a matrix's translation is row 3, and
`a @ b` applies a first. Quaternions are (x, y, z, w) tuples.
"""
from __future__ import annotations

import math

from .jit import kernel

TINY = 1e-300


@kernel
def add3(a, b):
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


@kernel
def sub3(a, b):
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


@kernel
def scale3(a, s):
    return (a[0] * s, a[1] * s, a[2] * s)


@kernel
def dot3(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@kernel
def cross3(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


@kernel
def norm3(a):
    return math.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2])


@kernel
def unit3(a):
    n = norm3(a)
    if n < TINY:
        n = 1.0
    return (a[0] / n, a[1] / n, a[2] / n)


@kernel
def reject3(v, axis):
    """v without its component along a unit axis."""
    return sub3(v, scale3(axis, dot3(v, axis)))


@kernel
def row3(m, i):
    return (m[i, 0], m[i, 1], m[i, 2])


@kernel
def translation(m):
    return (m[3, 0], m[3, 1], m[3, 2])


@kernel
def clip(x, lo, hi):
    return lo if x < lo else (min(x, hi))


@kernel
def identity(out):
    for i in range(4):
        for j in range(4):
            out[i, j] = 1.0 if i == j else 0.0


@kernel
def copy4(src, out):
    for i in range(4):
        for j in range(4):
            out[i, j] = src[i, j]


@kernel
def mul(a, b, out):
    """out = a @ b; out may be a or b."""
    r00 = a[0, 0] * b[0, 0] + a[0, 1] * b[1, 0] + a[0, 2] * b[2, 0] + a[0, 3] * b[3, 0]
    r01 = a[0, 0] * b[0, 1] + a[0, 1] * b[1, 1] + a[0, 2] * b[2, 1] + a[0, 3] * b[3, 1]
    r02 = a[0, 0] * b[0, 2] + a[0, 1] * b[1, 2] + a[0, 2] * b[2, 2] + a[0, 3] * b[3, 2]
    r03 = a[0, 0] * b[0, 3] + a[0, 1] * b[1, 3] + a[0, 2] * b[2, 3] + a[0, 3] * b[3, 3]
    r10 = a[1, 0] * b[0, 0] + a[1, 1] * b[1, 0] + a[1, 2] * b[2, 0] + a[1, 3] * b[3, 0]
    r11 = a[1, 0] * b[0, 1] + a[1, 1] * b[1, 1] + a[1, 2] * b[2, 1] + a[1, 3] * b[3, 1]
    r12 = a[1, 0] * b[0, 2] + a[1, 1] * b[1, 2] + a[1, 2] * b[2, 2] + a[1, 3] * b[3, 2]
    r13 = a[1, 0] * b[0, 3] + a[1, 1] * b[1, 3] + a[1, 2] * b[2, 3] + a[1, 3] * b[3, 3]
    r20 = a[2, 0] * b[0, 0] + a[2, 1] * b[1, 0] + a[2, 2] * b[2, 0] + a[2, 3] * b[3, 0]
    r21 = a[2, 0] * b[0, 1] + a[2, 1] * b[1, 1] + a[2, 2] * b[2, 1] + a[2, 3] * b[3, 1]
    r22 = a[2, 0] * b[0, 2] + a[2, 1] * b[1, 2] + a[2, 2] * b[2, 2] + a[2, 3] * b[3, 2]
    r23 = a[2, 0] * b[0, 3] + a[2, 1] * b[1, 3] + a[2, 2] * b[2, 3] + a[2, 3] * b[3, 3]
    r30 = a[3, 0] * b[0, 0] + a[3, 1] * b[1, 0] + a[3, 2] * b[2, 0] + a[3, 3] * b[3, 0]
    r31 = a[3, 0] * b[0, 1] + a[3, 1] * b[1, 1] + a[3, 2] * b[2, 1] + a[3, 3] * b[3, 1]
    r32 = a[3, 0] * b[0, 2] + a[3, 1] * b[1, 2] + a[3, 2] * b[2, 2] + a[3, 3] * b[3, 2]
    r33 = a[3, 0] * b[0, 3] + a[3, 1] * b[1, 3] + a[3, 2] * b[2, 3] + a[3, 3] * b[3, 3]
    out[0, 0], out[0, 1], out[0, 2], out[0, 3] = r00, r01, r02, r03
    out[1, 0], out[1, 1], out[1, 2], out[1, 3] = r10, r11, r12, r13
    out[2, 0], out[2, 1], out[2, 2], out[2, 3] = r20, r21, r22, r23
    out[3, 0], out[3, 1], out[3, 2], out[3, 3] = r30, r31, r32, r33


@kernel
def similarity_inverse(m, out):
    """Inverse of rotation times uniform scale plus translation (reflections included);
    out may be m."""
    s2 = m[0, 0] * m[0, 0] + m[0, 1] * m[0, 1] + m[0, 2] * m[0, 2]
    if s2 < TINY:
        s2 = 1.0
    t = translation(m)
    r0, r1, r2 = row3(m, 0), row3(m, 1), row3(m, 2)
    for i in range(3):
        out[i, 0], out[i, 1], out[i, 2], out[i, 3] = r0[i] / s2, r1[i] / s2, r2[i] / s2, 0.0
    for j in range(3):
        out[3, j] = -(t[0] * out[0, j] + t[1] * out[1, j] + t[2] * out[2, j])
    out[3, 3] = 1.0


@kernel
def affine_inverse(m, out):
    """Inverse of any affine matrix (shear and non-uniform scale included)."""
    a, b, c = m[0, 0], m[0, 1], m[0, 2]
    d, e, f = m[1, 0], m[1, 1], m[1, 2]
    g, h, k = m[2, 0], m[2, 1], m[2, 2]
    c00, c01, c02 = e * k - f * h, c * h - b * k, b * f - c * e
    det = a * c00 + d * c01 + g * c02
    if abs(det) < TINY:
        det = TINY
    t = translation(m)
    out[0, 0], out[0, 1], out[0, 2] = c00 / det, c01 / det, c02 / det
    out[1, 0], out[1, 1], out[1, 2] = (f * g - d * k) / det, (a * k - c * g) / det, (c * d - a * f) / det
    out[2, 0], out[2, 1], out[2, 2] = (d * h - e * g) / det, (b * g - a * h) / det, (a * e - b * d) / det
    for j in range(3):
        out[3, j] = -(t[0] * out[0, j] + t[1] * out[1, j] + t[2] * out[2, j])
        out[j, 3] = 0.0
    out[3, 3] = 1.0


@kernel
def rotate_row(v, m, s):
    """Row vector v through m's rotation block divided by the scale s (a direction carried
    from m's rest frame into its current one)."""
    return ((v[0] * m[0, 0] + v[1] * m[1, 0] + v[2] * m[2, 0]) / s,
            (v[0] * m[0, 1] + v[1] * m[1, 1] + v[2] * m[2, 1]) / s,
            (v[0] * m[0, 2] + v[1] * m[1, 2] + v[2] * m[2, 2]) / s)


@kernel
def transform_point(p, m):
    """Row-vector point p through the affine matrix m (rotation block, then translation)."""
    return add3(rotate_row(p, m, 1.0), translation(m))


@kernel
def scale_of(m):
    """Uniform scale of a rotation-times-scale matrix: the length of its first row."""
    return norm3(row3(m, 0))


@kernel
def set_rows(out, x, y, z, s, t):
    """out = rows (x, y, z) times s, translation t."""
    for j in range(3):
        out[0, j] = x[j] * s
        out[1, j] = y[j] * s
        out[2, j] = z[j] * s
        out[3, j] = t[j]
        out[j, 3] = 0.0
    out[3, 3] = 1.0


@kernel
def frame_rows(out, x, y, s, t):
    """Rotation with +Y along y and +X toward x (made orthogonal), Z = X x Y; times s, at t."""
    yu = unit3(y)
    xu = unit3(reject3(x, yu))
    set_rows(out, xu, yu, cross3(xu, yu), s, t)


@kernel
def axis_rotation(out, axis, degrees):
    """Row-vector rotation about X (0), Y (1) or Z (2), identity translation."""
    a = math.radians(degrees)
    c, s = math.cos(a), math.sin(a)
    identity(out)
    i, j = (axis + 1) % 3, (axis + 2) % 3
    out[i, i] = c
    out[i, j] = s
    out[j, i] = -s
    out[j, j] = c


@kernel
def quat_from_rows(m, scale):
    """Quaternion of a row-vector rotation block (divided by scale), w >= 0.

    Shepperd's method: computed from its largest component, so rotations near 180
    degrees keep their components' signs.
    """
    inv = 1.0 / scale
    # column-vector form r = m^T
    r00, r01, r02 = m[0, 0] * inv, m[1, 0] * inv, m[2, 0] * inv
    r10, r11, r12 = m[0, 1] * inv, m[1, 1] * inv, m[2, 1] * inv
    r20, r21, r22 = m[0, 2] * inv, m[1, 2] * inv, m[2, 2] * inv
    c0 = 1.0 + r00 - r11 - r22
    c1 = 1.0 - r00 + r11 - r22
    c2 = 1.0 - r00 - r11 + r22
    c3 = 1.0 + r00 + r11 + r22
    best, top = 0, c0
    if c1 > top:
        best, top = 1, c1
    if c2 > top:
        best, top = 2, c2
    if c3 > top:
        best, top = 3, c3
    t = math.sqrt(max(top, TINY)) * 2.0
    if best == 0:
        x, y, z, w = t / 4, (r01 + r10) / t, (r02 + r20) / t, (r21 - r12) / t
    elif best == 1:
        x, y, z, w = (r01 + r10) / t, t / 4, (r12 + r21) / t, (r02 - r20) / t
    elif best == 2:
        x, y, z, w = (r02 + r20) / t, (r12 + r21) / t, t / 4, (r10 - r01) / t
    else:
        x, y, z, w = (r21 - r12) / t, (r02 - r20) / t, (r10 - r01) / t, t / 4
    if w < 0.0:
        x, y, z, w = -x, -y, -z, -w
    n = math.sqrt(x * x + y * y + z * z + w * w)
    return (x / n, y / n, z / n, w / n)


@kernel
def set_quat(out, q, s, t):
    """out = rotation of unit quaternion q times s, translation t."""
    x, y, z, w = q
    set_rows(out, (1 - 2 * (y * y + z * z), 2 * (x * y + z * w), 2 * (x * z - y * w)),
             (2 * (x * y - z * w), 1 - 2 * (x * x + z * z), 2 * (y * z + x * w)),
             (2 * (x * z + y * w), 2 * (y * z - x * w), 1 - 2 * (x * x + y * y)), s, t)


@kernel
def slerp(q0, q1, t):
    dot = q0[0] * q1[0] + q0[1] * q1[1] + q0[2] * q1[2] + q0[3] * q1[3]
    sign = 1.0
    if dot < 0.0:
        sign, dot = -1.0, -dot
    theta = math.acos(clip(dot, -1.0, 1.0))
    sin = math.sin(theta)
    if sin < 1e-9:
        a, b = 1.0 - t, t
    else:
        a, b = math.sin((1.0 - t) * theta) / sin, math.sin(t * theta) / sin
    b *= sign
    x, y, z, w = a * q0[0] + b * q1[0], a * q0[1] + b * q1[1], a * q0[2] + b * q1[2], a * q0[3] + b * q1[3]
    n = math.sqrt(x * x + y * y + z * z + w * w)
    return (x / n, y / n, z / n, w / n)


@kernel
def blend(current, target, weight, out):
    """out = current blended toward target: translation and scale linearly, rotation by
    slerp. Weight 0 gives current and 1 gives target exactly. out may be current. Two
    mirrored frames (right-side control-rig frames are reflections) blend as minus the
    blend of their negatives, which are rotations: a quaternion of a reflection is no
    rotation at all, and the result would lose its handedness."""
    w = clip(weight, 0.0, 1.0)
    if w >= 1.0:
        copy4(target, out)
        return
    if w <= 0.0:
        copy4(current, out)
        return
    s0, s1 = scale_of(current), scale_of(target)
    if handedness(current) < 0.0 and handedness(target) < 0.0:
        s0, s1 = -s0, -s1  # -M: (-I) commutes with every rotation
    q = slerp(quat_from_rows(current, s0), quat_from_rows(target, s1), w)
    t0, t1 = translation(current), translation(target)
    set_quat(out, q, s0 + (s1 - s0) * w, add3(t0, scale3(sub3(t1, t0), w)))


@kernel
def handedness(m):
    """The sign of the rotation block's determinant: -1 for a reflection (a mirrored frame)."""
    return 1.0 if dot3(cross3(row3(m, 0), row3(m, 1)), row3(m, 2)) >= 0.0 else -1.0


@kernel
def turn3(x, axis, angle):
    """x turned by angle (radians) about a unit axis (Rodrigues)."""
    c, s = math.cos(angle), math.sin(angle)
    k, kk = cross3(axis, x), dot3(axis, x)
    return (x[0] * c + k[0] * s + axis[0] * kk * (1.0 - c), x[1] * c + k[1] * s + axis[1] * kk * (1.0 - c),
            x[2] * c + k[2] * s + axis[2] * kk * (1.0 - c))


@kernel
def turn_rows(out, axis, angle):
    """The rotation rows of out turned by angle about a unit axis (its translation stays)."""
    for r in range(3):
        x = turn3(row3(out, r), axis, angle)
        out[r, 0], out[r, 1], out[r, 2] = x


@kernel
def smallest_turn(u, w):
    """(unit axis, angle in radians) of the smallest rotation taking direction u onto w;
    opposite directions turn by pi about u crossed with the world axis least aligned with
    u; a zero vector gives no turn (angle 0)."""
    uu, ww = unit3(u), unit3(w)
    axis = cross3(uu, ww)
    s, c = norm3(axis), dot3(uu, ww)
    if s > 1e-15:
        return scale3(axis, 1.0 / s), math.atan2(s, c)
    if c >= 0.0 or norm3(u) < TINY or norm3(w) < TINY:
        return (1.0, 0.0, 0.0), 0.0
    least = (1.0, 0.0, 0.0)
    if abs(uu[1]) < abs(uu[0]) and abs(uu[1]) <= abs(uu[2]):
        least = (0.0, 1.0, 0.0)
    elif abs(uu[2]) < abs(uu[0]) and abs(uu[2]) < abs(uu[1]):
        least = (0.0, 0.0, 1.0)
    return unit3(cross3(uu, least)), math.pi
