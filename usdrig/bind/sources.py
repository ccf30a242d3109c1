"""Heat sources: the bone each point is heated by, and how far it is.

A point is heated by its nearest bone that it can see (the segment from the point to the
bone's closest point crosses no mesh) among its CANDIDATES nearest and no farther than
FARTHEST times the nearest (as Blender counts only the visible bones about as near as the
nearest), never by a bone of the other side when the point lies clearly on one side of the
mirror plane (beyond MIDLINE of the height). A point that sees none of them (under a brim, behind a shoulder, an eye in its
socket) is not heated by the nearest hidden bone: it takes the source of the nearest point
that sees one, along its own surface (a geodesic, Dijkstra over the mesh edges), at the
distance of that point's bone plus the path. An island with no seeing point at all (an
eye, a shirt over the skin, a hat) takes its sources from the points of the other islands
it touches (nearer than TOUCH of their own bone distance) and spreads them over itself the
same way; one that touches nothing takes the source of the nearest seeing point of the
body at its closest place (it floats: a prop). When nothing sees any bone (every joint
outside the meshes) each point takes its nearest bone.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .bones import MIDLINE, Bones, closest_points, ranked, segment_points  # MIDLINE: the mid-line band
from .pieces import unique_edges
from .threads import each
from .visibility import Caster

CANDIDATES = 6  # nearest bones tried for visibility, per point
FARTHEST = 1.25  # a visible bone heats a point only if it is no farther than this times the nearest
TOUCH = 0.5  # an island touches the body where the gap is under this part of the body's bone distance
CHUNK = 8192

SEES, PATH, CONTACT, FLOAT, NEAREST = range(5)  # how a point got its source


@dataclass
class Sources:
    joint: np.ndarray  # (k,) skeleton joint heating each point
    distance: np.ndarray  # (k,) distance to it (through the surface for points that see none)
    how: np.ndarray  # (k,) SEES, PATH, CONTACT, FLOAT or NEAREST
    nearest: np.ndarray  # (k,) distance to the nearest bone of its side (seen or not)


def point_sides(points: np.ndarray, mirror_x: float, height: float) -> np.ndarray:
    """+1 left of the mid-line band, -1 right, 0 in it."""
    lateral = points[:, 0] - mirror_x
    return np.where(lateral > MIDLINE * height, 1, np.where(lateral < -MIDLINE * height, -1, 0))


def _candidates(points: np.ndarray, bones: Bones, sides: np.ndarray):
    """Per point its CANDIDATES nearest segments of its own side or the centre, nearest first:
    (order (n, c) segment indices, distances (n, c), closest points (n, c, 3))."""
    n, c = len(points), min(CANDIDATES, len(bones.segs))
    order = np.empty((n, c), int)
    dist = np.empty((n, c))
    target = np.empty((n, c, 3))
    seg_side = bones.sides[bones.joints]
    centre = points.mean(axis=0)  # the products below lose less precision about the centre

    def fill(s: int) -> None:  # the points of one chunk (numpy's loops let go of the GIL: side by side)
        chunk = points[s:s + CHUNK]
        d, t = closest_points(chunk - centre, bones.segs - centre)
        key = ranked(bones, d, t)
        wrong = (seg_side[None, :] * sides[s:s + CHUNK, None]) < 0
        wrong &= ~wrong.all(axis=1, keepdims=True)  # a skeleton all on one side: sides ignored
        key = np.where(wrong, np.inf, key)
        o = np.argpartition(key, c - 1, axis=1)[:, :c] if c < key.shape[1] else \
            np.broadcast_to(np.arange(c), key.shape).copy()
        o = np.take_along_axis(o, np.argsort(np.take_along_axis(key, o, axis=1), axis=1, kind="stable"), axis=1)
        order[s:s + CHUNK] = o
        dist[s:s + CHUNK] = np.where(np.isfinite(np.take_along_axis(key, o, axis=1)),
                                     np.take_along_axis(d, o, axis=1), np.inf)
        target[s:s + CHUNK] = segment_points(bones.segs, o, np.take_along_axis(t, o, axis=1))

    each(fill, range(0, n, CHUNK))
    return order, dist, target


def _edge_graph(points: np.ndarray, faces: np.ndarray):
    from scipy.sparse import coo_matrix

    edges = unique_edges(faces)
    length = np.maximum(np.linalg.norm(points[edges[:, 0]] - points[edges[:, 1]], axis=1), 1e-30)
    n = len(points)
    return coo_matrix((length, (edges[:, 0], edges[:, 1])), shape=(n, n)).tocsr()


def _spread(graph, seeds: np.ndarray, targets: np.ndarray):
    """For each target point: the seed nearest along the surface and the path's length
    (-1, inf where no seed is reachable)."""
    from scipy.sparse.csgraph import dijkstra

    dist, _, origin = dijkstra(graph, directed=False, indices=seeds, min_only=True, return_predecessors=True)
    return origin[targets], dist[targets]


def _nearest_seeing(query: np.ndarray, points: np.ndarray):
    """(index into points, distance) of each query point's nearest point."""
    from scipy.spatial import cKDTree

    distance, index = cKDTree(points).query(query)
    return index, distance


def heat_sources(pieces, bones: Bones, caster: Caster, mirror_x: float, height: float) -> Sources:
    points = pieces.points
    n = len(points)
    sides = point_sides(points, mirror_x, height)
    order, dist, target = _candidates(points, bones, sides)
    chosen = np.full(n, -1)
    pending = np.arange(n)
    for k in range(order.shape[1]):  # the nearest first; cast again only for the hidden
        pending = pending[dist[pending, k] <= FARTHEST * dist[pending, 0]]
        if not len(pending):
            break
        hidden = caster.blocked(points[pending], target[pending, k])
        chosen[pending[~hidden]] = k
        pending = pending[hidden]
    rows = np.arange(n)
    sees = chosen >= 0
    seg = np.where(sees, order[rows, np.maximum(chosen, 0)], order[:, 0])
    joint = bones.joints[seg]
    distance = np.where(sees, dist[rows, np.maximum(chosen, 0)], dist[:, 0])
    how = np.where(sees, SEES, NEAREST)
    if sees.all():
        return Sources(joint, distance, how, dist[:, 0])
    if not sees.any():  # nothing sees a bone: the nearest, hidden or not
        return Sources(joint, distance, how, dist[:, 0])
    seeds = np.nonzero(sees)[0]
    seeing_islands = np.zeros(pieces.islands, bool)
    seeing_islands[pieces.island[seeds]] = True
    blind_islands = np.nonzero(~seeing_islands)[0]
    extra = []
    if len(blind_islands):
        members = np.nonzero(~seeing_islands[pieces.island])[0]
        near, gap = _nearest_seeing(points[members], points[seeds])
        body = seeds[near]
        touching = gap <= TOUCH * distance[body]
        for i in blind_islands:  # an island that touches nothing: its closest point to the body
            mine = np.nonzero(pieces.island[members] == i)[0]
            if not np.any(touching[mine]):
                touching[mine[np.argmin(gap[mine])]] = True
                how[members[mine[np.argmin(gap[mine])]]] = FLOAT
        at = np.nonzero(touching)[0]
        new = members[at]
        joint[new], distance[new] = joint[body[at]], distance[body[at]] + gap[at]
        how[new] = np.where(how[new] == FLOAT, FLOAT, CONTACT)
        extra.append(new)
    seeds = np.sort(np.concatenate([seeds] + extra))
    blind = np.nonzero(how == NEAREST)[0]
    origin, path = _spread(_edge_graph(points, pieces.faces), seeds, blind)
    reached = origin >= 0
    from_seed = origin[reached]
    how[blind[reached]] = np.where(how[from_seed] == FLOAT, FLOAT, PATH)
    joint[blind[reached]] = joint[from_seed]
    distance[blind[reached]] = distance[from_seed] + path[reached]
    return Sources(joint, distance, how, dist[:, 0])
