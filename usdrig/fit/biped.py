"""A standing biped (T- or A-pose) measured from its voxel body.

Legs: each foot's column of horizontal slices up to the crotch, where the legs meet. The
thigh joint is the leg's centre there; the ankle is the leg's centre just above the foot
(the lowest slice no longer than the shin is deep); the knee is the leg's crease between
them (or its middle, for a straight leg). The foot pivots sit at the sole's extremes, the
ball 70 % of the way from heel to toe.

Arms: each arm is walked in from its tip (the body's point farthest out on that side)
with cuts across its axis until the cut runs into the torso. The wrist is the thinnest cut
between the palm (the hand's widest) and the elbow, at the hand's end of that thin
stretch; the elbow is the centreline's crease between wrist and torso, and the upper arm
joint lies on the upper arm's axis just inside the torso's side.

Trunk: the hips above the thighs by half their spacing; the chest at the shoulder line;
spine joints evenly between, at 60 % of the torso's depth toward the back. The neck is the
thinnest part between the shoulders and the head's widest slice: its base where it gets
thinner than twice its thinnest, the head joint where it gets thicker again (the head
begins). The chin is the front of the head's lowest slice, the clavicles sit beside the
neck's base.
"""
from __future__ import annotations

import numpy as np

from ..errors import UsdrigError
from .anatomy import Body, column, crease, depth_point, ground_pieces, line_fit, lowest_slim, sole
from .estimate import PROPORTION, Estimate, bent, measured
from .sections import trace

BALL = 0.7  # share of the foot's length from heel to ball
FOOT = ("heel", "bank_in", "bank_out")
FOOT_HOW = {"ball": "70 % from heel to toe, low in the foot", "toe": "the foot's front end",
            "heel": "the sole's back end", "bank_in": "the sole's inner edge at the ball",
            "bank_out": "the sole's outer edge at the ball"}
ELBOW = 0.56  # share of shoulder -> wrist at the elbow of a straight arm (upper arm : forearm)
BACK = np.array([0.0, 0.0, -1.0])


def _side(name: str, side: float) -> str:
    return f"{name}_{'L' if side > 0 else 'R'}"


def feet(body: Body, file: str):
    pieces = [p for p in ground_pieces(body) if p.area > 1e-3 * body.height ** 2]
    left = [p for p in pieces if p.centre[0] > 0]
    right = [p for p in pieces if p.centre[0] < 0]
    if not left or not right:
        raise UsdrigError(f"{file}: not a standing biped: {len(pieces)} piece(s) on the ground where two feet "
                          f"should stand, one each side of the mirror plane")
    return {1.0: left[0], -1.0: right[0]}


def leg(body: Body, foot, side: float, file: str, out: dict[str, Estimate]) -> float:
    """Thigh, knee, ankle and the foot's pivots of one leg; returns the crotch height."""
    col = column(body, foot, side)
    if len(col.pieces) < 6:
        raise UsdrigError(f"{file}: a leg of the biped is too short to measure")
    pitch = body.vol.pitch
    thigh = col.top.centre
    length = thigh[1] - body.ground
    ia = lowest_slim(col, body.ground + 0.5 * length)
    ankle = col.pieces[ia].centre
    i, deviation = crease(col.centres[ia:])
    radius = float(np.sqrt(np.median([p.area for p in col.pieces[ia:]]) / np.pi))
    if deviation > 0.15 * radius:
        knee, how = col.pieces[ia + i].centre, "the leg's crease between ankle and thigh"
    else:
        knee, how = col.at(0.5 * (ankle[1] + thigh[1])).centre, "halfway between ankle and thigh (straight leg)"
    knee = bent(thigh, knee, ankle, [0.0, 0.0, 1.0])
    out[_side("thigh", side)] = measured(thigh, "the leg's centre where the legs meet (crotch)")
    out[_side("knee", side)] = measured(knee, how)
    out[_side("ankle", side)] = measured(ankle, "the leg's centre just above the foot")
    pivots = sole(body, col.pieces[:ia + 1], side, BALL, 0.95, {k: _side(k, side) for k in FOOT}
                  | {"joint": _side("ball", side), "tip": _side("toe", side)})
    for name, position in pivots.items():
        out[name] = measured(position, FOOT_HOW[name[:-2]])
    return col.top.y + pitch


def torso_piece(body: Body, y: float):
    """The slice's largest piece across the mirror plane at height y (the torso, or the neck
    and head)."""
    pieces = [p for p in body.pieces(body.level(y)) if p.x[0] <= 0.0 <= p.x[1]]
    return max(pieces, key=lambda p: p.area) if pieces else None


def spine_point(body: Body, y: float, how: str, file: str) -> Estimate:
    piece = torso_piece(body, y)
    if piece is None:
        raise UsdrigError(f"{file}: the biped's trunk does not cross its mirror plane at height {y:.3g} m")
    start = np.array([0.0, piece.y, piece.centre[2]])
    return measured(depth_point(body, start, BACK), how)


def arm(body: Body, side: float, crotch: float, file: str, out: dict[str, Estimate]) -> np.ndarray:
    """Upper arm, forearm (elbow) and hand (wrist) of one arm; returns the hand's tip."""
    pts = body.points
    upper = pts[pts[:, 1] > crotch]
    tip = upper[np.argmax(side * upper[:, 0])] if len(upper) else np.zeros(3)
    pitch = body.vol.pitch
    if side * tip[0] < 0.15 * body.height:
        raise UsdrigError(f"{file}: no arm reaches out on the biped's {'left' if side > 0 else 'right'} "
                          f"(fit needs a T- or A-pose)")
    tr = trace(body.vol, tip - [side * 2 * pitch, 0, 0], [-side, 0.0, 0.0], abs(tip[0]), 0.15 * body.height,
               join_after=0.12 * body.height, keep=lambda s: side * s.centre[0] > 0.03 * body.height)
    if len(tr.sections) < 8:
        raise UsdrigError(f"{file}: the biped's {'left' if side > 0 else 'right'} arm is too short to measure")
    arc = tr.arc()
    total = arc[-1]
    radii = np.array([s.radius for s in tr.sections])
    # the palm is the hand end's widest cut (fingers, thinner, lie beyond it); the wrist is
    # the thinnest cut between the palm and the elbow's side, moved to the hand's end of the
    # stretch that thin (where the hand starts to widen)
    palm = int(np.argmax(np.where(arc <= 0.35 * total, radii, -1.0)))
    hand = np.nonzero((arc > arc[palm]) & (arc <= 0.45 * total))[0]
    iw = int(hand[np.argmin(radii[hand])]) if len(hand) else int(np.argmin(np.abs(arc - 0.25 * total)))
    thinnest = radii[iw]
    while iw > palm + 1 and radii[iw - 1] <= 1.05 * thinnest:
        iw -= 1
    wrist = tr.sections[iw].centre
    centres = tr.centres
    i, deviation = crease(centres[iw:])
    arm_radius = float(np.median(radii[iw:]))
    end = centres[-1]
    # the torso's half width below the armpit
    below = torso_piece(body, end[1] - 2.5 * arm_radius)
    half = min(max(abs(below.x[0]), abs(below.x[1])), abs(end[0])) if below is not None else abs(end[0])
    if deviation > 0.15 * arm_radius and 0 < i < len(centres) - iw - 2:
        elbow, how = centres[iw + i], "the arm's crease between wrist and torso"
        c, d = line_fit(centres[iw + i:])  # the upper arm's axis
    else:
        elbow, how = None, ""
        c, d = line_fit(centres[iw:])
    if abs(d[0]) < 1e-6:
        shoulder = end
    else:
        t = (side * 0.9 * half - c[0]) / d[0]
        shoulder = c + t * d
    if elbow is None:
        elbow, how = shoulder + ELBOW * (wrist - shoulder), "56 % of the way from shoulder to wrist (straight arm)"
    elbow = bent(shoulder, elbow, wrist, BACK)
    out[_side("upperarm", side)] = measured(shoulder, "the upper arm's axis just inside the torso's side")
    out[_side("forearm", side)] = measured(elbow, how)
    out[_side("hand", side)] = measured(wrist, "the hand's end of the forearm's thinnest stretch (wrist)")
    return tip


def neck_and_head(body: Body, chest_y: float, file: str, out: dict[str, Estimate]) -> None:
    levels = range(body.level(chest_y), body.last + 1)
    pieces = [torso_piece(body, body.y(j)) for j in levels]
    pieces = [p for p in pieces if p is not None]
    if len(pieces) < 6:
        raise UsdrigError(f"{file}: the biped has no neck and head above its shoulders")
    areas = np.array([p.area for p in pieces])
    ys = np.array([p.y for p in pieces])
    upper = ys >= 0.5 * (chest_y + body.top)
    widest = int(np.nonzero(upper)[0][np.argmax(areas[upper])]) if upper.any() else len(pieces) - 1
    neck = int(np.argmin(areas[:widest + 1]))
    thin = areas <= 2.0 * areas[neck]
    start = neck
    while start > 0 and thin[start - 1]:
        start -= 1
    stop = neck
    while stop < widest and thin[stop + 1]:
        stop += 1
    base, neck_top = pieces[start], pieces[stop]
    top = pieces[min(stop + 1, widest)]  # the head joint where the head begins, over the neck
    middle = pieces[(start + stop) // 2]
    out["neck_01_C"] = measured([0.0, base.y, base.centre[2]], "the neck's base (twice its thinnest)")
    out["neck_02_C"] = measured([0.0, middle.y, middle.centre[2]], "halfway up the neck", PROPORTION)
    out["head_C"] = measured([0.0, top.y, neck_top.centre[2]], "where the head begins above the neck")
    out["head_end_C"] = measured([0.0, body.top, neck_top.centre[2]], "the top of the head")
    # the chin at the front of the head's lowest slice; the jaw's hinge above and behind it
    height = body.top - top.y
    low = torso_piece(body, top.y + 0.05 * height) or top
    depth = low.z[1] - low.z[0]
    chin = np.array([0.0, low.y, low.z[1] - 0.15 * depth])
    hinge = np.array([0.0, top.y + 0.13 * height, neck_top.centre[2] + 0.25 * (chin[2] - neck_top.centre[2])])
    out["jaw_C"] = measured(hinge, "above the head joint, a quarter of the way to the chin", PROPORTION)
    out["jaw_end_C"] = measured(chin, "the front of the head's lowest slice (chin)", PROPORTION)


def clavicle(body: Body, side: float, out: dict[str, Estimate]) -> None:
    """Near the neck's base at the front of the chest, a little above the shoulder line."""
    shoulder, neck = out[_side("upperarm", side)].position, out["neck_01_C"].position
    y = shoulder[1] + 0.2 * (neck[1] - shoulder[1])
    piece = torso_piece(body, y)
    front = piece.z[1] if piece is not None else shoulder[2]
    out[_side("clavicle", side)] = measured([0.11 * shoulder[0], y, shoulder[2] + 0.25 * (front - shoulder[2])],
                                            "beside the neck's base, toward the chest's front", PROPORTION)


def fit(body: Body, file: str, sides=(1.0,)) -> tuple[dict[str, Estimate], dict]:
    """Estimates for the biped's widgets (left side, and right with sides=(1, -1)), and the
    hands' (wrist, tip) the template's fingers are fitted to."""
    out: dict[str, Estimate] = {}
    found = feet(body, file)
    crotch = max(leg(body, found[s], s, file, out) for s in sides)
    tips = {s: arm(body, s, crotch, file, out) for s in sides}
    thighs = [out[_side("thigh", s)].position for s in sides]
    spacing = 2.0 * abs(thighs[0][0]) if len(thighs) == 1 else abs(thighs[0][0] - thighs[1][0])
    hips_y = float(np.mean([t[1] for t in thighs])) + 0.5 * spacing
    chest_y = float(np.mean([out[_side("upperarm", s)].position[1] for s in sides]))
    out["hips_C"] = spine_point(body, hips_y, "above the thighs by half their spacing, 60 % toward the back", file)
    out["chest_C"] = spine_point(body, chest_y, "the shoulder line, 60 % toward the back", file)
    for k in (1, 2, 3):
        y = hips_y + (chest_y - hips_y) * k / 4.0
        out[f"spine_0{k}_C"] = spine_point(body, y, "evenly between hips and chest", file)
        out[f"spine_0{k}_C"].confidence = PROPORTION
    neck_and_head(body, chest_y, file, out)
    for s in sides:
        clavicle(body, s, out)
    hands = {"L" if s > 0 else "R": (out[_side("hand", s)].position, tips[s]) for s in sides}
    return out, {"hands": hands}
