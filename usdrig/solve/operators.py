"""The operators' maths, exactly as the schema's doc strings specify them."""
from __future__ import annotations

import numpy as np
from pxr import Usd

from ..errors import UsdrigError
from . import mathx
from .rigdata import target_prim


def driven_key_curve(xs: np.ndarray, ys: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Piecewise linear through the keys, extrapolated with the end segments' slopes."""
    if len(xs) == 1:
        return np.full_like(x, ys[0])
    out = np.interp(x, xs, ys)
    lo_slope = (ys[1] - ys[0]) / (xs[1] - xs[0])
    hi_slope = (ys[-1] - ys[-2]) / (xs[-1] - xs[-2])
    out = np.where(x < xs[0], ys[0] + (x - xs[0]) * lo_slope, out)
    return np.where(x > xs[-1], ys[-1] + (x - xs[-1]) * hi_slope, out)


# --------------------------------------------------------------------------- constraint

def constraint(ev, prim: Usd.Prim, hierarchy_world: np.ndarray, rest_world: np.ndarray,
               worlds: dict, times: np.ndarray) -> np.ndarray:
    kind = str(prim.GetAttribute("usdrig:kind").Get() or "parent")
    targets = list(prim.GetRelationship("usdrig:targets").GetForwardedTargets())
    fixed = list(prim.GetAttribute("usdrig:weights").Get() or [])
    weight_rel = prim.GetRelationship("usdrig:weightAttrs")
    weight_paths = list(weight_rel.GetTargets()) if weight_rel else []
    motions, weights = [], []
    for i, target in enumerate(targets):
        if target not in worlds:
            continue  # a deleted or deactivated part: that target is gone
        if weight_paths:
            attr = None
            if i < len(weight_paths):
                owner = ev.stage.GetPrimAtPath(weight_paths[i].GetPrimPath())
                attr = owner.GetAttribute(weight_paths[i].name) if owner and owner.IsActive() else None
            w = ev.attr_value(attr if attr else None, times, 0.0)
        else:
            w = np.full(len(times), float(fixed[i]) if i < len(fixed) else 1.0)
        motions.append(np.linalg.inv(ev.rest_world(target)) @ worlds[target])
        weights.append(np.clip(w, 0.0, 1.0))
    if not motions:
        blended = np.broadcast_to(np.eye(4), hierarchy_world.shape)
    else:
        blended = blend_motions(np.stack(motions), np.stack(weights))
    result = rest_world @ blended
    if kind == "parent":
        return result
    out = hierarchy_world.copy()
    if kind == "orient":
        out[:, :3, :3] = result[:, :3, :3]
    elif kind == "point":
        out[:, 3, :3] = result[:, 3, :3]
    else:
        raise UsdrigError(f"{prim.GetPath()}: unknown constraint kind '{kind}'")
    return out


def blend_motions(motions: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """Weighted blend of (k, T, 4, 4) motions; the weight left below 1 goes to identity."""
    total = weights.sum(axis=0)
    scale_down = np.where(total > 1.0, total, 1.0)
    w = weights / scale_down
    rest_w = 1.0 - w.sum(axis=0)
    s, rot, t = mathx.decompose(motions)
    q = mathx.quat_from_rows(rot)
    q = np.where(np.sum(q * q[:1], axis=-1, keepdims=True) < 0, -q, q)
    identity = np.zeros(q.shape[1:])
    identity[..., 3] = 1.0
    if np.any(np.sum(identity * q[0], axis=-1) < 0):
        identity = np.where(np.sum(identity * q[0], axis=-1, keepdims=True) < 0, -identity, identity)
    qb = np.sum(w[..., None] * q, axis=0) + rest_w[..., None] * identity
    qb = qb / np.linalg.norm(qb, axis=-1, keepdims=True)
    tb = np.sum(w[..., None] * t, axis=0)
    sb = np.sum(w * s, axis=0) + rest_w
    return mathx.to4(mathx.rows_from_quat(qb) * sb[..., None, None], tb)


# --------------------------------------------------------------------------- joint operators

def _xform_world(ev, prim: Usd.Prim, name: str, controls: dict) -> tuple[np.ndarray, np.ndarray] | None:
    target = target_prim(ev.stage, prim, name)
    if target is None or target.GetPath() not in controls:
        return None
    return controls[target.GetPath()], ev.rest_world(target.GetPath())


def fk_driver(ev, op, pose, controls, times, influence) -> None:
    found = _xform_world(ev, op.prim, "usdrig:control", controls)
    if found is None:
        return
    current, rest = found
    j = op.joints[0]
    target = ev.rig.bind_world[j] @ np.linalg.inv(rest) @ current
    rotate_only = str(op.prim.GetAttribute("usdrig:channels").Get() or "rotate") == "rotate"
    pose.set_world(j, target, influence, rotate_only)


def two_bone_ik(ev, op, pose, controls, times, influence) -> None:
    goal = _xform_world(ev, op.prim, "usdrig:goal", controls)
    pole = _xform_world(ev, op.prim, "usdrig:pole", controls)
    if goal is None or pole is None or len(op.joints) != 3:
        return
    r, m, e = op.joints
    bind = ev.rig.bind_world
    a0, m0, e0 = bind[r, 3, :3], bind[m, 3, :3], bind[e, 3, :3]
    l1, l2 = np.linalg.norm(m0 - a0), np.linalg.norm(e0 - m0)
    goal_world = bind[e] @ np.linalg.inv(goal[1]) @ goal[0]
    g = goal_world[:, 3, :3]
    p = pole[0][:, 3, :3]
    lock_world = _xform_world(ev, op.prim, "usdrig:lockTarget", controls)
    lock_pos = lock_world[0][:, 3, :3] if lock_world is not None else p
    stretch = np.clip(ev.input_value(op.prim, "stretch", times), 0.0, 1.0)
    lock = np.clip(ev.input_value(op.prim, "lock", times), 0.0, 1.0)
    twist = ev.input_value(op.prim, "twist", times)

    a = pose.world(r)[:, 3, :3]
    d_vec = g - a
    d = np.linalg.norm(d_vec, axis=-1)
    reach = l1 + l2
    k = np.maximum(1.0, d / reach)
    f = 1.0 + stretch * (k - 1.0)
    L1, L2 = l1 * f, l2 * f
    rest_dir = mathx.unit(e0 - a0)
    at_root = d < 1e-9 * reach
    g_hat = np.where(at_root[:, None], rest_dir, d_vec / np.where(at_root, 1.0, d)[:, None])
    dc = np.clip(d, np.abs(L1 - L2) + 1e-12 * reach, L1 + L2)
    # Bend direction: the pole's offset from the root-goal line, else the rest bend.
    rest_bend = (m0 - a0) - np.dot(m0 - a0, rest_dir) * rest_dir
    pv = p - a
    b = pv - np.sum(pv * g_hat, axis=-1, keepdims=True) * g_hat
    degenerate = np.linalg.norm(b, axis=-1) < 1e-9 * reach
    if np.any(degenerate):
        fallback = rest_bend - np.sum(rest_bend * g_hat, axis=-1, keepdims=True) * g_hat
        b = np.where(degenerate[:, None], fallback, b)
    b_hat = mathx.unit(b)
    if np.any(twist != 0.0):
        ang = np.radians(twist)[:, None]
        b_hat = b_hat * np.cos(ang) + np.cross(g_hat, b_hat) * np.sin(ang)
    cos_a = np.clip((L1 ** 2 + dc ** 2 - L2 ** 2) / (2.0 * L1 * dc), -1.0, 1.0)
    sin_a = np.sqrt(1.0 - cos_a ** 2)
    mid = a + L1[:, None] * (cos_a[:, None] * g_hat + sin_a[:, None] * b_hat)
    end = a + dc[:, None] * g_hat
    mid = mid + lock[:, None] * (lock_pos - mid)
    end = end + lock[:, None] * (g - end)
    normal = mathx.unit(np.cross(b_hat, g_hat))
    # The joints' +X has at rest a fixed sign against the bend-plane normal.
    n0 = mathx.unit(np.cross(mathx.unit(rest_bend), rest_dir))
    s_root = np.sign(np.dot(bind[r, 0, :3], n0)) or 1.0
    s_mid = np.sign(np.dot(bind[m, 0, :3], n0)) or 1.0
    up_len = np.linalg.norm(mid - a, axis=-1)
    low_len = np.linalg.norm(end - mid, axis=-1)
    root_w = mathx.to4(mathx.frame_rows(s_root * normal, mid - a, up_len / l1), a)
    mid_w = mathx.to4(mathx.frame_rows(s_mid * normal, end - mid, low_len / l2), mid)
    _, end_rot, _ = mathx.decompose(goal_world)
    end_w = mathx.to4(end_rot, end)
    pose.set_chain([r, m, e], [root_w, mid_w, end_w], influence)


def _bezier(p: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Cubic Bezier points: p (T, 4, 3), u (T, k) -> (T, k, 3)."""
    u = u[..., None]
    v = 1.0 - u
    return (v ** 3 * p[:, None, 0] + 3 * v * v * u * p[:, None, 1] + 3 * v * u * u * p[:, None, 2]
            + u ** 3 * p[:, None, 3])


def _bezier_tangent(p: np.ndarray, u: np.ndarray) -> np.ndarray:
    u = u[..., None]
    v = 1.0 - u
    return mathx.unit(3 * v * v * (p[:, None, 1] - p[:, None, 0]) + 6 * v * u * (p[:, None, 2] - p[:, None, 1])
                      + 3 * u * u * (p[:, None, 3] - p[:, None, 2]))


SPLINE_SAMPLES = 64


def _curve_frames(points, start_normal, end_normal, fractions):
    """Arc-length params, positions and frames (T, k, 3, 3 columns n, t, b) at fractions."""
    count = points.shape[0]
    u = np.broadcast_to(np.linspace(0.0, 1.0, SPLINE_SAMPLES), (count, SPLINE_SAMPLES))
    pts = _bezier(points, u)
    seg = np.linalg.norm(np.diff(pts, axis=1), axis=-1)
    arc = np.concatenate([np.zeros((count, 1)), np.cumsum(seg, axis=1)], axis=1)
    length = arc[:, -1]
    tangents = _bezier_tangent(points, u)
    normals = np.empty_like(tangents)
    n = start_normal - np.sum(start_normal * tangents[:, 0], axis=-1, keepdims=True) * tangents[:, 0]
    normals[:, 0] = mathx.unit(n)
    for k in range(1, SPLINE_SAMPLES):  # parallel transport by projection
        n = normals[:, k - 1] - np.sum(normals[:, k - 1] * tangents[:, k], axis=-1, keepdims=True) * tangents[:, k]
        normals[:, k] = mathx.unit(n)
    t_end = tangents[:, -1]
    target = mathx.unit(end_normal - np.sum(end_normal * t_end, axis=-1, keepdims=True) * t_end)
    twist = np.arctan2(np.sum(np.cross(normals[:, -1], target) * t_end, axis=-1),
                       np.sum(normals[:, -1] * target, axis=-1))
    params = np.stack([np.interp(fractions * length[i], arc[i], u[i]) for i in range(count)])
    at = _bezier(points, params)
    tan = _bezier_tangent(points, params)
    nrm = np.stack([np.stack([np.interp(params[i], u[i], normals[i, :, c]) for c in range(3)], axis=-1)
                    for i in range(count)])
    nrm = mathx.unit(nrm - np.sum(nrm * tan, axis=-1, keepdims=True) * tan)
    ang = (twist[:, None] * params)[..., None]
    bin_ = np.cross(tan, nrm)
    nrm = nrm * np.cos(ang) + bin_ * np.sin(ang)
    frames = np.stack([nrm, tan, np.cross(nrm, tan)], axis=-1)  # columns
    return at, frames, length


def spline_ik(ev, op, pose, controls, times, influence) -> None:
    start = _xform_world(ev, op.prim, "usdrig:startControl", controls)
    end = _xform_world(ev, op.prim, "usdrig:endControl", controls)
    if start is None or end is None or len(op.joints) < 2:
        return
    mid = _xform_world(ev, op.prim, "usdrig:midControl", controls)
    chain = op.joints
    bind = ev.rig.bind_world
    r = bind[chain, 3, :3]
    seg = np.linalg.norm(np.diff(r, axis=0), axis=-1)
    fractions = np.concatenate([[0.0], np.cumsum(seg)]) / seg.sum()
    chord = np.linalg.norm(r[-1] - r[0])
    t0, t1 = mathx.unit(r[1] - r[0]), mathx.unit(r[-1] - r[-2])
    rest_pts = np.array([r[0], r[0] + t0 * chord / 3, r[-1] - t1 * chord / 3, r[-1]])
    count = len(times)
    d_start = np.linalg.inv(start[1]) @ start[0]
    d_end = np.linalg.inv(end[1]) @ end[0]

    def moved(point, motion):
        return (np.append(point, 1.0) @ motion)[..., :3]

    pts = np.stack([moved(rest_pts[0], d_start), moved(rest_pts[1], d_start),
                    moved(rest_pts[2], d_end), moved(rest_pts[3], d_end)], axis=1)
    if mid is not None:
        shift = mid[0][:, 3, :3] - mid[1][3, :3]
        pts[:, 1] += shift
        pts[:, 2] += shift
    x_start, x_end = bind[chain[0], 0, :3], bind[chain[-1], 0, :3]
    rest_batch = np.broadcast_to(rest_pts, (1, 4, 3))
    at0, f0, len0 = _curve_frames(rest_batch, x_start[None], x_end[None], fractions)
    at, f, length = _curve_frames(pts, x_start @ d_start[:, :3, :3], x_end @ d_end[:, :3, :3], fractions)
    stretch = np.clip(ev.input_value(op.prim, "stretch", times), 0.0, 1.0)
    scale = 1.0 + stretch * (length / len0[0] - 1.0)
    worlds = []
    for i, j in enumerate(chain):
        g = f[:, i] @ f0[0, i].T  # column-vector rotation from the rest frame to the posed frame
        offset = r[i] - at0[0, i]
        pos = at[:, i] + np.einsum("tij,j->ti", g, offset)
        rot = bind[j, :3, :3] @ np.swapaxes(g, -1, -2)
        s = scale if i < len(chain) - 1 else np.ones(count)
        worlds.append(mathx.to4(rot * s[:, None, None], pos))
    pose.set_chain(list(chain), worlds, influence)


def twist_distribution(ev, op, pose, controls, times, influence) -> None:
    prim = op.prim
    src = ev.rig.joint_index(str(prim.GetAttribute("usdrig:source").Get()), prim)
    ref = ev.rig.joint_index(str(prim.GetAttribute("usdrig:reference").Get()), prim)
    joints = [ev.rig.joint_index(str(t), prim) for t in prim.GetAttribute("usdrig:joints").Get()]
    fractions = list(prim.GetAttribute("usdrig:fractions").Get() or [])
    bind = ev.rig.bind_world
    _, src_rot, _ = mathx.decompose(pose.world(src))
    _, ref_rot, _ = mathx.decompose(pose.world(ref))
    rel = src_rot @ np.swapaxes(ref_rot, -1, -2)
    rel0 = bind[src, :3, :3] @ bind[ref, :3, :3].T
    delta = rel0.T @ rel  # in the reference's local frame
    q = mathx.quat_from_rows(delta)
    angle = 2.0 * np.degrees(np.arctan2(q[:, 1], q[:, 3]))
    angle = (angle + 180.0) % 360.0 - 180.0
    for j, fraction in zip(joints, fractions):
        rest = ev.rig.rest_local[j]
        twist = mathx.to4(mathx.axis_rotation(1, fraction * angle))
        pose.set_local(j, mathx.blend_local(pose.local[:, j], twist @ rest, influence))


JOINT_OPERATORS = {
    "UsdrigFkDriver": fk_driver,
    "UsdrigTwoBoneIk": two_bone_ik,
    "UsdrigSplineIk": spline_ik,
    "UsdrigTwistDistribution": twist_distribution,
}
