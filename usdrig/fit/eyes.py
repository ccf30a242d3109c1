"""The eyes: a left eye on the face's front (the right one is its mirror image).

An eye is its own mesh in most character files (or one mesh holds both): when the file has
a small mesh (under 5 % of the height across) whose left or right half's centre lies inside
the head, ahead of the head joint and within the head's size of it, with a twin across the
mirror plane, the eye joint is that half's centre (the eyeball's, where it turns). Otherwise
a biped's eyes follow the head's proportions: halfway from chin to crown, a fifth of the
head's width out from the mirror plane, an eyeball's radius (8 % of the head's width) behind
the face's front there. A quadruped's eyes without meshes keep the template's offset from
the head, scaled to the head (transfer.py). The gaze end is always carried from the eye.
"""
from __future__ import annotations

import numpy as np

from .anatomy import Body, span
from .biped import torso_piece
from .estimate import MEASURED, PROPORTION, Estimate

SMALL = 0.05  # an eye mesh (or its half) is less than this share of the height across
EYE_HEIGHT = 0.5  # share of chin -> crown at the eyes' centre
APART = 0.2  # share of the head's width from the mirror plane to each eye's centre
EYEBALL = 0.08  # an eyeball's radius as a share of the head's width


def _candidates(body: Body, triangles: np.ndarray, piece: np.ndarray, head: np.ndarray, reach: float):
    """(size, centre) of each mesh half (left and right of the plane) that could be an eye."""
    centroids = triangles.mean(axis=1)
    out = {1.0: [], -1.0: []}
    for k in np.unique(piece):
        for side in out:
            chosen = (piece == k) & (side * centroids[:, 0] > 0)
            if not chosen.any():
                continue
            points = triangles[chosen].reshape(-1, 3)
            lo, hi = points.min(axis=0), points.max(axis=0)
            size, centre = float((hi - lo).max()), 0.5 * (lo + hi)
            if size < SMALL * body.height and centre[2] > head[2] and np.linalg.norm(centre - head) < reach \
                    and body.inside(centre):
                out[side].append((size, centre))
    return out


def from_meshes(body: Body, triangles, piece, head, head_end) -> np.ndarray | None:
    """The left eye's centre from the file's eye meshes, or None when it has none."""
    reach = float(np.linalg.norm(np.asarray(head_end) - head))
    found = _candidates(body, triangles, piece, np.asarray(head, float), reach)
    twinned = [(size, c) for size, c in found[1.0]
               if any(np.linalg.norm(c * [-1.0, 1.0, 1.0] - t) < 0.5 * size for _, t in found[-1.0])]
    if not twinned:
        return None
    return max(twinned, key=lambda e: (e[0], tuple(e[1])))[1]  # the eyeball, not an iris inside it


def by_proportion(body: Body, chin: np.ndarray, crown: np.ndarray) -> np.ndarray:
    """A biped's left eye from the head's proportions (see the module's docstring)."""
    y = float(chin[1] + EYE_HEIGHT * (crown[1] - chin[1]))
    piece = torso_piece(body, y)
    width = piece.x[1] - piece.x[0]
    x = 0.5 * (piece.x[0] + piece.x[1]) + APART * width
    start = np.array([x, y, piece.centre[2]])
    ahead = span(body, start, [0.0, 0.0, 1.0])[1] if body.inside(start) else piece.z[1] - start[2]
    return np.array([x, y, start[2] + ahead - EYEBALL * width])


def place(body: Body, plan: str, triangles, piece, out: dict[str, Estimate]) -> None:
    """eye_L from the eye meshes, or (biped) the head's proportions; nothing otherwise."""
    head, head_end = out.get("head_C"), out.get("head_end_C")
    if head is None or head_end is None:
        return
    eye = from_meshes(body, triangles, piece, head.position, head_end.position)
    if eye is not None:
        out["eye_L"] = Estimate(eye, "the centre of the eye mesh on the head's left", MEASURED)
    elif plan == "biped" and "jaw_end_C" in out:
        out["eye_L"] = Estimate(by_proportion(body, out["jaw_end_C"].position, head_end.position),
                                "halfway from chin to crown, an eyeball behind the face's front", PROPORTION)
