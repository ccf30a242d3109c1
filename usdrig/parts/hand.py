"""The fingers of one hand: a thumb of three joints, four fingers of metacarpal + three.

Laid out along the A-pose hand direction with the palm facing down and in; every
finger joint bends toward the palm for positive values (curl). The hand joint (in the
arm part) aims at the middle finger's metacarpal.
"""
import numpy as np

from .base import PartType, WidgetSpec

_WRIST = np.array([0.601, 1.117, 0.0])
_ALONG = np.array([np.cos(np.radians(40.0)), -np.sin(np.radians(40.0)), 0.0])
_ACROSS = np.array([0.0, 0.0, 1.0])  # toward the thumb
_PALM = np.cross(_ALONG, _ACROSS)  # palm normal: down and in


def _at(along: float, across: float, curl: float = 0.0) -> tuple[float, float, float]:
    p = _WRIST + along * _ALONG + across * _ACROSS + curl * _PALM
    return tuple(round(float(v), 5) for v in p)


_PALM_DIR = tuple(round(float(v), 6) for v in _PALM)
_THUMB_DIR = tuple(round(float(v), 6) for v in (_PALM - _ACROSS) / np.linalg.norm(_PALM - _ACROSS))

# (name, along, across) of each finger's metacarpal base and knuckle, and phalanx lengths.
_FINGERS = (
    ("index", 0.012, 0.020, 0.095, 0.024, (0.042, 0.025, 0.022)),
    ("middle", 0.014, 0.005, 0.100, 0.006, (0.046, 0.028, 0.024)),
    ("ring", 0.012, -0.010, 0.095, -0.012, (0.043, 0.026, 0.022)),
    ("pinky", 0.010, -0.024, 0.086, -0.029, (0.032, 0.020, 0.019)),
)


def _finger(name, meta_along, meta_across, knuckle_along, knuckle_across, lengths):
    specs = [WidgetSpec(f"{name}_meta", _at(meta_along, meta_across, 0.006), bend=_PALM_DIR)]
    along, parent = knuckle_along, f"{name}_meta"
    roles = ("01", "02", "03", "end")
    specs.append(WidgetSpec(f"{name}_01", _at(along, knuckle_across), parent=parent, bend=_PALM_DIR))
    for i, length in enumerate(lengths):
        along += length
        role = f"{name}_{roles[i + 1]}"
        specs.append(WidgetSpec(role, _at(along, knuckle_across, 0.003 * (i + 1)),
                                parent=f"{name}_{roles[i]}", bend=_PALM_DIR, deform=role[-3:] != "end"))
    return specs


_THUMB = (
    WidgetSpec("thumb_01", _at(0.022, 0.022, 0.012), bend=_THUMB_DIR),
    WidgetSpec("thumb_02", _at(0.055, 0.045, 0.016), parent="thumb_01", bend=_THUMB_DIR),
    WidgetSpec("thumb_03", _at(0.088, 0.058, 0.018), parent="thumb_02", bend=_THUMB_DIR),
    WidgetSpec("thumb_end", _at(0.115, 0.066, 0.020), parent="thumb_03", bend=_THUMB_DIR, deform=False),
)

_BIPED = _THUMB + tuple(spec for finger in _FINGERS for spec in _finger(*finger))

PART = PartType(
    type_name="hand",
    sided=True,
    layouts={"biped": _BIPED},
    attach={"biped": "hand@side"},
    continues_parent=("middle_meta",),
    display_radius=0.004,
    description="thumb (3 joints) and four fingers (metacarpal + 3 joints), with tips",
)
