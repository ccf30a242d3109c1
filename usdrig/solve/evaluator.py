"""The reference evaluator: a rig loaded once from a stage, solved at any times.

Loading reads the rig's structure (prims, relationships, rest placements) and compiles
it into a Program of flat arrays (program.py); evaluate() re-reads only values that USD
reported as changed, then runs the compiled frame loop (vm.py) over all times at once.
So a pipeline can change controls and evaluate again, and a thousand frames cost one
call. Worlds are relative to the character's SkelRoot, the space the skeleton's bind
transforms are authored in.
"""
from __future__ import annotations

import os
import sys
from collections.abc import Mapping, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np
from pxr import Sdf, Usd, UsdGeom

from .. import schema, shot_typos
from ..errors import UsdrigError
from . import program as P
from .frame_joints import curve_frames
from .jit import needs_compiling
from .mathx import degenerate
from .operators import JOINT_OPERATORS, Constraint, input_slot
from .rigdata import read, target_attr, target_prim
from .scales import scale_problem
from .schedule import joint_dependencies, schedule
from .values import SlotTable, TrackCache
from .vm import run
from .xforms import OP_KINDS, SINGLE_AXIS

FRAMES_PER_CHUNK = 64  # below this, handing frames to a thread costs more than it saves
CHUNKS_PER_THREAD = 4
_POOLS: dict[int, ThreadPoolExecutor] = {}


def thread_count() -> int:
    """Threads for a long batch: USDRIG_THREADS (1 on a render farm that runs a process
    per core), else every core this process may use."""
    value = os.environ.get("USDRIG_THREADS", "").strip()
    if value:
        if not value.isdigit() or int(value) < 1:
            raise UsdrigError(f"USDRIG_THREADS: '{value}' is not a positive whole number")
        return int(value)
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)


def announce_compiling(*kernels) -> None:
    """One line on stderr before the first, otherwise silent ~20 s compile on a machine.
    Each caller names the kernels it is about to run (the evaluator its frame loop, bake
    its decomposition), so a kernel that only a later command compiles never makes every
    process announce; each set is checked once per process."""
    if kernels in _CHECKED:
        return
    _CHECKED.add(kernels)
    if needs_compiling(*kernels):
        print("usdrig: compiling the evaluator for this machine (once, about 20 s)", file=sys.stderr, flush=True)


_CHECKED: set[tuple] = set()


def _pool(threads: int) -> ThreadPoolExecutor:
    if threads not in _POOLS:
        _POOLS[threads] = ThreadPoolExecutor(threads, thread_name_prefix="usdrig-eval")
    return _POOLS[threads]


_NONE_KEPT = np.zeros(0, np.int64)  # no Xform rows copied out beside the full control worlds
OP_DEFAULTS = {P.SCALE: (1.0, 1.0, 1.0), P.ORIENT: (0.0, 0.0, 0.0, 1.0), P.TRANSFORM: np.eye(4)}


class ControlWorlds(Mapping):
    """Xform path -> (T, 4, 4) world, views into one (T, nx, 4, 4) array."""

    def __init__(self, worlds: np.ndarray, index: dict[Sdf.Path, int]):
        self.array, self._index = worlds, index

    def __getitem__(self, path: Sdf.Path) -> np.ndarray:
        return self.array[:, self._index[path]]

    def __iter__(self):
        return iter(self._index)

    def __len__(self) -> int:
        return len(self._index)


@dataclass
class Evaluation:
    times: np.ndarray
    local: np.ndarray  # (T, n, 4, 4) joint local transforms
    world: np.ndarray  # (T, n, 4, 4) joint world (skeleton space) transforms
    controls: ControlWorlds | None  # Xform path -> (T, 4, 4) world; None when not asked for


class Evaluator:
    """A rig loaded once from a stage; evaluate() reads the current values each call.

    A control's scale channel must be one uniform positive factor (scales.py): loading and
    every evaluate() after a change refuse one that is not, unless check_scales=False
    (validate, which reports it as a finding instead). Likewise a shot's opinion on a
    control, op or attribute the rig lacks (a misspelt name the evaluator would silently
    ignore, shot_typos.py) is refused, unless check_names=False."""

    def __init__(self, stage: Usd.Stage, file: str = "<stage>", check_scales: bool = True,
                 keep_schedule: bool = False, check_names: bool = True):
        if check_names:
            shot_typos.refuse(stage, file)
        self.stage = stage
        self.rig = read(stage, file)
        announce_compiling(run, curve_frames)
        self.values = TrackCache(stage, structure=("xformOpOrder", schema.CONTROL_CHANNELS), file=file)
        self.slots = SlotTable(self.values)
        self._scale_channels: list[tuple[Sdf.Path, Usd.Attribute]] = []
        self._scales_checked = -1 if check_scales else None  # the stage version last checked
        self._kept: tuple | None = None  # _kept_rows' last answer
        constraints = {path: Constraint(self, prim, path) for path, prim in self.rig.constraints.items()}
        operators = [op for op in (JOINT_OPERATORS[d.type_name](self, d) for d in self.rig.operators) if op.active]
        self.length_joints = [op.length_joint for op in operators if getattr(op, "length_joint", -1) >= 0]
        operators, phases = self._schedule(constraints, operators)
        if keep_schedule:  # what a rebuild of the rig elsewhere needs (usdrig.blender): the loaded
            # constraints, the joint operators in run order and each control-rig Xform's phase; only
            # on request, since they refer back to the evaluator (a cycle that keeps its stage, and
            # a layer edited on disk meanwhile, alive until the garbage collector runs)
            self.constraint_ops, self.run_order, self.phases = constraints, operators, phases
        self.index = {path: i for i, path in enumerate(self.rig.xform_order)}
        xforms, op_slots = self._xforms(phases, len(operators))
        driven_keys = self._driven_keys(op_slots)
        self.program = P.Program(self.slots.arrays(), xforms, _constraint_table([], {}, None, None), driven_keys,
                                 self._joints(), _stack([]), *_operator_tables([], self.index))
        self._rest_worlds = self._run(np.zeros(1), rest=True)[0][0]
        bad = np.flatnonzero(degenerate(self._rest_worlds))
        if len(bad):  # (a non-channel op scaled to zero, in the rig or in a shot): it cannot be inverted
            raise UsdrigError(f"{file}:{self.rig.xform_order[int(bad[0])]}: its rest transform is degenerate "
                              f"(scaled to zero, or not finite)")
        fk, ik, spline, twist = _operator_tables(operators, self.index)
        constraint_of = np.full(len(self.index), -1, np.int64)
        for row, path in enumerate(constraints):
            constraint_of[self.index[path]] = row
        self.program = self.program._replace(
            xforms=xforms._replace(constraint=constraint_of),
            constraints=_constraint_table(list(constraints.values()), self.index, self.rest_world,
                                          self.rig.bind_world),
            stack=_stack(operators), fk=fk, ik=ik, spline=spline, twist=twist)
        self._check_scales()

    def _schedule(self, constraints, operators):
        """Operators in run order, and the control-rig Xforms sorted by phase (parents and
        targets still first), for controls that ride on joints (schedule.py)."""
        rig = self.rig
        joint_targets = {path: [j for *_, j in c.targets if j >= 0] for path, c in constraints.items()}
        xform_targets = {path: [t for t, *_ in c.targets if t is not None] + ([c.base] if c.base else [])
                         for path, c in constraints.items()}
        deps = joint_dependencies(rig.xform_order, rig.xform_parent, joint_targets, xform_targets)
        operators, phases = schedule(operators, rig.parents, deps, rig.file)
        rig.xform_order = sorted(rig.xform_order, key=lambda path: phases[path])  # stable: still topological
        return operators, phases

    # ----------------------------------------------------------------------- loading

    def _xforms(self, phases, operators: int):
        first, kinds, inverse, channel, slots = [0], [], [], [], []
        op_slots = {}
        for path in self.rig.xform_order:
            for op in self.rig.xforms[path].ops:
                kind = OP_KINDS.get(op.kind)
                if kind is None:
                    raise UsdrigError(f"{self.rig.file}:{path}: unsupported xformOp type {op.kind}")
                default = OP_DEFAULTS.get(kind, 0.0 if P.OP_SIZE[kind] == 1 else (0.0, 0.0, 0.0))
                slot = self.slots.attribute(op.attr, default, P.OP_SIZE[kind], quaternion=kind == P.ORIENT)
                op_slots[id(op)] = slot
                if kind == P.SCALE and op.channel:
                    self._scale_channels.append((path, op.attr))
                kinds.append(kind)
                inverse.append(op.inverse)
                channel.append(op.channel)
                slots.append(slot)
            first.append(len(kinds))
        parent = [self.index[p] if (p := self.rig.xform_parent[path]) is not None else -1
                  for path in self.rig.xform_order]
        phase_counts = np.bincount(np.array([phases[path] for path in self.rig.xform_order], np.int64),
                                   minlength=operators + 1)
        return P.Xforms(P.ints(parent), P.ints(first), P.ints(kinds), P.bools(inverse), P.bools(channel),
                        P.ints(slots), P.ints(np.full(len(parent), -1)), P.ranges(phase_counts)), op_slots

    def _driven_keys(self, op_slots) -> P.DrivenKeys:
        drivers, driven, counts, xs_all, ys_all, influences = [], [], [], [], [], []
        for dk in self.rig.driven_keys:
            target = target_prim(self.stage, dk, "usdrig:driven")
            driver = target_attr(self.stage, dk, "usdrig:driver")
            if target is None or driver is None or target.GetPath() not in self.rig.xforms:
                continue
            channel = str(dk.GetAttribute("usdrig:drivenChannel").Get())
            xs = np.array(dk.GetAttribute("usdrig:driverValues").Get() or [], float)
            ys = np.array(dk.GetAttribute("usdrig:drivenValues").Get() or [], float)
            if len(xs) == 0 or len(xs) != len(ys) or np.any(np.diff(xs) <= 0):
                raise UsdrigError(f"{self.rig.file}:{dk.GetPath()}: driverValues must increase and match drivenValues")
            op = self.rig.xforms[target.GetPath()].channel_op(channel[:-1])
            if op is None:
                raise UsdrigError(f"{self.rig.file}:{dk.GetPath()}: {target.GetPath()} has no {channel[:-1]} op")
            axis = _driven_axis(op, channel)
            if axis is None:
                raise UsdrigError(f"{self.rig.file}:{dk.GetPath()}: drives {channel}, which the op "
                                  f"{op.attr.GetName()} of {target.GetPath()} does not have")
            drivers.append(self.slots.attribute(driver, 0.0, 1))
            driven.append(op_slots[id(op)] + axis)
            influences.append(input_slot(self, dk, "influence", 1.0))
            counts.append(len(xs))
            xs_all.append(xs)
            ys_all.append(ys)
        return P.DrivenKeys(P.ints(drivers), P.ints(driven), P.ranges(counts),
                            P.floats(np.concatenate(xs_all) if xs_all else []),
                            P.floats(np.concatenate(ys_all) if ys_all else []), P.ints(influences))

    def _joints(self) -> P.Joints:
        rig = self.rig
        below = []
        for j in range(len(rig.tokens)):
            found, stack = [], list(rig.children[j])
            while stack:
                k = stack.pop()
                found.append(k)
                stack.extend(rig.children[k])
            below.append(sorted(found))
        return P.Joints(P.ints(rig.parents), P.floats(rig.rest_local, (4, 4)), P.ranges([len(b) for b in below]),
                        P.ints([k for b in below for k in b]))

    def scale_problems(self) -> list[tuple[Sdf.Path, str]]:
        """(control, what is wrong) for every control whose scale channel is authored
        non-uniform or not positive, in any time sample."""
        found = []
        for path, attr in self._scale_channels:
            why = scale_problem(self.values.track(attr, OP_DEFAULTS[P.SCALE]))
            if why is not None:
                found.append((path, f"{attr.GetName()} {why}: a control scales by one uniform positive factor"))
        return found

    def _check_scales(self) -> None:
        """Refuse a bad scale channel, once per change of the stage (not when check_scales=False)."""
        if self._scales_checked is None or self._scales_checked == self.values.version:
            return
        problems = self.scale_problems()
        if problems:
            path, message = problems[0]
            raise UsdrigError(f"{self.rig.file}:{path}: {message}")
        self._scales_checked = self.values.version

    def _check_structure(self) -> None:
        """Refuse to evaluate once a control-rig Xform's xformOpOrder (or a control's
        channels) changed after loading: the compiled ops would no longer be the prim's."""
        changed = self.values.restructured
        if changed is not None and changed.GetPrimPath() in self.rig.xforms:
            raise UsdrigError(f"{self.rig.file}:{changed.GetPrimPath()}: its {changed.name} changed after the rig "
                              f"was loaded; load the rig again (a new Evaluator) to evaluate it")

    def rest_world(self, path: Sdf.Path) -> np.ndarray:
        """The rest world of a control-rig Xform: channels at identity, constraints off."""
        return self._rest_worlds[self.index[path]]

    # ----------------------------------------------------------------------- evaluation

    def _run(self, times: np.ndarray, rest: bool = False, keep_controls: bool = True, finite: bool = True,
             kept: np.ndarray = _NONE_KEPT):
        """Run the compiled frame loop. A long batch is cut into chunks that the threads take
        in turn, so a core busy with something else delays only its chunk, not half the
        batch; frames are independent, so the result is the same bit for bit. A frame whose
        joints are not finite is an error, unless finite=False (looking for its cause).
        Returns (every Xform's world, or None unless keep_controls; the worlds of the rows
        `kept`; joint locals; joint worlds)."""
        program = self.program._replace(slots=self.slots.arrays())
        count = len(times)
        joints = 0 if rest else len(self.rig.tokens)
        local = np.empty((count, joints, 4, 4))
        world = np.empty((count, joints, 4, 4))
        threads = min(thread_count(), max(1, count // FRAMES_PER_CHUNK))
        pieces = 1 if threads == 1 else min(threads * CHUNKS_PER_THREAD, count // FRAMES_PER_CHUNK)
        bounds = np.linspace(0, count, pieces + 1).astype(int)
        chunks = [slice(a, b) for a, b in zip(bounds[:-1], bounds[1:])]
        controls = np.empty((count if keep_controls else len(chunks), len(self.index), 4, 4))
        kept_worlds = np.empty((count, len(kept), 4, 4))

        def chunk(i: int) -> int:
            s = chunks[i]
            out = controls[s] if keep_controls else controls[i:i + 1]  # else a scratch per chunk
            work = P.work_for(program)
            run(program, times[s], work, out, kept, kept_worlds[s], local[s], world[s], rest)
            return -1 if work.bad[0] < 0 else s.start + int(work.bad[0])

        bad = [chunk(0)] if len(chunks) == 1 else list(_pool(threads).map(chunk, range(len(chunks))))
        if finite and any(f >= 0 for f in bad):
            self._not_finite(times, world, min(f for f in bad if f >= 0))
        return controls if keep_controls else None, kept_worlds, local, world

    def _not_finite(self, times, world, frame: int):
        """One line naming the cause: the first control-rig Xform whose world is degenerate
        (scaled to zero, or not finite) at that time, else the first joint affected."""
        time = float(times[frame])
        controls = self._run(np.array([time]), finite=False)[0]
        bad = np.flatnonzero(degenerate(controls[0]))
        if len(bad):
            where = self.rig.xform_order[int(bad[0])]
            raise UsdrigError(f"{self.rig.file}:{where}: its world transform is degenerate at time {time:g} "
                              f"(scaled to zero?), so the joints it drives are not finite")
        broken = np.flatnonzero(~np.isfinite(world[frame]).all(axis=(1, 2)))
        joint = self.rig.tokens[int(broken[0])] if len(broken) else "transforms"
        raise UsdrigError(f"{self.rig.file}:{self.rig.skeleton.GetPath()}: joint {joint} is not finite "
                          f"(or beyond float range) at time {time:g}")

    def evaluate(self, times, controls: bool | Sequence[Sdf.Path] = True, finite: bool = True) -> Evaluation:
        """Joints and, unless controls=False, every control-rig Xform's world at times, or
        only those of the Xform paths given. A batch that only needs the joints (baking), or
        some controls, skips storing the other worlds. A frame whose joints are not finite
        is an error naming its cause, unless finite=False (validate reports such frames)."""
        try:
            times = np.array(np.atleast_1d(times), dtype=float)  # a writable copy: one compiled type
        except (TypeError, ValueError):
            raise UsdrigError(f"{self.rig.file}: times must be numbers") from None
        if times.ndim != 1 or not np.all(np.isfinite(times)):
            raise UsdrigError(f"{self.rig.file}: times must be a list of finite numbers")
        self._check_structure()
        self._check_scales()
        if isinstance(controls, bool):
            worlds, _, local, world = self._run(times, keep_controls=controls, finite=finite)
            return Evaluation(times, local, world, ControlWorlds(worlds, self.index) if controls else None)
        rows, index = self._kept_rows(controls)
        _, worlds, local, world = self._run(times, keep_controls=False, finite=finite, kept=rows)
        return Evaluation(times, local, world, ControlWorlds(worlds, index))

    def _kept_rows(self, paths: Sequence[Sdf.Path]) -> tuple[np.ndarray, dict[Sdf.Path, int]]:
        """Xform rows of the paths, and path -> position; kept for the last sequence asked for
        (a caller that asks for the same controls every pose pays the look-ups once)."""
        if self._kept is None or self._kept[0] is not paths:
            paths = tuple(paths) if not isinstance(paths, tuple) else paths
            self._kept = (paths, P.ints([self.index[p] for p in paths]), {p: k for k, p in enumerate(paths)})
        return self._kept[1], self._kept[2]


def _driven_axis(op, channel: str) -> int | None:
    """The component of the op's value that a driven key of channel ('rotateX', 'translateZ')
    adds to: the axis of a three-component op; 0 for a single-axis rotate about that axis;
    None where the op has no such component (an orient, another axis, an unknown name)."""
    if channel[-1:] not in ("X", "Y", "Z") or channel[:-1] not in ("rotate", "translate"):
        return None
    if op.kind in SINGLE_AXIS:
        return 0 if SINGLE_AXIS[op.kind] == "XYZ".index(channel[-1]) else None
    if op.kind == UsdGeom.XformOp.TypeOrient:
        return None
    return "XYZ".index(channel[-1])


def _constraint_table(constraints, index, rest_world, bind_world) -> P.Constraints:
    kinds, rests, counts, targets, inverse_rests, weights, inverted = [], [], [], [], [], [], []
    joints, rest_points, bounded = [], [], []
    influences, bases, inverse_base_rests = [], [], []
    for c in constraints:
        kinds.append(c.kind)
        influences.append(c.influence)
        bases.append(index[c.base] if c.base is not None else -1)
        inverse_base_rests.append(np.linalg.inv(rest_world(c.base)) if c.base is not None else np.eye(4))
        rests.append(rest_world(c.constrained))
        counts.append(len(c.targets))
        for path, slot, inv, clamped, joint in c.targets:
            bounded.append(clamped)
            targets.append(index[path] if path is not None else -1)
            joints.append(joint)
            target_rest = rest_world(path) if path is not None else bind_world[joint]
            inverse_rests.append(np.linalg.inv(target_rest))
            rest_points.append(target_rest[3, :3])
            weights.append(slot)
            inverted.append(inv)
    return P.Constraints(P.ints(kinds), P.floats(rests, (4, 4)), P.ranges(counts), P.ints(targets),
                         P.ints(joints), P.floats(inverse_rests, (4, 4)), P.floats(rest_points, (3,)), P.ints(weights),
                         P.bools(inverted), P.bools(bounded), P.ints(influences),
                         P.ints(bases), P.floats(inverse_base_rests, (4, 4)))


STACK_KINDS = {"FkDriver": P.FK, "TwoBoneIk": P.TWO_BONE_IK, "SplineIk": P.SPLINE_IK, "TwistDistribution": P.TWIST}


def _stack(operators) -> P.Stack:
    rows = {kind: 0 for kind in STACK_KINDS.values()}
    kinds, index, influence = [], [], []
    for op in operators:
        kind = STACK_KINDS[type(op).__name__]
        kinds.append(kind)
        index.append(rows[kind])
        rows[kind] += 1
        influence.append(op.influence)
    return P.Stack(P.ints(kinds), P.ints(index), P.ints(influence))


def _operator_tables(operators, index):
    """The four joint-operator tables, each row from its operator's row()."""
    rows = {kind: [op.row(index) for op in operators if STACK_KINDS[type(op).__name__] == kind]
            for kind in STACK_KINDS.values()}

    def columns(kind):
        return lambda name: [row[name] for row in rows[kind]]

    def ragged(column):  # per-row lists -> (CSR offsets, concatenated values)
        return P.ranges([len(v) for v in column]), [x for v in column for x in v]

    fk = columns(P.FK)
    fk_table = P.FkDrivers(P.ints(fk("joint")), P.ints(fk("control")), P.ints(fk("space")), P.bools(fk("rotate_only")),
                           P.bools(fk("parent_space")), P.floats(fk("offset"), (4, 4)), P.floats(fk("after"), (4, 4)),
                           P.ints(fk("length_joint")), P.ints(fk("length")), P.ints(fk("volume")),
                           P.ints(fk("carrier")), P.floats(fk("carrier_scale")), P.floats(fk("parent_scale")))
    ik = columns(P.TWO_BONE_IK)
    ik_table = P.TwoBoneIks(
        P.ints(ik("joints"), 3), P.ints(ik("goal")), P.ints(ik("pole")), P.ints(ik("lock_target")),
        P.floats(ik("goal_offset"), (4, 4)), P.ints(ik("stretch")), P.ints(ik("lock")), P.ints(ik("twist")),
        P.ints(ik("softness")), P.ints(ik("volume")), P.floats(ik("rest_reach")),
        P.floats(ik("lengths"), (2,)), P.ints(ik("carrier")), P.floats(ik("carrier_scale")),
        P.floats(ik("rest_dir"), (3,)),
        P.floats(ik("rest_bend"), (3,)),
        P.floats(ik("signs"), (2,)), P.ints(ik("spring")), P.ints(ik("spring_end")), P.floats(ik("spring_v"), (3,)),
        P.floats(ik("spring_w"), (3,)), P.floats(ik("spring_hold"), (3,)))
    sp = columns(P.SPLINE_IK)
    first, joints = ragged(sp("joints"))
    sp_table = P.SplineIks(
        first, P.ints(joints), P.floats(ragged(sp("fractions"))[1]), P.floats(ragged(sp("offsets"))[1], (3,)),
        P.floats(ragged(sp("lengths"))[1]),
        P.floats(ragged(sp("rest_frame_t"))[1], (3, 3)), P.floats(ragged(sp("rest_rot"))[1], (3, 3)),
        P.ints(sp("start")), P.ints(sp("end")), P.ints(sp("mid")), P.floats(sp("inverse_start"), (4, 4)),
        P.floats(sp("inverse_end"), (4, 4)), P.ints(sp("mid_parent")), P.floats(sp("mid_rest"), (3,)),
        P.ints(sp("stretch")), P.ints(sp("volume")),
        P.floats(sp("rest_points"), (4, 3)), P.floats(sp("x_start"), (3,)), P.floats(sp("x_end"), (3,)),
        P.floats(sp("rest_length")), P.ints(sp("carrier")), P.floats(sp("carrier_scale")))
    tw = columns(P.TWIST)
    first, joints = ragged(tw("joints"))
    tw_table = P.Twists(P.ints(tw("source")), P.ints(tw("reference")), first, P.ints(joints),
                        P.floats(ragged(tw("fractions"))[1]), P.floats(tw("rest_relative_t"), (3, 3)),
                        P.bools(tw("axis_on_source")))
    return fk_table, ik_table, sp_table, tw_table


def evaluate(stage: Usd.Stage, times) -> np.ndarray:
    """Joint local transforms (n_times, n_joints, 4, 4) of the rig on a stage."""
    return Evaluator(stage).evaluate(times).local
