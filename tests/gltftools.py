"""Reading glTF files back in the tests: accessors as numpy arrays, node worlds at a key."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pygltflib
from pxr import Gf

WIDTH = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT4": 16}
DTYPE = {5126: np.float32, 5121: np.uint8, 5123: np.uint16, 5125: np.uint32}


class Gltf:
    def __init__(self, path: Path):
        self.doc = pygltflib.GLTF2().load(str(path))
        self.blob = self.doc.binary_blob() if Path(path).suffix == ".glb" else \
            (Path(path).parent / self.doc.buffers[0].uri).read_bytes()
        self.joints = self.doc.skins[0].joints
        self.names = [self.doc.nodes[j].name for j in self.joints]
        self.parent = {c: i for i, n in enumerate(self.doc.nodes) for c in n.children or []}

    def accessor(self, index: int) -> np.ndarray:
        a = self.doc.accessors[index]
        view = self.doc.bufferViews[a.bufferView]
        width = WIDTH[a.type]
        return np.frombuffer(self.blob, DTYPE[a.componentType], a.count * width,
                             (view.byteOffset or 0) + (a.byteOffset or 0)).reshape(a.count, width)

    def attribute(self, mesh: int, name: str) -> np.ndarray:
        return self.accessor(getattr(self.doc.meshes[mesh].primitives[0].attributes, name))

    def clip(self, name: str):
        return next(a for a in self.doc.animations if a.name == name)

    def seconds(self, name: str) -> np.ndarray:
        clip = self.clip(name)
        return self.accessor(clip.samplers[0].input).reshape(-1).astype(float)

    def trs(self, clip: str | None = None, key: int = 0) -> dict[int, list[np.ndarray]]:
        """node -> [t, r (x y z w), s] at rest, or at a key of a clip."""
        out = {k: [np.array(self.doc.nodes[k].translation or [0, 0, 0], float),
                   np.array(self.doc.nodes[k].rotation or [0, 0, 0, 1], float),
                   np.array(self.doc.nodes[k].scale or [1, 1, 1], float)] for k in self.joints}
        if clip is not None:
            animation = self.clip(clip)
            for channel in animation.channels:
                values = self.accessor(animation.samplers[channel.sampler].output)[key].astype(float)
                out[channel.target.node][("translation", "rotation", "scale").index(channel.target.path)] = values
        return out

    def worlds(self, clip: str | None = None, key: int = 0) -> np.ndarray:
        """(joints, 4, 4) node worlds (row vectors), composed with pxr's Gf from the TRS."""
        trs, worlds = self.trs(clip, key), {}
        for k in self.joints:  # parents come first
            t, r, s = trs[k]
            local = Gf.Matrix4d().SetScale(Gf.Vec3d(*s)) * Gf.Matrix4d().SetRotate(
                Gf.Quatd(r[3], Gf.Vec3d(*r[:3]))) * Gf.Matrix4d().SetTranslate(Gf.Vec3d(*t))
            worlds[k] = np.array(local) @ worlds[self.parent[k]] if k in self.parent else np.array(local)
        return np.array([worlds[k] for k in self.joints])

    def has_scale(self, clip: str) -> bool:
        return any(c.target.path == "scale" for c in self.clip(clip).channels)
