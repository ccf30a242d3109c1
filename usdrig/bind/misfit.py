"""Whether the meshes plainly do not fit the skeleton: another character's mesh (a fox on a
human's rig), a mesh in other units than its file says, or one placed far from the rig.

Joints outside the mesh and joints without weight are warned of too, but a fitted rig has
some of those (a hand's joints just outside a thin wrist), so they do not tell a mesh that
is not this skeleton's. Two measures do, with wide margins (docs/bind.md, "Warnings"):

- **reach**: on a body the skeleton was fitted to, every point lies within a limb's or a
  belly's radius of some bone: within 11 % of the skeleton's size (the diagonal of its
  bones' bounds) on both shared meshes, where the other's mesh on the same rig puts 39 %
  (the fox on CesiumMan's) and 58 % (CesiumMan on the fox's) of its area beyond FAR of
  that size. More than FAR_SHARE of the area beyond FAR is a misfit.
- **size**: the meshes' bounds and the bones' bounds agree within 2 % on both fitted
  characters; a factor beyond SIZE (a centimetre mesh read as metres is 100) is a misfit,
  whatever the reach says (a tiny mesh lies within reach of the bones it sits among).
"""
from __future__ import annotations

import numpy as np

FAR = 0.2  # a point this part of the skeleton's size from every bone is beyond its reach
FAR_SHARE = 0.1  # of the meshes' area beyond reach: a misfit
SIZE = 3.0  # the meshes' size over the skeleton's (or its inverse) beyond this: a misfit


def skeleton_size(segs: np.ndarray) -> float:
    """The diagonal of the bone segments' bounds."""
    ends = segs.reshape(-1, 3)
    return float(np.linalg.norm(np.ptp(ends, axis=0)))


def misfit(points: np.ndarray, area: np.ndarray, nearest: np.ndarray, segs: np.ndarray) -> str | None:
    """The warning line when the meshes (merged points, their areas, each point's distance
    to its nearest bone) do not fit the bones (segments (b, 2, 3)), else None."""
    size = skeleton_size(segs)
    if size <= 0 or len(points) == 0:
        return None
    ratio = float(np.linalg.norm(np.ptp(points, axis=0))) / size
    total = float(area.sum())
    beyond = float(area[nearest > FAR * size].sum()) / total if total > 0 else float(np.mean(nearest > FAR * size))
    reasons = []
    if ratio > SIZE or ratio < 1.0 / SIZE:
        reasons.append(f"they are {ratio:.3g} times the skeleton's size (units?)")
    if beyond > FAR_SHARE:
        reasons.append(f"{beyond:.0%} of their area lies farther than {FAR:.0%} of the skeleton's size "
                       "from every bone")
    if not reasons:
        return None
    return ("the meshes do not fit the skeleton: " + "; ".join(reasons) +
            " (another character's mesh or rig, or widgets not fitted to this mesh)")
