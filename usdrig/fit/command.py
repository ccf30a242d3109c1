"""`usdrig fit`: read the widget layer and the meshes, measure the body, write every widget.

The order is: every input read and checked, the body voxelised, its frame found, the
template's measures run, landmarks applied, the rest carried from the template, the right
side mirrored; only then is anything written (the widget layer, and the report with it as
one commit), so a refused mesh leaves every file as it was.
"""
from __future__ import annotations

import json
import os
import time
from dataclasses import dataclass

import numpy as np

from .. import widgets
from ..errors import UsdrigError
from ..layers import AtomicWriter
from ..template import MIRROR
from . import biped, eyes, frame as frames, landmarks as marks, quadruped
from .anatomy import Body, ground_pieces
from .estimate import LANDMARK, PROPORTION, Estimate
from .meshes import read_meshes
from .transfer import Transfer
from .volume import voxelize

ANALYSES = {"biped": biped.fit, "quadruped": quadruped.fit}
ASYMMETRIC = 0.95  # a body whose mirror image covers less of it than this is asymmetric
MOST_YAW = 30.0  # degrees a character may face away from the layer's forward


@dataclass
class FitResult:
    positions: dict[str, list[float]]  # widget -> stage position written
    report: dict
    seconds: float


def _decimals(height_units: float) -> int:
    return int(np.clip(6 - np.floor(np.log10(max(height_units, 1e-30))), 0, 12))


def _root(body: Body, frame, out: dict[str, Estimate]) -> None:
    """The root on the ground at the stage's origin when the character stands over it (an
    artist models round it), else under the middle of its feet."""
    feet = ground_pieces(body)[:4]
    lo = np.min([[p.x[0], p.z[0]] for p in feet], axis=0)
    hi = np.max([[p.x[1], p.z[1]] for p in feet], axis=0)
    origin = frame.to_character(np.zeros(3))
    if lo[0] <= origin[0] <= hi[0] and lo[1] <= origin[2] <= hi[1]:
        out["root_C"] = Estimate(np.array([origin[0], body.ground, origin[2]]), "the ground at the stage's origin, "
                                 "which the character stands over", PROPORTION)
    else:
        mid = 0.5 * (lo + hi)
        out["root_C"] = Estimate(np.array([mid[0], body.ground, mid[1]]), "the ground under the middle of the feet",
                                 PROPORTION)


def _to_character(ws, frame, position) -> np.ndarray:
    canonical = ws.conv.canonical_to_stage.T @ np.asarray(position, float) * ws.conv.meters_per_unit
    return frame.to_character(canonical)


def _to_stage(ws, frame, position) -> np.ndarray:
    return ws.conv.to_stage(frame.to_canonical(position))


def _axis_name(direction: np.ndarray) -> str:
    i = int(np.argmax(np.abs(direction)))
    return f"{'+' if direction[i] > 0 else '-'}{'XYZ'[i]}"


def measure(meshes, plan: str, file: str, keep_asymmetry: bool):
    """The body in its own frame and the template's measures of it: (vol, frame, body,
    estimates, extra, asymmetric, both sides measured)."""
    vol = voxelize(meshes.triangles)
    frames.check_standing(vol, plan, file)
    frame = frames.detect(vol, plan, file)
    if abs(frame.yaw) > MOST_YAW:
        turn = f"{abs(frame.yaw):.0f} degrees to its {'left' if frame.yaw > 0 else 'right'}"
        way = "backwards" if abs(frame.yaw) > 135 else turn
        raise UsdrigError(f"{file}: the character faces {way} of the widget layer's forward; turn the mesh to face it")
    triangles = meshes.triangles
    if not frame.identity:  # measure in the character's frame: the body's voxels anew, turned
        triangles = frame.to_character(triangles.reshape(-1, 3)).reshape(-1, 3, 3)
        keep = np.setdiff1d(np.arange(len(triangles)), vol.dropped)
        vol = voxelize(triangles[keep])
        vol.dropped = keep[vol.dropped]
    body = Body(vol)
    asymmetric = frame.symmetry < ASYMMETRIC
    both = keep_asymmetry and asymmetric
    analysis = ANALYSES.get(plan)
    if analysis is None:
        raise UsdrigError(f"{file}: fit knows the biped and quadruped templates, not '{plan}'")
    estimates, extra = analysis(body, file, (1.0, -1.0) if both else (1.0,))
    eyes.place(body, plan, triangles, meshes.piece, estimates)
    _root(body, frame, estimates)
    return vol, frame, body, estimates, extra, asymmetric, both


def complete(ws, estimates: dict[str, Estimate], transfer: Transfer, both: bool) -> dict[str, Estimate]:
    """Every widget of the layer: measured, else carried from the template onto its parent;
    the right side mirrored from the left unless both sides were measured."""
    final: dict[str, Estimate] = {}

    def carried(w) -> Estimate:
        if w.parent in final:
            return transfer.place(w.name, final[w.parent].position, w.parent)
        return Estimate(transfer.body * transfer.template[w.name], "the template, scaled", 0.2)

    for w in ws.widgets.values():  # namespace order: parents first
        if w.side != "R" or both:
            final[w.name] = estimates.get(w.name) or carried(w)
    for w in ws.widgets.values():
        if w.name in final:
            continue
        if w.mirror in final:
            left = final[w.mirror]
            final[w.name] = Estimate(MIRROR @ left.position, f"mirrored: {left.how}", left.confidence)
        else:
            final[w.name] = carried(w)
    return final


def fit(widget_file: str | os.PathLike, mesh_file: str | os.PathLike, landmarks_file=None, report_file=None,
        keep_asymmetry: bool = False) -> FitResult:
    start = time.perf_counter()
    widget_file, mesh_file = str(widget_file), str(mesh_file)
    ws = widgets.read(widget_file)
    stack = [layer.realPath for layer in ws.stage.GetLayerStack(includeSessionLayers=False) if layer.realPath]
    if report_file is not None and os.path.realpath(report_file) in {os.path.realpath(p) for p in stack}:
        raise UsdrigError(f"{report_file}: the report would overwrite a layer of the widget stage")
    meshes = read_meshes(mesh_file)
    marked = marks.read(landmarks_file, ws) if landmarks_file is not None else {}
    vol, frame, body, estimates, extra, asymmetric, both = measure(meshes, ws.plan, mesh_file, keep_asymmetry)
    for name, position in marked.items():
        estimates[name] = Estimate(_to_character(ws, frame, position), "landmark", LANDMARK)
        w = ws.widgets[name]
        if not both and w.side == "R" and w.mirror and w.mirror not in marked:  # the left side carries it
            estimates[w.mirror] = Estimate(MIRROR @ estimates[name].position, "landmark (its twin's, mirrored)",
                                           LANDMARK)
    final = complete(ws, estimates, Transfer(ws, estimates, extra.get("hands", {})), both)
    digits = _decimals(body.height / ws.conv.meters_per_unit)
    positions = {}
    for name in ws.widgets:
        stage = np.array(marked[name], float) if name in marked else _to_stage(ws, frame, final[name].position)
        positions[name] = [round(float(v), digits) + 0.0 for v in stage]
    report = _report(ws, meshes, vol, frame, body, final, positions, asymmetric, both, mesh_file)
    widgets.place(ws, positions)
    protected = [mesh_file] + stack[1:] + ([str(landmarks_file)] if landmarks_file is not None else [])
    with AtomicWriter(protected=protected) as writer:
        if report_file is not None:
            writer.add_text(report_file, json.dumps(report, indent=1) + "\n")
        writer.add_layer(ws.stage.GetRootLayer().realPath, ws.stage.GetRootLayer())
    return FitResult(positions, report, time.perf_counter() - start)


def _report(ws, meshes, vol, frame, body, final, positions, asymmetric, both, mesh_file) -> dict:
    conv = ws.conv
    normal = conv.direction(frame.left)
    offset = float(np.dot(frame.origin, frame.left)) / conv.meters_per_unit
    kept = np.ones(len(meshes.piece), bool)
    kept[vol.dropped] = False
    used = sorted({meshes.paths[i] for i in np.unique(meshes.piece[kept])})
    dropped = sorted(set(meshes.paths) - set(used))
    note = ("mirrored from the left side" if not both else "each side fitted on its own")
    if asymmetric and not both:
        note += " (the mesh is asymmetric: --keep-asymmetry fits each side on its own)"
    if not frame.identity:
        note += "; the mirror plane is not the layer's x = 0: build with --keep-asymmetry to keep the right side"
    return {
        "mesh": mesh_file,
        "template": ws.plan,
        "meshes": {"used": used, "ignored (apart from the body)": dropped},
        "height": round(body.height / conv.meters_per_unit, _decimals(body.height / conv.meters_per_unit)),
        "mirror_plane": {"normal": [round(float(v), 6) + 0.0 for v in normal], "offset": round(offset, 6) + 0.0,
                         "symmetry": round(frame.symmetry, 4)},
        "facing": {"direction": [round(float(v), 6) + 0.0 for v in conv.direction(frame.forward)],
                   "axis": _axis_name(conv.direction(frame.forward)), "yaw_degrees": frame.yaw},
        "right_side": note,
        "widgets": {name: {"position": positions[name], "how": final[name].how,
                           "confidence": round(final[name].confidence, 2)} for name in ws.widgets},
    }


def summary(result: FitResult, widget_file) -> str:
    r = result.report
    return (f"fitted {len(result.positions)} widgets in {widget_file} ({r['template']}: {r['height']:g} units tall, "
            f"facing {r['facing']['axis']}, mirror plane symmetry {100 * r['mirror_plane']['symmetry']:.1f} %; "
            f"{result.seconds:.2f} s)")

