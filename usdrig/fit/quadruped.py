"""A standing quadruped measured from its voxel body.

Legs: each paw's column of horizontal slices up to where the leg meets the trunk (or the
other leg). Front leg: the elbow a little below that junction, the carpus where the paw
ends (and no lower than a quarter of the elbow's height); the shoulder joint above the leg
at mid-depth of the trunk. Hind leg: the hock is the leg's backmost bend, the stifle the
foremost point above it, and the hip joint, at mid-depth of the trunk, lies above the
middle of paw and stifle.

Trunk, on the mirror plane (the body's underside and top there, per voxel column): the
pelvis at the centre of the body's cut through the hip joints; the neck's base above the
front of the shoulders; the head joint in the middle of the head's cut from the back of
the skull (the top line's corner) to the throat (the underside's corner); the chest midway
between pelvis and neck base. Spine, neck and tail run at 60 % of the body's depth from
below. The tail runs from its root (the underside's highest point behind the hips) to its
tip and is split evenly; the ears are walked down from their tips.
"""
from __future__ import annotations

import numpy as np
from scipy import ndimage

from ..errors import UsdrigError
from .anatomy import SPINE_DEPTH, Body, column, corner, crease, depth_point, ground_pieces, lowest_slim, sole
from .estimate import PROPORTION, Estimate, bent, measured
from .sections import trace

UP = np.array([0.0, 1.0, 0.0])
FRONT_TOE = 0.6  # share of the front paw's length from its back to the toe joint
HIND_TOE = 0.45
ELBOW = 0.9  # the elbow's height as a share of where the front leg meets the chest
CARPUS = 0.27  # the carpus no lower than this share of the elbow's height
TAIL_JOINTS = 5


def _side(name: str, side: float) -> str:
    return f"{name}_{'L' if side > 0 else 'R'}"


def feet(body: Body, file: str):
    pieces = [p for p in ground_pieces(body) if p.area > 5e-4 * body.height ** 2]
    left = sorted([p for p in pieces if p.centre[0] > 0][:2], key=lambda p: p.centre[2])
    right = sorted([p for p in pieces if p.centre[0] < 0][:2], key=lambda p: p.centre[2])
    if len(left) < 2 or len(right) < 2:
        raise UsdrigError(f"{file}: not a standing quadruped: {len(pieces)} piece(s) on the ground where four "
                          f"paws should stand, two each side of the mirror plane")
    return {1.0: (left[1], left[0]), -1.0: (right[1], right[0])}  # (front, hind)


def plane_top(body: Body, z: float) -> float:
    """The height of the body's top on the mirror plane at z."""
    zs, _, tops = plane_runs(body, z, z)
    return float(tops[0]) if len(zs) else body.top


def front_leg(body: Body, paw, side: float, out: dict[str, Estimate]) -> float:
    """The front leg's joints and paw pivots; returns the z of the front of its shoulder."""
    col = column(body, paw, side)
    top = col.top
    g = body.ground
    elbow_y = g + ELBOW * (top.y - g)
    elbow = col.at(elbow_y).centre
    ic = lowest_slim(col, g + 0.5 * (top.y - g))
    carpus_y = max(col.pieces[ic].y, g + CARPUS * (elbow_y - g))
    ic = col.pieces.index(col.at(carpus_y))
    carpus = col.pieces[ic].centre
    junction = top.y + body.vol.pitch
    back = plane_top(body, top.centre[2])
    shoulder = np.array([top.centre[0], 0.5 * (junction + back), top.centre[2]])
    elbow = bent(shoulder, elbow, carpus, [0.0, 0.0, -1.0])
    scapula = np.array([0.6 * shoulder[0], shoulder[1] + 0.75 * (back - shoulder[1]),
                        shoulder[2] - 0.4 * (back - shoulder[1])])
    out[_side("scapula", side)] = measured(scapula, "up and back from the shoulder toward the withers", PROPORTION)
    out[_side("upperarm", side)] = measured(shoulder, "above the leg at mid-depth of the trunk")
    out[_side("forearm", side)] = measured(elbow, "a little below where the leg meets the chest")
    out[_side("carpus", side)] = measured(carpus, "where the paw ends (or a quarter of the elbow's height)")
    names = {"heel": _side("front_heel", side), "bank_in": _side("front_bank_in", side),
             "bank_out": _side("front_bank_out", side), "joint": _side("front_toe", side),
             "tip": _side("front_toe_end", side)}
    paw_pieces = col.pieces[:max(ic, 1) + 1]
    pivots = sole(body, paw_pieces, side, FRONT_TOE, 1.0, names, lift=0.3)
    for name, position in pivots.items():
        out[name] = measured(position, "the paw's sole")
    meta = 0.5 * (carpus + pivots[names["joint"]])
    out[_side("metacarpus", side)] = measured(meta, "between carpus and toe", PROPORTION)
    return top.z[1]


def hind_leg(body: Body, paw, side: float, out: dict[str, Estimate]) -> None:
    col = column(body, paw, side)
    top = col.top
    g = body.ground
    ys = np.array([p.y for p in col.pieces])
    zs = col.centres[:, 2]
    height = top.y - g
    middle = np.nonzero((ys > g + 0.1 * height) & (ys < g + 0.8 * height))[0]
    ih = int(middle[np.argmin(zs[middle])]) if len(middle) else 0
    _, deviation = crease(col.centres)
    radius = float(np.sqrt(np.median([p.area for p in col.pieces]) / np.pi))
    if deviation > 0.15 * radius and len(middle):
        hock, how = col.pieces[ih].centre, "the leg's backmost bend (hock)"
    else:
        ih = col.pieces.index(col.at(g + 0.3 * height))
        hock, how = col.pieces[ih].centre, "30 % of the leg's free height (straight leg)"
    above = np.arange(ih, len(col.pieces))
    front = zs[above].max()
    stifle = col.pieces[int(above[np.nonzero(zs[above] >= front - 0.25 * body.vol.pitch)[0][-1]])].centre
    hip_z = 0.5 * (stifle[2] + paw.centre[2])  # over the leg's support, behind the forward-leaning femur's end
    back = plane_top(body, hip_z)
    hip = np.array([top.centre[0], 0.5 * (top.y + body.vol.pitch + back), hip_z])
    stifle = bent(hip, stifle, hock, [0.0, 0.0, 1.0])
    hock = bent(stifle, hock, col.pieces[0].centre, [0.0, 0.0, -1.0])
    out[_side("thigh", side)] = measured(hip, "above the paw at mid-depth of the trunk")
    out[_side("shin", side)] = measured(stifle, "the leg's foremost point above the hock (stifle)")
    out[_side("metatarsus", side)] = measured(hock, how)
    ia = lowest_slim(col, hock[1])
    names = {"heel": _side("hind_heel", side), "bank_in": _side("hind_bank_in", side),
             "bank_out": _side("hind_bank_out", side), "joint": _side("hind_toe", side),
             "tip": _side("hind_toe_end", side)}
    for name, position in sole(body, col.pieces[:max(ia, 1) + 1], side, HIND_TOE, 1.0, names, lift=0.3).items():
        out[name] = measured(position, "the paw's sole")


def plane_runs(body: Body, z_from: float, z_to: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(z, bottom, top) of the top-most run of solid on the mirror plane, per voxel column."""
    vol = body.vol
    ix = int(np.clip(np.rint(-vol.origin[0] / vol.pitch), 0, vol.solid.shape[0] - 1))
    k0, k1 = (int(np.clip(np.rint((z - vol.origin[2]) / vol.pitch), 0, vol.solid.shape[2] - 1)) for z in (z_from, z_to))
    zs, bottoms, tops = [], [], []
    for k in range(min(k0, k1), max(k0, k1) + 1):
        col = vol.solid[ix, :, k]
        filled = np.nonzero(col)[0]
        if not len(filled):
            continue
        j = filled[-1]
        while j > 0 and col[j - 1]:
            j -= 1
        zs.append(vol.origin[2] + k * vol.pitch)
        bottoms.append(vol.origin[1] + j * vol.pitch)
        tops.append(vol.origin[1] + filled[-1] * vol.pitch)
    return np.array(zs), np.array(bottoms), np.array(tops)


def spine_at(body: Body, z: float, how: str, confidence=None) -> Estimate:
    zs, bottoms, tops = plane_runs(body, z, z)
    if not len(zs):  # a gap in the body on the mirror plane: keep the point where it is
        return measured([0.0, body.ground + 0.5 * body.height, z], how, 0.2)
    start = np.array([0.0, 0.5 * (bottoms[0] + tops[0]), z])
    e = measured(depth_point(body, start, UP), how)
    if confidence is not None:
        e.confidence = confidence
    return e


def head_and_neck(body: Body, neck_z: float, file: str, out: dict[str, Estimate]) -> None:
    """Neck base (at z), neck, head joint and snout."""
    pts = body.points
    snout_z = float(pts[:, 2].max())
    zs, bottoms, tops = plane_runs(body, neck_z, snout_z)
    if len(zs) < 12:
        raise UsdrigError(f"{file}: the quadruped has no head and neck in front of its shoulders")
    crown = int(np.argmax(tops))
    io = corner(zs[:crown + 1], tops[:crown + 1]) if crown >= 6 else crown  # back of the skull
    it = corner(zs, bottoms)  # the throat
    head = 0.5 * (np.array([0.0, tops[io], zs[io]]) + np.array([0.0, bottoms[it], zs[it]]))
    out["neck_01_C"] = spine_at(body, neck_z, "the front of the shoulders (neck base)")
    out["head_C"] = measured(head, "the middle of the head's cut from the back of the skull to the throat")
    middle = 0.5 * (out["neck_01_C"].position + head)
    out["neck_02_C"] = measured(middle, "halfway along the neck", PROPORTION)
    tip = pts[pts[:, 2] >= snout_z - 1.5 * body.vol.pitch]
    out["head_end_C"] = measured([0.0, float(tip[:, 1].mean()), snout_z], "the snout's tip")
    length = snout_z - head[2]

    def low(z, share):
        i = int(np.argmin(np.abs(zs - z)))
        return np.array([0.0, bottoms[i] + share * (tops[i] - bottoms[i]), zs[i]])

    out["jaw_C"] = measured(low(head[2] + 0.15 * length, 0.4), "low in the head behind the eyes (hinge)", PROPORTION)
    out["jaw_end_C"] = measured(low(snout_z - 0.15 * length, 0.25), "under the snout (chin)", PROPORTION)


def tail(body: Body, hip_z: float, out: dict[str, Estimate]) -> None:
    """The tail from its root (where the underside behind the hips is highest) to its tip,
    split evenly along its line at 60 % of its depth."""
    tip_z = float(body.points[:, 2].min())
    zs, bottoms, tops = plane_runs(body, tip_z, hip_z)
    if len(zs) < 8:
        return
    root = int(np.argmax(bottoms))
    line = np.array([[0.0, b + SPINE_DEPTH * (t - b), z] for z, b, t in zip(zs[:root + 1], bottoms, tops)])
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(line, axis=0), axis=1))])
    total = arc[-1]
    out["tail_01_C"] = measured(line[-1], "the tail's root (its underside's highest point behind the hips)")
    for k in range(1, TAIL_JOINTS):
        i = int(np.argmin(np.abs(arc - total * (1.0 - k / TAIL_JOINTS))))
        out[f"tail_0{k + 1}_C"] = measured(line[i], "evenly along the tail, 60 % of its depth up", PROPORTION)
    out["tail_end_C"] = measured(line[0], "the tail's tip")


def ears(body: Body, side: float, neck_z: float, out: dict[str, Estimate]) -> None:
    pts = body.points
    head = pts[(pts[:, 2] > neck_z) & (side * pts[:, 0] > 0)]
    if not len(head):
        return
    tip = head[np.argmax(head[:, 1])]
    pitch = body.vol.pitch
    tr = trace(body.vol, tip - [0.0, 2 * pitch, 0.0], [-0.3 * side, -1.0, 0.0], 0.3 * body.height,
               0.15 * body.height)
    if len(tr.sections) < 4 or side * tip[0] < 2 * pitch:
        return
    base = tr.sections[-1].centre
    out[_side("ear_01", side)] = measured(base, "the ear's base, walked down from its tip")
    out[_side("ear_02", side)] = measured(tr.sections[len(tr.sections) // 2].centre, "halfway up the ear",
                                          PROPORTION)
    out[_side("ear_end", side)] = measured(tr.sections[0].centre, "the ear's tip")


def fit(body: Body, file: str, sides=(1.0,)) -> tuple[dict[str, Estimate], dict]:
    out: dict[str, Estimate] = {}
    found = feet(body, file)
    front_of_shoulder = {}
    for s in sides:
        front_of_shoulder[s] = front_leg(body, found[s][0], s, out)
        hind_leg(body, found[s][1], s, out)
    hips = [out[_side("thigh", s)].position for s in sides]
    hip_z = float(np.mean([h[2] for h in hips]))
    hip_y = float(np.mean([h[1] for h in hips]))
    out["pelvis_C"] = measured(pelvis(body, hip_y, hip_z), "the centre of the body's cut through the hip joints")
    neck_z = float(np.mean([front_of_shoulder[s] for s in sides]))
    head_and_neck(body, neck_z, file, out)
    chest_z = 0.5 * (hip_z + neck_z)
    out["chest_C"] = spine_at(body, chest_z, "midway between the hips and the neck's base")
    for k in (1, 2, 3):
        out[f"spine_0{k}_C"] = spine_at(body, hip_z + (chest_z - hip_z) * k / 4.0, "evenly between pelvis and chest",
                                        PROPORTION)
    tail(body, hip_z, out)
    for s in sides:
        ears(body, s, neck_z, out)
    return out, {}


def pelvis(body: Body, y: float, z: float) -> np.ndarray:
    """Centroid of the piece of the body's cut across z that holds the mirror-plane point at y."""
    vol = body.vol
    k = int(np.clip(np.rint((z - vol.origin[2]) / vol.pitch), 0, vol.solid.shape[2] - 1))
    labels, _ = ndimage.label(vol.solid[:, :, k], np.ones((3, 3), bool))
    ix = int(np.clip(np.rint(-vol.origin[0] / vol.pitch), 0, vol.solid.shape[0] - 1))
    jy = int(np.clip(np.rint((y - vol.origin[1]) / vol.pitch), 0, vol.solid.shape[1] - 1))
    label = labels[ix, jy]
    if label == 0:
        return np.array([0.0, y, z])
    ii, jj = np.nonzero(labels == label)
    return np.array([0.0, float(vol.origin[1] + jj.mean() * vol.pitch), z])
