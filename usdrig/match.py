"""`usdrig match`: switch a part between FK and IK (or spline IK) without its joints moving.

A part can be matched when it has an IK/FK switch: an IK operator (UsdrigTwoBoneIk for
arms, legs and quadruped legs, UsdrigSplineIk for the spine and the tail) whose influence
an attribute drives. Its FK side is the FK drivers of the joints that the switch's
operators write; its IK side is the controls those operators read (goal, pole, spline
controls), less any that also drive other joints in FK (the hips control).

to='fk' sets every FK control (parents first) so its driver reproduces its joint's world
rotation, and the FK length channels so the bones keep the length a stretched or locked IK
gave them; to='ik' places the IK controls: the goal so that it (through any pivots under the
control) lands where the soft, stretched or locked IK puts the end joint on the FK end
joint, the pole on the bend plane (on the mid joint when locked), the toe lift for the toe,
each spline control where its joint moved; the settings' stretch, lock and softness stay
as the animator has them. Then the switch flips. Each first answer is refined with the
evaluator (rekey.py) until the part's joints and everything below them are back where
they were; what cannot be reached (a pose outside what the other system can do, such as
an FK spine bent beyond a curve's reach) is measured and reported, never left silently.
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass

import numpy as np
from pxr import Usd

from . import schema
from .errors import UsdrigError
from .rekey import (
    Keys,
    PoseError,
    Variables,
    channel,
    channels_for_local,
    controls_in,
    meters_per_unit,
    refine,
    size_of,
    spaces_weighted_by,
    times_to_key,
    transform_channels,
)
from .shot import ShotCopy, rotate_op
from .solve import Evaluator, mathx
from .solve.probe import Probe
from .solve.rigdata import target_attr, target_prim

IK_TYPES = ("UsdrigTwoBoneIk", "UsdrigSplineIk")
# a joint's turn weighs like the distance it moves a point this far (times the character's
# size): about a bone's length
ROTATION_WEIGHT = 0.05
# solved this close (times the character's size), a match is done: the rotations it keys
# are floats, which round its joints by about 1e-7 of the size anyway
TOLERANCE = 1e-8


@dataclass
class MatchResult:
    """What match did: the controls it keyed, and how far the part's joints ended from
    their pose at each time (metres)."""

    controls: list[str]
    residuals: list[tuple[float, float]]


def control_of(prim: Usd.Prim) -> Usd.Prim | None:
    """The control a prim is (or hangs under: a goal pivot under an IK foot)."""
    while prim and not schema.has_api(prim, schema.CONTROL_API):
        prim = prim.GetParent()
    return prim if prim else None


class Systems:
    """The two sides of one part's switch, read from its operators."""

    def __init__(self, stage: Usd.Stage, evaluator: Evaluator, part: str, where: str):
        group = next((p for p in stage.Traverse() if p.GetName() == part and schema.has_api(p, schema.PART_API)),
                     None)
        if group is None:
            raise UsdrigError(f"{where}: no body part '{part}'")
        self.where = f"{where}:{group.GetPath()}"
        ops = [p for p in Usd.PrimRange(group) if p.GetTypeName() in ("UsdrigFkDriver",) + IK_TYPES]
        ik = next((p for p in ops if p.GetTypeName() in IK_TYPES and target_attr(stage, p, "usdrig:influenceAttr")),
                  None)
        if ik is None:
            raise UsdrigError(f"{self.where}: part '{part}' has no IK/FK switch to match")
        self.stage, self.evaluator = stage, evaluator
        rig = evaluator.rig
        self.index = {t: i for i, t in enumerate(rig.tokens)}
        self.switch = target_attr(stage, ik, "usdrig:influenceAttr")
        switched = [p for p in ops if (a := target_attr(stage, p, "usdrig:influenceAttr")) is not None
                    and a.GetPath() == self.switch.GetPath()]
        self.ik = ik
        self.two_bone = ik.GetTypeName() == "UsdrigTwoBoneIk"
        self.ik_joints = [self.index[str(t)] for t in ik.GetAttribute("usdrig:joints").Get()]
        self.ball = next((p for p in switched if p.GetTypeName() == "UsdrigFkDriver"), None)
        written = set(self.ik_joints) | {self._joint(p) for p in switched if p.GetTypeName() == "UsdrigFkDriver"}
        order = min(int(p.GetAttribute("usdrig:order").Get()) for p in switched)
        self.fk = sorted((p for p in ops if p.GetTypeName() == "UsdrigFkDriver" and p not in switched
                          and int(p.GetAttribute("usdrig:order").Get()) < order and self._joint(p) in written),
                         key=self._joint)
        fk_controls = {target_prim(stage, p, "usdrig:control").GetPath() for p in ops
                       if p.GetTypeName() == "UsdrigFkDriver" and self._joint(p) not in written}
        read = ["usdrig:goal", "usdrig:pole"] if self.two_bone else \
            ["usdrig:startControl", "usdrig:endControl", "usdrig:midControl"]
        self.ik_controls = []
        for name in read:
            found = target_prim(stage, ik, name)
            control = control_of(found) if found is not None else None
            if control is not None and control.GetPath() not in fk_controls and control not in self.ik_controls:
                self.ik_controls.append(control)
        self.ik_controls.sort(key=lambda p: str(p.GetPath()))  # parents before their children
        self.fk_controls = [target_prim(stage, p, "usdrig:control") for p in self.fk]
        goal = target_prim(stage, ik, "usdrig:goal") if self.two_bone else None
        self.lift = _toe_lift(stage, self.ball, control_of(goal), self.index) if goal is not None else None
        # the joints both sides turn: their rotations count (the others' follow from the
        # positions below them, or cannot be matched: a spline's end joint in FK)
        # the controls the switch moves through a space it weights (the auto-clavicle's aim at
        # the IK hand, weighted by ikFk): both directions key them back where they were, so
        # the joints they drive (the clavicle) count too
        self.carried = [c for space in spaces_weighted_by(stage, self.switch) for c in controls_in(space)]
        carried = {p.GetPath() for p in self.carried}
        carried_joints = {self._joint(p) for p in ops if p.GetTypeName() == "UsdrigFkDriver"
                          and target_prim(stage, p, "usdrig:control").GetPath() in carried}
        self.turned = np.array(sorted(({self._joint(op) for op in self.fk} & written) | carried_joints), np.int64)
        written |= carried_joints
        below = set(written)
        for j in range(len(rig.tokens)):  # what hangs from the switched joints (skeleton order)
            if rig.parents[j] in below:
                below.add(j)
        self.joints = np.array(sorted(below))

    def _joint(self, op: Usd.Prim) -> int:
        return self.index[str(op.GetAttribute("usdrig:joint").Get())]

    def keyed(self) -> list[Usd.Attribute]:
        """Every channel of the part's controls and its switch: the times --keys works at."""
        prims = self.fk_controls + self.ik_controls + self.carried + \
            [self.stage.GetPrimAtPath(self.switch.GetPrim().GetPath())]
        out = [self.switch]
        for prim in prims:
            for name in prim.GetAttribute(schema.CONTROL_CHANNELS).Get() or []:
                attr = prim.GetAttribute(str(name))
                if attr:
                    out.append(attr)
        return out


def match(shot_file: str | os.PathLike, part: str, to: str, out: str | os.PathLike, time: float | None = None,
          frames: tuple[float, float] | None = None, keys: bool = False) -> MatchResult:
    """Match a part's FK to its IK (to='fk') or IK to FK (to='ik') at the times asked for,
    and flip its switch; writes a copy of the shot's root layer to out."""
    if to not in ("fk", "ik"):
        raise UsdrigError(f"--to must be fk or ik, not '{to}'")
    copy = ShotCopy(shot_file, out)
    stage = copy.stage
    evaluator = Evaluator(stage, str(shot_file))
    systems = Systems(stage, evaluator, part, str(shot_file))
    times, hold = times_to_key(time, frames, keys, systems.keyed(), systems.where)
    before = evaluator.evaluate(times)
    size = size_of(evaluator.rig.bind_world)
    new = Keys(copy)
    written: list[str] = []
    previous = None
    for k, t in enumerate(times):
        probe = Probe(evaluator, t)
        solver = _Solver(systems, probe, before.world[k], size, previous)
        variables, x = solver.to_fk() if to == "fk" else solver.to_ik()
        previous = solver.answer
        for ch in variables.channels:
            new.add(ch.attr, t, variables.of(ch, x))
            if ch.prim.GetName() not in written:
                written.append(ch.prim.GetName())
        new.add(systems.switch, t, 0.0 if to == "fk" else 1.0)
    new.write(hold)
    after = evaluator.evaluate(times)
    error = PoseError(systems.joints, before.world[0], 1.0)
    residuals = []
    for k, t in enumerate(times):
        error.target = before.world[k]
        residuals.append((t, float(error.distances(after.world[k]).max()) * meters_per_unit(stage)))
    copy.save()
    return MatchResult(written, residuals)


class _Solver:
    """One time's match: closed-form first answers, then the refinement."""

    def __init__(self, systems: Systems, probe: Probe, target: np.ndarray, size: float,
                 previous: np.ndarray | None = None):
        self.s, self.probe, self.target, self.size = systems, probe, target, size
        self.previous = previous  # the refined channels of the time before, where there was one
        self.answer: np.ndarray | None = None
        self.ev = systems.evaluator
        self.bind = self.ev.rig.bind_world
        self.switch_slot = probe.slots_of(systems.switch)[0]
        now = self.probe.value(self.switch_slot)
        _, controls = self.probe.evaluate([self.switch_slot], np.array([[now]]))
        self.carried_worlds = [controls[0, self.ev.index[c.GetPath()]] for c in systems.carried]

    def _carried_channels(self) -> list:
        return [c for control in self.s.carried for c in transform_channels(self.probe, control, self.size)]

    def _carry(self, variables: Variables, x: np.ndarray, value: float) -> np.ndarray:
        """x with the carried controls (parents first) set back to their worlds before the
        switch, the switch at value."""
        for control, world in zip(self.s.carried, self.carried_worlds):
            _, controls = self._evaluate(variables, x, value)
            x = self._set_local(variables, x, control, world, controls, self.probe.time)
        return x

    def _evaluate(self, variables: Variables, x: np.ndarray, value: float):
        world, controls = self.probe.evaluate(variables.slots + [self.switch_slot], np.append(x, value)[None])
        return world[0], controls[0]

    def _world(self, controls: np.ndarray, prim: Usd.Prim) -> np.ndarray:
        return controls[self.ev.index[prim.GetPath()]]

    def _set_local(self, variables, x, prim, world_target, controls, t) -> np.ndarray:
        """x with prim's channels set so its world becomes world_target (its parent as now)."""
        local = world_target @ np.linalg.inv(self._world(controls, prim.GetParent()))
        reference = {ch.name: variables.of(ch, x) for ch in variables.channels if ch.prim == prim}
        found = channels_for_local(prim, local, t, reference)
        return variables.vector({str(prim.GetAttribute(n).GetPath()): v for n, v in found.items()}, x)

    def _refine(self, variables: Variables, x: np.ndarray, value: float, held: dict | None = None) -> np.ndarray:
        """x refined until the part's joints (and what hangs from them) are on their target,
        with the switch at value and the `held` slots fixed; starting from the best of x, the
        channels' values now and the previous time's answer (a range's frames are close)."""
        fixed = {**(held or {}), self.switch_slot: value}
        error = PoseError(self.s.joints, self.target, ROTATION_WEIGHT * self.size, self.s.turned)
        starts = [x, variables.values(self.probe)] + ([self.previous] if self.previous is not None
                                                     and len(self.previous) == len(x) else [])
        values = np.array([np.append(start, list(fixed.values())) for start in starts])
        world, _ = self.probe.evaluate(variables.slots + list(fixed), values, controls=False)
        best = int(np.argmin(np.sum(error(world) ** 2, axis=1)))
        x, _ = refine(self.probe, variables, starts[best], error, fixed, tolerance=TOLERANCE * self.size)
        self.answer = x
        return x

    # ------------------------------------------------------------------ IK (or spline) -> FK
    def to_fk(self) -> tuple[Variables, np.ndarray]:
        s, stage = self.s, self.s.stage
        channels = []
        for op, control in zip(s.fk, s.fk_controls):
            channels += [c for c in transform_channels(self.probe, control, self.size)
                         if c.name.startswith("xformOp:rotate")]
            if op.GetAttribute("usdrig:lengthJoint") and op.GetAttribute("usdrig:lengthJoint").Get():
                length = target_attr(stage, op, "usdrig:lengthAttr")
                found = channel(self.probe, length.GetPrim(), length.GetName(), self.size) if length else None
                if found is not None:
                    channels.append(found)
        variables = Variables(self._carried_channels() + channels)
        x = self._carry(variables, variables.values(self.probe), 0.0)
        t = self.probe.time
        first = s.fk[0] if s.fk else None
        carrier = self.ev.rig.parents[s._joint(first)] if first is not None else -1
        cs = _scale(self.target[carrier]) / _scale(self.bind[carrier]) if carrier >= 0 else 1.0
        for op, control in zip(s.fk, s.fk_controls):  # parents first: each sees the ones above set
            world, controls = self._evaluate(variables, x, 0.0)
            j = s._joint(op)
            wanted = self.ev.rest_world(control.GetPath()) @ np.linalg.inv(self.bind[j]) @ self.target[j]
            if str(op.GetAttribute("usdrig:space").Get() or "world") == "parent":
                # J = J0 inv(C0) C inv(S) S0 inv(P0) P  =>  C = C0 inv(J0) J inv(P) P0 inv(S0) S
                parent = self.ev.rig.parents[j]
                p_now = world[parent] if parent >= 0 else np.eye(4)
                p_rest = self.bind[parent] if parent >= 0 else np.eye(4)
                space = target_prim(stage, op, "usdrig:controlSpace")
                s_now = self._world(controls, space) if space else np.eye(4)
                s_rest = self.ev.rest_world(space.GetPath()) if space else np.eye(4)
                wanted = wanted @ np.linalg.inv(p_now) @ p_rest @ np.linalg.inv(s_rest) @ s_now
            rot = rotate_op(control)
            if rot is not None:
                local = wanted @ np.linalg.inv(self._world(controls, control.GetParent()))
                found = channels_for_local(control, local, t, {rot.GetName(): _current(variables, x, control, rot)})
                x = variables.vector({str(rot.GetAttr().GetPath()): found[rot.GetName()]}, x)
            token = op.GetAttribute("usdrig:lengthJoint")
            length = target_attr(stage, op, "usdrig:lengthAttr") if token and token.Get() else None
            if length is not None:
                child = s.index[str(token.Get())]
                now = np.linalg.norm(self.target[child, 3, :3] - self.target[j, 3, :3])
                rest = np.linalg.norm(self.bind[child, 3, :3] - self.bind[j, 3, :3]) * cs
                x = variables.vector({str(length.GetPath()): (100.0 * (now / rest - 1.0),)}, x)
        return variables, self._refine(variables, x, 0.0)

    # ------------------------------------------------------------------ FK -> IK (or spline)
    def to_ik(self) -> tuple[Variables, np.ndarray]:
        return self._to_two_bone() if self.s.two_bone else self._to_spline()

    def _to_spline(self) -> tuple[Variables, np.ndarray]:
        s = self.s
        variables = Variables([c for control in s.ik_controls
                               for c in transform_channels(self.probe, control, self.size)])
        x = variables.values(self.probe)
        spline = s.ik_joints
        for control in s.ik_controls:  # parents first: the tail tip and middle hang from its base
            _, controls = self._evaluate(variables, x, 1.0)
            rest = self.ev.rest_world(control.GetPath())
            n = min(range(len(spline)), key=lambda k: np.linalg.norm(self.bind[spline[k], 3, :3] - rest[3, :3]))
            motion = np.linalg.inv(self.bind[spline[n]]) @ self.target[spline[n]]  # as its joint moved ...
            ends = (n, n + 1) if n + 1 < len(spline) else (n - 1, n)
            was, now = (mathx.unit(m[spline[ends[1]], 3, :3] - m[spline[ends[0]], 3, :3]) for m in (self.bind,
                                                                                                     self.target))
            # ... turned so the chain's tangent there is the curve's (the FK end joint's own
            # turn is not the spline end control's: a curve's end tangent follows that control)
            motion[:3, :3] = motion[:3, :3] @ _aim(was @ motion[:3, :3] / _scale(motion), now)
            wanted = _scaled(rest @ motion, _scale(self._world(controls, control)))  # its scale, not the girth
            x = self._set_local(variables, x, control, wanted, controls, self.probe.time)
        return variables, self._refine(variables, x, 1.0)

    def _to_two_bone(self) -> tuple[Variables, np.ndarray]:
        s, stage, ik = self.s, self.s.stage, self.s.ik
        goal = target_prim(stage, ik, "usdrig:goal")
        control = control_of(goal)
        pole = target_prim(stage, ik, "usdrig:pole")
        channels = self._carried_channels() + transform_channels(self.probe, control, self.size)
        locked = _lock(self.ev, self.probe, s.ik_joints) > 0.0
        if locked:  # the mid joint goes toward the pole: its position counts
            channels += transform_channels(self.probe, pole, self.size)
        lift = s.lift
        lift_channel = channel(self.probe, control, lift[0].GetName(), self.size) if lift else None
        if lift_channel is not None:
            channels.append(lift_channel)
        variables = Variables(channels)
        everything = Variables(channels + ([] if locked else transform_channels(self.probe, pole, self.size)))
        x = self._carry(everything, everything.values(self.probe), 1.0)
        t = self.probe.time
        _, controls = self._evaluate(everything, x, 1.0)
        r, m, e = s.ik_joints
        a, mid, end = (self.target[j, 3, :3] for j in (r, m, e))
        line = end - a
        # the goal: the end joint's rotation, on the root-end line where the IK puts the end
        # joint on the FK one (farther out where soft IK holds the end back), through the
        # pivots between the control and the goal
        goal_target = _scaled(self.ev.rest_world(goal.GetPath()) @ np.linalg.inv(self.bind[e]) @ self.target[e],
                              _scale(self._world(controls, goal)))  # the goal's scale: the girth is the IK's
        chain = self._world(controls, goal) @ np.linalg.inv(self._world(controls, control))

        def at(distance: float) -> np.ndarray:
            wanted = goal_target.copy()
            wanted[3, :3] = a + line * distance
            return self._set_local(everything, x, control, np.linalg.inv(chain) @ wanted, controls, t)

        on_end, beyond = at(1.0), at(2.0)  # the channels are linear in the goal's distance

        def placed(distance: float) -> np.ndarray:
            return on_end + (distance - 1.0) * (beyond - on_end)

        x = placed(self._goal_distance(everything, placed, r, e, np.linalg.norm(line)) if np.any(line) else 0.0)
        if lift_channel is not None:
            x = self._lift(everything, x, lift, control)
        x = self._carry(everything, x, 1.0)  # the auto-clavicle aims at the goal as now placed
        # the pole, after the goal (a knee pole may follow the foot): on the bend plane, out
        # from the mid joint (on the mid joint when locked)
        _, controls = self._evaluate(everything, x, 1.0)
        off = (mid - a) - np.dot(mid - a, line) / max(np.dot(line, line), 1e-300) * line
        pole_target = self._world(controls, pole).copy()
        pole_target[3, :3] = mid if locked else mid + off / max(np.linalg.norm(off), 1e-300) * np.linalg.norm(mid - a)
        x = self._set_local(everything, x, pole, pole_target, controls, t)
        # refined: the control (and the toe lift, a locked pole and the carried controls); an
        # unlocked pole only sets the bend plane, which the closed form has exactly
        held = {c.slot + k: v for c in everything.channels if c not in variables.channels
                for k, v in enumerate(everything.of(c, x))}
        sub = np.array([v for c in variables.channels for v in everything.of(c, x)])
        sub = self._refine(variables, sub, 1.0, held)
        return everything, everything.vector({str(c.attr.GetPath()): variables.of(c, sub)
                                              for c in variables.channels}, x)

    def _goal_distance(self, variables: Variables, placed, root: int, end: int, reach: float) -> float:
        """The goal's distance along the root-end line (in units of the FK reach) at which the
        evaluator puts the end joint at the FK reach: 1 without soft IK, more with it (1 where
        no distance does: the refinement does what it can). Found on the evaluator (soft IK,
        stretch and lock as the rig has them): a batch of distances out to nine reaches, then
        finer ones in the bracket that holds it."""
        lo, hi = 1.0, 1.0 + 2.0 ** np.arange(-16.0, 4.0)
        for _ in range(4):
            candidates = np.concatenate([[lo], hi])
            trials = np.array([np.append(placed(d), 1.0) for d in candidates])
            world, _ = self.probe.evaluate(variables.slots + [self.switch_slot], trials, controls=False)
            ends = np.linalg.norm(world[:, end, 3, :3] - world[:, root, 3, :3], axis=-1) / reach
            if ends[0] >= 1.0 or ends[-1] < 1.0:
                return float(lo) if ends[0] >= 1.0 else 1.0  # there already; or out of reach: on the end
            k = int(np.argmax(ends >= 1.0))
            lo, top = candidates[k - 1], candidates[k]
            w = (1.0 - ends[k - 1]) / (ends[k] - ends[k - 1])
            hi = lo + (top - lo) * np.linspace(0.0, 1.0, 17)[1:]
            best = lo + w * (top - lo)
        return float(best)

    def _lift(self, variables: Variables, x: np.ndarray, lift, control: Usd.Prim) -> np.ndarray:
        """The toe lift that turns the ball goal to the toe's rotation about the lift pivot's X
        (the one axis the IK foot gives the toe), from the swing-twist of the turn needed."""
        attr, slope, pivot, goal, joint = lift
        _, controls = self._evaluate(variables, x, 1.0)
        pivot_now, goal_now = self._world(controls, pivot), self._world(controls, goal)
        wanted = _scaled(self.ev.rest_world(goal.GetPath()) @ np.linalg.inv(self.bind[joint]) @ self.target[joint],
                         _scale(goal_now))
        pivot_wanted = np.linalg.inv(goal_now @ np.linalg.inv(pivot_now)) @ wanted
        turn = pivot_wanted @ np.linalg.inv(pivot_now)  # about the pivot's own X (row vectors: local first)
        q = mathx.quat_from_rows(mathx.decompose(turn[None])[1])[0]
        delta = math.degrees(2.0 * math.atan2(q[0], q[3]))
        current = _current(variables, x, control, attr)
        return variables.vector({str(attr.GetPath()): (current[0] + delta / slope,)}, x)


def _aim(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The smallest rotation (row vectors) that turns unit vector a onto unit vector b."""
    axis, cos = np.cross(a, b), float(np.dot(a, b))
    sin = float(np.linalg.norm(axis))
    if sin < 1e-15:
        return np.eye(3)
    k = axis / sin
    skew = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    column = np.eye(3) + sin * skew + (1.0 - cos) * skew @ skew  # column-vector form
    return column.T


def _current(variables: Variables, x: np.ndarray, prim: Usd.Prim, op_or_attr) -> tuple:
    attr = op_or_attr.GetAttr() if hasattr(op_or_attr, "GetAttr") else op_or_attr
    for c in variables.channels:
        if c.prim == prim and c.attr.GetPath() == attr.GetPath():
            return variables.of(c, x)
    raise KeyError(attr.GetPath())


def _scale(m: np.ndarray) -> float:
    return float(np.linalg.norm(m[0, :3]))


def _scaled(m: np.ndarray, scale: float) -> np.ndarray:
    """m with its (uniform) scale replaced: a control's world placed from a joint's takes the
    control's own scale, not the joint's girth."""
    out = m.copy()
    out[:3, :3] *= scale / _scale(m)
    return out


def _lock(evaluator: Evaluator, probe: Probe, joints) -> float:
    """The two-bone IK's lock at the probe's time, from its row of the program."""
    ik = evaluator.program.ik
    row = next(i for i in range(len(ik.goal)) if list(ik.joints[i]) == list(joints))
    return min(max(probe.value(ik.lock[row]), 0.0), 1.0)


def _toe_lift(stage: Usd.Stage, ball_op: Usd.Prim | None, control: Usd.Prim, index: dict[str, int]):
    """(attribute, degrees per unit, pivot, goal, joint) of the toe lift: the driven key
    that turns the pivot the ball joint's IK goal hangs from, driven by the IK control;
    None without one."""
    goal = target_prim(stage, ball_op, "usdrig:control") if ball_op is not None else None
    if goal is None:
        return None
    pivot = goal.GetParent()
    for p in stage.Traverse():
        if p.GetTypeName() != "UsdrigDrivenKey" or p.GetAttribute("usdrig:drivenChannel").Get() != "rotateX":
            continue
        driven = target_prim(stage, p, "usdrig:driven")
        driver = target_attr(stage, p, "usdrig:driver")
        if driven is None or driven.GetPath() != pivot.GetPath() or driver is None \
                or driver.GetPrim().GetPath() != control.GetPath():
            continue
        xs, ys = p.GetAttribute("usdrig:driverValues").Get(), p.GetAttribute("usdrig:drivenValues").Get()
        slope = (ys[-1] - ys[0]) / (xs[-1] - xs[0])  # degrees of pivot turn per unit (linear keys)
        return driver, slope, pivot, goal, index[str(ball_op.GetAttribute("usdrig:joint").Get())]
    return None
