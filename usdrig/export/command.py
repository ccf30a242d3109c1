"""`usdrig export`: a bound character and its baked shots -> one .glb (or .gltf + .bin).

Read through pxr (character.py, shots.py), shaped for engines (joints.py: the deform
skeleton with one root, worlds kept; influences.py; profiles.py: engine names), packed
by pygltflib (gltf.py), written atomically (the .bin before the .gltf that names it).
Every check runs before anything is written, so a refusal leaves no file behind.
"""
from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import UsdrigError
from ..layers import AtomicWriter, Conventions, open_stage, usdrig_data
from . import joints as J
from .character import Skeleton, read_mesh, read_skeleton, skinning_queries
from .influences import remap
from .profiles import rename
from .shots import Clip, read_clip, rest_poses
from .vertices import vertices

SCALE_MODES = ("refuse", "strip")


@dataclass
class ExportResult:
    files: list[Path]
    joints: int
    meshes: int
    vertices: int
    clips: list[tuple[str, int]]  # (name, frames)
    size: int  # bytes written


def export(character: str | os.PathLike, out: str | os.PathLike, anims=(), naming: str | None = None,
           merge_twist: bool = False, root_motion: bool = False, no_scale: str | None = None,
           max_influences: int = 4) -> ExportResult:
    out = Path(out)
    if out.suffix.lower() not in (".glb", ".gltf"):
        raise UsdrigError(f"{out}: the output must be a .glb or .gltf file")
    if max_influences not in (4, 8):
        raise UsdrigError(f"--max-influences must be 4 or 8 (glTF's sets of four), not {max_influences}")
    if no_scale not in (None, *SCALE_MODES):
        raise UsdrigError(f"--no-scale must be refuse or strip, not '{no_scale}'")
    file = str(character)
    stage = open_stage(character)
    conv = Conventions.of_stage(stage, file)
    c, s = J.conversion(conv.up_axis, conv.meters_per_unit)
    skeleton = read_skeleton(stage, file)
    h = J.hierarchy(skeleton, merge_twist, root_motion, file)
    names = [n.name for n in h.nodes]
    if naming is not None:
        names = rename(names, _template(stage), naming, f"{file}:{skeleton.prim.GetPath()}")
    rest = _shaped(J.transforms(h, skeleton, rest_poses(skeleton), c, s), h, np.zeros(1), no_scale,
                   f"{file}:{skeleton.prim.GetPath()}")
    from . import gltf  # pygltflib: only once the inputs have been read

    doc = gltf.Document(names, [n.parent for n in h.nodes], (rest.translation[0], rest.rotation[0], rest.scale[0]),
                        np.array([np.eye(4) if n.joint is None else
                                  np.linalg.inv(J.bind_world(skeleton, n.joint, c, s)) for n in h.nodes]))
    for query in skinning_queries(stage, skeleton):
        doc.meshes.append(_mesh(read_mesh(query, skeleton, file), skeleton, h, c, max_influences, file))
    clips = _clips(anims, skeleton, [n.joint for n in h.nodes if n.joint is not None])
    for clip in clips:
        trs = _shaped(J.transforms(h, skeleton, clip.poses, c, s), h, clip.frames, no_scale,
                     f"{clip.file}:{clip.prim}")
        doc.clips.append(gltf.ClipOut(clip.name, clip.seconds, trs.translation, J.continuous(trs.rotation),
                                      None if no_scale else trs.scale))
    document = gltf.build(doc)
    inputs = [layer.realPath for st in [stage] + [clip.stage for clip in clips]
              for layer in st.GetLayerStack(includeSessionLayers=False) if layer.realPath]
    with AtomicWriter(protected=inputs) as writer:
        if out.suffix.lower() == ".glb":
            data = gltf.glb_bytes(document)
            writer.add_bytes(out, data)
            files, size = [out], len(data)
        else:
            binary = out.with_suffix(".bin")
            text, blob = gltf.gltf_files(document, binary.name)
            writer.add_bytes(binary, blob)
            writer.add_bytes(out, text)
            files, size = [out, binary], len(text) + len(blob)
    return ExportResult(files, len(h.nodes), len(doc.meshes), sum(len(m.positions) for m in doc.meshes),
                        [(clip.name, len(clip.frames)) for clip in clips], size)


def _template(stage) -> str | None:
    """The template the rig was built from (its provenance, in the rig's root layer)."""
    for layer in stage.GetLayerStack(includeSessionLayers=False):
        template = usdrig_data(layer).get("template")
        if template:
            return str(template)
    return None


def _shaped(trs: J.TRS, h: J.Hierarchy, frames, no_scale: str | None, where: str) -> J.TRS:
    if no_scale == "refuse":
        J.check_scales(trs, h, frames, where)
    elif no_scale == "strip":
        J.strip_scales(trs, h)
    return trs


def _clips(anims, skeleton: Skeleton, exported: list[int]) -> list[Clip]:
    clips, names = [], {}
    for path in anims:
        clip = read_clip(path, skeleton, exported)
        if clip.name in names:
            raise UsdrigError(f"{path}: its clip name '{clip.name}' is taken by {names[clip.name]} (rename one file)")
        names[clip.name] = path
        clips.append(clip)
    return clips


def _mesh(mesh, skeleton: Skeleton, h: J.Hierarchy, c: np.ndarray, count: int, file: str):
    from .gltf import MeshOut

    where = f"{file}:{mesh.path}"
    point_of, normals, uvs, triangles = vertices(mesh)
    to_world = skeleton.placement @ c  # skeleton space -> glTF space (row vectors)
    positions = mesh.points[point_of] @ to_world[:3, :3] + to_world[3, :3]
    if np.linalg.det(to_world[:3, :3]) < 0:
        triangles = triangles[:, ::-1]
    if normals is not None:
        normals = normals @ np.linalg.inv(to_world[:3, :3]).T
        length = np.linalg.norm(normals, axis=1, keepdims=True)
        normals = normals / length if np.all(length > 1e-12) else None  # a zero normal: none (engines compute)
    if uvs is not None:
        uvs = np.stack([uvs[:, 0], 1.0 - uvs[:, 1]], axis=1)  # glTF's v runs down the image
    joints, weights = remap(mesh.joints[point_of], mesh.weights[point_of], h.of_joint, count, where)
    return MeshOut(mesh.path.rsplit("/", 1)[-1], positions, np.ascontiguousarray(triangles), joints, weights,
                   normals, uvs)
