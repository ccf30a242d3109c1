"""Cross-sections of the voxel solid: the slab through a point across a direction, and limb traces.

A limb is a tube: cut it across its axis and the piece of the cut around the axis is its
cross-section, whose centroid lies on the limb's centreline and whose area says how thick it
is there. A trace walks such cuts from a limb's tip toward the body, each cut centred on the
last centroid and (optionally) turned to follow the centreline, and stops where the cut
leaves the solid or runs into something much thicker (the limb has joined the trunk).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy import ndimage

from .volume import Volume


@dataclass
class Section:
    centre: np.ndarray  # centroid of the cut's piece
    normal: np.ndarray  # the cut's direction
    area: float  # m^2
    points: np.ndarray  # the piece's voxel centres

    @property
    def radius(self) -> float:
        """Radius of the circle of the same area."""
        return float(np.sqrt(self.area / np.pi))


@dataclass
class Trace:
    sections: list[Section] = field(default_factory=list)
    stopped: str = ""  # why the walk ended: 'left the solid', 'joined', 'length'

    @property
    def centres(self) -> np.ndarray:
        return np.array([s.centre for s in self.sections]).reshape(-1, 3)

    @property
    def areas(self) -> np.ndarray:
        return np.array([s.area for s in self.sections])

    def arc(self) -> np.ndarray:
        """Arc length of each section's centre along the trace, from the first."""
        c = self.centres
        return np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(c, axis=0), axis=1))]) if len(c) else c


def cut(vol: Volume, centre, normal, reach: float) -> list[np.ndarray]:
    """The connected pieces (voxel centres) of the solid in the slab one voxel thick through
    `centre` across `normal`, within `reach` of the centre. Connectivity is read in the
    slab's own plane: the voxels projected onto it, neighbours one pixel apart."""
    centre, normal = np.asarray(centre, float), np.asarray(normal, float)
    normal = normal / np.linalg.norm(normal)
    lo = np.maximum(vol.index(centre - reach), 0)
    hi = np.minimum(vol.index(centre + reach) + 1, np.array(vol.solid.shape))
    box = vol.solid[lo[0]:hi[0], lo[1]:hi[1], lo[2]:hi[2]]
    idx = np.argwhere(box)
    if not len(idx):
        return []
    pts = vol.origin + (idx + lo) * vol.pitch
    off = pts - centre
    half = 0.5 * vol.pitch * float(np.abs(normal).sum())  # a 6-connected digital plane
    keep = (np.abs(off @ normal) <= half) & (np.einsum("ij,ij->i", off, off) <= reach * reach)
    if not keep.any():
        return []
    u = np.cross(normal, [1.0, 0, 0] if abs(normal[0]) < 0.9 else [0, 1.0, 0])
    u /= np.linalg.norm(u)
    v = np.cross(normal, u)
    kept = pts[keep]
    pix = np.rint(np.stack([off[keep] @ u, off[keep] @ v], axis=1) / vol.pitch).astype(np.int64)
    pix -= pix.min(axis=0)
    image = np.zeros(tuple(pix.max(axis=0) + 1), bool)
    image[pix[:, 0], pix[:, 1]] = True
    labels, count = ndimage.label(image, np.ones((3, 3), bool))
    which = labels[pix[:, 0], pix[:, 1]]
    return [kept[which == k] for k in range(1, count + 1)]


def section_at(vol: Volume, centre, normal, reach: float, near=None) -> Section | None:
    """The piece of the cut nearest `near` (default: the centre), or None where the cut is empty
    or its nearest piece is more than two voxels from that point."""
    near = np.asarray(centre if near is None else near, float)
    normal = np.asarray(normal, float) / np.linalg.norm(normal)
    pieces = cut(vol, centre, normal, reach)
    best, gap = None, np.inf
    for piece in pieces:
        d = float(np.min(np.linalg.norm(piece - near, axis=1)))
        if d < gap:
            best, gap = piece, d
    if best is None or gap > 2.0 * vol.pitch:
        return None
    area = len(best) * vol.pitch ** 2 / float(np.abs(normal).sum())
    return Section(best.mean(axis=0), normal, area, best)


def trace(vol: Volume, start, direction, length: float, reach: float, follow: bool = True,
          join_ratio: float = 2.5, join_after: float = 0.0, step: float | None = None, keep=None) -> Trace:
    """Walk cuts from `start` along `direction` for up to `length`. With `follow` the cut
    turns with the centreline; the walk stops where the cut leaves the solid, its area
    jumps above `join_ratio` times the median of the last ones once `join_after` has been
    walked (a finger widening into the palm is no trunk), or `keep(section)` is false."""
    step = step or vol.pitch
    out = Trace()
    d = np.asarray(direction, float) / np.linalg.norm(direction)
    c = np.asarray(start, float)
    walked = 0.0
    while walked <= length:
        # a cut needs to reach a few radii past the limb (to see the trunk it runs into), no more
        near = reach if not out.sections else min(reach, 3.0 * out.sections[-1].radius + 4.0 * vol.pitch)
        s = section_at(vol, c, d, near, near=c)
        if s is None:
            out.stopped = "left the solid"
            break
        recent = out.areas[-8:]
        if walked >= join_after and len(recent) >= 4 and s.area > join_ratio * float(np.median(recent)):
            out.stopped = "joined"
            break
        if keep is not None and not keep(s):
            out.stopped = "kept out"
            break
        out.sections.append(s)
        if follow and len(out.sections) >= 4:
            back = out.sections[-4].centre
            ahead = s.centre - back
            if np.linalg.norm(ahead) > 1e-9:
                d = 0.5 * d + 0.5 * ahead / np.linalg.norm(ahead)
                d /= np.linalg.norm(d)
        c = s.centre + d * step
        walked += step
    else:
        out.stopped = "length"
    return out
