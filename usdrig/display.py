"""Display geometry that makes a widget visible and selectable in any USD viewer.

It lives under a 'display' Scope child of the widget and is never read back: a small
sphere, two rings and a line to the parent widget, coloured by side.
"""
from __future__ import annotations

import math

from pxr import Gf, Sdf, Usd, UsdGeom, Vt

SIDE_COLOURS = {
    "L": Gf.Vec3f(0.15, 0.35, 1.0),
    "R": Gf.Vec3f(1.0, 0.2, 0.15),
    "C": Gf.Vec3f(1.0, 0.85, 0.1),
}
PIVOT_SHADE = 0.55  # pivots are paler than joints of the same side
RING_SEGMENTS = 16
DISPLAY = "display"


def widget_colour(side: str, kind: str) -> Gf.Vec3f:
    base = SIDE_COLOURS.get(side, SIDE_COLOURS["C"])
    if kind == "pivot":
        return Gf.Vec3f(*(c + (1.0 - c) * PIVOT_SHADE for c in base))
    return base


def _ring(radius: float, axis: int) -> list[Gf.Vec3f]:
    points = []
    for i in range(RING_SEGMENTS):
        a = 2.0 * math.pi * i / RING_SEGMENTS
        c, s = round(radius * math.cos(a), 9) + 0.0, round(radius * math.sin(a), 9) + 0.0
        p = [0.0, 0.0, 0.0]
        p[(axis + 1) % 3], p[(axis + 2) % 3] = c, s
        points.append(Gf.Vec3f(*p))
    return points


def _set_extent(gprim: UsdGeom.Boundable) -> None:
    """Extent, and purpose guide: widget geometry shows in viewers and is never rendered."""
    gprim.CreatePurposeAttr(UsdGeom.Tokens.guide)
    extent = UsdGeom.Boundable.ComputeExtentFromPlugins(gprim, Usd.TimeCode.Default())
    if extent:
        gprim.CreateExtentAttr(extent)


def author_display(stage: Usd.Stage, widget_path: Sdf.Path, side: str, kind: str,
                   radius: float, link_to_parent: Gf.Vec3d | None) -> None:
    """Create the widget's display geometry (sphere, two rings, link)."""
    colour = Vt.Vec3fArray([widget_colour(side, kind)])
    scope = UsdGeom.Scope.Define(stage, widget_path.AppendChild(DISPLAY))
    scope.CreatePurposeAttr(UsdGeom.Tokens.guide)
    sphere = UsdGeom.Sphere.Define(stage, scope.GetPath().AppendChild("sphere"))
    sphere.CreateRadiusAttr(radius * (0.6 if kind == "pivot" else 1.0))
    sphere.CreateDisplayColorAttr(colour)
    _set_extent(sphere)

    rings = UsdGeom.BasisCurves.Define(stage, scope.GetPath().AppendChild("rings"))
    rings.CreateTypeAttr(UsdGeom.Tokens.linear)
    rings.CreateWrapAttr(UsdGeom.Tokens.periodic)
    rings.CreateCurveVertexCountsAttr(Vt.IntArray([RING_SEGMENTS, RING_SEGMENTS]))
    rings.CreatePointsAttr(Vt.Vec3fArray(_ring(radius * 1.8, 0) + _ring(radius * 1.8, 2)))
    rings.CreateDisplayColorAttr(colour)
    _set_extent(rings)

    if link_to_parent is not None:
        set_link(stage, widget_path, link_to_parent, colour)


def set_link(stage: Usd.Stage, widget_path: Sdf.Path, parent_local: Gf.Vec3d,
             colour: Vt.Vec3fArray | None = None) -> None:
    """The line from the widget to its parent, in the widget's local space."""
    link = UsdGeom.BasisCurves.Define(stage, widget_path.AppendChild(DISPLAY).AppendChild("link"))
    link.CreateTypeAttr(UsdGeom.Tokens.linear)
    link.CreateWrapAttr(UsdGeom.Tokens.nonperiodic)
    link.CreateCurveVertexCountsAttr(Vt.IntArray([2]))
    link.CreatePointsAttr(Vt.Vec3fArray([Gf.Vec3f(0, 0, 0), Gf.Vec3f(parent_local)]))
    if colour is not None:
        link.CreateDisplayColorAttr(colour)
    _set_extent(link)
