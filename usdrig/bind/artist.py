"""Automatic weights against an artist's: the measures of tests/test_bind.py and
benchmarks/bench_bind_quality.py (docs/bind.md, "Quality").

The artist's skeleton (tests/data/*_truth.json) is coarser than usdrig's and its joints sit
elsewhere, so weights are compared on the artist's joints: each artist joint maps to the
usdrig joint of its role (`*_roles.json`: 'spine_1' -> spine_01_C, 'front_upperarm_L' ->
upperarm_L), and each usdrig joint gives its weight to the artist joint of itself or its
nearest ancestor that has one (spine_02_C -> spine_1, upperarm_twist_01_L -> upperarm_L,
the fingers -> hand_L). Then, per point:

- region agreement: the strongest joint is the artist's, grouped by the region of the
  artist's strongest joint (torso = hips/pelvis/spine/chest, head, arm, hand, leg, foot, tail);
- L1: the sum of absolute weight differences (0 .. 2);
- wrong side: a point more than BAND (of the height) off the mirror plane x = 0 that takes
  more than 1 % from joints of the other side (usdrig's _L/_R joints, the artist's by role);
- far: a point that takes more than 1 % from an artist joint 3 or more joints (in the
  artist's skeleton) from every one of the artist's own influences there;
- unweighted: a point whose weights sum to nothing.

The artists made their own choices: agreement measures, it does not define quality, and
nothing is tuned to a character.
"""
from __future__ import annotations

import json
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .bones import tree_distances

BAND = 0.01  # the mid-line band, as a fraction of the height, where either side may blend
SMALL = 0.01  # a weight above this counts
FAR = 3  # joints away in the artist's skeleton
REGIONS = (("tail", ("tail",)), ("hand", ("hand", "carpus", "metacarpus", "thumb", "index", "middle", "ring",
                                           "pinky", "front_toe")),
           ("foot", ("ankle", "ball", "toe", "metatarsus", "hind_toe", "heel")),
           ("leg", ("thigh", "knee", "shin", "hind_thigh", "hind_shin")),
           ("arm", ("clavicle", "scapula", "upperarm", "forearm", "front_upperarm", "front_forearm")),
           ("head", ("neck", "head", "jaw", "ear", "eye")),
           ("torso", ("hips", "pelvis", "spine", "chest", "root")))


def side_of(name: str | None) -> int:
    """+1 left, -1 right, 0 centre (a name or role ending in _L / _R)."""
    if name and name.endswith("_L"):
        return 1
    if name and name.endswith("_R"):
        return -1
    return 0


def region_of(role: str | None) -> str:
    base = re.sub(r"_[LRC]$", "", role or "")
    base = re.sub(r"_\d+$", "", base)
    for region, stems in REGIONS:
        if base in stems or base.split("_")[0] in stems:
            return region
    return "other"


@dataclass
class Artist:
    """The artist's rig of one mesh: joints, parents, roles and per-point weights."""
    joints: list[str]
    parents: np.ndarray  # (a,) parent index, -1 for a root
    roles: list[str | None]
    weights: np.ndarray  # (n, a) per point of the mesh prim, in point order
    height: float

    @classmethod
    def load(cls, truth: str | Path, roles: str | Path) -> "Artist":
        data = json.loads(Path(truth).read_text())
        role_of = json.loads(Path(roles).read_text())["roles"]
        joints = [j["name"] for j in data["joints"]]
        index = {name: i for i, name in enumerate(joints)}
        parents = np.array([index.get(j["parent"], -1) if j["parent"] else -1 for j in data["joints"]])
        mesh = data["meshes"][0]
        weights = np.zeros((len(mesh["influence_joints"]), len(joints)))
        for i, (names, values) in enumerate(zip(mesh["influence_joints"], mesh["influence_weights"])):
            for name, value in zip(names, values):
                if name is not None and value > 0:
                    weights[i, index[name]] += value
        return cls(joints, parents, [role_of.get(j) for j in joints], weights, float(data["height"]))


def joint_for_role(role: str | None, names: list[str]) -> int | None:
    """The usdrig joint of an artist role ('spine_1' -> spine_01_C, 'hind_thigh_L' ->
    thigh_L), or None when the skeleton has none."""
    if not role:
        return None
    side = role[-2:] if side_of(role) else ""
    base = role[:-2] if side else role
    for stem in (base, re.sub(r"^(front|hind)_", "", base)):
        name = re.sub(r"_(\d)$", r"_0\1", stem) + (side or "_C")
        if name in names:
            return names.index(name)
    return None


def collapse(names: list[str], parents: np.ndarray, artist: Artist) -> np.ndarray:
    """(j,) the artist joint each usdrig joint's weight goes to (its own role's joint, else its
    nearest ancestor's; -1 above every mapped joint)."""
    target = {}
    for a, role in enumerate(artist.roles):
        j = joint_for_role(role, names)
        if j is not None and j not in target:
            target[j] = a
    out = np.full(len(names), -1)
    for j in range(len(names)):
        k = j
        while k >= 0 and k not in target:
            k = parents[k]
        out[j] = target[k] if k >= 0 else -1
    return out


def on_artist(indices: np.ndarray, weights: np.ndarray, joint_map: np.ndarray, count: int) -> np.ndarray:
    """(n, a) weights by artist joint from (n, k) joint indices and weights."""
    out = np.zeros((len(indices), count))
    for k in range(indices.shape[1]):
        target = joint_map[indices[:, k]]
        ok = target >= 0
        np.add.at(out, (np.nonzero(ok)[0], target[ok]), weights[ok, k])
    return out


def wrong_side(points_x: np.ndarray, sides: np.ndarray, weights: np.ndarray, height: float) -> np.ndarray:
    """(n,) points off the mid-line band taking more than SMALL from the other side's joints;
    `weights` (n, j) by joint, `sides` (j,) +1/-1/0."""
    point_side = np.where(points_x > BAND * height, 1, np.where(points_x < -BAND * height, -1, 0))
    other = (weights * ((sides[None, :] * point_side[:, None]) < 0)).sum(axis=1)
    return (point_side != 0) & (other > SMALL)


def far_points(ours: np.ndarray, artist: np.ndarray, distances: np.ndarray) -> np.ndarray:
    """(n,) points taking more than SMALL from an artist joint FAR or more joints from every
    artist influence there (both (n, a) on the artist's joints)."""
    big = np.where(artist > 0, 0, 10 ** 6)  # (n, a): 0 where the artist has an influence
    nearest = (big[:, :, None] + distances[None]).min(axis=1)  # (n, a): joints to the nearest influence
    return ((ours > SMALL) & (nearest >= FAR)).any(axis=1)


def compare(points: np.ndarray, indices: np.ndarray, weights: np.ndarray, names: list[str],
            parents: np.ndarray, artist: Artist) -> dict:
    """The measures of one binding (per-point (n, k) joint indices and weights over the usdrig
    skeleton `names`, points (n, 3) in the mesh's own space, +X left) against the artist's."""
    joint_map = collapse(names, parents, artist)
    count = len(artist.joints)
    ours = on_artist(indices, weights, joint_map, count)
    truth = artist.weights
    regions = np.array([region_of(artist.roles[a]) for a in truth.argmax(axis=1)])
    agree = ours.argmax(axis=1) == truth.argmax(axis=1)
    by_region = {r: float(agree[regions == r].mean()) for r in sorted(set(regions))}
    sides = np.array([side_of(n) for n in names])
    dense = np.zeros((len(indices), len(names)))
    for k in range(indices.shape[1]):
        np.add.at(dense, (np.arange(len(indices)), indices[:, k]), weights[:, k])
    artist_sides = np.array([side_of(r) for r in artist.roles])
    return {"agreement": float(agree.mean()), "regions": by_region,
            "l1": float(np.abs(ours - truth).sum(axis=1).mean()),
            "wrong_side": float(wrong_side(points[:, 0], sides, dense, artist.height).mean()),
            "artist_wrong_side": float(wrong_side(points[:, 0], artist_sides, truth, artist.height).mean()),
            "far": float(far_points(ours, truth, tree_distances(artist.parents)).mean()),
            "unweighted": float((weights.sum(axis=1) <= 1e-6).mean())}


def strongest(dense: np.ndarray, count: int = 4) -> tuple[np.ndarray, np.ndarray]:
    """(n, count) joint indices and normalised weights of the strongest influences of dense
    (n, j) weights (another tool's, which keeps them all), as bind and the artists' files keep them."""
    order = np.argsort(-dense, axis=1, kind="stable")[:, :count]
    values = np.take_along_axis(dense, order, axis=1)
    total = values.sum(axis=1, keepdims=True)
    return order, np.divide(values, total, out=np.zeros_like(values), where=total > 0)
