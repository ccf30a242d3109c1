"""The bind command: mesh + rig -> character.usda (+ its binding layer).

character.usda sublayers the binding layer (character.binding.<build>.usda, named by a
hash of its content and committed with the root as one unit, see layerstack.py) and the rig,
and references the mesh file under the SkelRoot (the mesh file is never modified). The
binding layer applies UsdSkelBindingAPI to the referenced mesh: skel:skeleton,
primvars:skel:jointIndices and jointWeights (vertex interpolation, elementSize =
influences, normalised) and primvars:skel:geomBindTransform.
"""
from __future__ import annotations

import os
import time as clock
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pxr import Gf, Sdf, Usd, UsdGeom, UsdSkel, Vt

from ..errors import UsdrigError
from ..bounds import extent as extent_of
from ..layers import AtomicWriter, Conventions, apply_metadata, new_layer, open_stage, stage_metadata
from ..progress import Progress
from ..shot import relative_asset
from ..solve.rigdata import find_skeleton
from ..layerstack import write_stack
from .bones import deforming, segments
from .mesh import read_mesh
from .weights import heat_weights, limit, nearest_bones

BODY = "Body"


@dataclass
class BindResult:
    files: list[Path]
    vertices: int
    influences: int
    solver: str
    visibility: str
    seconds: float
    joint_indices: np.ndarray  # (n, k) per original point
    joint_weights: np.ndarray  # (n, k)
    bone_joints: np.ndarray  # skeleton joint index of each bone
    nearest_bone: np.ndarray  # (n,) per original point


def bind(rig_file: str | os.PathLike, mesh_file: str | os.PathLike, out: str | os.PathLike,
         max_influences: int = 4, method: str = "heat", quiet: bool = True) -> BindResult:
    start = clock.perf_counter()
    out = Path(out)
    if out.suffix.lower() != ".usda":
        raise UsdrigError(f"{out}: the character layer must be a .usda file")
    if not 1 <= max_influences <= 8:
        raise UsdrigError(f"--max-influences must be 1..8, not {max_influences}")
    if method not in ("heat", "nearest"):
        raise UsdrigError(f"--method must be heat or nearest, not '{method}'")
    rig = open_stage(rig_file)
    mesh_stage = open_stage(mesh_file)
    skel = find_skeleton(rig, str(rig_file))
    tokens = [str(t) for t in skel.GetJointsAttr().Get()]
    parents = np.array([UsdSkel.Topology(tokens).GetParent(i) for i in range(len(tokens))])
    bind_world = np.array([np.array(m) for m in skel.GetBindTransformsAttr().Get()], float)
    conv = Conventions.of_stage(rig, rig_file)
    mesh = read_mesh(mesh_stage, str(mesh_file), conv)
    bone_joints, segs = segments(bind_world, parents, deforming(skel, len(tokens), parents))
    if len(bone_joints) == 0:
        raise UsdrigError(f"{rig_file}:{skel.GetPath()}: no deforming joints to bind to")
    bar = Progress("binding", len(segs), quiet)
    progress = (lambda done, total: bar.advance(done))
    if method == "heat":
        result = heat_weights(mesh.merged, mesh.faces, segs, progress)
        weights, nearest, solver, visibility = result.weights, result.nearest, result.solver, result.visibility
    else:
        nearest, _, _, visibility = nearest_bones(mesh.merged, segs, mesh.faces, float(np.ptp(mesh.merged, 0).max()))
        weights = np.zeros((len(mesh.merged), len(segs)))
        weights[np.arange(len(nearest)), nearest] = 1.0
        solver = "none (nearest visible bone)"
    bar.close()
    order, values = limit(weights, nearest, max_influences)
    indices = bone_joints[order][mesh.inverse]
    values = values[mesh.inverse]
    if not np.all(np.isfinite(values)):
        raise UsdrigError(f"{mesh_file}:{mesh.prim_path}: the weight solve produced non-finite values")
    files = _write(rig, rig_file, mesh_stage, mesh_file, mesh, skel, indices, values, out)
    return BindResult(files, len(mesh.points), indices.shape[1], solver, visibility, clock.perf_counter() - start,
                      indices, values, bone_joints, bone_joints[nearest][mesh.inverse])


def _write(rig: Usd.Stage, rig_file, mesh_stage: Usd.Stage, mesh_file, mesh, skel, indices, values,
           out: Path) -> list[Path]:
    character = rig.GetDefaultPrim().GetName() if rig.GetDefaultPrim() else skel.GetPath().pathString.split("/")[1]
    mesh_default = mesh_stage.GetDefaultPrim()
    body = Sdf.Path(f"/{character}/{BODY}")
    inner = Sdf.Path(mesh.prim_path)
    if mesh_default and inner.HasPrefix(mesh_default.GetPath()):
        mesh_path = body.AppendPath(inner.MakeRelativePath(mesh_default.GetPath())) \
            if inner != mesh_default.GetPath() else body
        reference = Sdf.Reference(relative_asset(str(Path(mesh_file).resolve()), out))
    else:
        mesh_path = body.AppendChild(inner.name)
        reference = Sdf.Reference(relative_asset(str(Path(mesh_file).resolve()), out), inner.GetParentPath()
                                  if inner.GetParentPath() != Sdf.Path.absoluteRootPath else Sdf.Path())

    # The character layer: metadata, the referenced mesh under the SkelRoot, unit conversion.
    root = new_layer(out)
    apply_metadata(root, stage_metadata(rig))
    root.defaultPrim = character
    stage = Usd.Stage.Open(root)
    skel_root = stage.OverridePrim(f"/{character}")
    # The SkelRoot's extent holds the skeleton (the rig's extent) and the bound mesh at rest
    # (points in the SkelRoot's space), so viewers that frame or cull by extent see it all.
    extent = UsdGeom.Boundable(rig.GetPrimAtPath(f"/{character}")).GetExtentAttr().Get()
    held = np.concatenate([np.array(extent, float) if extent else mesh.points[:1], mesh.points])
    skel_root.CreateAttribute("extent", Sdf.ValueTypeNames.Float3Array, custom=False).Set(extent_of(held))
    body_prim = UsdGeom.Xform.Define(stage, body)
    body_prim.GetPrim().GetReferences().AddReference(reference)
    if not np.allclose(mesh.conversion, np.eye(4), atol=1e-12):  # other units or up axis
        body_prim.AddTransformOp().Set(Gf.Matrix4d(*mesh.conversion.reshape(-1).tolist()))
    skel_root.SetSpecifier(Sdf.SpecifierOver)  # the rig defines the SkelRoot; Define made it a def
    del stage

    # The binding layer: UsdSkelBindingAPI on the mesh.
    binding = new_layer(out.with_name(f"{out.stem}.binding{out.suffix}"))
    apply_metadata(binding, stage_metadata(rig))
    bstage = Usd.Stage.Open(binding)
    prim = bstage.OverridePrim(mesh_path)
    api = UsdSkel.BindingAPI.Apply(prim)
    api.CreateSkeletonRel().SetTargets([skel.GetPath()])
    k = indices.shape[1]
    api.CreateJointIndicesPrimvar(False, k).Set(Vt.IntArray.FromNumpy(indices.reshape(-1).astype(np.int32)))
    api.CreateJointWeightsPrimvar(False, k).Set(Vt.FloatArray.FromNumpy(values.reshape(-1).astype(np.float32)))
    api.CreateGeomBindTransformAttr(Gf.Matrix4d(*mesh.bind_matrix.reshape(-1).tolist()))
    # skel:skeleton on the mesh only: bound on the SkelRoot it would reach the control shapes too.
    del bstage

    inputs = [l.realPath for l in rig.GetLayerStack(False) if l.realPath] + [str(Path(mesh_file).resolve())]
    with AtomicWriter(protected=inputs) as writer:
        _, files = write_stack(writer, out, root, [("binding", binding)],
                               after=[relative_asset(str(Path(rig_file).resolve()), out)])
    return files
