"""The pieces of a character: every mesh's disconnected islands, gathered into one surface
for the heat solve, and which of them bind rigidly to one joint.

An island is a connected set of triangles of one mesh (after its coincident points are
merged). `--rigid auto` binds an island to a single joint when it is closed (every edge
has two triangles: an eye, a tooth, a button, an armour plate, a helmet) and one joint
(with its twist pieces) is the heat source of at least RIGID_SHARE of its area: such a
piece does not deform, it follows. A body, a sleeve or a leg spans joints that move
apart, and stays skinned. Named meshes (`--rigid PATTERN`) are rigid whatever they span.
"""
from __future__ import annotations

import fnmatch
from dataclasses import dataclass

import numpy as np

from ..errors import UsdrigError

RIGID_SHARE = 0.8
APART = 0.01  # an island farther than this part of the height from every other, with no bone in it, floats


@dataclass
class Pieces:
    points: np.ndarray  # (k, 3) the merged points of every mesh, mesh after mesh
    faces: np.ndarray  # (f, 3) their triangles
    starts: np.ndarray  # (m + 1,) where each mesh's points begin
    island: np.ndarray  # (k,) island of each point
    island_mesh: np.ndarray  # (i,) mesh of each island
    closed: np.ndarray  # (i,) whether the island has no boundary edge
    area: np.ndarray  # (k,) a third of the area of the triangles around each point

    @property
    def islands(self) -> int:
        return len(self.island_mesh)


def gather(meshes) -> Pieces:
    """One surface of all meshes (MeshData, see mesh.py) and its islands."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    sizes = [len(m.merged) for m in meshes]
    starts = np.concatenate([[0], np.cumsum(sizes)]).astype(int)
    points = np.concatenate([m.merged for m in meshes])
    faces = np.concatenate([m.faces + s for m, s in zip(meshes, starts)])
    n = len(points)
    edges = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    graph = coo_matrix((np.ones(len(edges)), (edges[:, 0], edges[:, 1])), shape=(n, n))
    count, island = connected_components(graph, directed=False)
    # islands numbered in point order (connected_components' order is an implementation's)
    first = np.full(count, n)
    np.minimum.at(first, island, np.arange(n))
    order = np.argsort(first, kind="stable")
    renumber = np.empty(count, int)
    renumber[order] = np.arange(count)
    island = renumber[island]
    mesh_of = np.searchsorted(starts, np.arange(n), side="right") - 1
    island_mesh = np.zeros(count, int)
    island_mesh[island] = mesh_of
    once = unique_edges(faces, counts=True)
    open_island = np.zeros(count, bool)
    open_island[island[once]] = True
    tri = points[faces]
    area3 = np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1) / 6.0
    area = np.zeros(n)
    for k in range(3):
        np.add.at(area, faces[:, k], area3)
    return Pieces(points, faces, starts, island, island_mesh, ~open_island, area)


def unique_edges(faces: np.ndarray, counts: bool = False) -> np.ndarray:
    """(e, 2) the undirected edges of triangles, each once (lower index first); with
    `counts`, instead the points of the edges that only one triangle has (boundaries)."""
    edges = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1)
    n = int(faces.max()) + 1 if len(faces) else 1
    keys, uses = np.unique(edges[:, 0].astype(np.int64) * n + edges[:, 1], return_counts=True)
    if counts:
        return keys[uses == 1] // n
    return np.stack([keys // n, keys % n], axis=1)


def parse_rigid(text: str) -> tuple[bool, list[str]]:
    """`--rigid`: 'auto', 'none', or comma-separated name patterns (fnmatch on a mesh prim's
    name or path), optionally with 'auto' among them: (auto rule on, patterns)."""
    items = [t.strip() for t in (text or "").split(",") if t.strip()]
    if not items:
        raise UsdrigError("--rigid must be auto, none or mesh name patterns")
    if items == ["none"]:
        return False, []
    if "none" in items:
        raise UsdrigError("--rigid none cannot be combined with other patterns")
    return ("auto" in items), [t for t in items if t != "auto"]


def rigid_islands(pieces: Pieces, mesh_paths: list[str], source: np.ndarray, twist_of: np.ndarray,
                  auto: bool, patterns: list[str]) -> dict[int, tuple[int, str]]:
    """{island: (joint, why)} for the islands bound to one joint. `source`: (k,) each point's
    heat source joint; the joint of a rigid island is the one (its twist pieces counted with
    it) that is the source of most of its area."""
    group = twist_of[source]
    out = {}
    for i in range(pieces.islands):
        path = mesh_paths[pieces.island_mesh[i]]
        named = any(fnmatch.fnmatchcase(path, p) or fnmatch.fnmatchcase(path.rsplit("/", 1)[-1], p)
                    for p in patterns)
        if not named and not (auto and pieces.closed[i]):
            continue
        members = np.nonzero(pieces.island == i)[0]
        weight = np.maximum(pieces.area[members], 1e-30)
        shares = np.bincount(group[members], weights=weight, minlength=len(twist_of)) / weight.sum()
        joint = int(np.argmax(shares))
        if named:
            out[i] = (joint, "named")
        elif shares[joint] >= RIGID_SHARE:
            out[i] = (joint, f"closed, {shares[joint]:.0%} on one joint")
    return out


def floating(pieces: Pieces, segs: np.ndarray, height: float) -> list[int]:
    """Islands that float: no bone passes through their bounds and every other island is
    farther than APART of the height (a prop beside the hand). They are bound to one joint."""
    if pieces.islands < 2:
        return []
    samples = (segs[:, :1] + np.linspace(0, 1, 9)[None, :, None] * (segs[:, 1:] - segs[:, :1])).reshape(-1, 3)
    out = []
    tree = None
    for i in range(pieces.islands):
        mine = pieces.island == i
        lo, hi = pieces.points[mine].min(axis=0), pieces.points[mine].max(axis=0)
        if np.any(np.all((samples >= lo) & (samples <= hi), axis=1)):
            continue
        if tree is None:
            from scipy.spatial import cKDTree

            tree = cKDTree(pieces.points)
        near = tree.query_ball_point(pieces.points[mine], APART * height)
        if not any(np.any(~mine[np.asarray(n, int)]) for n in near if len(n)):
            out.append(i)
    return out


def winding(points: np.ndarray, faces: np.ndarray, query: np.ndarray) -> np.ndarray:
    """(q,) the winding number of a closed surface about each query point (1 inside a
    consistently wound surface, 0 outside): the triangles' solid angles over 4 pi."""
    out = np.empty(len(query))
    for k, q in enumerate(query):
        a, b, c = (points[faces[:, i]] - q for i in range(3))
        la, lb, lc = (np.linalg.norm(v, axis=1) for v in (a, b, c))
        det = np.einsum("ij,ij->i", a, np.cross(b, c))
        div = la * lb * lc + np.einsum("ij,ij->i", a, b) * lc + np.einsum("ij,ij->i", b, c) * la + \
            np.einsum("ij,ij->i", c, a) * lb
        out[k] = 2.0 * np.arctan2(det, div).sum() / (4.0 * np.pi)
    return out


def holding(pieces: Pieces, joint_points: np.ndarray, piece_joints: np.ndarray, deform: np.ndarray) -> dict:
    """{island: (joint, why)}: each closed island that encloses a joint that deforms only
    pieces (an eyeball round its eye) and no other deforming joint within its bounds."""
    out = {}
    for i in np.nonzero(pieces.closed)[0]:
        mine = pieces.island == i
        lo, hi = pieces.points[mine].min(axis=0), pieces.points[mine].max(axis=0)
        within = np.nonzero(deform & np.all((joint_points >= lo) & (joint_points <= hi), axis=1))[0]
        if not len(within) or not piece_joints[within].all():
            continue
        faces = pieces.faces[mine[pieces.faces[:, 0]]]
        inside = within[np.abs(winding(pieces.points, faces, joint_points[within])) > 0.5]
        if len(inside):
            centre = pieces.points[mine].mean(axis=0)
            joint = int(inside[np.argmin(np.linalg.norm(joint_points[inside] - centre, axis=1))])
            out[int(i)] = (joint, "holds its joint")
    return out
