"""`usdrig bake`: evaluate a shot and write a UsdSkel SkelAnimation any DCC can play.

The animation layer holds a SkelAnimation (joints in skeleton order; translations,
rotations as quatf and scales as half3, all three authored with one sample per baked
frame) under the character's SkelRoot, and binds it to the Skeleton with
skel:animationSource. By default it also sublayers the shot, so it opens and plays on its
own; with sublayer=False it holds only the animation, to sublayer over a rig yourself.
"""
from __future__ import annotations

import os
import time as clock
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pxr import Sdf, Usd, UsdGeom, UsdSkel, Vt

from .bounds import corners
from .checks import frame_times
from .errors import UsdrigError
from .layers import AtomicWriter, apply_metadata, new_layer, open_stage, stage_metadata
from .progress import Progress
from .shot import relative_asset
from .solve import Evaluator
from .solve.evaluator import announce_compiling
from .solve.vm import decompose_into

CHUNK = 250  # frames evaluated per step (progress granularity)
MAX_FRAMES = 100_000  # over an hour at 24 fps; a baked frame of the biped holds ~15 KB in memory until written


@dataclass
class BakeResult:
    file: Path
    frames: int
    evaluate_seconds: float
    write_seconds: float


def frame_range(stage: Usd.Stage, file: str, start, end, step) -> np.ndarray:
    if start is None:
        start = stage.GetStartTimeCode() if stage.HasAuthoredTimeCodeRange() else None
    if end is None:
        end = stage.GetEndTimeCode() if stage.HasAuthoredTimeCodeRange() else None
    if start is None or end is None:
        raise UsdrigError(f"{file}: no time range (author startTimeCode/endTimeCode or give --start/--end)")
    return np.array(frame_times(start, end, step, MAX_FRAMES, file, "--step"))


def bake(shot_file: str | os.PathLike, out: str | os.PathLike, start=None, end=None, step: float = 1.0,
         quiet: bool = True, sublayer: bool = True) -> BakeResult:
    out = Path(out)
    stage = open_stage(shot_file)
    times = frame_range(stage, str(shot_file), start, end, step)
    t0 = clock.perf_counter()
    evaluator = Evaluator(stage, str(shot_file))
    bar = Progress("baking", len(times), quiet)
    local = np.empty((len(times), len(evaluator.rig.tokens), 4, 4))
    world = np.empty_like(local)  # skeleton space: the posed extents need it
    for i in range(0, len(times), CHUNK):
        frames = evaluator.evaluate(times[i:i + CHUNK], controls=False)
        local[i:i + CHUNK], world[i:i + CHUNK] = frames.local, frames.world
        bar.advance(min(i + CHUNK, len(times)))
    bar.close()
    t1 = clock.perf_counter()
    check_similarity(local, times, evaluator, str(shot_file))
    layer = anim_layer(stage, evaluator, times, local, world, out, shot_file if sublayer else None)
    inputs = [l.realPath for l in stage.GetLayerStack(includeSessionLayers=False) if l.realPath]
    with AtomicWriter(protected=inputs) as writer:
        writer.add_layer(out, layer)
    return BakeResult(out, len(times), t1 - t0, clock.perf_counter() - t1)


def check_similarity(local: np.ndarray, times: np.ndarray, evaluator: Evaluator, file: str) -> None:
    """A SkelAnimation stores rotation and scale per joint; a joint whose local transform
    scales unevenly or shears (a control scaled non-uniformly) cannot be baked faithfully."""
    x, y, z = (local[..., i, :3] for i in range(3))  # (T, n, 3) rows of each joint's 3x3

    def dot(a, b):
        return np.einsum("...i,...i->...", a, b)

    rows = np.sqrt(np.stack([dot(x, x), dot(y, y), dot(z, z)], axis=-1))  # (T, n, 3) row lengths
    off = np.maximum(np.maximum(np.abs(dot(x, y)), np.abs(dot(x, z))), np.abs(dot(y, z)))  # rows not orthogonal
    longest = rows.max(axis=-1)
    uneven = (longest - rows.min(axis=-1)) / np.maximum(longest, 1e-300)
    bad = np.argwhere((uneven > 1e-4) | (off > 1e-4 * longest ** 2))
    if len(bad):
        f, j = bad[0]
        raise UsdrigError(f"{file}: joint {evaluator.rig.tokens[j]} scales unevenly or shears at time "
                          f"{times[f]:g} (a control scaled non-uniformly?); a SkelAnimation cannot store it")


def decompose_locals(local: np.ndarray):
    """(T, n, 4, 4) similarity transforms -> translations, (x, y, z, w) quats, uniform scales."""
    local = np.ascontiguousarray(local, dtype=np.float64)
    translation, quat, scale = np.empty(local.shape[:2] + (3,)), np.empty(local.shape[:2] + (4,)), \
        np.empty(local.shape[:2])
    announce_compiling(decompose_into)
    decompose_into(local, translation, quat, scale)
    return translation, quat, scale


def posed_extents(rig, times, world) -> tuple[Sdf.Path | None, list]:
    """The SkelRoot's path and, per frame, the float3 corners of everything it holds posed:
    the joints, and every mesh this skeleton skins (UsdSkel's own skinning of its points)."""
    skel_prim = rig.skeleton.GetPrim()
    root = UsdSkel.Root.Find(skel_prim)
    if not root:
        return None, []
    skinning = np.linalg.inv(rig.bind_world)[None] @ world  # UsdSkel's skinning transforms
    cache = UsdSkel.Cache()
    cache.Populate(root, Usd.PrimDefaultPredicate)
    targets = [q for binding in cache.ComputeSkelBindings(root, Usd.PrimDefaultPredicate)
               if binding.GetSkeleton().GetPrim() == skel_prim for q in binding.GetSkinningTargets()
               if q.GetPrim().IsA(UsdGeom.PointBased)]
    rest_points = [UsdGeom.PointBased(q.GetPrim()).GetPointsAttr().Get() for q in targets]
    to_root, _ = UsdGeom.XformCache().ComputeRelativeTransform(skel_prim, root.GetPrim())
    to_root = np.array(to_root, float)
    lo, hi = world[:, :, 3, :3].min(axis=1), world[:, :, 3, :3].max(axis=1)  # (T, 3)
    for f, t in enumerate(times if targets else ()):
        xforms = Vt.Matrix4dArray.FromNumpy(skinning[f])
        for query, rest in zip(targets, rest_points):
            points = Vt.Vec3fArray(rest)
            if rest and query.ComputeSkinnedPoints(xforms, points, float(t)):
                pts = np.array(points, float)
                lo[f], hi[f] = np.minimum(lo[f], pts.min(axis=0)), np.maximum(hi[f], pts.max(axis=0))
    pick = np.stack(np.meshgrid([0, 1], [0, 1], [0, 1], indexing="ij"), -1).reshape(8, 3).astype(bool)
    # Padded by a millionth of the size: other applications skin in float32 and land a few
    # ulps away from pxr's points.
    pad = 1e-6 * (hi - lo).max(axis=1, keepdims=True)
    lo, hi = lo - pad, hi + pad
    box = np.where(pick[None], hi[:, None], lo[:, None])  # (T, 8, 3): every corner, into the SkelRoot's space
    low, high = corners(box @ to_root[:3, :3] + to_root[3, :3], axis=1)
    return root.GetPath(), list(zip(low, high))


def anim_layer(stage: Usd.Stage, evaluator: Evaluator, times, local, world, out: Path, shot_file) -> Sdf.Layer:
    skel = evaluator.rig.skeleton
    skel_path = skel.GetPath()
    anim_path = skel_path.GetParentPath().AppendChild("Animation")
    layer = new_layer(out)
    apply_metadata(layer, stage_metadata(stage))  # the shot's, else its rig's: never USD's fallback
    layer.startTimeCode, layer.endTimeCode = float(times[0]), float(times[-1])
    layer.defaultPrim = skel_path.pathString.strip("/").split("/")[0]  # the character's SkelRoot
    translation, quat, scale = decompose_locals(local)
    root_path, extents = posed_extents(evaluator.rig, times, world)
    with Sdf.ChangeBlock():
        anim = Sdf.CreatePrimInLayer(layer, anim_path)
        anim.specifier = Sdf.SpecifierDef
        anim.typeName = "SkelAnimation"
        joints = Sdf.AttributeSpec(anim, "joints", Sdf.ValueTypeNames.TokenArray, Sdf.VariabilityUniform)
        joints.default = Vt.TokenArray(evaluator.rig.tokens)
        specs = {name: Sdf.AttributeSpec(anim, name, vtype) for name, vtype in (
            ("translations", Sdf.ValueTypeNames.Float3Array), ("rotations", Sdf.ValueTypeNames.QuatfArray),
            ("scales", Sdf.ValueTypeNames.Half3Array))}
        scales3 = np.repeat(scale[..., None], 3, axis=-1)
        for i, t in enumerate(times):
            layer.SetTimeSample(specs["translations"].path, float(t),
                                Vt.Vec3fArray.FromNumpy(translation[i].astype(np.float32)))
            layer.SetTimeSample(specs["rotations"].path, float(t), Vt.QuatfArray.FromNumpy(quat[i].astype(np.float32)))
            layer.SetTimeSample(specs["scales"].path, float(t), Vt.Vec3hArray.FromNumpy(scales3[i].astype(np.float16)))
        skel_spec = Sdf.CreatePrimInLayer(layer, skel_path)
        skel_spec.SetInfo("apiSchemas", Sdf.TokenListOp.Create(prependedItems=["SkelBindingAPI"]))
        rel = Sdf.RelationshipSpec(skel_spec, UsdSkel.Tokens.skelAnimationSource, custom=False)
        rel.targetPathList.explicitItems = [anim_path]
        if root_path is not None:  # the SkelRoot's extent holds the posed character at every frame
            extent = Sdf.AttributeSpec(Sdf.CreatePrimInLayer(layer, root_path), "extent", Sdf.ValueTypeNames.Float3Array)
            for t, (lo, hi) in zip(times, extents):
                layer.SetTimeSample(extent.path, float(t), Vt.Vec3fArray.FromNumpy(np.stack([lo, hi])))
    if shot_file is not None:
        layer.subLayerPaths.append(relative_asset(str(Path(shot_file).resolve()), out))
    return layer
