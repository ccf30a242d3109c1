"""What a fit says about one widget: where, how it was found, and how sure it is."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# confidence of each way of finding a widget (1 = measured on a clear feature of the mesh)
MEASURED = 0.9
PROPORTION = 0.6  # placed by a proportion between measured widgets
TEMPLATE = 0.4  # the template's layout carried onto measured widgets
LANDMARK = 1.0


@dataclass
class Estimate:
    position: np.ndarray  # character frame, metres
    how: str
    confidence: float


def measured(position, how: str, confidence: float = MEASURED) -> Estimate:
    return Estimate(np.asarray(position, float), how, confidence)


def bent(root: np.ndarray, mid: np.ndarray, end: np.ndarray, toward, least: float = 0.02) -> np.ndarray:
    """`mid` moved off the root-end line toward `toward` until it is at least `least` of the
    limb's length off it: a straight limb has no bend plane, and a rig bends it the natural
    way only if its rest pose already leans that way."""
    chord = end - root
    length = float(np.linalg.norm(chord))
    if length == 0:
        return mid
    axis = chord / length
    off = (mid - root) - np.dot(mid - root, axis) * axis
    t = np.asarray(toward, float) - np.dot(toward, axis) * axis
    if np.linalg.norm(t) == 0:
        return mid
    t /= np.linalg.norm(t)
    lean = float(np.dot(off, t))
    if lean >= least * length:
        return mid
    return mid + t * (least * length - lean)
