"""The character's own frame: its mirror plane, which way it faces, and whether it stands.

Up is the file's up axis (its stage metadata, turned into the canonical y). Round that axis,
the mirror plane is the vertical plane that maps the body best onto itself (its voxels
reflected land inside the body): found by a scan of directions and a finer search near the
best. The facing is the side of that plane's in-plane axis the character looks to: a biped's
feet reach forward of its shins; a quadruped carries its head higher than its tail.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from ..errors import UsdrigError
from .volume import Volume

SNAP_DEGREES = 0.5  # a plane this close to the canonical one is the canonical one (exact mirroring)
SAMPLES = 6000


@dataclass
class Frame:
    """Character frame in canonical coordinates: the mirror plane through `origin` with
    normal `left`, the character facing `forward`; `yaw` in degrees from canonical +z."""

    origin: np.ndarray
    left: np.ndarray
    forward: np.ndarray
    yaw: float
    symmetry: float  # share of the body's voxels whose mirror image lies in the body

    @property
    def rotation(self) -> np.ndarray:
        """Rows: the character's left, up, forward (canonical -> character, column vectors)."""
        return np.array([self.left, [0.0, 1.0, 0.0], self.forward])

    def to_character(self, points) -> np.ndarray:
        return (np.asarray(points, float) - self.origin) @ self.rotation.T

    def to_canonical(self, points) -> np.ndarray:
        return np.asarray(points, float) @ self.rotation + self.origin

    @property
    def identity(self) -> bool:
        return self.yaw == 0.0 and not np.any(self.origin)


def _samples(vol: Volume) -> np.ndarray:
    pts = vol.points()
    stride = max(1, len(pts) // SAMPLES)
    return pts[::stride]


def _score(vol: Volume, pts: np.ndarray, normal: np.ndarray, offset: float) -> float:
    reflected = pts - 2.0 * ((pts @ normal) - offset)[:, None] * normal
    return float(np.mean(vol.inside(reflected)))


def _plane(vol: Volume, pts: np.ndarray, angle: float, shifts: int) -> tuple[float, float]:
    """(score, offset) of the best plane of this normal angle, offsets searched in half voxels
    round the plane through the centroid (a symmetric body's centroid lies on its plane)."""
    normal = np.array([np.cos(angle), 0.0, np.sin(angle)])
    centre = float(np.mean(pts @ normal))
    return max((_score(vol, pts, normal, centre + k * vol.pitch * 0.5), centre + k * vol.pitch * 0.5)
               for k in range(-shifts, shifts + 1))


def mirror_plane(vol: Volume) -> tuple[np.ndarray, float, float]:
    """(normal, offset, score) of the best vertical mirror plane, normal with x >= 0 or on +z."""
    pts = _samples(vol)
    coarse = [(np.radians(a),) + _plane(vol, pts[::4], np.radians(a), 0) for a in range(0, 180, 3)]
    angle = max(coarse, key=lambda c: c[1])[0]
    fine = [(angle + np.radians(a),) + _plane(vol, pts, angle + np.radians(a), 0) for a in np.arange(-3, 3.01, 0.5)]
    angle = max(fine, key=lambda c: c[1])[0]
    score, offset = _plane(vol, pts, angle, 4)
    normal = np.array([np.cos(angle), 0.0, np.sin(angle)])
    if normal[0] < -1e-12 or (abs(normal[0]) <= 1e-12 and normal[2] < 0):
        normal, offset = -normal, -offset
    return normal, offset, score


def _facing(vol: Volume, pts: np.ndarray, axis: np.ndarray, plan: str) -> float:
    """+1 where the character faces +axis, -1 where it faces -axis, 0 where no sign is found."""
    y = pts[:, 1]
    ground, height = float(y.min()), float(np.ptp(y))
    along = pts @ axis
    if plan == "biped":  # feet reach forward of the shins
        feet = along[y < ground + 0.04 * height]
        shins = along[(y > ground + 0.1 * height) & (y < ground + 0.25 * height)]
        if not len(feet) or not len(shins):
            return 0.0
        return float(np.sign(feet.mean() - shins.mean()))
    lo, hi = np.quantile(along, [0.2, 0.8])  # a quadruped holds its head above its tail
    front, back = y[along >= hi], y[along <= lo]
    return float(np.sign(front.max() - back.max()))


FEET = {"biped": (2, "two feet"), "quadruped": (4, "four paws")}


def _check_feet(vol: Volume, pts: np.ndarray, plan: str, file: str) -> None:
    """Refuse a body that does not stand on the template's feet: a slice a little above the
    ground must hold that many pieces (a box, a robe or a biped seen as a quadruped do not)."""
    height = float(np.ptp(pts[:, 1]))
    level = int(np.rint((pts[:, 1].min() + 0.03 * height - vol.origin[1]) / vol.pitch))
    labels, count = ndimage.label(vol.solid[:, level, :], np.ones((3, 3), bool))
    sizes = np.bincount(labels.ravel())[1:] * vol.pitch ** 2
    feet = int(np.sum(sizes > 5e-4 * height ** 2))
    need, what = FEET.get(plan, (2, "two feet"))
    if feet < need:
        raise UsdrigError(f"{file}: not a standing {plan}: {feet} piece(s) on the ground where {what} should stand")


def detect(vol: Volume, plan: str, file: str) -> Frame:
    pts = _samples(vol)
    normal, offset, score = mirror_plane(vol)
    in_plane = np.cross(normal, [0.0, 1.0, 0.0])  # horizontal, perpendicular to the normal
    _check_feet(vol, pts, plan, file)
    length, height = float(np.ptp(pts @ in_plane)), float(np.ptp(pts[:, 1]))
    if plan == "biped" and length > 0.6 * height:
        raise UsdrigError(f"{file}: not a standing biped: {length:.3g} m front to back for {height:.3g} m tall "
                          f"(a quadruped's widget layer is made by init --quadruped)")
    sign = _facing(vol, pts, in_plane, plan)
    if sign == 0.0:
        raise UsdrigError(f"{file}: cannot tell which way the character faces")
    forward = in_plane * sign
    left = np.cross([0.0, 1.0, 0.0], forward)
    yaw = float(np.degrees(np.arctan2(forward[0], forward[2])))
    origin = normal * offset
    if abs(yaw) < SNAP_DEGREES and abs(offset) < 0.002 * float(np.ptp(pts[:, 1])):
        return Frame(np.zeros(3), np.array([1.0, 0, 0]), np.array([0, 0, 1.0]), 0.0, score)
    return Frame(origin, left, forward, round(yaw, 3), score)


def check_standing(vol: Volume, plan: str, file: str) -> None:
    """Refuse what no template fits: a body lower than its footprint is long (lying down)."""
    pts = vol.points()
    extent = np.ptp(pts, axis=0)
    height, longest = float(extent[1]), float(max(extent[0], extent[2]))
    least = 0.45 if plan == "biped" else 0.2
    if height < least * longest:
        raise UsdrigError(f"{file}: the character is {height:.3g} m tall and {longest:.3g} m long: lying down? "
                          f"(fit needs it standing on its {'feet' if plan == 'biped' else 'four feet'}, up the file's "
                          f"up axis)")
