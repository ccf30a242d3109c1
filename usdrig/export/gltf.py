"""The glTF 2.0 document, built with pygltflib: nodes, one skin, meshes, animations, one buffer.

pygltflib holds the document model and writes GLB containers and glTF JSON; this module
only packs numpy arrays into its buffer (one bufferView per accessor, 4-byte aligned),
in a fixed order, so the same input gives the same bytes. Matrices go in as USD's
row-vector layout flattened row by row, which is glTF's column-major layout of the same
(column-vector) matrix. Skinned mesh nodes are scene roots without transforms, as glTF
asks (the skin alone places them).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pygltflib as gl

from .. import __version__

FLOAT, UBYTE, USHORT, UINT = 5126, 5121, 5123, 5125
TYPES = {1: "SCALAR", 2: "VEC2", 3: "VEC3", 4: "VEC4", 16: "MAT4"}
COMPONENTS = {np.dtype(np.float32): FLOAT, np.dtype(np.uint8): UBYTE, np.dtype(np.uint16): USHORT,
              np.dtype(np.uint32): UINT}
ARRAY_BUFFER, ELEMENT_ARRAY_BUFFER = 34962, 34963


@dataclass
class MeshOut:
    name: str
    positions: np.ndarray  # (v, 3) glTF space, bind pose
    triangles: np.ndarray  # (t, 3)
    joints: np.ndarray  # (v, 4 or 8) node indices
    weights: np.ndarray  # (v, 4 or 8) float32
    normals: np.ndarray | None = None  # (v, 3) unit
    uvs: np.ndarray | None = None  # (v, 2), glTF's v (top down)


@dataclass
class ClipOut:
    name: str
    seconds: np.ndarray  # (T,)
    translation: np.ndarray  # (T, nodes, 3)
    rotation: np.ndarray  # (T, nodes, 4)
    scale: np.ndarray | None  # (T, nodes, 3), None: no scale channels


@dataclass
class Document:
    names: list[str]  # joint nodes, parent before child
    parents: list[int]
    rest: tuple[np.ndarray, np.ndarray, np.ndarray]  # (nodes, 3), (nodes, 4), (nodes, 3)
    inverse_binds: np.ndarray  # (nodes, 4, 4) row-vector layout
    meshes: list[MeshOut] = field(default_factory=list)
    clips: list[ClipOut] = field(default_factory=list)


class _Packer:
    def __init__(self, gltf: gl.GLTF2):
        self.gltf, self.blob = gltf, bytearray()

    def add(self, values: np.ndarray, width: int, target: int | None = None, bounds: bool = False) -> int:
        values = np.ascontiguousarray(values)
        data = values.tobytes()
        self.gltf.bufferViews.append(gl.BufferView(buffer=0, byteOffset=len(self.blob), byteLength=len(data),
                                                   target=target))
        self.blob += data + b"\0" * (-len(data) % 4)
        flat = values.reshape(-1, width)
        accessor = gl.Accessor(bufferView=len(self.gltf.bufferViews) - 1, componentType=COMPONENTS[values.dtype],
                               count=len(flat), type=TYPES[width])
        if bounds:
            accessor.min, accessor.max = [float(v) for v in flat.min(0)], [float(v) for v in flat.max(0)]
        self.gltf.accessors.append(accessor)
        return len(self.gltf.accessors) - 1


def _f32(values) -> np.ndarray:
    return np.asarray(values, np.float32)


def _trs_fields(t, r, s) -> dict:
    """A node's TRS with the defaults left out."""
    out = {}
    if np.any(t != 0):
        out["translation"] = [float(v) for v in _f32(t)]
    if np.any(r != np.array([0, 0, 0, 1])):
        out["rotation"] = [float(v) for v in _f32(r)]
    if np.any(s != 1):
        out["scale"] = [float(v) for v in _f32(s)]
    return out


def build(doc: Document) -> gl.GLTF2:
    gltf = gl.GLTF2(asset=gl.Asset(generator=f"usdrig {__version__}", version="2.0"))
    packer = _Packer(gltf)
    count = len(doc.names)
    children: list[list[int]] = [[] for _ in range(count)]
    for k, p in enumerate(doc.parents):
        if p >= 0:
            children[p].append(k)
    for k, name in enumerate(doc.names):
        gltf.nodes.append(gl.Node(name=name, children=children[k],
                                  **_trs_fields(doc.rest[0][k], doc.rest[1][k], doc.rest[2][k])))
    root = doc.parents.index(-1)
    affine = np.array(doc.inverse_binds, float)
    affine[:, :3, 3], affine[:, 3, 3] = 0.0, 1.0  # exactly affine: inversion leaves 1e-17s there
    ibm = packer.add(_f32(affine), 16)
    gltf.skins.append(gl.Skin(inverseBindMatrices=ibm, skeleton=root, joints=list(range(count))))
    scene_nodes = [root]
    index_type = np.uint8 if count <= 256 else np.uint16
    for mesh in doc.meshes:
        attributes = gl.Attributes(POSITION=packer.add(_f32(mesh.positions), 3, ARRAY_BUFFER, bounds=True))
        if mesh.normals is not None:
            attributes.NORMAL = packer.add(_f32(mesh.normals), 3, ARRAY_BUFFER)
        if mesh.uvs is not None:
            attributes.TEXCOORD_0 = packer.add(_f32(mesh.uvs), 2, ARRAY_BUFFER)
        for set_ in range(mesh.joints.shape[1] // 4):
            setattr(attributes, f"JOINTS_{set_}",
                    packer.add(mesh.joints[:, 4 * set_:4 * set_ + 4].astype(index_type), 4, ARRAY_BUFFER))
            setattr(attributes, f"WEIGHTS_{set_}", packer.add(_f32(mesh.weights[:, 4 * set_:4 * set_ + 4]), 4,
                                                              ARRAY_BUFFER))
        vertex_type = np.uint16 if len(mesh.positions) <= 65535 else np.uint32
        indices = packer.add(mesh.triangles.astype(vertex_type), 1, ELEMENT_ARRAY_BUFFER)
        gltf.meshes.append(gl.Mesh(name=mesh.name, primitives=[gl.Primitive(attributes=attributes, indices=indices)]))
        gltf.nodes.append(gl.Node(name=mesh.name, mesh=len(gltf.meshes) - 1, skin=0))
        scene_nodes.append(len(gltf.nodes) - 1)
    for clip in doc.clips:
        _animation(gltf, packer, clip, count)
    gltf.scenes.append(gl.Scene(nodes=scene_nodes))
    gltf.scene = 0
    gltf.buffers.append(gl.Buffer(byteLength=len(packer.blob)))
    gltf.set_binary_blob(bytes(packer.blob))
    return gltf


def _animation(gltf: gl.GLTF2, packer: _Packer, clip: ClipOut, count: int) -> None:
    animation = gl.Animation(name=clip.name)
    times = packer.add(_f32(clip.seconds), 1, bounds=True)
    channels = [("translation", clip.translation, 3), ("rotation", clip.rotation, 4)]
    if clip.scale is not None:
        channels.append(("scale", clip.scale, 3))
    for node in range(count):
        for path, values, width in channels:
            output = packer.add(_f32(values[:, node]), width)
            animation.samplers.append(gl.AnimationSampler(input=times, output=output, interpolation="LINEAR"))
            animation.channels.append(gl.AnimationChannel(sampler=len(animation.samplers) - 1,
                                                          target=gl.AnimationChannelTarget(node=node, path=path)))
    gltf.animations.append(animation)


def glb_bytes(gltf: gl.GLTF2) -> bytes:
    return b"".join(gltf.save_to_bytes())


def gltf_files(gltf: gl.GLTF2, bin_name: str) -> tuple[bytes, bytes]:
    """(JSON, buffer) of a .gltf with its buffer in the file `bin_name` beside it."""
    blob = gltf.binary_blob()
    gltf.buffers[0].uri = bin_name
    try:
        return gltf.gltf_to_json().encode("utf-8") + b"\n", bytes(blob)
    finally:
        gltf.buffers[0].uri = None
