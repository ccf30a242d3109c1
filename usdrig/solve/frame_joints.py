"""Compiled joint side of a frame: the pose (lazy joint worlds, invalidated below a change)
and the joint operators of the stack, exactly as schema.usda specifies them (UsdrigFkDriver,
UsdrigTwoBoneIk, UsdrigSplineIk, UsdrigTwistDistribution).
"""
from __future__ import annotations

import math

from .jit import kernel
from .linalg import (
    add3,
    axis_rotation,
    blend,
    clip,
    copy4,
    cross3,
    dot3,
    frame_rows,
    identity,
    mul,
    norm3,
    quat_from_rows,
    reject3,
    rotate_row,
    row3,
    scale3,
    scale_of,
    set_rows,
    similarity_inverse,
    sub3,
    transform_point,
    translation,
    unit3,
)
from .program import SPLINE_SAMPLES

LOCK_FADE = 0.01  # of the reach: a lock target this near the root or the goal fades the lock


@kernel(inline="always")
def world_of(jt, local, world, valid, stack, j):
    """Bring joint j's world up to date, computing what is stale above it first."""
    n, k = 0, j
    while k >= 0 and not valid[k]:
        stack[n] = k
        n += 1
        k = jt.parent[k]
    for i in range(n - 1, -1, -1):
        k = stack[i]
        if jt.parent[k] < 0:
            copy4(local[k], world[k])
        else:
            mul(local[k], world[jt.parent[k]], world[k])
        valid[k] = True


@kernel(inline="always")
def changed(jt, valid, j):
    valid[j] = False
    for i in range(jt.below_first[j], jt.below_first[j + 1]):
        valid[jt.below[i]] = False


@kernel(inline="always")
def parent_world(jt, local, world, valid, stack, j, out):
    """out = the world of joint j's parent (identity at the root)."""
    p = jt.parent[j]
    if p < 0:
        identity(out)
    else:
        world_of(jt, local, world, valid, stack, p)
        copy4(world[p], out)


@kernel(inline="always")
def set_world(pose, j, target, influence, rotate_only, scratch):
    """Blend joint j toward a world target (rotate_only: keep its local translation and scale)."""
    jt, local, world, valid, stack = pose
    inv, wanted = scratch[5], scratch[6]
    parent_world(jt, local, world, valid, stack, j, wanted)
    similarity_inverse(wanted, inv)
    mul(target, inv, wanted)
    set_local_target(pose, j, wanted, influence, rotate_only)


@kernel(inline="always")
def set_local_target(pose, j, wanted, influence, rotate_only):
    """Blend joint j's local toward wanted (rotate_only: keep its translation and scale);
    wanted is overwritten."""
    jt, local, world, valid, stack = pose
    if rotate_only:
        s, keep = scale_of(wanted), scale_of(local[j])
        set_rows(wanted, scale3(row3(wanted, 0), 1.0 / s), scale3(row3(wanted, 1), 1.0 / s),
                 scale3(row3(wanted, 2), 1.0 / s), keep, translation(local[j]))
    blend(local[j], wanted, influence, local[j])
    changed(jt, valid, j)


@kernel
def set_chain(pose, joints, worlds, influence, scratch):
    """Blend a solved chain in: each target local is taken against the solved parent (not
    the blended one), so influence blends the chain's locals, as FK/IK blends do."""
    jt, local, world, valid, stack = pose
    inv, wanted = scratch[5], scratch[6]
    for i in range(joints.shape[0]):
        j = joints[i]
        found = -1
        for k in range(i):
            if joints[k] == jt.parent[j]:
                found = k
        if found >= 0:
            similarity_inverse(worlds[found], inv)
        else:
            parent_world(jt, local, world, valid, stack, j, wanted)
            similarity_inverse(wanted, inv)
        mul(worlds[i], inv, wanted)
        blend(local[j], wanted, influence, local[j])
        changed(jt, valid, j)


@kernel(inline="always")
def fk_driver(fk, i, controls, pose, influence, scratch):
    """UsdrigFkDriver: the joint follows its control (world or parent space)."""
    jt, local, world, valid, stack = pose
    j = fk.joint[i]
    target, tmp, inv = scratch[7], scratch[8], scratch[9]
    if not fk.parent_space[i]:
        mul(fk.offset[i], controls[fk.control[i]], target)
        set_world(pose, j, target, influence, fk.rotate_only[i], scratch)
        return
    # parent space: world target offset * C * inverse(S) * after * parent world, whose local
    # (times the inverse parent world) needs no joint world at all
    if fk.space[i] >= 0:
        similarity_inverse(controls[fk.space[i]], inv)
        mul(controls[fk.control[i]], inv, tmp)
        mul(fk.offset[i], tmp, target)
    else:
        mul(fk.offset[i], controls[fk.control[i]], target)
    mul(target, fk.after[i], target)
    set_local_target(pose, j, target, influence, fk.rotate_only[i])


@kernel
def two_bone_ik(ik, i, v, controls, pose, influence, scratch, chain):
    """UsdrigTwoBoneIk: law of cosines in the plane of root, goal and pole."""
    jt, local, world, valid, stack = pose
    r = ik.joints[i, 0]
    l1, l2 = ik.lengths[i, 0], ik.lengths[i, 1]
    goal_world = scratch[7]
    mul(ik.goal_offset[i], controls[ik.goal[i]], goal_world)
    g = translation(goal_world)
    pole = translation(controls[ik.pole[i]])
    lock_pos = translation(controls[ik.lock_target[i]])
    stretch = clip(v[ik.stretch[i]], 0.0, 1.0)
    lock = clip(v[ik.lock[i]], 0.0, 1.0)
    twist = v[ik.twist[i]]
    world_of(jt, local, world, valid, stack, r)
    a = translation(world[r])
    rest_dir, rest_bend = row3(ik.rest_dir, i), row3(ik.rest_bend, i)  # in the carrier's bind frame
    carrier, cs = ik.carrier[i], 1.0
    if carrier >= 0:  # its world is up to date: world_of(r) computed it
        s = scale_of(world[carrier])
        cs = s / ik.carrier_scale[i]  # a scaled character keeps its proportions
        rest_dir, rest_bend = rotate_row(rest_dir, world[carrier], s), rotate_row(rest_bend, world[carrier], s)
    d_vec = sub3(g, a)
    d = norm3(d_vec)
    rest_1, rest_2 = l1 * cs, l2 * cs
    reach = rest_1 + rest_2  # the same sum as L1 + L2 below at f = 1: a straight chain stays straight
    soft = reach * clip(v[ik.softness[i]], 0.0, 100.0) / 100.0
    solved = d
    if soft > 0.0 and d > reach - soft:  # eases into full extension
        solved = reach - soft + soft * (1.0 - math.exp(-(d - reach + soft) / soft))
    elif soft <= 0.0:
        solved = min(d, reach)
    f = 1.0 + stretch * (d / solved - 1.0) if solved > 0.0 else 1.0
    L1, L2 = rest_1 * f, rest_2 * f
    at_root = d < 1e-9 * reach
    g_hat = rest_dir if at_root else scale3(d_vec, 1.0 / d)
    dc = clip(solved * f, abs(L1 - L2) + 1e-12 * reach, L1 + L2)
    b = reject3(sub3(pole, a), g_hat)
    if at_root or norm3(b) < 1e-9 * reach:  # goal at the root, or pole on the root-goal line
        b = reject3(rest_bend, g_hat)
    b_hat = unit3(b)
    if twist != 0.0:
        ang = math.radians(twist)
        b_hat = add3(scale3(b_hat, math.cos(ang)), scale3(cross3(g_hat, b_hat), math.sin(ang)))
    # law of cosines, factored: 1 -+ cos from the triangle's side differences, so a chain at
    # full reach (L1 + L2 - dc = 0) has sin exactly 0 rather than sqrt(rounding) ~ 1e-8
    one_minus = max((dc + L2 - L1) * (L1 + L2 - dc), 0.0) / (2.0 * L1 * dc)
    one_plus = max((L1 + dc - L2) * (L1 + dc + L2), 0.0) / (2.0 * L1 * dc)
    cos_a = clip(0.5 * (one_plus - one_minus), -1.0, 1.0)
    sin_a = math.sqrt(one_minus * one_plus)
    mid = add3(a, scale3(add3(scale3(g_hat, cos_a), scale3(b_hat, sin_a)), L1))
    end = add3(a, scale3(g_hat, dc))
    # a lock target near the root or the goal would collapse a segment: the lock fades out
    near = min(norm3(sub3(lock_pos, a)), norm3(sub3(g, lock_pos))) / (LOCK_FADE * reach)
    near = clip(near, 0.0, 1.0)
    lock *= near * near * (3.0 - 2.0 * near)
    mid = add3(mid, scale3(sub3(lock_pos, mid), lock))
    end = add3(end, scale3(sub3(g, end), lock))
    normal = unit3(cross3(b_hat, g_hat))
    upper, lower = sub3(mid, a), sub3(end, mid)
    frame_rows(chain[0], scale3(normal, ik.signs[i, 0]), upper, norm3(upper) / l1, a)
    frame_rows(chain[1], scale3(normal, ik.signs[i, 1]), lower, norm3(lower) / l2, mid)
    s = scale_of(goal_world)
    set_rows(chain[2], scale3(row3(goal_world, 0), 1.0 / s), scale3(row3(goal_world, 1), 1.0 / s),
             scale3(row3(goal_world, 2), 1.0 / s), cs, end)  # the goal's rotation, the character's scale
    set_chain(pose, ik.joints[i], chain, influence, scratch)


@kernel
def bezier(p, u):
    w = 1.0 - u
    c0, c1, c2, c3 = w * w * w, 3.0 * w * w * u, 3.0 * w * u * u, u * u * u
    return (c0 * p[0, 0] + c1 * p[1, 0] + c2 * p[2, 0] + c3 * p[3, 0],
            c0 * p[0, 1] + c1 * p[1, 1] + c2 * p[2, 1] + c3 * p[3, 1],
            c0 * p[0, 2] + c1 * p[1, 2] + c2 * p[2, 2] + c3 * p[3, 2])


@kernel
def bezier_tangent(p, u):
    w = 1.0 - u
    c0, c1, c2 = 3.0 * w * w, 6.0 * w * u, 3.0 * u * u
    return unit3((c0 * (p[1, 0] - p[0, 0]) + c1 * (p[2, 0] - p[1, 0]) + c2 * (p[3, 0] - p[2, 0]),
                  c0 * (p[1, 1] - p[0, 1]) + c1 * (p[2, 1] - p[1, 1]) + c2 * (p[3, 1] - p[2, 1]),
                  c0 * (p[1, 2] - p[0, 2]) + c1 * (p[2, 2] - p[1, 2]) + c2 * (p[3, 2] - p[2, 2])))


@kernel
def _interp_index(xp, x):
    """Segment of increasing samples xp holding x, and the weight within it."""
    n = xp.shape[0]
    count = 0
    for k in range(n):
        if xp[k] <= x:
            count += 1
    i = min(max(count - 1, 0), n - 2)
    span = xp[i + 1] - xp[i]
    w = clip((x - xp[i]) / (span if span > 0.0 else 1.0), 0.0, 1.0)
    return i, w


@kernel
def curve_frames(points, start_normal, end_normal, fractions, at, frames, arc, normals):
    """Points and frames (columns: normal, tangent, binormal) at arc-length fractions of a
    cubic Bezier; normals parallel-transported from start_normal and twisted linearly in
    the curve parameter to meet end_normal. Returns the curve's length."""
    S = SPLINE_SAMPLES
    arc[0] = 0.0
    prev = bezier(points, 0.0)
    for k in range(1, S):
        pt = bezier(points, k / (S - 1))
        arc[k] = arc[k - 1] + norm3(sub3(pt, prev))
        prev = pt
    length = arc[S - 1]
    n = unit3(reject3(start_normal, bezier_tangent(points, 0.0)))
    normals[0, 0], normals[0, 1], normals[0, 2] = n
    for k in range(1, S):  # parallel transport by projection
        n = unit3(reject3(n, bezier_tangent(points, k / (S - 1))))
        normals[k, 0], normals[k, 1], normals[k, 2] = n
    t_end = bezier_tangent(points, 1.0)
    target = unit3(reject3(end_normal, t_end))
    twist = math.atan2(dot3(cross3(n, target), t_end), dot3(n, target))
    for i in range(fractions.shape[0]):
        k, w = _interp_index(arc, fractions[i] * length)
        u = (k + w) / (S - 1)  # grid parameters are uniform
        pos, tan = bezier(points, u), bezier_tangent(points, u)
        k, w = _interp_index_uniform(u, S)
        nrm = add3(scale3(row3(normals, k), 1.0 - w), scale3(row3(normals, k + 1), w))
        nrm = unit3(reject3(nrm, tan))
        ang = twist * u
        nrm = add3(scale3(nrm, math.cos(ang)), scale3(cross3(tan, nrm), math.sin(ang)))
        bin_ = cross3(nrm, tan)
        at[i, 0], at[i, 1], at[i, 2] = pos
        for r in range(3):
            frames[i, r, 0], frames[i, r, 1], frames[i, r, 2] = nrm[r], tan[r], bin_[r]
    return length


@kernel
def _interp_index_uniform(u, samples):
    i = min(max(int(math.floor(u * (samples - 1))), 0), samples - 2)  # noqa: RUF046 (numba needs the int)
    return i, clip(u * (samples - 1) - i, 0.0, 1.0)


@kernel
def spline_ik(sp, i, v, controls, pose, influence, scratch, chain, work):
    """UsdrigSplineIk: joints ride a Bezier from the start to the end control."""
    d_start, d_end, pts = scratch[7], scratch[8], work.points
    mul(sp.inverse_start[i], controls[sp.start[i]], d_start)
    mul(sp.inverse_end[i], controls[sp.end[i]], d_end)
    for k in range(4):
        pts[k, 0], pts[k, 1], pts[k, 2] = transform_point(sp.rest_points[i, k], d_start if k < 2 else d_end)
    if sp.mid[i] >= 0:  # its own displacement: from where its parent carries its rest position
        carried = row3(sp.mid_rest, i)
        if sp.mid_parent[i] >= 0:
            carried = transform_point(carried, controls[sp.mid_parent[i]])
        shift = sub3(translation(controls[sp.mid[i]]), carried)
        for k in (1, 2):
            for c in range(3):
                pts[k, c] += shift[c]
    jt, local, world, valid, stack = pose
    first = sp.joints[sp.first[i]]
    if jt.parent[first] >= 0:  # rooted: the curve starts where the first joint's parent carries it
        p = jt.parent[first]
        world_of(jt, local, world, valid, stack, p)
        carried = transform_point(translation(local[first]), world[p])
        shift = sub3(carried, row3(pts, 0))
        for k in (0, 1):
            for c in range(3):
                pts[k, c] += shift[c]
    start_normal = rotate_row(row3(sp.x_start, i), d_start, 1.0)  # the rest +X axes, moved
    end_normal = rotate_row(row3(sp.x_end, i), d_end, 1.0)
    a, b = sp.first[i], sp.first[i + 1]
    count = b - a
    at, frames = work.at[:count], work.frames[:count]
    length = curve_frames(pts, start_normal, end_normal, sp.fractions[a:b], at, frames, work.arc, work.normals)
    cs = 1.0  # the world scale of the chain's parent over its bind scale: the character's scale
    if sp.carrier[i] >= 0:
        world_of(jt, local, world, valid, stack, sp.carrier[i])
        cs = scale_of(world[sp.carrier[i]]) / sp.carrier_scale[i]
    scale = cs * (1.0 + clip(v[sp.stretch[i]], 0.0, 1.0) * (length / (sp.rest_length[i] * cs) - 1.0))
    g = work.g
    for n in range(count):
        m = a + n
        for r in range(3):  # g = frame @ rest frame^T: rest frame -> posed frame (columns)
            for c in range(3):
                g[r, c] = frames[n, r, 0] * sp.rest_frame_t[m, 0, c] + frames[n, r, 1] * sp.rest_frame_t[m, 1, c] \
                    + frames[n, r, 2] * sp.rest_frame_t[m, 2, c]
        s = scale if n < count - 1 else cs
        out = chain[n]
        for r in range(3):
            for c in range(3):
                out[r, c] = s * (sp.rest_rot[m, r, 0] * g[c, 0] + sp.rest_rot[m, r, 1] * g[c, 1]
                                 + sp.rest_rot[m, r, 2] * g[c, 2])
            out[r, 3] = 0.0
            out[3, r] = at[n, r] + cs * (g[r, 0] * sp.offsets[m, 0] + g[r, 1] * sp.offsets[m, 1]
                                         + g[r, 2] * sp.offsets[m, 2])
        out[3, 3] = 1.0
    set_chain(pose, sp.joints[a:b], chain[:count], influence, scratch)


@kernel
def twist_distribution(tw, i, pose, influence, scratch):
    """UsdrigTwistDistribution: twist joints take fractions of the source's twist about Y."""
    jt, local, world, valid, stack = pose
    world_of(jt, local, world, valid, stack, tw.source[i])
    world_of(jt, local, world, valid, stack, tw.reference[i])
    src, ref = world[tw.source[i]], world[tw.reference[i]]
    ss, sr = scale_of(src), scale_of(ref)
    delta = scratch[7]
    for r in range(3):  # rest_relative_t @ (src_rot @ ref_rot^T), in the reference's frame
        for c in range(3):
            acc = 0.0
            for k in range(3):
                rel = 0.0
                for m in range(3):
                    rel += src[k, m] / ss * ref[c, m] / sr
                acc += tw.rest_relative_t[i, r, k] * rel
            delta[r, c] = acc
    q = quat_from_rows(delta, 1.0)
    angle = 2.0 * math.degrees(math.atan2(q[1], q[3])) + 180.0
    angle = angle - 360.0 * math.floor(angle / 360.0) - 180.0
    twist, wanted = scratch[8], scratch[9]
    for n in range(tw.first[i], tw.first[i + 1]):
        j = tw.joints[n]
        axis_rotation(twist, 1, tw.fractions[n] * angle)
        mul(twist, jt.rest_local[j], wanted)
        blend(local[j], wanted, influence, local[j])
        changed(jt, valid, j)
