"""The character as voxels: the solid its surfaces enclose.

Surfaces are rasterised by sampling every triangle finer than the voxel pitch, and the solid
is what they enclose (every voxel the outside cannot reach through face-neighbours): this
needs no closed, manifold or single mesh, so eyes, clothing and seams need no repair. The
body is the largest connected piece; anything apart from it (a floating prop) is dropped.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

VOXELS = 192  # voxels along the body's largest extent
FULL = ndimage.generate_binary_structure(3, 3)


@dataclass
class Volume:
    origin: np.ndarray  # centre of voxel (0, 0, 0), metres
    pitch: float
    solid: np.ndarray  # bool (nx, ny, nz): the body
    dropped: np.ndarray  # triangle indices of pieces apart from the body

    def index(self, points) -> np.ndarray:
        """Voxel indices of points (clipped to the grid)."""
        i = np.rint((np.asarray(points, float) - self.origin) / self.pitch).astype(np.int64)
        return np.clip(i, 0, np.array(self.solid.shape) - 1)

    def centre(self, index) -> np.ndarray:
        return self.origin + np.asarray(index, float) * self.pitch

    def inside(self, points) -> np.ndarray:
        return self.solid[tuple(self.index(points).T)]

    def points(self) -> np.ndarray:
        """Centres of the solid's voxels (n, 3)."""
        return self.centre(np.argwhere(self.solid))


def surface_samples(triangles: np.ndarray, spacing: float) -> tuple[np.ndarray, np.ndarray]:
    """Points on every triangle no farther apart than `spacing`, and each one's triangle."""
    a, b, c = triangles[:, 0], triangles[:, 1], triangles[:, 2]
    longest = np.max(np.stack([np.linalg.norm(b - a, axis=1), np.linalg.norm(c - b, axis=1),
                               np.linalg.norm(a - c, axis=1)]), axis=0)
    steps = np.maximum(1, np.ceil(longest / spacing)).astype(np.int64)
    out, owner = [], []
    for n in np.unique(steps):
        pick = np.nonzero(steps == n)[0]
        i, j = np.meshgrid(np.arange(n + 1), np.arange(n + 1), indexing="ij")
        keep = i + j <= n
        u, v = i[keep] / n, j[keep] / n  # barycentric grid of the triangle
        pa, pb, pc = a[pick], b[pick], c[pick]
        pts = pa[:, None] + (pb - pa)[:, None] * u[None, :, None] + (pc - pa)[:, None] * v[None, :, None]
        out.append(pts.reshape(-1, 3))
        owner.append(np.repeat(pick, len(u)))
    return np.concatenate(out), np.concatenate(owner)


def voxelize(triangles: np.ndarray, voxels: int = VOXELS) -> Volume:
    lo, hi = triangles.reshape(-1, 3).min(0), triangles.reshape(-1, 3).max(0)
    pitch = float((hi - lo).max()) / voxels
    origin = lo - 2 * pitch
    shape = tuple(np.ceil((hi - lo) / pitch).astype(int) + 5)
    samples, owner = surface_samples(triangles, 0.5 * pitch)
    index = np.rint((samples - origin) / pitch).astype(np.int64)
    surface = np.zeros(shape, bool)
    surface[tuple(index.T)] = True
    solid = ndimage.binary_fill_holes(surface)
    labels, count = ndimage.label(solid, FULL)
    dropped = np.zeros(0, np.int64)
    if count > 1:
        sizes = np.bincount(labels.ravel())
        sizes[0] = 0
        body = int(np.argmax(sizes))
        solid = labels == body
        hit = labels[tuple(index.T)]
        dropped = np.unique(owner[(hit != body) & (hit > 0)])
    return Volume(origin, pitch, solid, dropped)
