"""The operators' maths, exactly as the schema's doc strings specify them.

Each operator is resolved once when the rig loads (its targets, attributes and everything
derived from the rest pose), then run for any batch of times.
"""
from __future__ import annotations

import numpy as np
from pxr import Usd

from ..errors import UsdrigError
from . import mathx
from .rigdata import resolve_attr, target_attr, target_prim


def driven_key_curve(xs: np.ndarray, ys: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Piecewise linear through the keys, extrapolated with the end segments' slopes."""
    if len(xs) == 1:
        return np.full_like(x, ys[0])
    out = np.interp(x, xs, ys)
    lo_slope = (ys[1] - ys[0]) / (xs[1] - xs[0])
    hi_slope = (ys[-1] - ys[-2]) / (xs[-1] - xs[-2])
    out = np.where(x < xs[0], ys[0] + (x - xs[0]) * lo_slope, out)
    return np.where(x > xs[-1], ys[-1] + (x - xs[-1]) * hi_slope, out)


class Input:
    """A float operator input: its driving attribute when one is targeted, else its value."""

    def __init__(self, ev, prim: Usd.Prim, name: str, default: float = 0.0):
        rel = prim.GetRelationship(f"usdrig:{name}Attr")
        self.attr = None
        self.constant = None
        if rel and rel.GetTargets():
            self.attr = target_attr(ev.stage, prim, f"usdrig:{name}Attr")
            if self.attr is None:
                self.constant = 0.0  # its driver is gone (a removed part)
        else:
            attr = prim.GetAttribute(f"usdrig:{name}")
            if attr and attr.HasValue():
                self.attr = attr
            else:
                self.constant = default
        self.ev = ev

    def __call__(self, times: np.ndarray) -> np.ndarray:
        if self.attr is None:
            return np.full(len(times), self.constant)
        return self.ev.values.scalar(self.attr, times)


# --------------------------------------------------------------------------- constraint

class Constraint:
    def __init__(self, ev, prim: Usd.Prim, constrained):
        self.prim = prim
        self.kind = str(prim.GetAttribute("usdrig:kind").Get() or "parent")
        if self.kind not in ("parent", "orient", "point"):
            raise UsdrigError(f"{ev.rig.file}:{prim.GetPath()}: unknown constraint kind '{self.kind}'")
        targets = list(prim.GetRelationship("usdrig:targets").GetForwardedTargets())
        fixed = list(prim.GetAttribute("usdrig:weights").Get() or [])
        rel = prim.GetRelationship("usdrig:weightAttrs")
        weight_paths = list(rel.GetTargets()) if rel else []
        invert = list(prim.GetAttribute("usdrig:invertWeights").Get() or []) \
            if prim.GetAttribute("usdrig:invertWeights") else []
        entries = prim.GetAttribute("usdrig:weightAttrIndices")
        entry_of = list(entries.Get() or []) if entries else list(range(len(targets)))
        self.targets = []  # (path, inverse rest, weight attr or None, fixed weight, inverted)
        for i, target in enumerate(targets):
            if target not in ev.rig.xforms:
                continue  # a deleted or deactivated part: that target is gone
            attr, weight = None, float(fixed[i]) if i < len(fixed) else 1.0
            entry = entry_of[i] if i < len(entry_of) else -1
            if weight_paths and entry >= 0:
                weight = 0.0  # driven, and its driver may be gone (a removed part)
                if entry < len(weight_paths):
                    attr = resolve_attr(ev.stage, weight_paths[entry])
            self.targets.append((target, None, attr, weight, bool(invert[i]) if i < len(invert) else False))
        self.constrained = constrained

    def resolve_rest(self, ev) -> None:
        self.targets = [(t, np.linalg.inv(ev.rest_world(t)), a, w, inv) for t, _, a, w, inv in self.targets]
        self.rest = ev.rest_world(self.constrained)

    def _weight(self, ev, attr, fixed, inverted, times):
        value = ev.values.scalar(attr, times) if attr is not None else np.full(len(times), fixed)
        return np.clip(1.0 - value if inverted else value, 0.0, 1.0)

    def __call__(self, ev, hierarchy_world, worlds, times):
        weights = [self._weight(ev, a, w, inv, times) for _, _, a, w, inv in self.targets]
        live = [(t, inv_rest, w) for (t, inv_rest, _, _, _), w in zip(self.targets, weights) if np.any(w > 0.0)]
        if not live:  # every weight zero: world space, the rest placement
            result = np.broadcast_to(self.rest, hierarchy_world.shape)
        elif len(live) == 1 and np.all(live[0][2] >= 1.0):  # one full target: a plain parent
            result = self.rest @ live[0][1] @ worlds[live[0][0]]
        else:
            shape = hierarchy_world.shape
            motions = np.stack([np.broadcast_to(inv_rest @ worlds[t], shape) for t, inv_rest, _ in live])
            result = self.rest @ blend_motions(motions, np.stack([w for _, _, w in live]))
        if self.kind == "parent":
            return result
        out = hierarchy_world.copy()
        if self.kind == "orient":
            out[:, :3, :3] = result[:, :3, :3]
        else:
            out[:, 3, :3] = result[:, 3, :3]
        return out


def blend_motions(motions: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """Weighted blend of (k, T, 4, 4) motions; the weight left below 1 goes to identity."""
    total = weights.sum(axis=0)
    w = weights / np.where(total > 1.0, total, 1.0)
    rest_w = 1.0 - w.sum(axis=0)
    s, rot, t = mathx.decompose(motions)
    q = mathx.quat_from_rows(rot)
    q = np.where(np.sum(q * q[:1], axis=-1, keepdims=True) < 0, -q, q)
    identity = np.zeros(q.shape[1:])
    identity[..., 3] = np.where(q[0, ..., 3] < 0, -1.0, 1.0)
    qb = np.sum(w[..., None] * q, axis=0) + rest_w[..., None] * identity
    qb = qb / np.linalg.norm(qb, axis=-1, keepdims=True)
    tb = np.sum(w[..., None] * t, axis=0)
    sb = np.sum(w * s, axis=0) + rest_w
    return mathx.to4(mathx.rows_from_quat(qb) * sb[..., None, None], tb)


# --------------------------------------------------------------------------- joint operators

class JointOperator:
    """Shared set-up: the prim, its joints, its influence input, and xform targets."""

    def __init__(self, ev, data):
        self.ev, self.prim, self.joints = ev, data.prim, data.joints
        self.influence = Input(ev, data.prim, "influence", 1.0)
        self.active = True

    def xform(self, name: str):
        target = target_prim(self.ev.stage, self.prim, name)
        if target is None or target.GetPath() not in self.ev.rig.xforms:
            self.active = False
            return None
        return target.GetPath()


class FkDriver(JointOperator):
    def __init__(self, ev, data):
        super().__init__(ev, data)
        self.control = self.xform("usdrig:control")
        self.rotate_only = str(self.prim.GetAttribute("usdrig:channels").Get() or "rotate") == "rotate"
        space = self.prim.GetAttribute("usdrig:space")
        self.parent_space = bool(space) and str(space.Get() or "world") == "parent"
        self.control_space = None
        if self.parent_space:
            found = target_prim(ev.stage, self.prim, "usdrig:controlSpace")
            self.control_space = found.GetPath() if found is not None and found.GetPath() in ev.rig.xforms else None

    def resolve_rest(self):
        if not self.active:
            return
        j = self.joints[0]
        bind = self.ev.rig.bind_world
        self.offset = bind[j] @ np.linalg.inv(self.ev.rest_world(self.control))
        if self.parent_space:
            parent = self.ev.rig.parents[j]
            parent_rest = bind[parent] if parent >= 0 else np.eye(4)
            space_rest = self.ev.rest_world(self.control_space) if self.control_space is not None else np.eye(4)
            self.after = space_rest @ np.linalg.inv(parent_rest)

    def __call__(self, pose, controls, times, influence):
        j = self.joints[0]
        control = controls[self.control]
        if not self.parent_space:
            pose.set_world(j, self.offset @ control, influence, self.rotate_only)
            return
        if self.control_space is not None:
            control = control @ mathx.similarity_inverse(controls[self.control_space])
        pose.set_world(j, self.offset @ control @ self.after @ pose.parent_world(j), influence, self.rotate_only)


class TwoBoneIk(JointOperator):
    def __init__(self, ev, data):
        super().__init__(ev, data)
        if len(self.joints) != 3:
            raise UsdrigError(f"{ev.rig.file}:{self.prim.GetPath()}: two-bone IK needs three joints")
        self.goal = self.xform("usdrig:goal")
        self.pole = self.xform("usdrig:pole")
        lock = target_prim(ev.stage, self.prim, "usdrig:lockTarget")
        self.lock_target = lock.GetPath() if lock is not None and lock.GetPath() in ev.rig.xforms else self.pole
        self.stretch = Input(ev, self.prim, "stretch")
        self.lock = Input(ev, self.prim, "lock")
        self.twist = Input(ev, self.prim, "twist")
        bind = ev.rig.bind_world
        r, m, e = self.joints
        a0, m0, e0 = bind[r, 3, :3], bind[m, 3, :3], bind[e, 3, :3]
        self.l1, self.l2 = np.linalg.norm(m0 - a0), np.linalg.norm(e0 - m0)
        self.rest_dir = mathx.unit(e0 - a0)
        self.rest_bend = (m0 - a0) - np.dot(m0 - a0, self.rest_dir) * self.rest_dir
        n0 = mathx.unit(np.cross(mathx.unit(self.rest_bend), self.rest_dir))
        self.s_root = np.sign(np.dot(bind[r, 0, :3], n0)) or 1.0
        self.s_mid = np.sign(np.dot(bind[m, 0, :3], n0)) or 1.0

    def resolve_rest(self):
        if self.active:
            self.goal_offset = self.ev.rig.bind_world[self.joints[2]] @ np.linalg.inv(self.ev.rest_world(self.goal))

    def __call__(self, pose, controls, times, influence):
        r, m, e = self.joints
        l1, l2 = self.l1, self.l2
        goal_world = self.goal_offset @ controls[self.goal]
        g = goal_world[:, 3, :3]
        p = controls[self.pole][:, 3, :3]
        lock_pos = controls[self.lock_target][:, 3, :3]
        stretch = np.clip(self.stretch(times), 0.0, 1.0)
        lock = np.clip(self.lock(times), 0.0, 1.0)
        twist = self.twist(times)
        a = pose.world(r)[:, 3, :3]
        d_vec = g - a
        d = np.linalg.norm(d_vec, axis=-1)
        reach = l1 + l2
        f = 1.0 + stretch * (np.maximum(1.0, d / reach) - 1.0)
        L1, L2 = l1 * f, l2 * f
        at_root = d < 1e-9 * reach
        g_hat = np.where(at_root[:, None], self.rest_dir, d_vec / np.where(at_root, 1.0, d)[:, None])
        dc = np.clip(d, np.abs(L1 - L2) + 1e-12 * reach, L1 + L2)
        pv = p - a
        b = pv - np.sum(pv * g_hat, axis=-1, keepdims=True) * g_hat
        degenerate = np.linalg.norm(b, axis=-1) < 1e-9 * reach
        if np.any(degenerate):  # pole on the root-goal line: the rest bend plane
            fallback = self.rest_bend - np.sum(self.rest_bend * g_hat, axis=-1, keepdims=True) * g_hat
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
        root_w = mathx.to4(mathx.frame_rows(self.s_root * normal, mid - a, np.linalg.norm(mid - a, axis=-1) / l1), a)
        mid_w = mathx.to4(mathx.frame_rows(self.s_mid * normal, end - mid, np.linalg.norm(end - mid, axis=-1) / l2), mid)
        _, end_rot, _ = mathx.decompose(goal_world)
        pose.set_chain([r, m, e], [root_w, mid_w, mathx.to4(end_rot, end)], influence)


SPLINE_SAMPLES = 64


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


def _batched_interp(x: np.ndarray, xp: np.ndarray, fp: np.ndarray) -> np.ndarray:
    """np.interp per row: x (T, k), xp (T, S) increasing, fp (T, S, c) -> (T, k, c)."""
    idx = np.clip(np.sum(xp[:, None, :] <= x[:, :, None], axis=-1) - 1, 0, xp.shape[1] - 2)
    rows = np.arange(x.shape[0])[:, None]
    x0, x1 = xp[rows, idx], xp[rows, idx + 1]
    w = np.clip((x - x0) / np.where(x1 > x0, x1 - x0, 1.0), 0.0, 1.0)[..., None]
    return fp[rows, idx] * (1.0 - w) + fp[rows, idx + 1] * w


def curve_frames(points, start_normal, end_normal, fractions):
    """Positions, frames (columns: normal, tangent, binormal) at arc-length fractions, and length."""
    count = points.shape[0]
    grid = np.linspace(0.0, 1.0, SPLINE_SAMPLES)
    u = np.broadcast_to(grid, (count, SPLINE_SAMPLES))
    pts = _bezier(points, u)
    arc = np.concatenate([np.zeros((count, 1)), np.cumsum(np.linalg.norm(np.diff(pts, axis=1), axis=-1), axis=1)],
                         axis=1)
    length = arc[:, -1]
    tangents = _bezier_tangent(points, u)
    normals = np.empty_like(tangents)
    n = start_normal - np.sum(start_normal * tangents[:, 0], axis=-1, keepdims=True) * tangents[:, 0]
    normals[:, 0] = mathx.unit(n)
    for k in range(1, SPLINE_SAMPLES):  # parallel transport by projection, all times at once
        n = normals[:, k - 1] - np.sum(normals[:, k - 1] * tangents[:, k], axis=-1, keepdims=True) * tangents[:, k]
        normals[:, k] = mathx.unit(n)
    t_end = tangents[:, -1]
    target = mathx.unit(end_normal - np.sum(end_normal * t_end, axis=-1, keepdims=True) * t_end)
    twist = np.arctan2(np.sum(np.cross(normals[:, -1], target) * t_end, axis=-1),
                       np.sum(normals[:, -1] * target, axis=-1))
    params = _batched_interp(fractions[None, :] * length[:, None], arc, u[..., None])[..., 0]
    at = _bezier(points, params)
    tan = _bezier_tangent(points, params)
    nrm = _batched_interp(params, u, normals)
    nrm = mathx.unit(nrm - np.sum(nrm * tan, axis=-1, keepdims=True) * tan)
    ang = (twist[:, None] * params)[..., None]
    nrm = nrm * np.cos(ang) + np.cross(tan, nrm) * np.sin(ang)
    return at, np.stack([nrm, tan, np.cross(nrm, tan)], axis=-1), length


class SplineIk(JointOperator):
    def __init__(self, ev, data):
        super().__init__(ev, data)
        if len(self.joints) < 2:
            raise UsdrigError(f"{ev.rig.file}:{self.prim.GetPath()}: spline IK needs two joints or more")
        self.start = self.xform("usdrig:startControl")
        self.end = self.xform("usdrig:endControl")
        mid = target_prim(ev.stage, self.prim, "usdrig:midControl")
        self.mid = mid.GetPath() if mid is not None and mid.GetPath() in ev.rig.xforms else None
        self.stretch = Input(ev, self.prim, "stretch")
        bind = ev.rig.bind_world
        r = bind[self.joints, 3, :3]
        seg = np.linalg.norm(np.diff(r, axis=0), axis=-1)
        self.fractions = np.concatenate([[0.0], np.cumsum(seg)]) / seg.sum()
        chord = np.linalg.norm(r[-1] - r[0])
        t0, t1 = mathx.unit(r[1] - r[0]), mathx.unit(r[-1] - r[-2])
        self.rest_pts = np.array([r[0], r[0] + t0 * chord / 3, r[-1] - t1 * chord / 3, r[-1]])
        self.x_start, self.x_end = bind[self.joints[0], 0, :3], bind[self.joints[-1], 0, :3]
        at0, f0, len0 = curve_frames(self.rest_pts[None], self.x_start[None], self.x_end[None], self.fractions)
        self.offsets = r - at0[0]
        self.f0t = np.swapaxes(f0[0], -1, -2)
        self.len0 = len0[0]
        self.rest_rot = bind[self.joints, :3, :3]

    def resolve_rest(self):
        if self.active:
            self.inv_start = np.linalg.inv(self.ev.rest_world(self.start))
            self.inv_end = np.linalg.inv(self.ev.rest_world(self.end))
            self.mid_rest = self.ev.rest_world(self.mid)[3, :3] if self.mid is not None else None

    def __call__(self, pose, controls, times, influence):
        count = len(times)
        d_start = self.inv_start @ controls[self.start]
        d_end = self.inv_end @ controls[self.end]
        homog = np.concatenate([self.rest_pts, np.ones((4, 1))], axis=1)
        pts = np.empty((count, 4, 3))
        pts[:, :2] = (homog[:2] @ d_start)[..., :3]
        pts[:, 2:] = (homog[2:] @ d_end)[..., :3]
        if self.mid is not None:
            shift = controls[self.mid][:, 3, :3] - self.mid_rest
            pts[:, 1] += shift
            pts[:, 2] += shift
        at, frames, length = curve_frames(pts, self.x_start @ d_start[:, :3, :3], self.x_end @ d_end[:, :3, :3],
                                          self.fractions)
        scale = 1.0 + np.clip(self.stretch(times), 0.0, 1.0) * (length / self.len0 - 1.0)
        worlds = []
        last = len(self.joints) - 1
        for i in range(len(self.joints)):
            g = frames[:, i] @ self.f0t[i]  # column-vector rotation, rest frame -> posed frame
            pos = at[:, i] + np.einsum("tij,j->ti", g, self.offsets[i])
            rot = self.rest_rot[i] @ np.swapaxes(g, -1, -2)
            if i < last:
                rot = rot * scale[:, None, None]
            worlds.append(mathx.to4(rot, pos))
        pose.set_chain(list(self.joints), worlds, influence)


class TwistDistribution(JointOperator):
    def __init__(self, ev, data):
        super().__init__(ev, data)
        prim = self.prim
        self.src = ev.rig.joint_index(str(prim.GetAttribute("usdrig:source").Get()), prim)
        self.ref = ev.rig.joint_index(str(prim.GetAttribute("usdrig:reference").Get()), prim)
        self.twist_joints = [ev.rig.joint_index(str(t), prim) for t in prim.GetAttribute("usdrig:joints").Get()]
        self.fractions = list(prim.GetAttribute("usdrig:fractions").Get() or [])
        bind = ev.rig.bind_world
        self.rel0_t = (bind[self.src, :3, :3] @ bind[self.ref, :3, :3].T).T

    def resolve_rest(self):
        pass

    def __call__(self, pose, controls, times, influence):
        _, src_rot, _ = mathx.decompose(pose.world(self.src))
        _, ref_rot, _ = mathx.decompose(pose.world(self.ref))
        delta = self.rel0_t @ (src_rot @ np.swapaxes(ref_rot, -1, -2))  # in the reference's frame
        q = mathx.quat_from_rows(delta)
        angle = (2.0 * np.degrees(np.arctan2(q[:, 1], q[:, 3])) + 180.0) % 360.0 - 180.0
        for j, fraction in zip(self.twist_joints, self.fractions):
            twist = mathx.to4(mathx.axis_rotation(1, fraction * angle))
            pose.set_local(j, mathx.blend_local(pose.local[:, j], twist @ self.ev.rig.rest_local[j], influence))


JOINT_OPERATORS = {
    "UsdrigFkDriver": FkDriver,
    "UsdrigTwoBoneIk": TwoBoneIk,
    "UsdrigSplineIk": SplineIk,
    "UsdrigTwistDistribution": TwistDistribution,
}
