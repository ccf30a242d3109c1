"""Control shapes, colours by side and purpose, and authoring offset + control pairs.

Every purpose has one (shape, shade) pair, so no two controls of different purpose share
both shape and colour on one side. Rotation controls use the circle family, translation
controls arrows/boxes, attribute holders a distinct glyph.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pxr import Gf, Sdf, Vt

from . import schema, specs

SIDE_RGB = {"L": (0.1, 0.3, 1.0), "R": (1.0, 0.12, 0.1), "C": (1.0, 0.85, 0.05)}

# purpose -> (shape, shade). shade > 0 lightens toward white, < 0 darkens toward black.
PURPOSES: dict[str, tuple[str, float]] = {
    "world": ("circle_arrows", 0.0),
    "cog": ("octagon", 0.0),
    "pivot": ("locator", 0.3),
    "fk": ("circle", 0.0),
    "fk_ball": ("double_circle", 0.0),
    "ik_goal": ("box", 0.0),
    "pole": ("diamond", 0.0),
    "pole_knee": ("diamond", 0.45),
    "settings": ("cross", 0.5),
    "spline": ("square", 0.0),
    "spline_mid": ("diamond", -0.4),
    "head": ("circle", 0.45),
    "jaw": ("half_circle", 0.0),
    "clavicle": ("half_circle", 0.4),
    "fk_finger": ("circle", -0.35),
    "fk_tail": ("circle", 0.25),
    "neck": ("square", 0.35),
    "eye_aim": ("capsule", 0.0),
    "eye_target": ("eye", 0.0),
}

# Rotation orders (USD op types: the first axis is applied first, innermost) by purpose: the
# least used axis sits in the middle, where 90 degrees locks the other two together. Limb
# FK controls twist about Y (first), bend sideways about Z and forward about X (last); the
# ball joint at a limb's root (shoulder, hip) raises through 90 degrees about Z, so its
# order is XYZ: forward swing first, the raise last, its twist in the middle.
ROTATION_ORDERS: dict[str, str] = {
    "world": "ZXY", "cog": "ZXY", "ik_goal": "ZXY", "head": "ZXY", "spline": "ZXY", "fk_ball": "XYZ",
    "fk": "YZX", "fk_finger": "YZX", "fk_tail": "YZX", "clavicle": "YZX", "jaw": "YZX",
    "pole": "XYZ", "pole_knee": "XYZ", "settings": "XYZ", "spline_mid": "ZXY", "pivot": "XYZ", "neck": "ZXY",
    "eye_aim": "XYZ", "eye_target": "XYZ",
}


def colour(side: str, purpose: str) -> tuple[float, float, float]:
    base = np.array(SIDE_RGB.get(side, SIDE_RGB["C"]))
    shade = PURPOSES[purpose][1]
    mixed = base + (1.0 - base) * shade if shade >= 0 else base * (1.0 + shade)
    return tuple(round(float(c), 4) for c in mixed)


def _circle(radius: float, n: int = 24, axis: int = 1) -> list[tuple]:
    pts = []
    for i in range(n):
        a = 2 * math.pi * i / n
        p = [0.0, 0.0, 0.0]
        p[(axis + 1) % 3], p[(axis + 2) % 3] = radius * math.cos(a), radius * math.sin(a)
        pts.append(tuple(p))
    return pts


def shape_curves(shape: str, size: float) -> tuple[list[int], list[tuple], bool]:
    """(vertex counts, points, periodic) of a shape of a given size, in control space."""
    r = size
    if shape == "circle":
        return [24], _circle(r), True
    if shape == "double_circle":  # two rings: a ball joint (a limb's root)
        return [24, 24], _circle(r) + _circle(0.8 * r), True
    if shape == "half_circle":
        pts = [(r * math.cos(math.pi * i / 12), 0.0, r * math.sin(math.pi * i / 12)) for i in range(13)]
        return [13], pts, False
    if shape == "octagon":
        pts = [(r * math.cos(math.pi * (i + 0.5) / 4), 0.0, r * math.sin(math.pi * (i + 0.5) / 4)) for i in range(8)]
        return [8], pts, True
    if shape == "square":
        return [4], [(r, 0.0, r), (-r, 0.0, r), (-r, 0.0, -r), (r, 0.0, -r)], True
    if shape == "circle_arrows":
        pts = _circle(r)
        arrows = []
        for a in range(4):
            c, s = math.cos(a * math.pi / 2), math.sin(a * math.pi / 2)
            tip, left, right = (1.35 * r, 0.15 * r), (1.1 * r, 0.12 * r), (1.1 * r, -0.12 * r)
            for x, z in (left, (tip[0], 0.0), right):
                arrows.append((x * c - z * s, 0.0, x * s + z * c))
        return [24] + [3] * 4, pts + arrows, False
    if shape == "box":
        h = r
        corners = [(x, y, z) for x in (-h, h) for y in (-h, h) for z in (-h, h)]
        order = [0, 1, 3, 2, 0, 4, 5, 7, 6, 4, 5, 1, 3, 7, 6, 2]
        return [len(order)], [corners[i] for i in order], False
    if shape == "diamond":
        pts = [(0, r, 0), (r, 0, 0), (0, -r, 0), (-r, 0, 0), (0, r, 0), (0, 0, r), (0, -r, 0), (0, 0, -r), (0, r, 0)]
        return [9], pts, False
    if shape == "cross":
        t = r * 0.3
        pts = [(t, r, 0), (-t, r, 0), (-t, t, 0), (-r, t, 0), (-r, -t, 0), (-t, -t, 0), (-t, -r, 0), (t, -r, 0),
               (t, -t, 0), (r, -t, 0), (r, t, 0), (t, t, 0)]
        return [12], pts, True
    if shape == "capsule":  # a stadium facing forward (in the XY plane): the look-at control of both eyes
        arc = [(r * (1.0 + 0.5 * math.sin(math.pi * i / 12)), 0.5 * r * math.cos(math.pi * i / 12), 0.0)
               for i in range(13)]
        return [26], arc + [(-x, -y, 0.0) for x, y, _ in arc], True
    if shape == "eye":  # an almond with its pupil, facing forward: one eye's look-at target
        upper = [(r * math.cos(math.pi * i / 12), 0.45 * r * math.sin(math.pi * i / 12), 0.0) for i in range(12)]
        pupil = [(0.3 * r * math.cos(math.pi * i / 6), 0.3 * r * math.sin(math.pi * i / 6), 0.0) for i in range(12)]
        return [24, 12], upper + [(-x, -y, 0.0) for x, y, _ in upper] + pupil, True
    if shape == "locator":
        return [2, 2, 2], [(-r, 0, 0), (r, 0, 0), (0, -r, 0), (0, r, 0), (0, 0, -r), (0, 0, r)], False
    raise ValueError(f"unknown control shape {shape}")


def matrix(m: np.ndarray) -> Gf.Matrix4d:
    return Gf.Matrix4d(*(round(float(v), 12) + 0.0 for v in np.asarray(m).reshape(-1)))


def author_shape(layer: Sdf.Layer, path: Sdf.Path, shape: str, size: float, rgb) -> None:
    """The control's BasisCurves (linear; purpose guide: drawn in viewers, never rendered)."""
    counts, points, periodic = shape_curves(shape, size)
    curves = specs.define(layer, path, "BasisCurves")
    names = Sdf.ValueTypeNames
    points = Vt.Vec3fArray.FromNumpy((np.round(np.array(points, float), 7) + 0.0).astype(np.float32))
    specs.attribute(curves, "type", names.Token, "linear", uniform=True)
    specs.attribute(curves, "wrap", names.Token, "periodic" if periodic else "nonperiodic", uniform=True)
    specs.attribute(curves, "curveVertexCounts", names.IntArray, Vt.IntArray(counts))
    specs.attribute(curves, "points", names.Point3fArray, points)
    specs.attribute(curves, "primvars:displayColor", names.Color3fArray, Vt.Vec3fArray([Gf.Vec3f(*rgb)]))
    specs.attribute(curves, "purpose", names.Token, "guide", uniform=True)
    corners = np.array(points)  # unwidened curves: the extent is the points' box
    lo, hi = (Gf.Vec3f(*map(float, c)) for c in (corners.min(axis=0), corners.max(axis=0)))
    specs.attribute(curves, "extent", names.Float3Array, Vt.Vec3fArray([lo, hi]))


@dataclass
class ControlSpec:
    """What a part asks for: a control of a purpose at a rest placement."""

    name: str
    purpose: str
    rest: np.ndarray  # world rest matrix (4x4, row vectors), possibly improper on the right
    size: float
    channels: tuple[str, ...] = ("rotate",)
    driven: bool = False  # an attribute layer (driven-key group) between offset and control
    pivot: tuple[float, float, float] | None = None  # a fixed rotate pivot, in the control's rest frame
    axes: tuple[float, float, float, float] | None = None  # the frame its rotate channel turns in (quaternion
    # x, y, z, w, relative to its rest frame): translation keeps the rest frame's axes


def display_group(name: str, part_type: str) -> str:
    """The default displayGroup of a custom attribute: the space switches ('follow*') of
    every part together as 'Space', the rest under their part type ('Arm', 'Hand')."""
    return "Space" if name.startswith("follow") else part_type.replace("_", " ").title()


def add_attribute(prim: Sdf.PrimSpec, name: str, default: float, lo: float, hi: float, doc: str,
                  group: str) -> Sdf.AttributeSpec:
    """A custom animatable float in the usdrig:attr: namespace, with USD limits (hard and
    soft), its one-line `documentation` and its `displayGroup`: metadata every USD
    application reads, so the attribute explains itself without usdrig."""
    doc = " ".join(str(doc).split())
    if not doc:
        raise ValueError(f"{prim.path}: attribute '{name}' needs a one-line doc")
    attr = specs.attribute(prim, f"{schema.ATTR_NAMESPACE}{name}", Sdf.ValueTypeNames.Float, float(default),
                           custom=True)
    limits = {"minimum": Vt.Float(float(lo)), "maximum": Vt.Float(float(hi))}
    attr.SetInfo("limits", {"hard": dict(limits), "soft": dict(limits)})
    attr.documentation = doc
    attr.displayGroup = group
    return attr


def author_control(layer: Sdf.Layer, parent: Sdf.Path, parent_world: np.ndarray, spec: ControlSpec,
                   part: str, side: str) -> Sdf.Path:
    """offset Xform (rest, relative to its parent) > [driven Xform] > control Xform (zeroed ops) > shape."""
    offset = specs.define(layer, parent.AppendChild(f"{spec.name}_offset"), "Xform")
    specs.add_op(offset, "transform", matrix(spec.rest @ np.linalg.inv(parent_world)))
    holder = offset
    if spec.driven:
        holder = specs.define(layer, offset.path.AppendChild(f"{spec.name}_driven"), "Xform")
        specs.add_op(holder, "rotateXYZ", Gf.Vec3f(0, 0, 0), "driven")
    ctrl = specs.define(layer, holder.path.AppendChild(spec.name), "Xform")
    channels = []
    if "translate" in spec.channels:
        channels.append(specs.add_op(ctrl, "translate", Gf.Vec3d(0, 0, 0)))
    if "pivot" in spec.channels:  # a relocatable rotate pivot (the body control)
        channels.append(specs.add_op(ctrl, "translate", Gf.Vec3d(0, 0, 0), "pivot"))
    elif spec.pivot is not None:  # a fixed one (not a channel): the chest turns about the mid-spine
        specs.add_op(ctrl, "translate", Gf.Vec3d(*(round(float(c), 9) + 0.0 for c in spec.pivot)), "pivot")
    if spec.axes is not None:  # rotate about the joint's axes, translate along the rest frame's
        x, y, z, w = spec.axes
        specs.add_op(ctrl, "orient", Gf.Quatd(w, x, y, z), "axes", value_type=Sdf.ValueTypeNames.Quatd)
    if "rotate" in spec.channels:
        channels.append(specs.add_op(ctrl, f"rotate{ROTATION_ORDERS[spec.purpose]}", Gf.Vec3f(0, 0, 0)))
    if spec.axes is not None:
        specs.add_op(ctrl, "orient", suffix="axes", inverse=True)
    if "pivot" in spec.channels or spec.pivot is not None:
        specs.add_op(ctrl, "translate", suffix="pivot", inverse=True)
    if "scale" in spec.channels:
        channels.append(specs.add_op(ctrl, "scale", Gf.Vec3f(1, 1, 1)))
    specs.apply_schema(ctrl, schema.CONTROL_API)
    shape, _ = PURPOSES[spec.purpose]
    for name, vtype, value in (
        (schema.CONTROL_ROLE, Sdf.ValueTypeNames.Token, spec.purpose),
        (schema.CONTROL_PART, Sdf.ValueTypeNames.String, part),
        (schema.CONTROL_SIDE, Sdf.ValueTypeNames.Token, side),
        (schema.CONTROL_SHAPE, Sdf.ValueTypeNames.Token, shape),
        (schema.CONTROL_CHANNELS, Sdf.ValueTypeNames.TokenArray, Vt.TokenArray(channels)),
    ):
        specs.attribute(ctrl, name, vtype, value, uniform=True)
    # Unique leaf names: Blender names objects by leaf name.
    author_shape(layer, ctrl.path.AppendChild(f"{spec.name}_shape"), shape, spec.size, colour(side, spec.purpose))
    return ctrl.path


def author_group(layer: Sdf.Layer, path: Sdf.Path, local: np.ndarray | None = None) -> Sdf.Path:
    xf = specs.define(layer, path, "Xform")
    if local is not None:
        specs.add_op(xf, "transform", matrix(local))
    return xf.path


def author_pivot(layer: Sdf.Layer, parent: Sdf.Path, parent_world: np.ndarray, name: str,
                 rest: np.ndarray) -> Sdf.Path:
    """A foot-roll pivot: a plain Xform at its rest placement with a rotate op for driven keys."""
    xf = specs.define(layer, parent.AppendChild(name), "Xform")
    specs.add_op(xf, "transform", matrix(rest @ np.linalg.inv(parent_world)))
    specs.add_op(xf, "rotateXYZ", Gf.Vec3f(0, 0, 0), "driven")
    return xf.path
