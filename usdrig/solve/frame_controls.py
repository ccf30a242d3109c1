"""Compiled control side of a frame (schema: UsdrigDrivenKey, UsdrigConstraint, xformOps):
sampling the slots, driven keys, every control-rig Xform's world and its constraint.
"""
from __future__ import annotations

import math

from .frame_joints import world_of
from .jit import kernel
from .linalg import (
    add3,
    affine_inverse,
    axis_rotation,
    blend,
    clip,
    copy4,
    dot3,
    identity,
    mul,
    norm3,
    quat_from_rows,
    row3,
    scale3,
    scale_of,
    set_quat,
    slerp,
    smallest_turn,
    sub3,
    transform_point,
    translation,
    turn_rows,
)
from .program import (
    AIM,
    ORIENT,
    ORIENT_ONLY,
    PARENT,
    POINT,
    ROTATE_X,
    ROTATE_XYZ,
    ROTATE_XZY,
    ROTATE_YXZ,
    ROTATE_YZX,
    ROTATE_Z,
    ROTATE_ZXY,
    ROTATE_ZYX,
    SCALE,
    TRANSFORM,
    TRANSLATE,
)


@kernel
def constant_slots(slots, out):
    for s in range(slots.constant.shape[0]):
        out[s] = slots.constant[s]


@kernel
def _segment(times, a, b, t):
    """lo with times[lo] <= t < times[lo + 1], for times[a] < t < times[b - 1]."""
    lo, hi = a, b - 1
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if times[mid] <= t:
            lo = mid
        else:
            hi = mid
    return lo


@kernel
def sample_slots(slots, t, out):
    """The animated slots at time t (constant ones were written once, constant_slots):
    linear between samples, held outside them; orient values slerp on the shorter arc."""
    for n in range(slots.animated.shape[0]):
        s = slots.animated[n]
        a, b = slots.first[s], slots.first[s + 1]
        if t <= slots.times[a]:
            out[s] = slots.values[a]
        elif t >= slots.times[b - 1]:
            out[s] = slots.values[b - 1]
        else:
            lo = _segment(slots.times, a, b, t)
            t0, t1 = slots.times[lo], slots.times[lo + 1]
            out[s] = slots.values[lo] + (slots.values[lo + 1] - slots.values[lo]) * (t - t0) / (t1 - t0)
    for n in range(slots.quaternions.shape[0]):
        s = slots.quaternions[n]
        a, b = slots.first[s], slots.first[s + 1]
        if t <= slots.times[a] or t >= slots.times[b - 1]:
            continue  # held: the sample itself
        lo = _segment(slots.times, a, b, t)
        w = (t - slots.times[lo]) / (slots.times[lo + 1] - slots.times[lo])
        q = slerp(_sample_quaternion(slots, s, lo - a), _sample_quaternion(slots, s, lo - a + 1), w)
        out[s], out[s + 1], out[s + 2], out[s + 3] = q


@kernel
def _sample_quaternion(slots, s, k):
    """The k-th sample of the orient value in slots s..s+3, made unit length."""
    v, f = slots.values, slots.first
    x, y, z, w = v[f[s] + k], v[f[s + 1] + k], v[f[s + 2] + k], v[f[s + 3] + k]
    n = math.sqrt(x * x + y * y + z * z + w * w)
    return (x / n, y / n, z / n, w / n) if n > 0.0 else (0.0, 0.0, 0.0, 1.0)


@kernel
def driven_key_curve(xs, ys, x):
    """Piecewise linear through the keys, extrapolated with the end segments' slopes."""
    n = xs.shape[0]
    if n == 1:
        return ys[0]
    if x < xs[0]:
        return ys[0] + (x - xs[0]) * (ys[1] - ys[0]) / (xs[1] - xs[0])
    if x > xs[n - 1]:
        return ys[n - 1] + (x - xs[n - 1]) * (ys[n - 1] - ys[n - 2]) / (xs[n - 1] - xs[n - 2])
    i = 0
    while i < n - 2 and x > xs[i + 1]:
        i += 1
    return ys[i] + (ys[i + 1] - ys[i]) * (x - xs[i]) / (xs[i + 1] - xs[i])


@kernel
def apply_driven_keys(keys, slots, values, outputs):
    """All outputs (times each key's influence) from the undriven values first, then added
    to the op attributes' values: keys do not chain."""
    for k in range(keys.driver.shape[0]):
        d = keys.driven[k]
        if slots.first[d] == slots.first[d + 1]:
            values[d] = slots.constant[d]  # undo the last frame's addition
    for k in range(keys.driver.shape[0]):
        a, b = keys.first[k], keys.first[k + 1]
        influence = clip(values[keys.influence[k]], 0.0, 1.0)
        outputs[k] = influence * driven_key_curve(keys.xs[a:b], keys.ys[a:b], values[keys.driver[k]])
    for k in range(keys.driver.shape[0]):
        values[keys.driven[k]] += outputs[k]


@kernel
def op_matrix(kind, v, s, out, tmp):
    """The matrix of one xformOp whose value starts at v[s]."""
    if kind == TRANSLATE:
        identity(out)
        out[3, 0], out[3, 1], out[3, 2] = v[s], v[s + 1], v[s + 2]
    elif kind == SCALE:
        identity(out)
        out[0, 0], out[1, 1], out[2, 2] = v[s], v[s + 1], v[s + 2]
    elif kind <= ROTATE_Z:
        axis_rotation(out, kind - ROTATE_X, v[s])
    elif kind <= ROTATE_ZYX:
        if kind == ROTATE_XYZ:
            a0, a1, a2 = 0, 1, 2
        elif kind == ROTATE_XZY:
            a0, a1, a2 = 0, 2, 1
        elif kind == ROTATE_YXZ:
            a0, a1, a2 = 1, 0, 2
        elif kind == ROTATE_YZX:
            a0, a1, a2 = 1, 2, 0
        elif kind == ROTATE_ZXY:
            a0, a1, a2 = 2, 0, 1
        else:
            a0, a1, a2 = 2, 1, 0
        axis_rotation(out, a0, v[s + a0])  # the first axis applies first (row vectors)
        axis_rotation(tmp, a1, v[s + a1])
        mul(out, tmp, out)
        axis_rotation(tmp, a2, v[s + a2])
        mul(out, tmp, out)
    elif kind == ORIENT:
        n = math.sqrt(v[s] ** 2 + v[s + 1] ** 2 + v[s + 2] ** 2 + v[s + 3] ** 2)
        if n == 0.0:
            n = 1.0
        set_quat(out, (v[s] / n, v[s + 1] / n, v[s + 2] / n, v[s + 3] / n), 1.0, (0.0, 0.0, 0.0))
    elif kind == TRANSFORM:
        for i in range(4):
            for j in range(4):
                out[i, j] = v[s + 4 * i + j]


@kernel
def control_worlds(p, v, worlds, rest, scratch, weights, lo, hi, pose):
    """World of the Xforms lo..hi-1 (rest: channels at identity and constraints off); a
    constraint target that is a joint reads the pose as the operators so far left it."""
    xf = p.xforms
    local, m, tmp = scratch[0], scratch[1], scratch[2]
    for x in range(lo, hi):
        identity(local)
        for k in range(xf.op_first[x], xf.op_first[x + 1]):
            if rest and xf.op_channel[k]:
                continue
            op_matrix(xf.op_kind[k], v, xf.op_slot[k], m, tmp)
            if xf.op_inverse[k]:
                affine_inverse(m, tmp)
                copy4(tmp, m)
            mul(m, local, local)  # op[0] is outermost: local = op[k] * ... * op[0]
        if xf.parent[x] >= 0:
            mul(local, worlds[xf.parent[x]], worlds[x])
        else:
            copy4(local, worlds[x])
        if not rest and xf.constraint[x] >= 0:
            constrain(p.constraints, xf.constraint[x], v, worlds, worlds[x], scratch, weights, pose)


@kernel(inline="always")
def target_world(c, k, worlds, pose):
    """The current world of constraint target k: a control-rig Xform's, or a joint's."""
    j = c.target_joint[k]
    if j < 0:
        return worlds[c.target[k]]
    jt, local, world, valid, stack = pose
    world_of(jt, local, world, valid, stack, j)
    return world[j]


@kernel
def constrain(c, i, v, worlds, out, scratch, weights, pose):
    """Blend the constrained Xform's rest-relative target motions (schema: UsdrigConstraint),
    then blend that over its hierarchy world by the constraint's influence."""
    influence = clip(v[c.influence[i]], 0.0, 1.0)
    if influence <= 0.0:
        return
    result, motion, hierarchy = scratch[3], scratch[4], scratch[10]
    copy4(out, hierarchy)
    a, b = c.first[i], c.first[i + 1]
    total, live, last = 0.0, 0, -1
    for k in range(a, b):
        w = v[c.weight[k]]
        w = clip(1.0 - w if c.inverted[k] else w, 0.0, 1.0) if c.bounded[k] else max(w, 0.0)
        weights[k - a] = w
        if w > 0.0:
            total += w
            live += 1
            last = k
    if c.kind[i] == AIM:
        if live > 0:
            aim_at(c, i, worlds, out, weights, total, pose)
        if influence < 1.0:
            blend(hierarchy, out, influence, out)
        return
    base = scratch[4]
    if c.base[i] >= 0:  # what the weights' remainder follows: the world control's motion
        mul(c.inverse_base_rest[i], worlds[c.base[i]], base)
    else:  # or the stage's world
        identity(base)
    if live == 0:  # every weight zero: 'world' space
        mul(c.rest[i], base, result)
    elif live == 1 and weights[last - a] >= 1.0:  # one full target: a plain parent
        mul(c.inverse_rest[last], target_world(c, last, worlds, pose), result)
        mul(c.rest[i], result, result)
    else:  # an ordered stack: from the base, each target blends in by its share so far
        norm = max(1.0, total)
        held = 1.0 - total / norm  # the base's weight
        origin = translation(c.rest[i])
        bs = scale_of(base)
        q, s, p = quat_from_rows(base, bs), bs, transform_point(origin, base)
        motion = scratch[4]  # the base is read out: reuse its matrix
        for k in range(a, b):
            w = weights[k - a] / norm
            if w <= 0.0:
                continue
            held += w
            mul(c.inverse_rest[k], target_world(c, k, worlds, pose), motion)
            share = w / held
            ts = scale_of(motion)
            q = slerp(q, quat_from_rows(motion, ts), share)
            s += (ts - s) * share
            p = add3(p, scale3(sub3(transform_point(origin, motion), p), share))
        set_quat(motion, q, s, (0.0, 0.0, 0.0))  # the blended motion, placing the origin at p
        shift = sub3(p, transform_point(origin, motion))
        motion[3, 0], motion[3, 1], motion[3, 2] = shift
        mul(c.rest[i], motion, result)
    kind = c.kind[i]
    if kind == PARENT:
        copy4(result, out)
    elif kind == ORIENT_ONLY:
        for r in range(3):
            for col in range(3):
                out[r, col] = result[r, col]
    elif kind == POINT:
        out[3, 0], out[3, 1], out[3, 2] = result[3, 0], result[3, 1], result[3, 2]
    if influence < 1.0:
        blend(hierarchy, out, influence, out)


@kernel
def aim_at(c, i, worlds, out, weights, total, pose):
    """Kind 'aim': turn out (the hierarchy world) by the smallest rotation that takes its rest
    aim, carried into its frame, onto the weighted mean of the targets' positions."""
    a = c.first[i]
    tx = ty = tz = rx = ry = rz = 0.0
    for k in range(a, c.first[i + 1]):
        w = weights[k - a] / total
        if w <= 0.0:
            continue
        t = translation(target_world(c, k, worlds, pose))
        tx, ty, tz = tx + w * t[0], ty + w * t[1], tz + w * t[2]
        rx, ry, rz = rx + w * c.rest_point[k, 0], ry + w * c.rest_point[k, 1], rz + w * c.rest_point[k, 2]
    rest = c.rest[i]
    d0 = sub3((rx, ry, rz), translation(rest))
    s0 = scale_of(rest)
    carried = (0.0, 0.0, 0.0)
    for r in range(3):  # d0's components in the rest frame, on the current frame's axes
        carried = add3(carried, scale3(row3(out, r), dot3(d0, row3(rest, r)) / (s0 * s0)))
    d = sub3((tx, ty, tz), translation(out))
    nd, nc = norm3(d), norm3(carried)
    if nd <= 1e-12 * nc or nc <= 1e-12 * nd:
        return
    axis, angle = smallest_turn(carried, d)
    if angle != 0.0:
        turn_rows(out, axis, angle)
