"""Every mesh of a file as one triangle soup in the canonical frame (x left, y up, z forward, metres).

A character file holds a body and often more (clothing, eyes, hair, props): all of them are
read, each in its own stage's conventions (up axis, units) and world transform, and each
triangle keeps the index of its mesh so the fit can say which pieces it used. Guide-purpose
and invisible meshes are left out: they are not what the character looks like.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pxr import UsdGeom

from ..bind.mesh import fan_triangles, mesh_arrays, world_transform
from ..errors import UsdrigError
from ..layers import Conventions, open_stage


@dataclass
class Meshes:
    file: str
    triangles: np.ndarray  # (k, 3, 3) canonical metres
    piece: np.ndarray  # (k,) index into paths
    paths: list[str]  # mesh prim paths
    conventions: Conventions  # the mesh file's own
    points: int  # points read, all meshes together


def read_meshes(file: str) -> Meshes:
    stage = open_stage(file)
    conv = Conventions.of_stage(stage, file)
    to_canonical = conv.canonical_to_stage.T * conv.meters_per_unit  # column vectors
    tris, piece, paths, count = [], [], [], 0
    for prim in stage.Traverse():
        if not prim.IsA(UsdGeom.Mesh):
            continue
        imageable = UsdGeom.Imageable(prim)
        if imageable.ComputeVisibility() == UsdGeom.Tokens.invisible or \
                imageable.ComputePurpose() == UsdGeom.Tokens.guide:
            continue
        points, counts, indices = mesh_arrays(prim, file)
        triangles = fan_triangles(counts, indices)
        if not len(points) or not len(triangles):
            continue
        world = world_transform(prim, file)
        with np.errstate(all="ignore"):
            canonical = (np.concatenate([points, np.ones((len(points), 1))], axis=1) @ world)[:, :3] @ to_canonical.T
        if not np.all(np.isfinite(canonical)):
            raise UsdrigError(f"{file}:{prim.GetPath()}: mesh points are beyond float range in metres")
        tris.append(canonical[triangles])
        piece.append(np.full(len(triangles), len(paths)))
        paths.append(str(prim.GetPath()))
        count += len(points)
    if not tris:
        raise UsdrigError(f"{file}: no mesh with faces to fit to")
    return Meshes(file, np.concatenate(tris), np.concatenate(piece), paths, conv, count)
