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
    smallest_turn,
    sub3,
    transform_point,
    translation,
    turn3,
    turn_rows,
    unit3,
)
from .program import SPLINE_FRAMES, SPLINE_SAMPLES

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
    blend_local(local[j], wanted, influence)
    changed(jt, valid, j)


@kernel(inline="always")
def blend_local(local, wanted, influence):
    """local blended toward wanted (blend), a partial blend's scale then rounded onto the
    half-float grid: the solvers' girths live there, but a blend between two of them (an
    FK bone at 1 and a stretched IK one at ikFk 0.5) does not, and a SkelAnimation stores
    joint scales as half3, so the baked joint would differ from the evaluated one (by
    2.8e-4 m at an arm's hand)."""
    blend(local, wanted, influence, local)
    if 0.0 < influence < 1.0:
        s = scale_of(local)
        k = to_half(s) / s
        if k != 1.0:
            for r in range(3):
                for c in range(3):
                    local[r, c] *= k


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
        blend_local(local[j], wanted, influence)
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
def fk_length(fk, i, v, pose, influence):
    """UsdrigFkDriver's length channel (FK stretch): the bone from the joint to its length
    joint takes k = 1 + length / 100 times its rest length (times the influence's share,
    k >= 0.01) on the length joint's translation; the joint carries its girth as a
    uniform scale relative to the girth its parent passes down, on the half-float grid,
    and the length joint gets back the character's scale, as the two-bone IK does."""
    jt, local, world, valid, stack = pose
    j, k = fk.joint[i], fk.length_joint[i]
    ratio = max(1.0 + influence * v[fk.length[i]] / 100.0, 0.01)
    p, c = jt.parent[j], fk.carrier[i]
    inherited = 1.0  # the girth the joint's parent carries, over the character's scale
    if p >= 0 and p != c:
        cs = 1.0
        if c >= 0:
            world_of(jt, local, world, valid, stack, c)
            cs = scale_of(world[c]) / fk.carrier_scale[i]
        world_of(jt, local, world, valid, stack, p)
        inherited = scale_of(world[p]) / (cs * fk.parent_scale[i])
    if ratio == 1.0 and inherited == 1.0:
        return  # the rest length under an unstretched parent: nothing to change
    g = to_half(girth(ratio, clip(v[fk.volume[i]], 0.0, 1.0)) / inherited)
    held = inherited * g  # the joint's girth
    m = local[j]
    s = g * scale_of(jt.rest_local[j]) / scale_of(m)
    set_rows(m, scale3(row3(m, 0), s), scale3(row3(m, 1), s), scale3(row3(m, 2), s), 1.0, translation(m))
    m = local[k]
    s = to_half(1.0 / held) * scale_of(jt.rest_local[k]) / scale_of(m)
    set_rows(m, scale3(row3(m, 0), s), scale3(row3(m, 1), s), scale3(row3(m, 2), s), 1.0,
             scale3(translation(jt.rest_local[k]), ratio / held))
    changed(jt, valid, j)


@kernel
def two_bone_ik(ik, i, v, controls, pose, influence, scratch, chain):
    """UsdrigTwoBoneIk: law of cosines in the plane of root, goal and pole."""
    jt, local, world, valid, stack = pose
    r = ik.joints[i, 0]
    l1, l2 = ik.lengths[i, 0], ik.lengths[i, 1]
    goal_world = scratch[7]
    mul(ik.goal_offset[i], controls[ik.goal[i]], goal_world)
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
    rest_1, rest_2 = l1 * cs, l2 * cs
    reach = rest_1 + rest_2  # the same sum as L1 + L2 below at f = 1: a straight chain stays straight
    spring = clip(v[ik.spring[i]], 0.0, 1.0)
    if ik.spring_end[i] >= 0 and spring > 0.0:
        spring_goal(ik, i, controls[ik.spring_end[i]], a, pole, rest_bend, twist, cs, rest_2, reach, spring,
                    goal_world)
    g = translation(goal_world)
    d_vec = sub3(g, a)
    d = norm3(d_vec)
    # soft IK eases into full extension over `soft` of the reach, starting no nearer than the
    # rest extension, so the rest pose stays the bind pose whatever the softness
    start = max(reach * (1.0 - clip(v[ik.softness[i]], 0.0, 100.0) / 100.0), ik.rest_reach[i] * cs)
    soft = reach - start
    solved, gap = d, -1.0  # gap: reach - solved where the ease gives it without cancellation
    if soft > 0.0 and d > start:
        ease = math.exp(-(d - start) / soft)
        solved, gap = start + soft * (1.0 - ease), soft * ease
    elif soft <= 0.0:
        solved = min(d, reach)
    f = 1.0 + stretch * (d / solved - 1.0) if solved > 0.0 else 1.0
    L1, L2 = rest_1 * f, rest_2 * f
    at_root = d < 1e-9 * reach
    g_hat = rest_dir if at_root else scale3(d_vec, 1.0 / d)
    dc = clip(solved * f, abs(L1 - L2) + 1e-12 * reach, L1 + L2)
    # how far the chain is from straight: near full extension L1 + L2 - dc is the difference of
    # two near-equal numbers, so the soft zone takes it from its ease instead (f times the gap)
    short = f * gap if gap >= 0.0 and dc == solved * f else L1 + L2 - dc
    b = reject3(sub3(pole, a), g_hat)
    if at_root or norm3(b) < 1e-9 * reach:  # goal at the root, or pole on the root-goal line
        b = reject3(rest_bend, g_hat)
    b_hat = unit3(b)
    if twist != 0.0:
        ang = math.radians(twist)
        b_hat = add3(scale3(b_hat, math.cos(ang)), scale3(cross3(g_hat, b_hat), math.sin(ang)))
    # law of cosines, factored: 1 -+ cos from the triangle's side differences, so a chain at
    # full reach (L1 + L2 - dc = 0) has sin exactly 0 rather than sqrt(rounding) ~ 1e-8
    one_minus = max((dc + L2 - L1) * short, 0.0) / (2.0 * L1 * dc)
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
    # lengths ride on the joints' translations; the segments' scale is their girth (uniform,
    # on the half-float grid), the end joint's the character's again
    volume = clip(v[ik.volume[i]], 0.0, 1.0)
    g1 = to_half(girth(norm3(upper) / (l1 * cs), volume))
    g2 = g1 * to_half(girth(norm3(lower) / (l2 * cs), volume) / g1)
    frame_rows(chain[0], scale3(normal, ik.signs[i, 0]), upper, cs * g1, a)
    frame_rows(chain[1], scale3(normal, ik.signs[i, 1]), lower, cs * g2, mid)
    s = scale_of(goal_world)
    set_rows(chain[2], scale3(row3(goal_world, 0), 1.0 / s), scale3(row3(goal_world, 1), 1.0 / s),
             scale3(row3(goal_world, 2), 1.0 / s), cs * g2 * to_half(1.0 / g2), end)  # the goal's rotation
    set_chain(pose, ik.joints[i], chain, influence, scratch)


@kernel
def spring_goal(ik, i, spring_end, a, pole, rest_bend, twist, cs, shin, reach, spring, goal_world):
    """Turn the goal about the spring end toward the three-bone spring solution (schema:
    UsdrigTwoBoneIk, Spring): the first and third segments keep their rest angle, so the
    chain root -> (root + V) -> spring end is a virtual two-bone chain."""
    e = translation(spring_end)
    to_end = sub3(e, a)
    dist = norm3(to_end)
    if dist < 1e-9 * reach:
        return
    x = scale3(to_end, 1.0 / dist)
    y = reject3(sub3(pole, a), x)
    if norm3(y) < 1e-9 * reach:
        y = reject3(rest_bend, x)
    y = unit3(y)
    if twist != 0.0:
        ang = math.radians(twist)
        y = add3(scale3(y, math.cos(ang)), scale3(cross3(x, y), math.sin(ang)))
    z = cross3(x, y)
    v0, v1, v2 = ik.spring_v[i, 0], ik.spring_v[i, 1], ik.spring_v[i, 2]
    across = math.sqrt(v1 * v1 + v2 * v2)
    big, small = cs * math.sqrt(v0 * v0 + across * across), shin
    dc = clip(dist, abs(big - small), big + small)
    alpha = math.acos(clip((big * big + dc * dc - small * small) / (2.0 * big * dc), -1.0, 1.0))
    q = y if across < 1e-12 * big else unit3(add3(scale3(y, v1), scale3(z, v2)))
    w = add3(add3(scale3(x, cs * ik.spring_w[i, 0]), scale3(y, cs * ik.spring_w[i, 1])),
             scale3(z, cs * ik.spring_w[i, 2]))
    w = turn3(w, unit3(cross3(x, q)), alpha - math.atan2(across, v0))
    hock = sub3(e, w)
    held = transform_point(row3(ik.spring_hold, i), spring_end)
    axis, angle = smallest_turn(sub3(held, e), sub3(hock, e))
    if angle == 0.0:
        return
    g = add3(e, turn3(sub3(translation(goal_world), e), axis, spring * angle))
    turn_rows(goal_world, axis, spring * angle)
    goal_world[3, 0], goal_world[3, 1], goal_world[3, 2] = g


@kernel
def bezier(p, u):
    w = 1.0 - u
    c0, c1, c2, c3 = w * w * w, 3.0 * w * w * u, 3.0 * w * u * u, u * u * u
    return (c0 * p[0, 0] + c1 * p[1, 0] + c2 * p[2, 0] + c3 * p[3, 0],
            c0 * p[0, 1] + c1 * p[1, 1] + c2 * p[2, 1] + c3 * p[3, 1],
            c0 * p[0, 2] + c1 * p[1, 2] + c2 * p[2, 2] + c3 * p[3, 2])


@kernel
def bezier_derivative(p, u):
    w = 1.0 - u
    c0, c1, c2 = 3.0 * w * w, 6.0 * w * u, 3.0 * u * u
    return (c0 * (p[1, 0] - p[0, 0]) + c1 * (p[2, 0] - p[1, 0]) + c2 * (p[3, 0] - p[2, 0]),
            c0 * (p[1, 1] - p[0, 1]) + c1 * (p[2, 1] - p[1, 1]) + c2 * (p[3, 1] - p[2, 1]),
            c0 * (p[1, 2] - p[0, 2]) + c1 * (p[2, 2] - p[1, 2]) + c2 * (p[3, 2] - p[2, 2]))


@kernel
def bezier_tangent(p, u):
    return unit3(bezier_derivative(p, u))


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
def curve_setup(points, start_normal, end_normal, arc, normals):
    """Arc lengths at the curve's SPLINE_SAMPLES samples, and normals parallel-transported
    from start_normal at SPLINE_FRAMES + 1 parameters k / SPLINE_FRAMES (each step turns the
    normal by the smallest rotation from the last tangent onto the next); returns the
    curve's length and the twist (radians) that meets end_normal."""
    S = SPLINE_SAMPLES
    arc[0] = 0.0
    prev = bezier(points, 0.0)
    for k in range(1, S):
        pt = bezier(points, k / (S - 1))
        arc[k] = arc[k - 1] + norm3(sub3(pt, prev))
        prev = pt
    t = bezier_tangent(points, 0.0)
    n = unit3(reject3(start_normal, t))
    normals[0, 0], normals[0, 1], normals[0, 2] = n
    for k in range(1, SPLINE_FRAMES + 1):
        t1 = bezier_tangent(points, k / SPLINE_FRAMES)
        n = turned_normal(n, t, t1)
        t = t1
        normals[k, 0], normals[k, 1], normals[k, 2] = n
    target = unit3(reject3(end_normal, t))
    return arc[S - 1], math.atan2(dot3(cross3(n, target), t), dot3(n, target))


@kernel
def turned_normal(n, t0, t1):
    """Normal n (across tangent t0) turned by the smallest rotation that takes t0 onto t1."""
    c = dot3(t0, t1)
    if c > -0.999999:
        s = dot3(n, t1) / (1.0 + c)
        n = (n[0] - s * (t0[0] + t1[0]), n[1] - s * (t0[1] + t1[1]), n[2] - s * (t0[2] + t1[2]))
    return unit3(reject3(n, t1))


@kernel(inline="always")
def frame_sample(fraction):
    """The transported normal a joint's frame is turned from: the sample nearest its rest
    arc-length fraction (fixed per joint, so that the frame is one smooth turn of it)."""
    return min(max(int(math.floor(fraction * SPLINE_FRAMES + 0.5)), 0), SPLINE_FRAMES)  # noqa: RUF046


@kernel
def curve_at(points, u, normals, twist, sample):
    """Point and frame (normal, tangent, binormal) at parameter u: the normal is the
    transported normal at sample k / SPLINE_FRAMES turned by the smallest rotation onto
    the tangent at u, then twisted by twist * u; beyond u = 1 the curve goes on straight
    along its end derivative, with the end's frame."""
    uc = clip(u, 0.0, 1.0)
    pos, tan = bezier(points, uc), bezier_tangent(points, uc)
    if u > 1.0:
        pos = add3(pos, scale3(bezier_derivative(points, 1.0), u - 1.0))
    nrm = turned_normal(row3(normals, sample), bezier_tangent(points, sample / SPLINE_FRAMES), tan)
    ang = twist * uc
    nrm = add3(scale3(nrm, math.cos(ang)), scale3(cross3(tan, nrm), math.sin(ang)))
    return pos, nrm, tan, cross3(nrm, tan)


@kernel
def parameter_at(points, arc, s):
    """The parameter at arc length s (beyond the end: along the straight continuation)."""
    S = SPLINE_SAMPLES
    length = arc[S - 1]
    if s > length:
        speed = norm3(bezier_derivative(points, 1.0))
        return 1.0 + (s - length) / speed if speed > 0.0 else 1.0
    k, w = _interp_index(arc, s)
    return (k + w) / (S - 1)  # grid parameters are uniform


@kernel
def curve_frames(points, start_normal, end_normal, fractions, at, frames, arc, normals):
    """Points and frames (columns: normal, tangent, binormal) at arc-length fractions of a
    cubic Bezier; normals parallel-transported from start_normal and twisted linearly in
    the curve parameter to meet end_normal. Returns the curve's length."""
    length, twist = curve_setup(points, start_normal, end_normal, arc, normals)
    for i in range(fractions.shape[0]):
        pos, nrm, tan, bin_ = curve_at(points, parameter_at(points, arc, fractions[i] * length), normals, twist,
                                       frame_sample(fractions[i]))
        at[i, 0], at[i, 1], at[i, 2] = pos
        for r in range(3):
            frames[i, r, 0], frames[i, r, 1], frames[i, r, 2] = nrm[r], tan[r], bin_[r]
    return length


@kernel
def _carried(sp, m, points, u, normals, twist, cs):
    """Where joint m sits at curve parameter u: the curve point plus its rest offset turned
    with the curve's frame (and the character's scale)."""
    pos, nrm, tan, bin_ = curve_at(points, u, normals, twist, frame_sample(sp.fractions[m]))
    out = pos
    for c in range(3):
        # g = frame @ rest_frame^T maps the rest frame to this one (columns); offset in it
        gx = nrm[0] * sp.rest_frame_t[m, 0, c] + tan[0] * sp.rest_frame_t[m, 1, c] + bin_[0] * sp.rest_frame_t[m, 2, c]
        gy = nrm[1] * sp.rest_frame_t[m, 0, c] + tan[1] * sp.rest_frame_t[m, 1, c] + bin_[1] * sp.rest_frame_t[m, 2, c]
        gz = nrm[2] * sp.rest_frame_t[m, 0, c] + tan[2] * sp.rest_frame_t[m, 1, c] + bin_[2] * sp.rest_frame_t[m, 2, c]
        out = add3(out, scale3((gx, gy, gz), cs * sp.offsets[m, c]))
    return out


@kernel
def _chord_step(sp, m, points, normals, twist, cs, u0, previous, length, guess):
    """The parameter after u0 where joint m sits `length` from the previous joint: Newton
    steps on the distance (its slope taken along the curve) from a guess (where the joint
    would sit spanning the curve: close unless the curve changed length much), kept inside
    a bracket that halves whenever a step would leave it."""
    lo, hi = u0, 1e300
    u = guess if guess > u0 else u0 + 1.0 / (SPLINE_SAMPLES - 1)
    for _ in range(60):
        diff = sub3(_carried(sp, m, points, u, normals, twist, cs), previous)
        dist = norm3(diff)
        err = dist - length
        if abs(err) <= 1e-13 * length:
            break
        if err > 0.0:
            hi = min(hi, u)
        else:
            lo = max(lo, u)
        slope = dot3(diff, bezier_derivative(points, clip(u, 0.0, 1.0))) / dist if dist > 0.0 else 0.0
        step = u - err / slope if slope > 0.0 else -1.0
        if not (lo < step < hi):  # off the bracket: halve it, or grow it while it is open above
            step = 0.5 * (lo + hi) if hi < 1e300 else u + 2.0 * (u - u0) + 1e-3
        u = step
    return u


@kernel(inline="always")
def to_half(x):
    """x rounded to the nearest half-precision float (11 significant bits, ties to even):
    a SkelAnimation stores joint scales as half3, so the rig's scales live on that grid and
    a baked animation reproduces the evaluator exactly."""
    m, e = math.frexp(x)
    return math.ldexp(float(round(m * 2048.0)) / 2048.0, e)


@kernel(inline="always")
def girth(ratio, volume):
    """Cross-section scale that keeps a fraction `volume` of the volume when a segment's
    length changes by ratio: ratio^(-volume/2)."""
    return math.exp(-0.5 * volume * math.log(max(ratio, 1e-6)))


@kernel
def spline_ik(sp, i, v, controls, pose, influence, scratch, chain, work):
    """UsdrigSplineIk: joints ride a Bezier from the start to the end control, at their
    rest lengths (stretch 0) or spanning it (stretch 1); the last joint takes the end
    control's orientation; girth keeps the volume."""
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
    at, params = work.at[:count], work.arc_params[:count]
    length, twist = curve_setup(pts, start_normal, end_normal, work.arc, work.normals)
    cs = 1.0  # the world scale of the chain's parent over its bind scale: the character's scale
    if sp.carrier[i] >= 0:
        world_of(jt, local, world, valid, stack, sp.carrier[i])
        cs = scale_of(world[sp.carrier[i]]) / sp.carrier_scale[i]
    stretch = clip(v[sp.stretch[i]], 0.0, 1.0)
    u_keep = 0.0
    for n in range(count):  # joint positions: at rest lengths along the curve, or spanning it
        m = a + n
        u_span = parameter_at(pts, work.arc, sp.fractions[m] * length)
        if stretch < 1.0:
            if n > 0:
                u_keep = _chord_step(sp, m, pts, work.normals, twist, cs, u_keep, row3(work.kept, n - 1),
                                     sp.lengths[m - 1] * cs, u_span)
            kept = _carried(sp, m, pts, u_keep, work.normals, twist, cs)
            work.kept[n, 0], work.kept[n, 1], work.kept[n, 2] = kept
        if stretch <= 0.0:
            pos, params[n] = kept, u_keep
        else:
            spanned = _carried(sp, m, pts, u_span, work.normals, twist, cs)
            if stretch >= 1.0:
                pos, params[n] = spanned, u_span
            else:
                pos = add3(kept, scale3(sub3(spanned, kept), stretch))
                params[n] = u_keep + (u_span - u_keep) * stretch
        at[n, 0], at[n, 1], at[n, 2] = pos
    volume = clip(v[sp.volume[i]], 0.0, 1.0)
    held = 1.0  # the girth so far along the chain (its parent: 1), on the half-float grid
    g = work.g
    for n in range(count):
        m = a + n
        out = chain[n]
        if n == count - 1:  # the end joint: the end control's orientation, no girth
            s = scale_of(d_end)
            step = to_half(1.0 / held)
            for r in range(3):
                for c in range(3):
                    out[r, c] = cs * held * step * (sp.rest_rot[m, r, 0] * d_end[0, c] + sp.rest_rot[m, r, 1]
                                                    * d_end[1, c] + sp.rest_rot[m, r, 2] * d_end[2, c]) / s
            set_rows(out, row3(out, 0), row3(out, 1), row3(out, 2), 1.0, row3(at, n))
            break
        pos, nrm, tan, bin_ = curve_at(pts, params[n], work.normals, twist, frame_sample(sp.fractions[m]))
        for r in range(3):  # g = frame @ rest frame^T: rest frame -> posed frame (columns)
            for c in range(3):
                g[r, c] = nrm[r] * sp.rest_frame_t[m, 0, c] + tan[r] * sp.rest_frame_t[m, 1, c] \
                    + bin_[r] * sp.rest_frame_t[m, 2, c]
        for r in range(3):
            for c in range(3):
                out[r, c] = sp.rest_rot[m, r, 0] * g[c, 0] + sp.rest_rot[m, r, 1] * g[c, 1] \
                    + sp.rest_rot[m, r, 2] * g[c, 2]
        bone = sub3(row3(at, n + 1), row3(at, n))
        ratio = norm3(bone) / (sp.lengths[m] * cs)
        held_next = held * to_half(girth(ratio, volume) / held)
        aim_rows(out, bone)  # +Y down the bone, at its child
        set_rows(out, row3(out, 0), row3(out, 1), row3(out, 2), cs * held_next, row3(at, n))
        held = held_next
    set_chain(pose, sp.joints[a:b], chain[:count], influence, scratch)


@kernel
def aim_rows(out, direction):
    """Turn the rotation rows of out (unit, orthogonal) by the smallest rotation that takes
    its +Y row onto direction."""
    y = row3(out, 1)
    d = unit3(direction)
    axis = cross3(y, d)
    s, c = norm3(axis), dot3(y, d)
    if s < 1e-15:
        return
    axis = scale3(axis, 1.0 / s)
    for r in range(3):  # Rodrigues on each row
        x = row3(out, r)
        k = cross3(axis, x)
        kk = dot3(axis, x)
        for col in range(3):
            out[r, col] = x[col] * c + k[col] * s + axis[col] * kk * (1.0 - c)


@kernel
def twist_distribution(tw, i, pose, influence, scratch):
    """UsdrigTwistDistribution: twist joints take fractions of the twist, about the axis
    joint's +Y, of the source's rotation relative to the reference since rest (swing-twist)."""
    jt, local, world, valid, stack = pose
    world_of(jt, local, world, valid, stack, tw.source[i])
    world_of(jt, local, world, valid, stack, tw.reference[i])
    src, ref = world[tw.source[i]], world[tw.reference[i]]
    ss, sr = scale_of(src), scale_of(ref)
    rel, delta = scratch[7], scratch[8]
    for r in range(3):  # src_rot @ ref_rot^T: the source's rotation in the reference's frame
        for c in range(3):
            acc = 0.0
            for m in range(3):
                acc += src[r, m] / ss * ref[c, m] / sr
            rel[r, c] = acc
    on_source = tw.axis_on_source[i]
    for r in range(3):  # its motion since rest, in the axis joint's frame (row vectors)
        for c in range(3):
            acc = 0.0
            for k in range(3):
                if on_source:  # rel @ rest_relative_t: in the source's rest frame
                    acc += rel[r, k] * tw.rest_relative_t[i, k, c]
                else:  # rest_relative_t @ rel: in the reference's frame
                    acc += tw.rest_relative_t[i, r, k] * rel[k, c]
            delta[r, c] = acc
    q = quat_from_rows(delta, 1.0)
    angle = twist_angle(q[1], q[3])
    twist, wanted = scratch[9], scratch[10]
    for n in range(tw.first[i], tw.first[i + 1]):
        j = tw.joints[n]
        axis_rotation(twist, 1, tw.fractions[n] * angle)
        mul(twist, jt.rest_local[j], wanted)
        blend_local(local[j], wanted, influence)
        changed(jt, valid, j)


@kernel(inline="always")
def twist_angle(qy, qw):
    """The twist (degrees) about +Y of the rotation with quaternion components y and w,
    2 atan2(y, w), in [-180, 180): continuous everywhere but at a half turn, where a
    stateless measure must wrap (q and -q are the same rotation)."""
    angle = 2.0 * math.degrees(math.atan2(qy, qw)) + 180.0
    return angle - 360.0 * math.floor(angle / 360.0) - 180.0
