"""`usdrig match`: switch a limb between FK and IK without its joints moving.

to='fk': every FK control of the part is set (parents first) so that its FK driver
reproduces the joint's current world rotation; then ikFk = 0. to='ik': the IK goal control
is placed so the goal (through any pivots under it) lands on the end joint, the pole on the
current bend plane, the toe lift so the toe keeps its bend (its rotation about the toe-lift
pivot's axis), stretch and lock keep the current segment lengths out of the way (stretch is
kept, lock set to 0); then ikFk = 1. Values are written at one time, into a
copy of the shot's root layer.
"""
from __future__ import annotations

import os

import numpy as np
from pxr import Usd, UsdGeom

from .errors import UsdrigError
from .shot import ShotCopy, rotate_axes, rotate_op
from .solve import Evaluator, mathx
from .solve.rigdata import target_prim

ORDERS = {"XYZ": (0, 1, 2), "XZY": (0, 2, 1), "YXZ": (1, 0, 2), "YZX": (1, 2, 0), "ZXY": (2, 0, 1), "ZYX": (2, 1, 0)}


def euler(rot: np.ndarray, order: str) -> np.ndarray:
    """Euler angles (degrees, indexed x, y, z) of a row-vector rotation for a USD rotate order."""
    i, j, k = ORDERS[order]
    # rot = R_i(ai) R_j(aj) R_k(ak): in column form rot^T = R_k^T R_j^T R_i^T, a standard
    # decomposition of the column matrix M = rot^T = Rk(ak) Rj(aj) Ri(ai) in extrinsic order i, j, k.
    m = rot.T
    parity = 1.0 if (i, j, k) in ((0, 1, 2), (1, 2, 0), (2, 0, 1)) else -1.0
    sj = -parity * m[k, i]
    aj = np.arcsin(np.clip(sj, -1.0, 1.0))
    if abs(sj) < 1.0 - 1e-12:
        ai = np.arctan2(parity * m[k, j], m[k, k])
        ak = np.arctan2(parity * m[j, i], m[i, i])
    else:  # gimbal: put everything in the first angle
        ai = np.arctan2(-parity * m[j, k], m[j, j])
        ak = 0.0
    out = np.zeros(3)
    out[i], out[j], out[k] = np.degrees(ai), np.degrees(aj), np.degrees(ak)
    return out


def _rotation_order(op: UsdGeom.XformOp) -> str:
    return op.GetOpType().name.replace("TypeRotate", "")


def _local_in_parent(evaluation, prim: Usd.Prim, world: np.ndarray) -> np.ndarray:
    parent = prim.GetParent().GetPath()
    parent_world = evaluation.controls[parent][0]
    return world @ np.linalg.inv(parent_world)


def match(shot_file: str | os.PathLike, part: str, to: str, time: float, out: str | os.PathLike) -> None:
    if to not in ("fk", "ik"):
        raise UsdrigError(f"--to must be fk or ik, not '{to}'")
    copy = ShotCopy(shot_file, out)
    stage = copy.stage
    group = next((p for p in stage.Traverse() if p.GetName() == part and "UsdrigPartAPI" in p.GetAppliedSchemas()),
                 None)
    if group is None:
        raise UsdrigError(f"{shot_file}: no body part '{part}'")
    ops = [p for p in Usd.PrimRange(group) if p.GetTypeName() in ("UsdrigTwoBoneIk", "UsdrigFkDriver")]
    ik = next((p for p in ops if p.GetTypeName() == "UsdrigTwoBoneIk"), None)
    if ik is None:
        raise UsdrigError(f"{shot_file}:{group.GetPath()}: part '{part}' has no IK to match")
    switch = ik.GetRelationship("usdrig:influenceAttr").GetTargets()[0]
    switch_prim, switch_attr = stage.GetPrimAtPath(switch.GetPrimPath()), switch.name
    evaluator = Evaluator(stage, str(shot_file))
    current = evaluator.evaluate([time])
    world = current.world[0]
    index = {t: i for i, t in enumerate(evaluator.rig.tokens)}
    if to == "fk":
        fk_ops = [p for p in ops if p.GetTypeName() == "UsdrigFkDriver" and int(p.GetAttribute("usdrig:order").Get()) < 200]
        fk_ops.sort(key=lambda p: index[str(p.GetAttribute("usdrig:joint").Get())])
        for op in fk_ops:
            joint = index[str(op.GetAttribute("usdrig:joint").Get())]
            control = target_prim(stage, op, "usdrig:control")
            rest = evaluator.rest_world(control.GetPath())
            evaluation = evaluator.evaluate([time])  # parents set so far
            target = rest @ np.linalg.inv(evaluator.rig.bind_world[joint]) @ world[joint]
            space = op.GetAttribute("usdrig:space")
            if space and space.Get() == "parent":
                # J = J0 inv(C0) C inv(S) S0 inv(P0) P  =>  C = C0 inv(J0) J inv(P) P0 inv(S0) S
                parent = evaluator.rig.parents[joint]
                p_now = evaluation.world[0, parent] if parent >= 0 else np.eye(4)
                p_rest = evaluator.rig.bind_world[parent] if parent >= 0 else np.eye(4)
                s_prim = target_prim(stage, op, "usdrig:controlSpace")
                s_now = evaluation.controls[s_prim.GetPath()][0] if s_prim else np.eye(4)
                s_rest = evaluator.rest_world(s_prim.GetPath()) if s_prim else np.eye(4)
                target = target @ np.linalg.inv(p_now) @ p_rest @ np.linalg.inv(s_rest) @ s_now
            local = _local_in_parent(evaluation, control, target)
            rot = rotate_op(control)
            _, rows, _ = mathx.decompose(local[None])
            copy.set(control.GetName(), rot.GetName(), euler(rows[0], _rotation_order(rot)), time)
        copy.set(switch_prim.GetName(), switch_attr, (0.0,), time)
    else:
        joints = [index[str(t)] for t in ik.GetAttribute("usdrig:joints").Get()]
        goal = target_prim(stage, ik, "usdrig:goal")
        control = _goal_control(goal)
        evaluation = current
        goal_world_now = evaluation.controls[goal.GetPath()][0]
        control_world_now = evaluation.controls[control.GetPath()][0]
        chain = goal_world_now @ np.linalg.inv(control_world_now)  # pivots between control and goal
        goal_target = evaluator.rest_world(goal.GetPath()) @ np.linalg.inv(evaluator.rig.bind_world[joints[2]]) \
            @ world[joints[2]]
        control_target = np.linalg.inv(chain) @ goal_target
        _set_transform(copy, evaluation, control, control_target, time, evaluator)
        pole = target_prim(stage, ik, "usdrig:pole")
        a, m, e = (world[j, 3, :3] for j in joints)
        line = e - a
        off = (m - a) - np.dot(m - a, line) / np.dot(line, line) * line
        pole_pos = m + off / max(np.linalg.norm(off), 1e-12) * np.linalg.norm(m - a)
        pole_target = evaluation.controls[pole.GetPath()][0].copy()
        pole_target[3, :3] = pole_pos
        _set_transform(copy, evaluation, pole, pole_target, time, evaluator)
        _match_toe(stage, ops, evaluator, evaluation, world, index, control, control_target, copy, time)
        lock = ik.GetRelationship("usdrig:lockAttr").GetTargets()
        if lock:
            copy.set(stage.GetPrimAtPath(lock[0].GetPrimPath()).GetName(), lock[0].name, (0.0,), time)
        copy.set(switch_prim.GetName(), switch_attr, (1.0,), time)
    copy.save()


def _match_toe(stage, ops, evaluator, evaluation, world, index, control, control_target, copy, time) -> None:
    """The IK ball/toe joint follows a goal under the toe-lift pivot: set the attribute that
    drives that pivot (toeLift) so the goal takes the FK toe's rotation about the pivot's X
    (the one axis the IK foot gives the toe)."""
    ball_op = next((p for p in ops if p.GetTypeName() == "UsdrigFkDriver"
                    and int(p.GetAttribute("usdrig:order").Get()) >= 200), None)
    goal = target_prim(stage, ball_op, "usdrig:control") if ball_op is not None else None
    if goal is None:
        return
    lift = goal.GetParent()
    key = next((p for p in stage.Traverse() if p.GetTypeName() == "UsdrigDrivenKey"
                and (t := target_prim(stage, p, "usdrig:driven")) is not None and t.GetPath() == lift.GetPath()
                and p.GetAttribute("usdrig:drivenChannel").Get() == "rotateX"), None)
    driver = key.GetRelationship("usdrig:driver").GetTargets() if key is not None else []
    if not driver or driver[0].GetPrimPath() != control.GetPath():
        return
    xs, ys = key.GetAttribute("usdrig:driverValues").Get(), key.GetAttribute("usdrig:drivenValues").Get()
    slope = (ys[-1] - ys[0]) / (xs[-1] - xs[0])  # degrees of pivot turn per unit (linear keys)
    joint = index[str(ball_op.GetAttribute("usdrig:joint").Get())]
    wanted_goal = evaluator.rest_world(goal.GetPath()) @ np.linalg.inv(evaluator.rig.bind_world[joint]) @ world[joint]
    lift_now, goal_now = evaluation.controls[lift.GetPath()][0], evaluation.controls[goal.GetPath()][0]
    lift_moved = lift_now @ np.linalg.inv(evaluation.controls[control.GetPath()][0]) @ control_target
    lift_wanted = np.linalg.inv(goal_now @ np.linalg.inv(lift_now)) @ wanted_goal
    turn = lift_wanted @ np.linalg.inv(lift_moved)  # about the pivot's own X (row vectors: local first)
    q = mathx.quat_from_rows(mathx.decompose(turn[None])[1])[0]
    delta = np.degrees(2.0 * np.arctan2(q[0], q[3]))  # its twist about X (swing-twist)
    attr = stage.GetPrimAtPath(driver[0].GetPrimPath()).GetAttribute(driver[0].name)
    copy.set(control.GetName(), driver[0].name, (float(attr.Get(time) or 0.0) + delta / slope,), time)


def _goal_control(goal: Usd.Prim) -> Usd.Prim:
    prim = goal
    while prim and "UsdrigControlAPI" not in prim.GetAppliedSchemas():
        prim = prim.GetParent()
    if not prim:
        raise UsdrigError(f"{goal.GetPath()}: the IK goal is not under a control")
    return prim


def _set_transform(copy, evaluation, control, target_world, time, evaluator) -> None:
    local = _local_in_parent(evaluation, control, target_world)
    scale, rows, translation = mathx.decompose(local[None])
    ops = UsdGeom.Xformable(control).GetOrderedXformOps()
    for op in ops:
        if op.GetOpType() == UsdGeom.XformOp.TypeTranslate and not op.IsInverseOp() and "pivot" not in op.GetName():
            copy.set(control.GetName(), op.GetName(), tuple(translation[0]), time)
    rot = rotate_op(control)
    if rot is not None:
        axes = rotate_axes(control)
        copy.set(control.GetName(), rot.GetName(), euler(axes @ rows[0] @ axes.T, _rotation_order(rot)), time)

