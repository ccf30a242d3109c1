"""Measuring a fit against the artists' rigs: usdrig's widgets and joints mapped to their roles.

The artists' joints (tests/data/*_truth.json) carry anatomical roles (*_roles.json). This
module maps each role to the usdrig widget that plays it, measures how far a widget layer
puts those widgets from the artist's joints (in % of the character's height), and how often
`usdrig bind` picks the artist's strongest joint for a point (usdrig's joints mapped to the
artist's by role: a joint with no role of its own, such as a twist joint, spine_02 or a
finger, counts as its nearest ancestor that has one).

It is measurement, not product: the benchmark and the tests import it; usdrig never does.
"""
from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

DATA = Path(__file__).resolve().parent.parent / "tests" / "data"

CHARACTERS = {"cesiumman": "biped", "fox": "quadruped"}

# artist role (side suffix removed) -> usdrig widget role (side suffix removed)
ROLE_WIDGETS = {
    "biped": {"hips": "hips", "spine_1": "spine_01", "chest": "chest", "neck_1": "neck_01", "head": "head",
              "upperarm": "upperarm", "forearm": "forearm", "hand": "hand",
              "thigh": "thigh", "knee": "knee", "ankle": "ankle", "ball": "ball"},
    "quadruped": {"root": "root", "pelvis": "pelvis", "spine_1": "spine_01", "chest": "chest", "neck_1": "neck_01",
                  "head": "head", "front_upperarm": "upperarm", "front_forearm": "forearm", "carpus": "carpus",
                  "tail_1": "tail_01", "tail_2": "tail_02", "tail_3": "tail_03",
                  "hind_thigh": "thigh", "hind_shin": "shin", "metatarsus": "metatarsus", "hind_toe": "hind_toe"},
}


# Chains the artist built with fewer joints than usdrig's template map by position along the
# chain, not by number: the fox's tail has 3 joints (tail_1 at the root, tail_2 a fifth of the
# way along, tail_3 three fifths), usdrig's 5 evenly spaced ones (tail_01 at the root, tail_02
# at a fifth, tail_04 at three fifths). Measured from the artist's skeleton, never from a fit.
CHAIN_ROLES = {"fox": {"tail_3": "tail_04_C"}}


# Roles the roles files call doubtful: CesiumMan's "ball" sits 40 % along the foot, about 7 cm
# behind an anatomical ball ("it could also be read as a generic foot/toe joint"); the fox's
# first front-leg joint could be a scapula and its carpus a metacarpus. The artist-joint
# baseline of the bind agreement leaves these where the fit put them (strict=True moves them
# too), so it measures the fit's placement of the clear joints, not a naming doubt.
DOUBTFUL = {"cesiumman": {"ball"}, "fox": {"front_upperarm", "carpus"}}


@dataclass
class Truth:
    name: str
    plan: str
    height: float  # in the mesh file's units
    up_axis: str
    meters_per_unit: float
    joints: dict[str, np.ndarray]  # artist joint -> world position (mesh file's units and frame)
    roles: dict[str, str]  # artist joint -> role (joints without one left out)
    parents: dict[str, str | None]
    influence_joints: np.ndarray  # (points, 4) artist joint indices per mesh point
    influence_weights: np.ndarray
    joint_order: list[str]

    def widget_of(self, role: str) -> str:
        """The usdrig widget name that plays an artist role ('front_upperarm_L' -> 'upperarm_L')."""
        if role in CHAIN_ROLES.get(self.name, {}):
            return CHAIN_ROLES[self.name][role]
        side = role[-1] if role[-2:] in ("_L", "_R") else "C"
        base = role[:-2] if side != "C" else role
        return f"{ROLE_WIDGETS[self.plan][base]}_{side}"


def truth(name: str, data: Path = DATA) -> Truth:
    t = json.loads((data / f"{name}_truth.json").read_text())
    roles = json.loads((data / f"{name}_roles.json").read_text())["roles"]
    mesh = t["meshes"][0]
    return Truth(name, CHARACTERS[name], float(t["height"]), t["up_axis"], float(t["meters_per_unit"]),
                 {j["name"]: np.array(j["position"], float) for j in t["joints"]},
                 {k: v for k, v in roles.items() if v}, {j["name"]: j["parent"] for j in t["joints"]},
                 _indices(mesh["influence_joints"], [j["name"] for j in t["joints"]]),
                 np.array(mesh["influence_weights"], float), [j["name"] for j in t["joints"]])


def _indices(names: list[list[str]], order: list[str]) -> np.ndarray:
    index = {name: i for i, name in enumerate(order)}
    return np.array([[index.get(n, -1) if n else -1 for n in row] for row in names], int)  # None: no influence


def _layer_to_mesh(ws, t: Truth) -> np.ndarray:
    """4x4 (row vectors) taking widget-stage coordinates into the truth's (mesh file's) frame."""
    from usdrig.layers import Conventions

    mesh_conv = Conventions(t.up_axis, t.meters_per_unit)
    rot = mesh_conv.canonical_to_stage @ ws.conv.canonical_to_stage.T * (ws.conv.meters_per_unit / t.meters_per_unit)
    m = np.eye(4)
    m[:3, :3] = rot.T
    return m


def widget_positions_in_truth_frame(widget_file, t: Truth, keep_asymmetry: bool = False) -> dict[str, np.ndarray]:
    """Every widget's resolved position (right side mirrored as the build does), in the truth's frame."""
    from usdrig import widgets

    ws = widgets.read(widget_file)
    m = _layer_to_mesh(ws, t)
    return {k: (np.append(v, 1.0) @ m)[:3] for k, v in widgets.resolved_positions(ws, keep_asymmetry).items()}


def role_errors(widget_file, t: Truth, keep_asymmetry: bool = False) -> list[tuple[str, str, float]]:
    """(role, widget, distance in % of height) for every artist joint with a role."""
    pos = widget_positions_in_truth_frame(widget_file, t, keep_asymmetry)
    out = []
    for joint, role in t.roles.items():
        widget = t.widget_of(role)
        out.append((role, widget, 100.0 * float(np.linalg.norm(pos[widget] - t.joints[joint])) / t.height))
    return out


def summary(errors: list[tuple[str, str, float]]) -> tuple[float, float]:
    values = [e for _, _, e in errors]
    return float(np.mean(values)), float(np.max(values))


# widgets between two role-playing widgets of one chain, which the artists' rigs do not have
BETWEEN = [("spine_01_C", ("spine_02_C", "spine_03_C"), "chest_C"), ("neck_01_C", ("neck_02_C",), "head_C"),
           ("tail_02_C", ("tail_03_C",), "tail_04_C")]


def _base(role: str) -> str:
    return role[:-2] if role[-2:] in ("_L", "_R") else role


def artist_positions(t: Truth, ws, strict: bool = True) -> dict[str, list[float]]:
    """The artist's joint positions for the widgets that play their roles (the doubtful ones
    too only when strict), in the widget stage's frame and units (both sides: build with
    keep_asymmetry to keep the right side as placed), and the widgets between two of them in
    a chain (spine_02, spine_03, neck_02) evenly spaced."""
    inverse = np.linalg.inv(_layer_to_mesh(ws, t))
    out = {t.widget_of(role): (np.append(t.joints[j], 1.0) @ inverse)[:3] for j, role in t.roles.items()
           if strict or _base(role) not in DOUBTFUL.get(t.name, ())}
    for start, middle, end in BETWEEN:
        if start not in out or end not in out:
            continue
        for i, name in enumerate(middle, 1):
            out[name] = out[start] + (out[end] - out[start]) * i / (len(middle) + 1)
    return {name: [float(v) for v in p] for name, p in out.items()}


def joint_to_artist(rig_file, t: Truth) -> np.ndarray:
    """For each usdrig skeleton joint, the index (in the truth's joint order) of the artist
    joint it stands for: its own role's, or its nearest ancestor's; -1 where none has one."""
    from pxr import Usd, UsdSkel

    stage = Usd.Stage.Open(str(rig_file))
    skel = next(UsdSkel.Skeleton(p) for p in stage.Traverse() if p.IsA(UsdSkel.Skeleton))
    tokens = [str(tok) for tok in skel.GetJointsAttr().Get()]
    by_widget = {t.widget_of(role): t.joint_order.index(j) for j, role in t.roles.items()}
    out = []
    for token in tokens:
        parts = token.split("/")
        found = -1
        for leaf in reversed(parts):
            if leaf in by_widget:
                found = by_widget[leaf]
                break
        out.append(found)
    return np.array(out)


def artist_strongest(t: Truth) -> np.ndarray:
    """Per mesh point, the index (truth's joint order) of the artist's strongest joint."""
    return t.influence_joints[np.arange(len(t.influence_joints)), np.argmax(t.influence_weights, axis=1)]


def strongest_joints(rig_file, result, t: Truth) -> np.ndarray:
    """Per mesh point, the artist joint (index) its strongest usdrig joint stands for.
    `result` is a usdrig.bind BindResult for the truth's mesh."""
    mapping = joint_to_artist(rig_file, t)
    return mapping[result.joint_indices[np.arange(len(result.joint_indices)), np.argmax(result.joint_weights, axis=1)]]


def misses_by_role(t: Truth, **bound: np.ndarray) -> list[tuple[str, int, dict[str, int]]]:
    """Where binds miss the artist's strongest joint: per artist role, its points (those whose
    artist's strongest joint plays it) and, per named bind (keyword -> strongest_joints'
    array), how many of them that bind gives another joint. Roles in the truth's order."""
    theirs = artist_strongest(t)
    out = []
    for index, joint in enumerate(t.joint_order):
        mine = theirs == index
        if joint in t.roles and mine.any():
            out.append((t.roles[joint], int(mine.sum()), {k: int(np.sum(v[mine] != index)) for k, v in bound.items()}))
    return out


INIT = {"cesiumman": {"plan": "biped"}, "fox": {"plan": "quadruped", "meters_per_unit": 0.01}}


def fitted_layer(folder: Path, name: str, mesh: Path | None = None, **options) -> Path:
    """A fresh widget layer for the character (in its mesh's units), fitted to its mesh."""
    from usdrig.fit.command import fit
    from usdrig.widgets import init

    layer = Path(folder) / f"{name}.usda"
    init(layer, **INIT[name])
    fit(layer, mesh or DATA / f"{name}_body.usda", **options)
    return layer


def hand_fit_layer(folder: Path, name: str) -> Path:
    """The shipped hand fit (tests/fits) as a widget layer: today's baseline."""
    from usdrig.widgets import init, set_positions

    layer = Path(folder) / f"{name}.hand.usda"
    init(layer, **INIT[name])
    set_positions(layer, json.loads((DATA.parent / "fits" / f"{name}.json").read_text()))
    return layer


def bound(folder: Path, layer: Path, t: Truth, artist: bool = False, strict: bool = False,
          moves: dict[str, list[float]] | None = None, tag: str = "") -> np.ndarray:
    """Build the layer (with artist=True: a copy with its role widgets moved to the artist's
    joints, both sides kept; the doubtful roles too with strict; with `moves`: a copy with
    those widgets at those stage positions, both sides kept, named by `tag`) and bind the
    character's mesh; strongest_joints' array."""
    from usdrig.bind import bind
    from usdrig.build import build
    from usdrig.widgets import init, read, set_positions

    folder = Path(folder)
    if artist or moves:
        copy = folder / f"{layer.stem}.{'artist' if artist else 'moved'}{'.strict' if strict else ''}{tag}.usda"
        init(copy, **INIT[t.name])
        set_positions(copy, {name: [float(v) for v in w.position] for name, w in read(layer).widgets.items()})
        if artist:
            set_positions(copy, artist_positions(t, read(copy), strict))
        if moves:
            set_positions(copy, moves)
        layer = copy
    rig = folder / f"{layer.stem}.rig.usda"
    build(layer, rig, keep_asymmetry=bool(artist or moves))
    result = bind(rig, DATA / f"{t.name}_body.usda", folder / f"{layer.stem}.character.usda")
    return strongest_joints(rig, result, t)


def agreement(folder: Path, layer: Path, t: Truth, artist: bool = False, strict: bool = False) -> float:
    """The strongest-joint agreement in % of `bound(...)` (arguments as there)."""
    return 100.0 * float(np.mean(bound(folder, layer, t, artist, strict) == artist_strongest(t)))
