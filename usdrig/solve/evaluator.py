"""The reference evaluator: control transforms, then the joint constraint stack.

Order of work for a batch of times:
1. driven keys add their outputs to the op channels they drive;
2. every Xform of the control rig gets its world transform, parents and constraint targets
   first (the order is computed once when the rig is loaded; cycles are rejected there);
3. joints start at their rest locals and each joint operator, in stack order, blends its
   result in by its influence.
Worlds are relative to the character's SkelRoot, the space the skeleton's bind
transforms are authored in.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pxr import Sdf, Usd

from ..errors import UsdrigError
from . import mathx, operators
from .rigdata import RigData, read, target_attr, target_prim
from .values import sample
from .xforms import SINGLE_AXIS


@dataclass
class Evaluation:
    times: np.ndarray
    local: np.ndarray  # (T, n, 4, 4) joint local transforms
    world: np.ndarray  # (T, n, 4, 4) joint world (skeleton space) transforms
    controls: dict[Sdf.Path, np.ndarray]  # Xform path -> (T, 4, 4) world


class Pose:
    """Joint locals with lazily computed, cached worlds (invalidated below a change)."""

    def __init__(self, rig: RigData, count: int):
        self.rig = rig
        self.parents = rig.parents
        self.local = np.broadcast_to(rig.rest_local, (count,) + rig.rest_local.shape).copy()
        self._world: list[np.ndarray | None] = [None] * len(rig.tokens)
        self._children = [[] for _ in rig.tokens]
        for i, p in enumerate(self.parents):
            if p >= 0:
                self._children[p].append(i)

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
        if p < 0:
            return np.broadcast_to(np.eye(4), self.local[:, j].shape)
        return self.world(p)

    def set_world(self, j: int, w: np.ndarray, influence: np.ndarray, rotate_only: bool = False) -> None:
        target = w @ np.linalg.inv(self.parent_world(j))
        current = self.local[:, j]
        if rotate_only:
            s, rot, _ = mathx.decompose(target)
            cs, _, ct = mathx.decompose(current)
            target = mathx.to4(rot * cs[:, None, None], ct)
        self.set_local(j, mathx.blend_local(current, target, influence))

    def set_chain(self, joints: list[int], worlds: list[np.ndarray], influence: np.ndarray) -> None:
        """Blend a solved chain in: each target local is taken against the solved parent
        (not the blended one), so influence blends the chain's locals, as FK/IK blends do."""
        targets = {}
        for j, w in zip(joints, worlds):
            p = self.parents[j]
            parent = targets[p] if p in targets else self.parent_world(j)
            targets[j] = w
            local = w @ np.linalg.inv(parent)
            self.set_local(j, mathx.blend_local(self.local[:, j], local, influence))

    def all_worlds(self) -> np.ndarray:
        return np.stack([self.world(j) for j in range(len(self.rig.tokens))], axis=1)


class Evaluator:
    """A rig loaded once from a stage; evaluate() reads the current values each call."""

    def __init__(self, stage: Usd.Stage, file: str = "<stage>"):
        self.stage = stage
        self.rig = read(stage, file)
        self._rest: dict[Sdf.Path, np.ndarray] = {}
        zero = np.zeros(1)
        self._rest = self._control_worlds(zero, rest=True)
        self._rest = {k: v[0] for k, v in self._rest.items()}

    # ------------------------------------------------------------------ values
    def attr_value(self, attr: Usd.Attribute | None, times: np.ndarray, missing: float = 0.0) -> np.ndarray:
        if attr is None:
            return np.full(len(times), missing)
        return sample(attr, times, missing).reshape(len(times))

    def input_value(self, prim: Usd.Prim, name: str, times: np.ndarray, default: float = 0.0) -> np.ndarray:
        """An operator input: its driving attribute when targeted (missing -> 0), else its own value."""
        rel = prim.GetRelationship(f"usdrig:{name}Attr")
        if rel and rel.GetTargets():
            return self.attr_value(target_attr(self.stage, prim, f"usdrig:{name}Attr"), times, 0.0)
        attr = prim.GetAttribute(f"usdrig:{name}")
        return self.attr_value(attr if attr and attr.HasValue() else None, times, default)

    # ------------------------------------------------------------------ controls
    def _apply_driven_keys(self, times: np.ndarray) -> None:
        for xf in self.rig.xforms.values():
            for op in xf.ops:
                op.added = None
        for dk in self.rig.driven_keys:
            driven = target_prim(self.stage, dk, "usdrig:driven")
            driver = target_attr(self.stage, dk, "usdrig:driver")
            if driven is None or driver is None or driven.GetPath() not in self.rig.xforms:
                continue
            channel = str(dk.GetAttribute("usdrig:drivenChannel").Get())
            xs = np.array(dk.GetAttribute("usdrig:driverValues").Get() or [], float)
            ys = np.array(dk.GetAttribute("usdrig:drivenValues").Get() or [], float)
            if len(xs) == 0 or len(xs) != len(ys):
                raise UsdrigError(f"{self.rig.file}:{dk.GetPath()}: driverValues and drivenValues differ in length")
            out = operators.driven_key_curve(xs, ys, self.attr_value(driver, times))
            op = self.rig.xforms[driven.GetPath()].channel_op(channel[:-1])
            if op is None:
                raise UsdrigError(f"{self.rig.file}:{dk.GetPath()}: {driven.GetPath()} has no {channel[:-1]} op")
            axis = "XYZ".index(channel[-1])
            single = op.kind in SINGLE_AXIS
            add = np.zeros((len(times),) if single else (len(times), 3))
            if single:
                add += out
            else:
                add[:, axis] = out
            op.added = add if op.added is None else op.added + add

    def _control_worlds(self, times: np.ndarray, rest: bool = False) -> dict[Sdf.Path, np.ndarray]:
        if not rest:
            self._apply_driven_keys(times)
        worlds: dict[Sdf.Path, np.ndarray] = {}
        for path in self.rig.xform_order:
            local = self.rig.xforms[path].matrices(times, rest=rest)
            parent = self.rig.xform_parent[path]
            world = local if parent is None else local @ worlds[parent]
            constraint = self.rig.constraints.get(path)
            if constraint is not None and not rest:
                world = operators.constraint(self, constraint, world, self._rest[path], worlds, times)
            worlds[path] = world
        return worlds

    def rest_world(self, path: Sdf.Path) -> np.ndarray:
        return self._rest[path]

    # ------------------------------------------------------------------ joints
    def evaluate(self, times) -> Evaluation:
        times = np.atleast_1d(np.asarray(times, float))
        controls = self._control_worlds(times)
        pose = Pose(self.rig, len(times))
        for op in self.rig.operators:
            influence = self.input_value(op.prim, "influence", times, 1.0)
            influence = np.clip(influence, 0.0, 1.0)
            if not np.any(influence > 0.0):
                continue
            operators.JOINT_OPERATORS[op.type_name](self, op, pose, controls, times, influence)
        return Evaluation(times, pose.local, pose.all_worlds(), controls)


def evaluate(stage: Usd.Stage, times) -> np.ndarray:
    """Joint local transforms (n_times, n_joints, 4, 4) of the rig on a stage."""
    return Evaluator(stage).evaluate(times).local
