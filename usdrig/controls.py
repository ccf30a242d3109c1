"""Control shapes, colours by side and purpose, and authoring offset + control pairs.

Every purpose has one (shape, shade) pair, so no two controls of different purpose share
both shape and colour on one side. Rotation controls use the circle family, translation
controls arrows/boxes, attribute holders a distinct glyph.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pxr import Gf, Sdf, Usd, UsdGeom, Vt

from . import schema

SIDE_RGB = {"L": (0.1, 0.3, 1.0), "R": (1.0, 0.12, 0.1), "C": (1.0, 0.85, 0.05)}

# purpose -> (shape, shade). shade > 0 lightens toward white, < 0 darkens toward black.
PURPOSES: dict[str, tuple[str, float]] = {
    "world": ("circle_arrows", 0.0),
    "cog": ("octagon", 0.0),
    "pivot": ("locator", 0.3),
    "fk": ("circle", 0.0),
    "ik_goal": ("box", 0.0),
    "pole": ("diamond", 0.0),
    "settings": ("cross", 0.5),
    "spline": ("square", 0.0),
    "spline_mid": ("diamond", -0.4),
    "head": ("circle", 0.45),
    "jaw": ("half_circle", 0.0),
    "clavicle": ("half_circle", 0.4),
    "fk_finger": ("circle", -0.35),
    "fk_tail": ("circle", 0.25),
    "neck": ("square", 0.35),
}

# Rotation orders (USD op types) by purpose: the least used axis sits in the middle.
ROTATION_ORDERS: dict[str, str] = {
    "world": "ZXY", "cog": "ZXY", "ik_goal": "ZXY", "head": "ZXY", "spline": "ZXY",
    "fk": "YZX", "fk_finger": "YZX", "fk_tail": "YZX", "clavicle": "YZX", "jaw": "YZX",
    "pole": "XYZ", "settings": "XYZ", "spline_mid": "ZXY", "pivot": "XYZ", "neck": "ZXY",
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
    if shape == "locator":
        return [2, 2, 2], [(-r, 0, 0), (r, 0, 0), (0, -r, 0), (0, r, 0), (0, 0, -r), (0, 0, r)], False
    raise ValueError(f"unknown control shape {shape}")


def matrix(m: np.ndarray) -> Gf.Matrix4d:
    return Gf.Matrix4d(*(round(float(v), 12) + 0.0 for v in np.asarray(m).reshape(-1)))


def author_shape(stage: Usd.Stage, path: Sdf.Path, shape: str, size: float, rgb) -> None:
    counts, points, periodic = shape_curves(shape, size)
    curves = UsdGeom.BasisCurves.Define(stage, path)
    curves.CreateTypeAttr(UsdGeom.Tokens.linear)
    curves.CreateWrapAttr(UsdGeom.Tokens.periodic if periodic else UsdGeom.Tokens.nonperiodic)
    curves.CreateCurveVertexCountsAttr(Vt.IntArray(counts))
    curves.CreatePointsAttr(Vt.Vec3fArray([Gf.Vec3f(*(round(c, 7) + 0.0 for c in p)) for p in points]))
    curves.CreateDisplayColorAttr(Vt.Vec3fArray([Gf.Vec3f(*rgb)]))
    curves.CreatePurposeAttr(UsdGeom.Tokens.guide)  # drawn in viewers, never rendered
    extent = UsdGeom.Boundable.ComputeExtentFromPlugins(curves, Usd.TimeCode.Default())
    curves.CreateExtentAttr(extent)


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


def add_attribute(prim: Usd.Prim, name: str, default: float, lo: float, hi: float) -> Usd.Attribute:
    """A custom animatable float in the usdrig:attr: namespace, with USD limits."""
    attr = prim.CreateAttribute(f"usdrig:attr:{name}", Sdf.ValueTypeNames.Float, custom=True)
    attr.Set(float(default))
    for limits in (attr.GetHardLimits(), attr.GetSoftLimits()):
        limits.SetMinimum(float(lo))
        limits.SetMaximum(float(hi))
    return attr


def author_control(stage: Usd.Stage, parent: Sdf.Path, parent_world: np.ndarray, spec: ControlSpec,
                   part: str, side: str) -> Sdf.Path:
    """offset Xform (rest, relative to its parent) > [driven Xform] > control Xform (zeroed ops) > shape."""
    offset = UsdGeom.Xform.Define(stage, parent.AppendChild(f"{spec.name}_offset"))
    local = spec.rest @ np.linalg.inv(parent_world)
    offset.AddTransformOp().Set(matrix(local))
    holder = offset
    if spec.driven:
        holder = UsdGeom.Xform.Define(stage, offset.GetPath().AppendChild(f"{spec.name}_driven"))
        holder.AddRotateXYZOp(UsdGeom.XformOp.PrecisionFloat, "driven").Set(Gf.Vec3f(0, 0, 0))
    ctrl = UsdGeom.Xform.Define(stage, holder.GetPath().AppendChild(spec.name))
    channels = []
    if "translate" in spec.channels:
        ctrl.AddTranslateOp().Set(Gf.Vec3d(0, 0, 0))
        channels.append("xformOp:translate")
    pivot = None
    if "pivot" in spec.channels:  # a relocatable rotate pivot (the body control)
        pivot = ctrl.AddTranslateOp(UsdGeom.XformOp.PrecisionDouble, "pivot")
        pivot.Set(Gf.Vec3d(0, 0, 0))
        channels.append(pivot.GetName())
    elif spec.pivot is not None:  # a fixed one (not a channel): the chest turns about the mid-spine
        pivot = ctrl.AddTranslateOp(UsdGeom.XformOp.PrecisionDouble, "pivot")
        pivot.Set(Gf.Vec3d(*(round(float(c), 9) + 0.0 for c in spec.pivot)))
    if "rotate" in spec.channels:
        order = ROTATION_ORDERS[spec.purpose]
        op = ctrl.AddXformOp(getattr(UsdGeom.XformOp, f"TypeRotate{order}"), UsdGeom.XformOp.PrecisionFloat)
        op.Set(Gf.Vec3f(0, 0, 0))
        channels.append(op.GetName())
    if pivot is not None:
        ctrl.AddTranslateOp(UsdGeom.XformOp.PrecisionDouble, "pivot", isInverseOp=True)
    if "scale" in spec.channels:
        ctrl.AddScaleOp().Set(Gf.Vec3f(1, 1, 1))
        channels.append("xformOp:scale")
    prim = ctrl.GetPrim()
    prim.AddAppliedSchema(schema.CONTROL_API)
    shape, _ = PURPOSES[spec.purpose]
    for name, vtype, value in (
        (schema.CONTROL_ROLE, Sdf.ValueTypeNames.Token, spec.purpose),
        (schema.CONTROL_PART, Sdf.ValueTypeNames.String, part),
        (schema.CONTROL_SIDE, Sdf.ValueTypeNames.Token, side),
        (schema.CONTROL_SHAPE, Sdf.ValueTypeNames.Token, shape),
    ):
        prim.CreateAttribute(name, vtype, variability=Sdf.VariabilityUniform).Set(value)
    prim.CreateAttribute(schema.CONTROL_CHANNELS, Sdf.ValueTypeNames.TokenArray,
                         variability=Sdf.VariabilityUniform).Set(Vt.TokenArray(channels))
    # Unique leaf names: Blender names objects by leaf name.
    author_shape(stage, ctrl.GetPath().AppendChild(f"{spec.name}_shape"), shape, spec.size, colour(side, spec.purpose))
    return ctrl.GetPath()


def author_group(stage: Usd.Stage, path: Sdf.Path, local: np.ndarray | None = None) -> Sdf.Path:
    xf = UsdGeom.Xform.Define(stage, path)
    if local is not None:
        xf.AddTransformOp().Set(matrix(local))
    return xf.GetPath()


def author_pivot(stage: Usd.Stage, parent: Sdf.Path, parent_world: np.ndarray, name: str,
                 rest: np.ndarray) -> Sdf.Path:
    """A foot-roll pivot: a plain Xform at its rest placement with a rotate op for driven keys."""
    xf = UsdGeom.Xform.Define(stage, parent.AppendChild(name))
    xf.AddTransformOp().Set(matrix(rest @ np.linalg.inv(parent_world)))
    xf.AddRotateXYZOp(UsdGeom.XformOp.PrecisionFloat, "driven").Set(Gf.Vec3f(0, 0, 0))
    return xf.GetPath()
