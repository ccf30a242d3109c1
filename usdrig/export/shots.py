"""Baked shots (`usdrig bake` output) read as per-frame joint locals of the character's skeleton.

A shot's SkelAnimation is read through UsdSkel.AnimQuery on the shot's own stage (the one
bound to the character's Skeleton path, else the only one there) and mapped onto the
character's joint order with UsdSkel.AnimMapper, joints it does not animate keeping the
rest transforms, as UsdSkel.SkeletonQuery composes them. Its frames are the animation's
own time samples; the clip's seconds are (frame - first frame) / timeCodesPerSecond. The
Skeleton's placement at each frame is the shot's (a shot may move the SkelRoot).
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pxr import Usd, UsdGeom, UsdSkel, Vt

from ..errors import UsdrigError
from ..layers import open_stage
from .character import Skeleton

MAX_FRAMES = 100_000  # the bake's own limit


@dataclass
class Poses:
    """Skeleton-order joint locals at T times, as components and as matrices (UsdSkel's own
    MakeTransforms of the components), and the Skeleton's placement in the world."""

    translations: np.ndarray  # (T, n, 3)
    rotations: np.ndarray  # (T, n, 4) unit quaternions, x y z w
    scales: np.ndarray  # (T, n, 3)
    local: np.ndarray  # (T, n, 4, 4)
    placement: np.ndarray  # (T, 4, 4)


@dataclass
class Clip:
    name: str
    file: str
    prim: str  # the SkelAnimation
    frames: np.ndarray  # (T,) time codes
    seconds: np.ndarray  # (T,) from 0
    poses: Poses
    stage: Usd.Stage  # kept open: its layers are inputs the output must not replace


def _components(t, r, s) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    matrices = np.array(UsdSkel.MakeTransforms(t, r, s), float).reshape(-1, 4, 4)
    quats = np.array(r, float).reshape(-1, 4)
    return np.array(t, float).reshape(-1, 3), quats / np.linalg.norm(quats, axis=1, keepdims=True), \
        np.array(s, float).reshape(-1, 3), matrices


def rest_poses(skeleton: Skeleton) -> Poses:
    """The skeleton at rest, as one pose."""
    t, r, s, m = _components(*UsdSkel.DecomposeTransforms(Vt.Matrix4dArray.FromNumpy(skeleton.rest)))
    return Poses(t[None], r[None], s[None], m[None], skeleton.placement[None])


def clip_name(path: Path) -> str:
    """'walk' for walk.anim.usda (the bake's naming), else the file's stem."""
    stem = path.name.rsplit(".", 1)[0]
    return stem[: -len(".anim")] if stem.endswith(".anim") and len(stem) > 5 else stem


def _animation(stage: Usd.Stage, skeleton: Skeleton, file: str) -> Usd.Prim:
    skel = stage.GetPrimAtPath(skeleton.prim.GetPath())
    if skel and skel.HasAPI(UsdSkel.BindingAPI):
        source = UsdSkel.BindingAPI(skel).GetAnimationSource()
        if source and source.IsA(UsdSkel.Animation):
            return source
    found = [p for p in stage.Traverse() if p.IsA(UsdSkel.Animation)]
    if len(found) != 1:
        raise UsdrigError(f"{file}:{skeleton.prim.GetPath()}: no SkelAnimation bound to the character's skeleton "
                          f"({len(found)} SkelAnimation prims in the file; bake the shot with usdrig bake)")
    return found[0]


def read_clip(path: str | Path, skeleton: Skeleton, exported: list[int]) -> Clip:
    """The shot's clip; every exported joint (skeleton indices) must be animated in it (a
    baked shot animates them all: one that does not is a shot of another character)."""
    path = Path(path)
    file = str(path)
    stage = open_stage(path)
    prim = _animation(stage, skeleton, file)
    query = UsdSkel.Cache().GetAnimQuery(prim)
    order = [str(t) for t in query.GetJointOrder()]
    where = f"{file}:{prim.GetPath()}"
    missing = [skeleton.names[j] for j in exported if skeleton.tokens[j] not in set(order)]
    if missing:
        raise UsdrigError(f"{where}: the animation has no joint {missing[0]}" +
                          (f" (nor {len(missing) - 1} more)" if len(missing) > 1 else "") +
                          " of the character's skeleton (a shot of another character?)")
    frames = np.array(query.GetJointTransformTimeSamples(), float)
    if len(frames) == 0:  # unanimated: one pose at the default time
        frames = np.array([0.0])
        times = [Usd.TimeCode.Default()]
    else:
        times = [Usd.TimeCode(float(f)) for f in frames]
    if len(frames) > MAX_FRAMES:
        raise UsdrigError(f"{where}: {len(frames)} frames; export takes at most {MAX_FRAMES}")
    tcps = stage.GetTimeCodesPerSecond()
    if not (np.isfinite(tcps) and tcps > 0):
        raise UsdrigError(f"{file}: timeCodesPerSecond must be positive, not {tcps}")
    mapper = UsdSkel.AnimMapper(Vt.TokenArray(order), Vt.TokenArray(skeleton.tokens))
    rest = UsdSkel.DecomposeTransforms(Vt.Matrix4dArray.FromNumpy(np.ascontiguousarray(skeleton.rest)))
    n = len(skeleton.tokens)
    poses = Poses(np.empty((len(times), n, 3)), np.empty((len(times), n, 4)), np.empty((len(times), n, 3)),
                  np.empty((len(times), n, 4, 4)), np.empty((len(times), 4, 4)))
    for i, t in enumerate(times):
        found = query.ComputeJointLocalTransformComponents(t)
        if not found:
            raise UsdrigError(f"{where}: translations, rotations and scales do not match its joints at frame "
                              f"{frames[i]:g}")
        mapped = [mapper.Remap(values, type(values)(fallback)) for values, fallback in zip(found, rest)]
        poses.translations[i], poses.rotations[i], poses.scales[i], poses.local[i] = _components(*mapped)
    if not np.all(np.isfinite(poses.local)):
        f = int(np.argwhere(~np.isfinite(poses.local))[0][0])
        raise UsdrigError(f"{where}: joint transforms are not finite at frame {frames[f]:g}")
    skel = stage.GetPrimAtPath(skeleton.prim.GetPath())
    if skel and skel.IsA(UsdSkel.Skeleton):  # the shot composes the character: its placement per frame
        poses.placement[:] = [UsdGeom.XformCache(t).GetLocalToWorldTransform(skel) for t in times]
    else:  # an animation alone (bake --no-sublayer): the character's placement
        poses.placement[:] = skeleton.placement
    return Clip(clip_name(path), file, str(prim.GetPath()), frames, (frames - frames[0]) / tcps, poses, stage)
