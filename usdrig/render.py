"""`usdrig render`: pictures of widget layers, rigs and posed frames, drawn with matplotlib.

Orthographic views in the character's canonical frame (Z-up stages are turned Y-up first):
front (from +Z: the character's left on the picture's right), side (from +X, facing left),
top (from above, front at the bottom), three-quarter (45 degrees round, 20 up); 'all' gives
a 2x2 contact sheet and frames=(start, end, step) a strip of a shot's frames in the chosen
view ('all': one row per view). Bones
are coloured by body part, control shapes in their own display colours, widgets by side.
The same input gives the same pixels (Agg, fixed size, no timestamps).
"""
from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from pxr import Usd, UsdGeom

from . import schema
from .checks import frame_times
from .display import SIDE_COLOURS
from .errors import UsdrigError
from .layers import AtomicWriter, Conventions, open_stage

VIEWS = ("front", "side", "top", "three-quarter")
MAX_STRIP = 64  # frames in one --frames strip
PART_PALETTE = ("#1b9e77", "#d95f02", "#7570b3", "#e7298a", "#66a61e", "#e6ab02", "#a6761d", "#666666",
                "#1f78b4", "#b15928", "#6a3d9a", "#33a02c")


def view_matrix(view: str) -> np.ndarray:
    """Rows: picture right, picture up, toward the viewer (canonical x left, y up, z forward)."""
    if view == "front":
        return np.array([[1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0]])
    if view == "side":
        return np.array([[0, 0, -1.0], [0, 1.0, 0], [1.0, 0, 0]])
    if view == "top":
        return np.array([[1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0]])
    if view == "three-quarter":
        yaw, pitch = np.radians(45.0), np.radians(20.0)
        turn = np.array([[np.cos(yaw), 0, np.sin(yaw)], [0, 1, 0], [-np.sin(yaw), 0, np.cos(yaw)]])
        tilt = np.array([[1, 0, 0], [0, np.cos(pitch), -np.sin(pitch)], [0, np.sin(pitch), np.cos(pitch)]])
        return tilt @ turn
    raise UsdrigError(f"--view must be one of {', '.join(VIEWS)} or all, not '{view}'")


@dataclass
class Drawing:
    """What to draw, in canonical coordinates: segments, polylines and points."""

    segments: list[tuple[np.ndarray, np.ndarray, str, float]] = field(default_factory=list)
    polylines: list[tuple[np.ndarray, str, bool]] = field(default_factory=list)
    points: list[tuple[np.ndarray, str, float]] = field(default_factory=list)
    labels: list[tuple[np.ndarray, str]] = field(default_factory=list)
    triangles: np.ndarray | None = None  # (k, 3, 3) mesh silhouette

    def all_points(self) -> np.ndarray:
        pts = [p for a, b, _, _ in self.segments for p in (a, b)] + [p for p, _, _ in self.points]
        pts += [q for line, _, _ in self.polylines for q in line]
        if self.triangles is not None:
            pts += list(self.triangles.reshape(-1, 3))
        return np.array(pts) if pts else np.zeros((1, 3))


def _to_canonical(stage: Usd.Stage, file: str | None = None):
    conv = Conventions.of_stage(stage, file)
    back = conv.canonical_to_stage.T  # stage -> canonical rotation

    def convert(points):
        return np.asarray(points, float) @ back.T * conv.meters_per_unit

    return convert


def _hex(rgb) -> str:
    r, g, b = (int(round(255 * float(np.clip(c, 0, 1)))) for c in rgb)
    return f"#{r:02x}{g:02x}{b:02x}"


def widget_drawing(stage: Usd.Stage, file: str, labels: bool) -> Drawing:
    """Widgets (read and checked as every command reads them) and the links to their parents."""
    from .widgets import read

    convert = _to_canonical(stage, file)
    positions, drawing = {}, Drawing()
    for w in read(file, stage).widgets.values():
        pos = convert(w.position)
        positions[w.name] = pos
        colour = _hex(SIDE_COLOURS.get(w.side, SIDE_COLOURS["C"]))
        drawing.points.append((pos, colour, 10.0 if w.kind == "joint" else 5.0))
        if w.parent in positions:
            drawing.segments.append((positions[w.parent], pos, colour, 1.0))
        if labels:
            drawing.labels.append((pos, w.name))
    return drawing


def rig_drawing(stage: Usd.Stage, file: str, time: float, labels: bool) -> Drawing:
    from .solve import Evaluator

    convert = _to_canonical(stage)
    evaluator = Evaluator(stage, file)
    evaluation = evaluator.evaluate([time])
    world = evaluation.world[0]
    rig = evaluator.rig
    drawing = Drawing()
    part_of = {}
    parts = [p for p in stage.Traverse() if schema.has_api(p, schema.PART_API)]
    for k, part in enumerate(sorted(parts, key=lambda p: p.GetName())):
        for token in part.GetAttribute(schema.PART_JOINTS).Get() or []:
            part_of[str(token)] = PART_PALETTE[k % len(PART_PALETTE)]
    joints = convert(world[:, 3, :3])
    for i, parent in enumerate(rig.parents):
        colour = part_of.get(rig.tokens[i], "#333333")
        if parent >= 0:
            drawing.segments.append((joints[parent], joints[i], colour, 2.2))
        drawing.points.append((joints[i], colour, 6.0))
        if labels:
            drawing.labels.append((joints[i], rig.tokens[i].rsplit("/", 1)[-1]))
    for prim in stage.Traverse():
        if not schema.has_api(prim, schema.CONTROL_API) or prim.GetPath() not in evaluation.controls:
            continue
        control_world = evaluation.controls[prim.GetPath()][0]
        for child in prim.GetChildren():
            if not child.IsA(UsdGeom.BasisCurves):
                continue
            curves = UsdGeom.BasisCurves(child)
            points = np.array(curves.GetPointsAttr().Get() or [], float)
            counts = list(curves.GetCurveVertexCountsAttr().Get() or [])
            colour = curves.GetDisplayColorAttr().Get()
            hex_colour = _hex(colour[0]) if colour else "#000000"
            periodic = curves.GetWrapAttr().Get() == UsdGeom.Tokens.periodic
            homog = np.concatenate([points, np.ones((len(points), 1))], axis=1) @ control_world
            placed = convert(homog[:, :3])
            start = 0
            for n in counts:
                drawing.polylines.append((placed[start:start + n], hex_colour, periodic))
                start += n
    return drawing


def mesh_triangles(path: str | os.PathLike | None, stage: Usd.Stage | None = None) -> np.ndarray | None:
    """World-space triangles of every Mesh in a file (or on a stage), for the silhouette."""
    from .bind.mesh import fan_triangles, mesh_arrays, world_transform

    source = open_stage(path) if path is not None else stage
    if source is None:
        return None
    file = str(path) if path is not None else source.GetRootLayer().realPath
    convert = _to_canonical(source, file)
    tris = []
    for prim in source.Traverse():
        if not prim.IsA(UsdGeom.Mesh):
            continue
        points, counts, indices = mesh_arrays(prim, file)
        if not len(points):
            continue
        m = world_transform(prim, file)
        world = (np.concatenate([points, np.ones((len(points), 1))], axis=1) @ m)[:, :3]
        tris.append(world[fan_triangles(counts, indices)])
    tris = np.concatenate(tris) if tris else np.zeros((0, 3, 3))
    return convert(tris.reshape(-1, 3)).reshape(-1, 3, 3) if len(tris) else None


def _draw(ax, drawing: Drawing, view: str, bounds: tuple[np.ndarray, np.ndarray]):
    from matplotlib.collections import LineCollection, PolyCollection

    rot = view_matrix(view)

    def project(p):
        q = np.asarray(p) @ rot.T
        return q[..., :2]

    if drawing.triangles is not None:
        tris = project(drawing.triangles)
        ax.add_collection(PolyCollection(tris, facecolors="#d9d9d9", edgecolors="none", zorder=0))
    if drawing.polylines:
        lines = []
        colours = []
        for line, colour, periodic in drawing.polylines:
            pts = project(line)
            if periodic:
                pts = np.vstack([pts, pts[:1]])
            lines.append(pts)
            colours.append(colour)
        ax.add_collection(LineCollection(lines, colors=colours, linewidths=1.0, zorder=2))
    if drawing.segments:
        ax.add_collection(LineCollection([project(np.array([a, b])) for a, b, _, _ in drawing.segments],
                                         colors=[c for _, _, c, _ in drawing.segments],
                                         linewidths=[w for _, _, _, w in drawing.segments], zorder=3))
    if drawing.points:
        pts = project(np.array([p for p, _, _ in drawing.points]))
        ax.scatter(pts[:, 0], pts[:, 1], s=[s for _, _, s in drawing.points],
                   c=[c for _, c, _ in drawing.points], zorder=4, linewidths=0)
    for p, text in drawing.labels:
        q = project(p)
        ax.annotate(text, q, fontsize=5, color="#222222", zorder=5)
    corners = np.array([[x, y, z] for x in bounds[0][:1].tolist() + bounds[1][:1].tolist()
                        for y in (bounds[0][1], bounds[1][1]) for z in (bounds[0][2], bounds[1][2])])
    flat = project(corners)
    lo, hi = flat.min(axis=0), flat.max(axis=0)
    pad = 0.06 * max(hi - lo)
    ax.set_xlim(lo[0] - pad, hi[0] + pad)
    ax.set_ylim(lo[1] - pad, hi[1] + pad)
    ax.set_aspect("equal")
    ax.axis("off")
    ax.set_title(view, fontsize=9, color="#444444")


@dataclass
class Picture:
    """The rendered image (H, W, 4 uint8) and, per panel, a world -> pixel mapping."""

    image: np.ndarray
    panels: list


def _parse_size(size: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in size.lower().split("x"))
    except ValueError:
        raise UsdrigError(f"--size must look like 1600x1200, not '{size}'") from None
    if not (64 <= w <= 8000 and 64 <= h <= 8000):
        raise UsdrigError(f"--size {size} is outside 64..8000 pixels")
    return w, h


def picture(file: str | os.PathLike, view: str = "front", time: float = 0.0, size: str = "1600x1200",
            mesh: str | os.PathLike | None = None, labels: bool = False, frames=None) -> Picture:
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    width, height = _parse_size(size)
    stage = open_stage(file)
    is_rig = any(p.GetTypeName() == "Skeleton" for p in stage.Traverse())
    is_widgets = any(schema.has_api(p, schema.WIDGET_API) for p in stage.Traverse())
    if not (is_rig or is_widgets):
        raise UsdrigError(f"{file}: neither a rig nor a widget layer (no Skeleton, no widgets)")
    triangles = mesh_triangles(mesh) if mesh is not None else mesh_triangles(None, stage)

    def make(t):
        d = rig_drawing(stage, str(file), t, labels) if is_rig else widget_drawing(stage, str(file), labels)
        d.triangles = triangles
        return d

    if frames is not None:
        times = frame_times(*frames, MAX_STRIP, "--frames", "--frames step")
        views = VIEWS if view == "all" else (view,)
        for v in views:
            view_matrix(v)
        drawings = [make(float(t)) for t in times]  # one row per view, one column per frame
        panels = [(d, v, f"{v}, frame {t:g}") for v in views for d, t in zip(drawings, times)]
        shape = (len(views), len(times))
    elif view == "all":
        drawing = make(time)
        panels = [(drawing, v, v) for v in VIEWS]
        shape = (2, 2)
    else:
        view_matrix(view)
        panels = [(make(time), view, view)]
        shape = (1, 1)
    everything = np.concatenate([d.all_points() for d, _, _ in panels])
    bounds = (everything.min(axis=0), everything.max(axis=0))
    fig = Figure(figsize=(width / 100.0, height / 100.0), dpi=100, facecolor="white")
    canvas = FigureCanvasAgg(fig)
    axes = fig.subplots(*shape, squeeze=False).reshape(-1)
    mapping = []
    for ax, (drawing, v, title) in zip(axes, panels):
        _draw(ax, drawing, v, bounds)
        ax.set_title(title, fontsize=9, color="#444444")
        mapping.append((ax, v))
    fig.suptitle(Path(file).name, fontsize=10, color="#444444")
    canvas.draw()
    image = np.asarray(canvas.buffer_rgba()).copy()

    convert = _to_canonical(stage)

    def world_to_pixel(index, point):
        """A stage-space point -> (column, row) in the image."""
        ax, v = mapping[index]
        q = convert(np.asarray(point, float)) @ view_matrix(v).T
        x, y = ax.transData.transform(q[:2])
        return float(x), float(image.shape[0] - y)

    return Picture(image, [lambda p, i=i: world_to_pixel(i, p) for i in range(len(mapping))])


def render(file: str | os.PathLike, out: str | os.PathLike, **options) -> Picture:
    from PIL import Image

    out = Path(out)
    if out.suffix.lower() != ".png":
        raise UsdrigError(f"{out}: renders are PNG files")
    pic = picture(file, **options)
    import io

    buffer = io.BytesIO()
    Image.fromarray(pic.image).save(buffer, format="PNG", optimize=False)
    inputs = [str(Path(file).resolve())]
    with AtomicWriter(protected=inputs) as writer:
        writer.add_bytes(out, buffer.getvalue())
    return pic
