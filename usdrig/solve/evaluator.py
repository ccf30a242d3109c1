"""The reference evaluator: control transforms, then the joint constraint stack.

Order of work for a batch of times:
1. driven keys add their outputs to the op channels they drive;
2. every Xform of the control rig gets its world transform, parents and constraint targets
   first (the order is computed once when the rig is loaded; cycles are rejected there);
3. joints start at their rest locals and each joint operator, in stack order, blends its
   result in by its influence.
The rig's structure (prims, relationships, rest placements) is read once, when the
Evaluator is made; values (channels, attributes, time samples) are read at every
evaluate(), so a pipeline can change controls and evaluate again. Worlds are relative to
the character's SkelRoot, the space the skeleton's bind transforms are authored in.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pxr import Sdf, Usd

from ..errors import UsdrigError
from . import mathx
from .operators import JOINT_OPERATORS, Constraint, driven_key_curve
from .rigdata import RigData, read, target_attr, target_prim
from .values import TrackCache
from .xforms import SINGLE_AXIS


@dataclass
class Evaluation:
    times: np.ndarray
    local: np.ndarray  # (T, n, 4, 4) joint local transforms
    world: np.ndarray  # (T, n, 4, 4) joint world (skeleton space) transforms
    controls: dict[Sdf.Path, np.ndarray]  # Xform path -> (T, 4, 4) world


class Values(TrackCache):
    """Attribute values, each attribute's track read once and kept until USD changes it."""

    def scalar(self, attr: Usd.Attribute, times: np.ndarray) -> np.ndarray:
        return self.track(attr, 0.0).at(times).reshape(len(times))


class Pose:
    """Joint locals with lazily computed, cached worlds (invalidated below a change)."""

    def __init__(self, rig: RigData, count: int):
        self.parents = rig.parents
        self.local = np.broadcast_to(rig.rest_local, (count,) + rig.rest_local.shape).copy()
        self._world: list[np.ndarray | None] = [None] * len(rig.tokens)
        self._children = rig.children
        self._identity = np.broadcast_to(np.eye(4), (count, 4, 4))

    def world(self, j: int) -> np.ndarray:
        w = self._world[j]
        if w is None:
            p = self.parents[j]
            w = self.local[:, j] if p < 0 else self.local[:, j] @ self.world(p)
            self._world[j] = w
        return w

    def _invalidate(self, j: int) -> None:
        stack = [j]
        while stack:
            k = stack.pop()
            if self._world[k] is not None or k == j:
                self._world[k] = None
                stack.extend(self._children[k])

    def set_local(self, j: int, m: np.ndarray) -> None:
        self.local[:, j] = m
        self._invalidate(j)

    def parent_world(self, j: int) -> np.ndarray:
        p = self.parents[j]
        return self._identity if p < 0 else self.world(p)

    def set_world(self, j: int, w: np.ndarray, influence: np.ndarray, rotate_only: bool = False) -> None:
        target = w @ mathx.similarity_inverse(self.parent_world(j))
        if rotate_only:
            _, rot, _ = mathx.decompose(target)
            cs, _, ct = mathx.decompose(self.local[:, j])
            target = mathx.to4(rot * cs[:, None, None], ct)
        self.set_local(j, mathx.blend_local(self.local[:, j], target, influence))

    def set_chain(self, joints: list[int], worlds: list[np.ndarray], influence: np.ndarray) -> None:
        """Blend a solved chain in: each target local is taken against the solved parent
        (not the blended one), so influence blends the chain's locals, as FK/IK blends do."""
        targets = {}
        for j, w in zip(joints, worlds):
            p = self.parents[j]
            parent = targets[p] if p in targets else self.parent_world(j)
            targets[j] = w
            self.set_local(j, mathx.blend_local(self.local[:, j], w @ mathx.similarity_inverse(parent), influence))

    def all_worlds(self) -> np.ndarray:
        return np.stack([self.world(j) for j in range(len(self.parents))], axis=1)


class Evaluator:
    """A rig loaded once from a stage; evaluate() reads the current values each call."""

    def __init__(self, stage: Usd.Stage, file: str = "<stage>"):
        self.stage = stage
        self.rig = read(stage, file)
        self.values = Values(stage)
        self._driven_key = None
        self._driven = self._resolve_driven_keys()
        self._constraints = {path: Constraint(self, prim, path) for path, prim in self.rig.constraints.items()}
        self._rest = {k: v[0] for k, v in self._control_worlds(np.zeros(1), rest=True).items()}
        for c in self._constraints.values():
            c.resolve_rest(self)
        self._operators = []
        for data in self.rig.operators:
            op = JOINT_OPERATORS[data.type_name](self, data)
            if op.active:
                op.resolve_rest()
                self._operators.append(op)

    def _resolve_driven_keys(self):
        out = []
        for dk in self.rig.driven_keys:
            driven = target_prim(self.stage, dk, "usdrig:driven")
            driver = target_attr(self.stage, dk, "usdrig:driver")
            if driven is None or driver is None or driven.GetPath() not in self.rig.xforms:
                continue
            channel = str(dk.GetAttribute("usdrig:drivenChannel").Get())
            xs = np.array(dk.GetAttribute("usdrig:driverValues").Get() or [], float)
            ys = np.array(dk.GetAttribute("usdrig:drivenValues").Get() or [], float)
            if len(xs) == 0 or len(xs) != len(ys) or np.any(np.diff(xs) <= 0):
                raise UsdrigError(f"{self.rig.file}:{dk.GetPath()}: driverValues must increase and match drivenValues")
            op = self.rig.xforms[driven.GetPath()].channel_op(channel[:-1])
            if op is None:
                raise UsdrigError(f"{self.rig.file}:{dk.GetPath()}: {driven.GetPath()} has no {channel[:-1]} op")
            out.append((driver, xs, ys, op, "XYZ".index(channel[-1]), op.kind in SINGLE_AXIS))
        return out

    def rest_world(self, path: Sdf.Path) -> np.ndarray:
        return self._rest[path]

    def _driven_additions(self, times: np.ndarray) -> None:
        """Driven-key outputs onto their ops: (1, ...) when every driver is constant, and only
        recomputed when the stage changed, the times changed, or a driver is animated."""
        animated = any(self.values.track(driver, 0.0).animated for driver, *_ in self._driven)
        key = (self.values.version, times.tobytes() if animated else None)
        if key == self._driven_key:
            return
        self._driven_key = key
        pick = times if animated else times[:1]
        for _, _, _, op, _, _ in self._driven:
            op.added = None
        touched = set()
        for driver, xs, ys, op, axis, single in self._driven:
            out = driven_key_curve(xs, ys, self.values.scalar(driver, pick))
            add = out if single else np.zeros((len(pick), 3))
            if not single:
                add[:, axis] = out
            op.added = add if op.added is None else op.added + add
            touched.add(id(op))
        for xf in self.rig.xforms.values():
            if any(id(op) in touched for op in xf.ops):
                xf.added_stamp += 1

    def _control_worlds(self, times: np.ndarray, rest: bool = False) -> dict[Sdf.Path, np.ndarray]:
        if not rest:
            self._driven_additions(times)
        worlds: dict[Sdf.Path, np.ndarray] = {}
        count = len(times)
        for path in self.rig.xform_order:
            local = self.rig.xforms[path].matrices(times, self.values, rest=rest)
            parent = self.rig.xform_parent[path]
            world = local if parent is None else local @ worlds[parent]
            if not rest and path in self._constraints:
                world = self._constraints[path](self, np.broadcast_to(world, (count, 4, 4)), worlds, times)
            worlds[path] = world
        return {p: (w if w.shape[0] == count else np.broadcast_to(w, (count, 4, 4))) for p, w in worlds.items()}

    def evaluate(self, times) -> Evaluation:
        times = np.atleast_1d(np.asarray(times, float))
        controls = self._control_worlds(times)
        pose = Pose(self.rig, len(times))
        for op in self._operators:
            influence = np.clip(op.influence(times), 0.0, 1.0)
            if np.any(influence > 0.0):
                op(pose, controls, times, influence)
        return Evaluation(times, pose.local, pose.all_worlds(), controls)


def evaluate(stage: Usd.Stage, times) -> np.ndarray:
    """Joint local transforms (n_times, n_joints, 4, 4) of the rig on a stage."""
    return Evaluator(stage).evaluate(times).local
