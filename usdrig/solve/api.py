"""The public evaluator, `usdrig.Evaluator`: a rig loaded once, evaluated at any times.

The compiled evaluator (evaluator.py) works in the character's own spaces: joints in
skeleton space, control-rig Xforms relative to the prim that holds the rig (the SkelRoot).
This front gives a pipeline names and spaces: joint tokens, control paths, and worlds in
'world' space (the stage's world: the SkelRoot's and the Skeleton's own placement
included, as UsdGeom.XformCache and UsdSkel.SkeletonQuery compute them) or in 'skeleton'
space (the space of the Skeleton's bind transforms). The placements are read through
pxr, again only after USD reports a change, and multiplied in only when a world is asked
for, so an evaluation costs what the compiled frame loop costs.
"""
from __future__ import annotations

import os
from typing import NamedTuple

import numpy as np
from pxr import Sdf, Usd, UsdGeom

from .. import schema
from ..errors import UsdrigError
from ..layers import open_stage
from .evaluator import Evaluation
from .evaluator import Evaluator as Solver

SPACES = ("world", "skeleton")
_IDENTITY = np.eye(4)


class _Placement(NamedTuple):
    """Matrices that carry the solver's spaces into the stage world and skeleton space,
    each (1, 4, 4) when the placement is static, (T, 4, 4) when it is animated, and None
    where it is exactly the identity (nothing to multiply: the usual case)."""

    skeleton: np.ndarray | None  # skeleton space -> world: the Skeleton prim's local-to-world
    group_of: np.ndarray  # (controls,) row in the two lists below
    to_world: list[np.ndarray | None]  # per holder prim: the solver's control space -> world
    to_skeleton: list[np.ndarray | None]  # per holder prim: the solver's control space -> skeleton space


def _unless_identity(matrices: np.ndarray) -> np.ndarray | None:
    return None if np.array_equal(matrices, np.broadcast_to(_IDENTITY, matrices.shape)) else matrices


def _times(matrices: np.ndarray, placement: np.ndarray | None) -> np.ndarray:
    """(T, n, 4, 4) @ (1 or T, 4, 4); the matrices themselves for an identity placement."""
    return matrices if placement is None else matrices @ placement[:, None]


class Poses:
    """What Evaluator.evaluate() returns: the rig at some times, as numpy arrays.

    Matrices are 4x4 in USD's row-vector convention (translation in the last row, the
    layout of Gf.Matrix4d and of np.array(Gf.Matrix4d)). Joints are in skeleton order (the
    order of the Skeleton's and a SkelAnimation's `joints`); controls in stage order.
    """

    def __init__(self, evaluator: Evaluator, solved: Evaluation, placement: _Placement):
        self.times: np.ndarray = solved.times  # (T,)
        self.joints: tuple[str, ...] = evaluator.joints  # joint tokens
        self.names: tuple[str, ...] = evaluator.names  # joint leaf names
        self.controls: tuple[str, ...] = evaluator.controls if solved.controls is not None else ()
        self.local: np.ndarray = solved.local  # (T, joints, 4, 4) joint local transforms
        self._solved, self._placement = solved, placement
        self._cache: dict[tuple[str, str], np.ndarray] = {}

    def joint_worlds(self, space: str = "world") -> np.ndarray:
        """(T, joints, 4, 4): every joint's world in the stage ('world') or in skeleton space."""
        _check_space(space)
        if space == "skeleton":
            return self._solved.world
        key = ("joints", space)
        if key not in self._cache:
            self._cache[key] = _times(self._solved.world, self._placement.skeleton)
        return self._cache[key]

    def control_worlds(self, space: str = "world") -> np.ndarray:
        """(T, controls, 4, 4): every control's world in the stage ('world') or in skeleton
        space, in the order of `controls`."""
        _check_space(space)
        if self._solved.controls is None:
            raise UsdrigError("control worlds were not evaluated (evaluate(..., controls=False))")
        key = ("controls", space)
        if key not in self._cache:
            out = self._solved.controls.array  # (T, controls, 4, 4): only the controls were kept
            matrices = self._placement.to_world if space == "world" else self._placement.to_skeleton
            if len(matrices) == 1:  # every control hangs from one prim, the SkelRoot
                out = _times(out, matrices[0])
            else:  # some controls reset the transform stack, or hang from elsewhere
                out = out.copy()
                for group, placement in enumerate(matrices):
                    members = np.flatnonzero(self._placement.group_of == group)
                    out[:, members] = _times(out[:, members], placement)
            self._cache[key] = out
        return self._cache[key]


class Evaluator:
    """A rig on a stage (or in a file), loaded once and evaluated at any times.

        evaluator = usdrig.Evaluator(stage)          # or usdrig.Evaluator("shot.usda")
        poses = evaluator.evaluate([1, 2, 3])        # any number of times, as often as needed
        poses.local                                  # (3, joints, 4, 4)
        poses.joint_worlds("world")                  # or "skeleton"
        poses.control_worlds()                       # (3, controls, 4, 4)

    Values are re-read after USD reports a change, so a pipeline can edit the stage and
    evaluate again; the rig's structure (prims, targets, rest placements) is read once.
    """

    def __init__(self, stage: Usd.Stage | str | os.PathLike, file: str | None = None):
        if not isinstance(stage, Usd.Stage):
            file = str(stage) if file is None else file
            stage = open_stage(stage)
        self.stage = stage
        self.file = file or stage.GetRootLayer().identifier
        self._solver = solver = Solver(stage, self.file)
        rig = solver.rig
        self.skeleton: str = str(rig.skeleton.GetPath())
        self.joints: tuple[str, ...] = tuple(rig.tokens)
        self.names: tuple[str, ...] = tuple(t.rsplit("/", 1)[-1] for t in rig.tokens)
        controls = [p for p in rig.xforms if schema.has_api(stage.GetPrimAtPath(p), schema.CONTROL_API)]
        self.controls: tuple[str, ...] = tuple(str(p) for p in controls)
        self.operators: tuple[str, ...] = tuple(str(op.prim.GetPath()) for op in rig.operators)  # stack order
        self._control_paths = tuple(controls)  # one tuple, so the solver looks its rows up once
        self._holders = [_holder(rig, p) for p in controls]  # the prim each control's world hangs from
        self._static: tuple[int, _Placement] | None = None

    @property
    def has_rig(self) -> bool:
        """Whether the skeleton carries a rig: at least one control and one joint operator
        (a plain export of the skeleton has neither, and evaluates to its rest pose)."""
        return bool(self.controls) and bool(self.operators)

    def evaluate(self, times, controls: bool = True) -> Poses:
        """The rig at times (a number or a sequence). controls=False skips the control
        worlds (what baking needs: joint locals), which saves their storage in long batches."""
        solved = self._solver.evaluate(times, self._control_paths if controls else False)
        return Poses(self, solved, self._placement(solved.times))

    # ----------------------------------------------------------------------- placement

    def _placement(self, times: np.ndarray) -> _Placement:
        version = self._solver.values.version
        if self._static is not None and self._static[0] == version:
            return self._static[1]
        skeleton = self._solver.rig.skeleton.GetPrim()
        holders = sorted({h for h in self._holders if h is not None}, key=str)
        prims = [skeleton] + [self.stage.GetPrimAtPath(h) for h in holders]
        animated = any(_might_vary(p) for p in prims)
        # a static placement is the same at every numeric time (a single time sample is held),
        # not at the Default time, which ignores samples
        caches = ([UsdGeom.XformCache(Usd.TimeCode(t)) for t in times] if animated
                  else [UsdGeom.XformCache(Usd.TimeCode.EarliestTime())])
        skel_world = np.array([_world(c, skeleton) for c in caches])
        to_world, to_skeleton = [], []
        for path in holders:
            prim = self.stage.GetPrimAtPath(path)
            world = np.array([_world(c, prim) for c in caches])
            to_world.append(world)
            to_skeleton.append(np.array([_to_skeleton(c, prim, skeleton, w, s)
                                         for c, w, s in zip(caches, world, skel_world)]))
        if any(h is None for h in self._holders):  # '!resetXformStack!': the solver's space is the world
            to_world.append(_IDENTITY[None])
            to_skeleton.append(np.linalg.inv(skel_world))
        index = {h: i for i, h in enumerate(holders)}
        group_of = np.array([index[h] if h is not None else len(holders) for h in self._holders], np.int64)
        placement = _Placement(_unless_identity(skel_world), group_of, [_unless_identity(m) for m in to_world],
                               [_unless_identity(m) for m in to_skeleton])
        if not animated:
            self._static = (version, placement)
        return placement


def _check_space(space: str) -> None:
    if space not in SPACES:
        raise UsdrigError(f"space must be 'world' or 'skeleton', not '{space}'")


def _holder(rig, path: Sdf.Path) -> Sdf.Path | None:
    """The prim whose world a control's solver world is relative to: the parent of its
    outermost control-rig Xform (the SkelRoot, for a usdrig rig), None when that Xform
    resets the transform stack (its world is then its own)."""
    while rig.xform_parent[path] is not None:
        path = rig.xform_parent[path]
    return None if rig.xforms[path].resets else path.GetParentPath()


def _might_vary(prim: Usd.Prim) -> bool:
    """Whether the prim's local-to-world may change over time (any xformable ancestor's ops)."""
    while prim and not prim.IsPseudoRoot():
        xformable = UsdGeom.Xformable(prim)
        if xformable and xformable.TransformMightBeTimeVarying():
            return True
        if xformable and xformable.GetResetXformStack():
            return False
        prim = prim.GetParent()
    return False


def _world(cache: UsdGeom.XformCache, prim: Usd.Prim) -> np.ndarray:
    return np.array(cache.GetLocalToWorldTransform(prim), float)


def _to_skeleton(cache, holder: Usd.Prim, skeleton: Usd.Prim, holder_world, skel_world) -> np.ndarray:
    """holder's space -> skeleton space: the inverse of the skeleton's transform relative to
    the holder when the holder is its ancestor (exactly identity for an unplaced Skeleton
    under its SkelRoot), else through the world."""
    if skeleton.GetPath().HasPrefix(holder.GetPath()):
        relative, resets = cache.ComputeRelativeTransform(skeleton, holder)
        if not resets:
            relative = np.array(relative, float)
            return _IDENTITY if np.array_equal(relative, _IDENTITY) else np.linalg.inv(relative)
    return holder_world @ np.linalg.inv(skel_world)
