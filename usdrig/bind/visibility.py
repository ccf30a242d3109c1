"""Ray casts against every bound mesh at once (Embree, through embreex directly).

Visibility is tested against all meshes together: a hat's brim does not see the shoulder's
bones through the shoulder, and a shirt does not see the spine through the skin. embreex
is used without trimesh: trimesh's import (it loads scipy.spatial) cost more than the whole
bind of a small mesh. Without embreex every bone counts as visible.
"""
from __future__ import annotations

import numpy as np

# 14 directions: the axes and the diagonals; a point from which one of them escapes every
# mesh is outside them all
_DIRECTIONS = np.array([(1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0), (0, 0, 1), (0, 0, -1)] +
                       [(x, y, z) for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)
_DIRECTIONS /= np.linalg.norm(_DIRECTIONS, axis=1, keepdims=True)


class Caster:
    """Occlusion queries against a triangle soup (points (k, 3), faces (f, 3))."""

    def __init__(self, points: np.ndarray, faces: np.ndarray):
        self.size = float(np.ptp(points, axis=0).max()) or 1.0
        try:
            from embreex import rtcore_scene
            from embreex.mesh_construction import TriangleMesh
        except ImportError:
            self.scene, self.how = None, "none (embreex not installed)"
            return
        # float32 about the centre keeps the precision of far-off characters
        self.centre = points.mean(axis=0)
        self.scene = rtcore_scene.EmbreeScene()
        TriangleMesh(self.scene, (points - self.centre).astype(np.float32), faces.astype(np.int32))
        self.how = "embree ray casts"

    def blocked(self, origins: np.ndarray, targets: np.ndarray) -> np.ndarray:
        """(n,) whether a surface lies between each origin and its target (the origin's own
        surface and the target's neighbourhood excepted)."""
        out = np.zeros(len(origins), bool)
        if self.scene is None or len(origins) == 0:
            return out
        eps = 1e-4 * self.size
        direction = targets - origins
        length = np.linalg.norm(direction, axis=1)
        ok = length > 4 * eps
        if not np.any(ok):
            return out
        unit = direction[ok] / length[ok, None]
        start = (origins[ok] - self.centre + unit * eps).astype(np.float32)
        hit = self.scene.run(start, unit.astype(np.float32), dists=(length[ok] - 2 * eps).astype(np.float32),
                             query="OCCLUDED")
        out[np.nonzero(ok)[0]] = np.asarray(hit) != -1
        return out

    def outside(self, points: np.ndarray) -> np.ndarray:
        """(n,) whether a ray from the point escapes every mesh in one of 14 directions."""
        if self.scene is None or len(points) == 0:
            return np.zeros(len(points), bool)
        origins = np.repeat(points - self.centre, len(_DIRECTIONS), axis=0).astype(np.float32)
        directions = np.tile(_DIRECTIONS, (len(points), 1)).astype(np.float32)
        hit = np.asarray(self.scene.run(origins, directions, query="OCCLUDED")) != -1
        return ~hit.reshape(len(points), len(_DIRECTIONS)).all(axis=1)
