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

# Driven keys of the hand attributes at 100 (degrees about each joint's axis; X bends
# toward the palm, Z fans toward the thumb side, Y rolls about the finger).
_FINGER_NAMES = ("index", "middle", "ring", "pinky")
_CURL = {"01": 80.0, "02": 95.0, "03": 70.0}
_SCRUNCH = {"01": -30.0, "02": 70.0, "03": 60.0}
_RELAX = {"index": 10.0, "middle": 20.0, "ring": 30.0, "pinky": 40.0}
_CUP = {"index": 0.0, "middle": 4.0, "ring": 10.0, "pinky": 20.0}
_SPREAD = {"index": 15.0, "middle": 0.0, "ring": -15.0, "pinky": -30.0}
_MID_SPREAD = {"index": 8.0, "middle": 0.0, "ring": -8.0, "pinky": -16.0}


HAND_DOCS = {  # the hand attributes: 0 rest, 100 the full pose (the degrees of hand_poses)
    "curl": "Curls every finger toward the palm (100: a fist).",
    "thumbCurl": "Curls the thumb's two outer joints toward the palm.",
    "scrunch": "Claws the fingers: the knuckles bend back, the outer joints curl.",
    "thumbScrunch": "Claws the thumb: its middle joint bends back, its tip curls.",
    "relax": "A relaxed hand: the fingers curl progressively, least the index, most the pinky.",
    "cup": "Cups the palm: the metacarpals of the middle, ring and pinky and the thumb base bend in.",
    "spread": "Fans the fingers apart at the knuckles (the middle finger stays).",
    "midSpread": "Fans the metacarpals apart (the middle finger stays).",
    "thumbSpread": "Spreads the thumb at its base (thumb_01 about Z).",
    "twist": "Rolls every finger about its own length at the knuckle.",
    "lean": "Leans every finger sideways toward the thumb at the knuckle.",
}


def hand_poses() -> dict[str, list[tuple[str, str, float]]]:
    """attribute -> [(joint role, channel, degrees at 100)]: the hand's driven keys."""
    poses: dict[str, list[tuple[str, str, float]]] = {name: [] for name in (
        "curl", "thumbCurl", "scrunch", "thumbScrunch", "relax", "cup", "spread", "midSpread",
        "thumbSpread", "twist", "lean")}
    for f in _FINGER_NAMES:
        for k in ("01", "02", "03"):
            poses["curl"].append((f"{f}_{k}", "rotateX", _CURL[k]))
            poses["scrunch"].append((f"{f}_{k}", "rotateX", _SCRUNCH[k]))
            poses["relax"].append((f"{f}_{k}", "rotateX", _RELAX[f]))
        poses["cup"].append((f"{f}_meta", "rotateX", _CUP[f]))
        poses["spread"].append((f"{f}_01", "rotateZ", _SPREAD[f]))
        poses["midSpread"].append((f"{f}_meta", "rotateZ", _MID_SPREAD[f]))
        poses["twist"].append((f"{f}_01", "rotateY", 20.0))
        poses["lean"].append((f"{f}_01", "rotateZ", 20.0))
    poses["thumbCurl"] += [("thumb_02", "rotateX", 50.0), ("thumb_03", "rotateX", 70.0)]
    poses["thumbScrunch"] += [("thumb_02", "rotateX", -25.0), ("thumb_03", "rotateX", 60.0)]
    poses["thumbSpread"].append(("thumb_01", "rotateZ", 30.0))  # away from the index, as spread opens
    poses["cup"].append(("thumb_01", "rotateX", 20.0))
    return poses


def _rig(ctx) -> None:
    """FK controls per phalanx (base to tip) over an attribute layer, and one attribute
    holder whose attributes (0 rest, 100 full) drive that layer through driven keys. The
    finger joints follow their controls relative to the hand joint, so they never leave
    the hand, whichever of the arm's FK or IK moves it."""
    joints = ctx.joints()
    space = ctx.joint_space("hand_space", ctx.parent_joint())  # the hand joint, FK, IK or between
    holder = ctx.control("settings_hand", "settings", ctx.bind("middle_meta"), 0.012, (), space)
    attrs = {name: ctx.attr(holder, name, 0.0, doc=HAND_DOCS[name]) for name in hand_poses()}
    driven: dict[str, object] = {}
    for chain in ("thumb",) + _FINGER_NAMES:
        parent = space
        roles = [r for r in (f"{chain}_meta", f"{chain}_01", f"{chain}_02", f"{chain}_03") if r in joints]
        for role in roles:
            ctl = ctx.control(f"fk_{role}", "fk_finger", ctx.bind(role), 0.008, ("rotate",), parent, driven=True)
            driven[role] = ctl.GetParentPath()
            ctx.fk(role, ctl, control_space=parent)
            parent = ctl
    for name, keys in hand_poses().items():
        for role, channel, degrees in keys:
            if role in driven and degrees != 0.0:
                ctx.driven_key(f"{name}_{role}", attrs[name], driven[role], channel, [(0.0, 0.0), (100.0, degrees)])


PART = PartType(
    type_name="hand",
    sided=True,
    layouts={"biped": _BIPED},
    attach={"biped": "hand@side"},
    continues_parent=("middle_meta",),
    display_radius=0.004,
    description="thumb (3 joints) and four fingers (metacarpal + 3 joints), with tips",
    rig=_rig,
)
