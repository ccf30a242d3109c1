"""Measures of a standing body that both templates read: feet, leg columns, spans, creases.

All in the character frame (x the character's left, y up, z forward; the mirror plane is
x = 0, the ground is the lowest voxel). A leg is followed up from its foot through
horizontal slices (the piece of each slice that overlaps the piece below it) until it
meets the other leg or the trunk; a span is the run of solid along a line; a crease is the
point of a centreline farthest from its chord, and a profile's corner is where its best fit
by two straight pieces bends.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
from scipy import ndimage

from .volume import Volume

EIGHT = np.ones((3, 3), bool)
SPINE_DEPTH = 0.6  # spine and tail run at this share of the body's depth from its front (belly) side


@dataclass
class Piece:
    """A connected piece of one horizontal slice."""

    level: int
    mask: np.ndarray  # (nx, nz) bool
    y: float
    centre: np.ndarray  # (x, y, z) centroid
    area: float
    x: tuple[float, float]
    z: tuple[float, float]


@dataclass
class Column:
    """A leg followed up through horizontal slices, lowest first."""

    pieces: list[Piece] = field(default_factory=list)
    stopped: str = ""

    @property
    def centres(self) -> np.ndarray:
        return np.array([p.centre for p in self.pieces])

    @property
    def top(self) -> Piece:
        return self.pieces[-1]

    def at(self, y: float) -> Piece:
        """The piece nearest height y."""
        return min(self.pieces, key=lambda p: abs(p.y - y))

    def depth(self) -> np.ndarray:
        """Forward extent (z range) of each piece."""
        return np.array([p.z[1] - p.z[0] for p in self.pieces])


class Body:
    """A voxel body in its character frame, with its horizontal slices labelled on demand."""

    def __init__(self, vol: Volume):
        self.vol = vol
        ys = np.nonzero(vol.solid.any(axis=(0, 2)))[0]
        self.first, self.last = int(ys[0]), int(ys[-1])
        self.ground = float(vol.origin[1] + self.first * vol.pitch)
        self.top = float(vol.origin[1] + self.last * vol.pitch)
        self._labels: dict[int, tuple[np.ndarray, int]] = {}

    @property
    def height(self) -> float:
        return self.top - self.ground

    @cached_property
    def points(self) -> np.ndarray:
        return self.vol.points()

    def level(self, y: float) -> int:
        return int(np.clip(np.rint((y - self.vol.origin[1]) / self.vol.pitch), self.first, self.last))

    def y(self, level: int) -> float:
        return float(self.vol.origin[1] + level * self.vol.pitch)

    def labels(self, level: int) -> tuple[np.ndarray, int]:
        if level not in self._labels:
            self._labels[level] = ndimage.label(self.vol.solid[:, level, :], EIGHT)
        return self._labels[level]

    def piece(self, level: int, mask: np.ndarray) -> Piece:
        v = self.vol
        ii, kk = np.nonzero(mask)
        x, z = v.origin[0] + ii * v.pitch, v.origin[2] + kk * v.pitch
        y = self.y(level)
        return Piece(level, mask, y, np.array([x.mean(), y, z.mean()]), len(ii) * v.pitch ** 2,
                     (float(x.min()), float(x.max())), (float(z.min()), float(z.max())))

    def pieces(self, level: int) -> list[Piece]:
        labels, count = self.labels(level)
        return [self.piece(level, labels == k) for k in range(1, count + 1)]

    def inside(self, point) -> bool:
        return bool(self.vol.inside(np.asarray(point, float)[None])[0])


def ground_pieces(body: Body, fraction: float = 0.03) -> list[Piece]:
    """The pieces of the slice a little above the ground, largest first (the feet)."""
    pieces = body.pieces(body.level(body.ground + fraction * body.height))
    return sorted(pieces, key=lambda p: (-p.area, p.centre[0], p.centre[2]))


def column(body: Body, start: Piece, side: float, join_ratio: float = 2.5) -> Column:
    """Follow a leg up from `start` (a piece on the side of x with sign `side`) until its
    piece reaches the mirror plane (the legs have met), its area jumps (the trunk), or the
    slices end."""
    out = Column([start])
    mask = start.mask
    for level in range(start.level + 1, body.last + 1):
        labels, _ = body.labels(level)
        touching = np.unique(labels[mask & (labels > 0)])
        if not len(touching):
            out.stopped = "ended"
            break
        merged = np.isin(labels, touching)
        piece = body.piece(level, merged)
        recent = [p.area for p in out.pieces[-6:]]
        if (side > 0 and piece.x[0] <= 0.0) or (side < 0 and piece.x[1] >= 0.0):
            out.stopped = "met the other side"
            break
        if len(recent) >= 3 and piece.area > join_ratio * float(np.median(recent)):
            out.stopped = "joined"
            break
        out.pieces.append(piece)
        mask = merged
    else:
        out.stopped = "top"
    return out


def span(body: Body, point, direction, limit: float | None = None) -> tuple[float, float]:
    """(back, ahead) distances along `direction` from `point` to where the solid ends."""
    d = np.asarray(direction, float) / np.linalg.norm(direction)
    p = np.asarray(point, float)
    limit = limit or 2.0 * body.height
    step = 0.5 * body.vol.pitch
    t = np.arange(step, limit, step)
    out = []
    for sign in (-1.0, 1.0):
        inside = body.vol.inside(p + sign * t[:, None] * d)
        gone = np.nonzero(~inside)[0]
        out.append(float(t[gone[0]] - step) if len(gone) else float(t[-1]))
    return out[0], out[1]


def depth_point(body: Body, point, dorsal, share: float = SPINE_DEPTH) -> np.ndarray:
    """The point on the line through `point` along `dorsal` at `share` of the body's depth
    there, from the ventral side (the line's run of solid through the point)."""
    d = np.asarray(dorsal, float) / np.linalg.norm(dorsal)
    p = np.asarray(point, float)
    if not body.inside(p):
        return p
    back, ahead = span(body, p, d)
    return p + d * (-back + share * (back + ahead))


def crease(points: np.ndarray) -> tuple[int, float]:
    """(index, distance) of the point farthest from the chord of the first and last points."""
    a, b = points[0], points[-1]
    chord = b - a
    length = np.linalg.norm(chord)
    if len(points) < 3 or length == 0:
        return 0, 0.0
    off = points - a
    along = off @ chord / length
    perp = np.linalg.norm(off - along[:, None] * chord / length, axis=1)
    i = int(np.argmax(perp))
    return i, float(perp[i])


def corner(x: np.ndarray, y: np.ndarray, least: int = 3) -> int:
    """Index of the corner of the best fit of y(x) by two straight pieces of at least `least`
    samples each (least squares, every split tried)."""

    def cost(i, j):  # residual of one line through samples i..j-1
        a = np.vstack([x[i:j], np.ones(j - i)]).T
        _, res, *_ = np.linalg.lstsq(a, y[i:j], rcond=None)
        return float(res[0]) if len(res) else 0.0

    splits = range(least, len(x) - least + 1)
    return min(splits, key=lambda i: (cost(0, i) + cost(i, len(x)), i)) if len(splits) else len(x) // 2


def line_fit(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(centroid, unit direction) of the least-squares line through points."""
    c = points.mean(axis=0)
    _, _, vt = np.linalg.svd(points - c)
    return c, vt[0]


def footprint(body: Body, pieces: list[Piece]) -> tuple[np.ndarray, np.ndarray]:
    """(x, z) of the voxels of a foot: the union of a column's pieces below its ankle."""
    mask = np.any([p.mask for p in pieces], axis=0)
    ii, kk = np.nonzero(mask)
    return body.vol.origin[0] + ii * body.vol.pitch, body.vol.origin[2] + kk * body.vol.pitch


def thickness(body: Body, x: float, z: float) -> float:
    """How high the body reaches above the ground at (x, z) (a foot's or paw's height there)."""
    return span(body, [x, body.ground + body.vol.pitch, z], [0, 1.0, 0])[1] + body.vol.pitch


def sole(body: Body, pieces: list[Piece], side: float, joint: float, tip: float, names: dict[str, str],
         lift: float = 0.35) -> dict[str, np.ndarray]:
    """A foot's pivots and toe joints from its footprint (the pieces below its ankle or carpus):
    heel at the back, the toe tip at the front, a joint `joint` of the way from heel to tip
    (ball of the foot, toe of a paw) `lift` of the foot's height up, the banks at the
    footprint's inner and outer edges there. `names` maps heel/joint/tip/bank_in/bank_out to
    the widget roles."""
    fx, fz = footprint(body, pieces)
    heel_z, toe_z = float(fz.min()), float(fz.max())
    centre_x = float(np.median(fx))
    at = heel_z + joint * (toe_z - heel_z)
    near = np.abs(fz - at) <= 1.5 * body.vol.pitch
    inner, outer = (fx[near].min(), fx[near].max()) if near.any() else (fx.min(), fx.max())
    if side < 0:
        inner, outer = outer, inner
    end = heel_z + tip * (toe_z - heel_z)
    g = body.ground
    return {names["joint"]: np.array([centre_x, g + lift * thickness(body, centre_x, at), at]),
            names["tip"]: np.array([centre_x, g + 0.2 * thickness(body, centre_x, end), end]),
            names["heel"]: np.array([centre_x, g, heel_z]),
            names["bank_in"]: np.array([inner, g, at]),
            names["bank_out"]: np.array([outer, g, at])}


def lowest_slim(column: Column, below: float, ratio: float = 1.35) -> int:
    """Index of the lowest piece under height `below` no deeper (forward) than `ratio` times
    the leg's typical depth: where a foot or paw ends and the leg above it begins."""
    depth = column.depth()
    ys = np.array([p.y for p in column.pieces])
    length = ys[-1] - ys[0]
    mid = (ys > ys[0] + 0.25 * length) & (ys < ys[0] + 0.6 * length)
    typical = float(np.median(depth[mid])) if mid.any() else float(np.median(depth))
    low = np.nonzero((depth <= ratio * typical) & (ys < below))[0]
    return int(low[0]) if len(low) else 0
