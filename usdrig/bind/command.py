"""The bind command: mesh files + rig -> character.usda (+ its binding layer).

character.usda sublayers the binding layer (character.binding.<build>.usda, named by a
hash of its content and committed with the root as one unit, see layerstack.py) and the
rig, and references each mesh file under the SkelRoot: the file's default prim (or each of
its root prims that holds a mesh) as a child of the SkelRoot of the same name, so every
mesh keeps its name, its hierarchy and its material bindings, and stays the source file's
to edit (the files are never modified). The binding layer applies UsdSkelBindingAPI to
each referenced mesh: skel:skeleton, primvars:skel:jointIndices and jointWeights (vertex
interpolation, elementSize = influences, normalised) and primvars:skel:geomBindTransform.
"""
from __future__ import annotations

import os
import time as clock
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from pxr import Gf, Sdf, Usd, UsdGeom, UsdSkel, Vt

from ..bounds import extent as extent_of
from ..errors import UsdrigError
from ..layers import (AtomicWriter, Conventions, apply_metadata, new_layer, open_stage, refuse_overwrite,
                      stage_metadata)
from ..layerstack import write_stack
from ..progress import Progress
from .bones import bones as bone_segments, deforming, pieces_only, tree_distances
from .mesh import MeshData, read_meshes
from .misfit import misfit
from .pieces import floating, gather, holding, parse_rigid, rigid_islands
from .sources import FLOAT, MIDLINE, NEAREST, heat_sources
from .visibility import Caster
from .weights import REACH, heat_weights, keep_sides, limit

NAMES_SHOWN = 8  # names listed in a warning line before "..."


@dataclass
class MeshBinding:
    file: str
    prim_path: str  # in its file
    bound_path: str  # in the character
    joint_indices: np.ndarray  # (n, k) per point
    joint_weights: np.ndarray  # (n, k)
    source_joint: np.ndarray  # (n,) the joint heating each point


@dataclass
class BindResult:
    files: list[Path]
    vertices: int
    influences: int
    solver: str
    visibility: str
    seconds: float
    meshes: list[MeshBinding]
    rigid: list[tuple[str, int, str, str]]  # (bound mesh path, island of the mesh, joint, why)
    warnings: list[str] = field(default_factory=list)

    @property
    def joint_indices(self) -> np.ndarray:
        """(points, k) over every mesh, mesh after mesh."""
        return np.concatenate([m.joint_indices for m in self.meshes])

    @property
    def joint_weights(self) -> np.ndarray:
        return np.concatenate([m.joint_weights for m in self.meshes])

    @property
    def nearest_bone(self) -> np.ndarray:
        """(points,) each point's heat source joint (its nearest visible bone when it sees one)."""
        return np.concatenate([m.source_joint for m in self.meshes])


def _skeleton(rig: Usd.Stage, rig_file) -> UsdSkel.Skeleton:
    """The rig's skeleton: the first under the default prim (or anywhere). Not through
    usdrig.solve, whose import brings the evaluator and numba for nothing here."""
    default = rig.GetDefaultPrim()
    for root in ([default] if default else list(rig.GetPseudoRoot().GetChildren())):
        for prim in Usd.PrimRange(root):
            if prim.IsA(UsdSkel.Skeleton):
                return UsdSkel.Skeleton(prim)
    raise UsdrigError(f"{rig_file}: no UsdSkel Skeleton found")


def relative_asset(path: str, out: Path) -> str:
    """An asset path to `path` from the folder of the layer `out` ('./x.usda', '../a/x.usda'),
    as usdrig.shot writes them (not imported from there: it loads UsdUtils and UsdShade)."""
    rel = Path(os.path.relpath(path, out.resolve().parent)).as_posix()
    return rel if rel.startswith("..") else f"./{rel}"


def _listed(names: list[str]) -> str:
    return ", ".join(names[:NAMES_SHOWN]) + (f", ... ({len(names) - NAMES_SHOWN} more)" if len(names) > NAMES_SHOWN
                                             else "")


def bind(rig_file: str | os.PathLike, mesh_files, out: str | os.PathLike, max_influences: int = 4,
         method: str = "heat", quiet: bool = True, rigid: str = "auto", strict: bool = False,
         warn=None) -> BindResult:
    """Bind every Mesh prim of `mesh_files` (one path or several) to the rig's skeleton and
    write the character (see the module's docstring). `warn(line)` hears each warning
    before anything is written; with `strict` a warning fails (exit 1, nothing written)."""
    start = clock.perf_counter()
    out = Path(out)
    mesh_files = [mesh_files] if isinstance(mesh_files, (str, os.PathLike)) else list(mesh_files)
    if out.suffix.lower() != ".usda":
        raise UsdrigError(f"{out}: the character layer must be a .usda file")
    if not 1 <= max_influences <= 8:
        raise UsdrigError(f"--max-influences must be 1..8, not {max_influences}")
    if method not in ("heat", "nearest"):
        raise UsdrigError(f"--method must be heat or nearest, not '{method}'")
    if not mesh_files:
        raise UsdrigError("--mesh: no mesh file given")
    auto, patterns = parse_rigid(rigid)
    rig = open_stage(rig_file)
    skel = _skeleton(rig, rig_file)
    tokens = [str(t) for t in skel.GetJointsAttr().Get()]
    names = [t.rsplit("/", 1)[-1] for t in tokens]
    topology = UsdSkel.Topology(tokens)
    parents = np.array([topology.GetParent(i) for i in range(len(tokens))])
    bind_world = np.array([np.array(m) for m in skel.GetBindTransformsAttr().Get()], float)
    conv = Conventions.of_stage(rig, rig_file)
    stages, meshes, file_of = [], [], []
    for f, file in enumerate(mesh_files):
        stages.append(open_stage(file))
        found = read_meshes(stages[-1], str(file), conv)
        meshes += found
        file_of += [f] * len(found)
    inputs = [layer.realPath for stage in [rig] + stages for layer in stage.GetLayerStack(False) if layer.realPath]
    refuse_overwrite(out, inputs)  # before any work or warning, not after them
    deform = deforming(skel, len(tokens), parents)
    roots = np.nonzero(parents < 0)[0]
    mirror_x = float(bind_world[roots[0], 3, 0]) if len(roots) else 0.0
    bones = bone_segments(bind_world, parents, deform, mirror_x)
    if len(bones.joints) == 0:
        raise UsdrigError(f"{rig_file}:{skel.GetPath()}: no deforming joints to bind to")
    columns = bones.owners()  # the skeleton joints that take weight
    bar = Progress("binding", 3, quiet)
    pieces = gather(meshes)
    height = float(np.ptp(np.concatenate([pieces.points, bind_world[:, 3, :3]]) @ conv.up)) or 1.0
    caster = Caster(pieces.points, pieces.faces)
    mesh_paths = [m.prim_path for m in meshes]
    piece_joints = pieces_only(skel, len(tokens)) & deform
    sources, rigid_of = _sources_and_rigid(pieces, bones, caster, mirror_x, height, mesh_paths, auto, patterns,
                                           piece_joints, bind_world[:, 3, :3], deform)
    bar.advance(1)
    floats = [i for i in floating(pieces, bones.segs, height) if i not in rigid_of]
    for i in floats:  # nothing to deform it: it follows the joint its sources favour
        rigid_of[i] = (int(np.bincount(bones.twist_of[sources.joint[pieces.island == i]]).argmax()), "floats")
    column = np.searchsorted(columns, sources.joint)
    rigid_points = np.isin(pieces.island, list(rigid_of))
    if method == "heat":
        # a point takes weight only from joints within REACH of its source along the skeleton
        # (twist pieces counted as their bone): what heat carries farther is diffusion's trace
        apart = tree_distances(parents)[np.ix_(bones.twist_of, bones.twist_of)][np.ix_(columns, columns)]
        groups = np.searchsorted(columns, bones.twist_of[columns])
        weights, solver = heat_weights(pieces.points, pieces.faces, column, sources.distance, groups,
                                       apart <= REACH, ~rigid_points)
        lateral = pieces.points[:, 0] - mirror_x
        weights = keep_sides(weights, bones.sides[columns], lateral, MIDLINE * height)
    else:
        weights = np.zeros((len(pieces.points), len(columns)))
        weights[np.arange(len(column)), column] = 1.0
        solver = "none (nearest visible bone)"
    for island, (joint, _) in rigid_of.items():
        members = pieces.island == island
        weights[members] = 0.0
        weights[members, np.searchsorted(columns, joint)] = 1.0
    bar.advance(2)
    order, values = limit(weights, column, max_influences)
    bar.close()
    if not np.all(np.isfinite(values)):
        raise UsdrigError(f"{mesh_files[0]}: the weight solve produced non-finite values")
    default = rig.GetDefaultPrim()
    character = default.GetName() if default else skel.GetPath().pathString.split("/")[1]
    skel_root = rig.GetPrimAtPath(f"/{character}")
    taken = {c.GetName() for c in skel_root.GetAllChildren()} if skel_root else set()
    containers, placed = place(character, taken, stages, meshes, file_of)
    bindings = []
    for m, mesh in enumerate(meshes):
        span = slice(pieces.starts[m], pieces.starts[m + 1])
        merged_indices = columns[order[span]]
        bindings.append(MeshBinding(mesh.file, mesh.prim_path, placed[m][1],
                                    merged_indices[mesh.inverse], values[span][mesh.inverse],
                                    sources.joint[span][mesh.inverse]))
    rigid_list = [(placed[pieces.island_mesh[i]][1], int(np.sum(pieces.island_mesh[:i] == pieces.island_mesh[i])),
                   names[j], why) for i, (j, why) in sorted(rigid_of.items())]
    warnings = _warnings(names, deform & ~piece_joints, columns, order, values, caster, bind_world, pieces, sources,
                         placed, rigid_of, bones.segs)
    for line in warnings:
        if warn is not None:
            warn(line)
    if strict and warnings:
        raise UsdrigError(f"--strict: {len(warnings)} warning(s), nothing written", exit_code=1)
    files = _write(rig, rig_file, mesh_files, character, containers, meshes, bindings, skel, out, inputs)
    return BindResult(files, sum(len(m.points) for m in meshes), order.shape[1], solver, caster.how,
                      clock.perf_counter() - start, bindings, rigid_list, warnings)


def _sources_and_rigid(pieces, bones, caster, mirror_x, height, mesh_paths, auto, patterns, piece_joints,
                       joint_points, deform):
    """Heat sources and rigid islands. A joint that deforms only pieces (an eye) takes the
    closed islands that enclose it (its eyeball: whatever --rigid says) and heats nothing:
    every other point is heated, and every other island judged, as if it were not there
    (the face does not follow the gaze; a helmet over the eyes stays the head's)."""
    skin = bones.without(piece_joints) if piece_joints.any() else bones
    if not len(skin.joints):  # nothing but piece joints: they heat everything
        skin = bones
    sources = heat_sources(pieces, skin, caster, mirror_x, height)
    held = holding(pieces, joint_points, piece_joints, deform) if skin is not bones else {}
    for i, (joint, _) in held.items():  # an eyeball's source is its eye
        sources.joint[pieces.island == i] = joint
    rest = rigid_islands(pieces, mesh_paths, sources.joint, bones.twist_of, auto, patterns)
    return sources, {**{i: r for i, r in rest.items() if i not in held}, **held}


def _warnings(names, deform, columns, order, values, caster, bind_world, pieces, sources, placed, rigid_of,
              segs) -> list[str]:
    """One line per kind of trouble: meshes that do not fit the skeleton, joints outside
    every mesh, deforming joints with no weight, islands bound to one joint because they
    touch nothing."""
    out = []
    line = misfit(pieces.points, pieces.area, sources.nearest, segs)
    if line:
        out.append(line)
    joints = np.nonzero(deform)[0]
    outside = joints[caster.outside(bind_world[joints, 3, :3])]
    if len(outside):
        out.append(f"{len(outside)} of {len(joints)} deforming joints lie outside every mesh: "
                   f"{_listed([names[j] for j in outside])}")
    used = np.zeros(len(columns), bool)
    used[order[values > 0]] = True
    unused = [names[j] for j in joints if j not in set(columns[used].tolist())]
    if unused:
        out.append(f"{len(unused)} of {len(joints)} deforming joints get no weight: {_listed(unused)}")
    fallback = []
    for i in range(pieces.islands):
        how = sources.how[pieces.island == i]
        mesh = placed[pieces.island_mesh[i]][1]
        if rigid_of.get(i, (0, ""))[1] == "floats":
            fallback.append(f"{mesh} (floats free of the body) -> {names[rigid_of[i][0]]}")
        elif np.all((how == FLOAT) | (how == NEAREST)):
            joint = names[np.bincount(sources.joint[pieces.island == i]).argmax()]
            fallback.append(f"{mesh} ({'touches nothing that sees a bone' if np.any(how == FLOAT) else 'sees no bone'})"
                            f" -> {joint}")
    if fallback:
        out.append(f"{len(fallback)} island(s) fall back to a rigid joint: {_listed(fallback)}")
    return out


@dataclass
class Container:
    """A child of the SkelRoot referencing one root prim of a mesh file."""
    file: int  # index of the mesh file
    root: Sdf.Path  # the referenced prim in the file
    default: bool  # whether it is the file's default prim (referenced without a path)
    path: Sdf.Path  # in the character
    conversion: np.ndarray  # the file's units and up axis -> the rig's


def place(character: str, taken: set[str], stages, meshes: list[MeshData], file_of: list[int]):
    """The containers, and per mesh (its container, its path in the character). A file's
    default prim holds all its meshes in most files: it is referenced whole; otherwise each
    root prim holding a mesh is. A container is named after its root prim (a name the
    SkelRoot already has gets _2, _3)."""
    containers: list[Container] = []
    index: dict[tuple[int, str], int] = {}
    placed = []
    for mesh, f in zip(meshes, file_of):
        inner = Sdf.Path(mesh.prim_path)
        default = stages[f].GetDefaultPrim()
        whole = bool(default) and all(Sdf.Path(x.prim_path).HasPrefix(default.GetPath())
                                      for x, g in zip(meshes, file_of) if g == f)
        root = default.GetPath() if whole else inner.GetPrefixes()[0]
        if (f, str(root)) not in index:
            name, k = root.name, 1
            while name in taken:
                k += 1
                name = f"{root.name}_{k}"
            taken.add(name)
            index[(f, str(root))] = len(containers)
            containers.append(Container(f, root, whole, Sdf.Path(f"/{character}/{name}"), mesh.conversion))
        c = index[(f, str(root))]
        path = containers[c].path
        placed.append((c, str(path if inner == root else path.AppendPath(inner.MakeRelativePath(root)))))
    return containers, placed


def _write(rig: Usd.Stage, rig_file, mesh_files, character: str, containers: list[Container], meshes,
           bindings, skel, out: Path, inputs: list[str]) -> list[Path]:
    # The character layer: metadata, the referenced meshes under the SkelRoot, unit conversion.
    root = new_layer(out)
    apply_metadata(root, stage_metadata(rig))
    root.defaultPrim = character
    stage = Usd.Stage.Open(root)
    skel_root = stage.OverridePrim(f"/{character}")
    # The SkelRoot's extent holds the skeleton (the rig's extent) and every bound mesh at rest
    # (points in the SkelRoot's space), so viewers that frame or cull by extent see it all.
    extent = UsdGeom.Boundable(rig.GetPrimAtPath(f"/{character}")).GetExtentAttr().Get()
    every = np.concatenate([m.points for m in meshes])
    held = np.concatenate([np.array(extent, float) if extent else every[:1], every])
    skel_root.CreateAttribute("extent", Sdf.ValueTypeNames.Float3Array, custom=False).Set(extent_of(held))
    for container in containers:
        prim = UsdGeom.Xform.Define(stage, container.path)
        asset = relative_asset(str(Path(mesh_files[container.file]).resolve()), out)
        prim.GetPrim().GetReferences().AddReference(
            Sdf.Reference(asset) if container.default else Sdf.Reference(asset, container.root))
        if not np.allclose(container.conversion, np.eye(4), atol=1e-12):  # other units or up axis
            prim.AddTransformOp().Set(Gf.Matrix4d(*container.conversion.reshape(-1).tolist()))
    skel_root.SetSpecifier(Sdf.SpecifierOver)  # the rig defines the SkelRoot; Define made it a def
    del stage

    # The binding layer: UsdSkelBindingAPI on each mesh.
    binding = new_layer(out.with_name(f"{out.stem}.binding{out.suffix}"))
    apply_metadata(binding, stage_metadata(rig))
    bstage = Usd.Stage.Open(binding)
    for mesh, bound in zip(meshes, bindings):
        prim = bstage.OverridePrim(bound.bound_path)
        api = UsdSkel.BindingAPI.Apply(prim)
        api.CreateSkeletonRel().SetTargets([skel.GetPath()])
        k = bound.joint_indices.shape[1]
        api.CreateJointIndicesPrimvar(False, k).Set(
            Vt.IntArray.FromNumpy(bound.joint_indices.reshape(-1).astype(np.int32)))
        api.CreateJointWeightsPrimvar(False, k).Set(
            Vt.FloatArray.FromNumpy(bound.joint_weights.reshape(-1).astype(np.float32)))
        api.CreateGeomBindTransformAttr(Gf.Matrix4d(*mesh.bind_matrix.reshape(-1).tolist()))
    # skel:skeleton on the meshes only: bound on the SkelRoot it would reach the control shapes too.
    del bstage

    with AtomicWriter(protected=inputs) as writer:
        _, files = write_stack(writer, out, root, [("binding", binding)],
                               after=[relative_asset(str(Path(rig_file).resolve()), out)])
    return files
