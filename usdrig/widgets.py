"""The widget stage: init a user layer over a template, read widgets, set, mirror, add parts.

The user's layer holds only the user's opinions and sublayers a copy of the template
written beside it, so it opens in any USD application without usdrig installed.
Edits (set, mirror, add) are sparse opinions on that user layer; the template is never
changed.
"""
from __future__ import annotations

import hashlib
import json
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pxr import Gf, Sdf, Usd, UsdGeom

from . import display, naming, schema
from .checks import numbers_of
from .errors import UsdrigError
from .layers import AtomicWriter, Conventions, apply_conventions, open_stage, usdrig_data
from .parts import DEFAULT_HEIGHT, PLANS, REGISTRY, PartType
from .resolved import ResolvedWidget, ResolvedWidgets, frozen_vector
from .template import (MAX_COORDINATE, MIRROR, WIDGETS_ROOT, Placement, author_part_widgets, checked_height,
                       default_attach_position, template_layer)

DEFAULT = Usd.TimeCode.Default()


@dataclass
class Widget:
    name: str
    path: Sdf.Path
    parent: str | None
    role: str
    part: str
    part_type: str
    side: str
    kind: str
    position: np.ndarray
    bend: np.ndarray
    mirror: str | None
    own_opinion: bool


@dataclass
class WidgetStage:
    """A composed widget stage, its template layer and its widgets in namespace order."""

    file: str
    stage: Usd.Stage
    template: Sdf.Layer
    plan: str
    height: float
    conv: Conventions
    widgets: dict[str, Widget]

    def get(self, name: str) -> Widget:
        if name not in self.widgets:
            raise UsdrigError(f"{self.file}: no widget named '{name}'")
        return self.widgets[name]

    @property
    def scale(self) -> float:
        """Stage units per metre of the default character of the plan."""
        return self.height / DEFAULT_HEIGHT[self.plan] / self.conv.meters_per_unit

    def input_hash(self) -> str:
        """sha256 over the contents of every layer in the stack (not their paths)."""
        digest = hashlib.sha256()
        for layer in self.stage.GetLayerStack(includeSessionLayers=False):
            digest.update(layer.ExportToString().encode("utf-8"))
        return digest.hexdigest()


# --------------------------------------------------------------------------- init

def template_copy_path(user_path: Path) -> Path:
    return user_path.with_name(f"{user_path.stem}.template{user_path.suffix}")


def init(out: str | os.PathLike, plan: str, parts: list[str] | None = None, height: float | None = None,
         up_axis: str = "Y", meters_per_unit: float = 1.0, force: bool = False) -> list[Path]:
    """Write the user's widget layer and the template copy it sublayers."""
    out = Path(out)
    if out.suffix.lower() != ".usda":
        raise UsdrigError(f"{out}: the widget layer must be a .usda file (it is meant to be diffed)")
    copy = template_copy_path(out)
    conv = Conventions(up_axis.upper() if isinstance(up_axis, str) else up_axis, float(meters_per_unit))
    for target in (out, copy):
        if target.exists() and not force:
            raise UsdrigError(f"{target}: already exists (use --force to overwrite)")
    template = template_layer(plan, parts, height, conv)
    user = Sdf.Layer.CreateAnonymous("widgets.usda")
    apply_conventions(user, conv)
    user.defaultPrim = WIDGETS_ROOT.strip("/")
    user.subLayerPaths.append(f"./{copy.name}")
    user.customLayerData = {"usdrig": {"role": "widgets", "plan": plan}}
    with AtomicWriter() as writer:
        writer.add_layer(copy, template)
        writer.add_layer(out, user)
    return [out, copy]


# --------------------------------------------------------------------------- read

def _template_layer(stage: Usd.Stage, file: str) -> Sdf.Layer:
    for layer in stage.GetLayerStack(includeSessionLayers=False):
        if usdrig_data(layer).get("role") == "template":
            return layer
    raise UsdrigError(f"{file}: no usdrig template in its layer stack (was it written by `usdrig init`?)")


def _own_opinion(prim: Usd.Prim, template: Sdf.Layer) -> bool:
    """True when a layer other than the template authors the widget's transform."""
    for name in ("xformOpOrder",) + tuple(UsdGeom.Xformable(prim).GetXformOpOrderAttr().Get() or ()):
        attr = prim.GetAttribute(name)
        if attr and any(spec.layer != template for spec in attr.GetPropertyStack(DEFAULT)):
            return True
    return False


def read(file: str | os.PathLike, stage: Usd.Stage | None = None) -> WidgetStage:
    """Read and check a widget stage: conventions, template, widgets and their hierarchy."""
    file = str(file)
    stage = stage or open_stage(file)
    template = _template_layer(stage, file)
    data = usdrig_data(template)
    plan = str(data.get("plan", ""))
    if plan not in PLANS:
        raise UsdrigError(f"{template.realPath or file}: unknown template '{plan}' "
                          f"(known: {', '.join(sorted(PLANS))})")
    conv = Conventions.of_stage(stage, file)
    height = checked_height(data.get("height", DEFAULT_HEIGHT[plan]), conv,
                            f"{template.realPath or file}: customLayerData usdrig.height")
    authored = Conventions.of_layer(template) or Conventions("Y", 0.01)
    if authored.up_axis != conv.up_axis:
        raise UsdrigError(f"{file}:{WIDGETS_ROOT}: up-axis mismatch: the stage is {conv.up_axis}-up but its template "
                          f"{Path(template.realPath).name} is {authored.up_axis}-up")
    if not np.isclose(authored.meters_per_unit, conv.meters_per_unit, rtol=1e-9):
        raise UsdrigError(f"{file}:{WIDGETS_ROOT}: metersPerUnit mismatch: the stage says {conv.meters_per_unit} but its "
                          f"template {Path(template.realPath).name} says {authored.meters_per_unit}")
    cache = UsdGeom.XformCache(DEFAULT)
    widgets: dict[str, Widget] = {}
    for prim in stage.Traverse():
        if not schema.has_api(prim, schema.WIDGET_API):
            continue
        w = _read_widget(file, prim, cache, template)
        if w.name in widgets:
            raise UsdrigError(f"{file}:{prim.GetPath()}: duplicate widget name '{w.name}' "
                              f"(also at {widgets[w.name].path})")
        widgets[w.name] = w
    if not widgets:
        raise UsdrigError(f"{file}:{WIDGETS_ROOT}: no widgets found")
    ws = WidgetStage(file, stage, template, plan, height, conv, widgets)
    check_parts(ws)
    return ws


def _read_widget(file: str, prim: Usd.Prim, cache: UsdGeom.XformCache, template: Sdf.Layer) -> Widget:
    path = prim.GetPath()

    def value(name, required=True):
        attr = prim.GetAttribute(name)
        v = attr.Get() if attr else None
        if v is None and required:
            raise UsdrigError(f"{file}:{path}: widget has no {name}")
        return v

    matrix = cache.GetLocalToWorldTransform(prim)
    position = np.array(matrix.ExtractTranslation(), float)
    if not np.all(np.isfinite(np.array(matrix, float))):
        raise UsdrigError(f"{file}:{path}: widget position is not finite ({tuple(position)})")
    if np.abs(position).max() > MAX_COORDINATE:
        raise UsdrigError(f"{file}:{path}: widget position {tuple(position)} is too large "
                          f"(over {MAX_COORDINATE:g} stage units)")
    side = str(value(schema.WIDGET_SIDE))
    if side not in naming.SIDES:
        raise UsdrigError(f"{file}:{path}: widget side must be L, R or C, not '{side}'")
    kind = str(value(schema.WIDGET_KIND))
    if kind not in ("joint", "pivot"):
        raise UsdrigError(f"{file}:{path}: widget kind must be joint or pivot, not '{kind}'")
    bend = np.array(value(schema.WIDGET_BEND, required=False) or (0.0, 0.0, 0.0), float)
    if not np.all(np.isfinite(bend)):
        raise UsdrigError(f"{file}:{path}: bendDirection is not finite")
    parent = prim.GetParent()
    while parent and not schema.has_api(parent, schema.WIDGET_API):
        if parent.GetPath() == Sdf.Path.absoluteRootPath:
            parent = None
            break
        parent = parent.GetParent()
    rel = prim.GetRelationship(schema.WIDGET_MIRROR)
    targets = rel.GetTargets() if rel else []
    return Widget(
        name=prim.GetName(), path=path, parent=parent.GetName() if parent else None,
        role=str(value(schema.WIDGET_NAME)), part=str(value(schema.WIDGET_PART)),
        part_type=str(value(schema.WIDGET_PART_TYPE)), side=side, kind=kind,
        position=position, bend=bend, mirror=targets[0].name if targets else None,
        own_opinion=_own_opinion(prim, template),
    )


def part_instances(ws: WidgetStage) -> dict[str, list[Widget]]:
    """Widgets grouped by part instance, in namespace order."""
    groups: dict[str, list[Widget]] = {}
    for w in ws.widgets.values():
        groups.setdefault(w.part, []).append(w)
    return groups


def check_parts(ws: WidgetStage) -> None:
    """Every part instance has all its widgets, each under the parent its part declares."""
    for instance, members in part_instances(ws).items():
        type_name = members[0].part_type
        if type_name not in REGISTRY:
            raise UsdrigError(f"{ws.file}:{members[0].path}: unknown body part type '{type_name}'")
        part = REGISTRY[type_name]
        by_role = {w.role: w for w in members}
        _, layout = part.layout_matching(set(by_role))
        expected = {spec.name for spec in layout}
        for w in members:
            if w.part_type != type_name:
                raise UsdrigError(f"{ws.file}:{w.path}: part '{instance}' mixes types '{type_name}' and '{w.part_type}'")
            if w.role not in expected:
                raise UsdrigError(f"{ws.file}:{w.path}: '{w.role}' is not a widget of a {type_name} part")
        for spec in layout:
            w = by_role.get(spec.name)
            if w is None:
                anchor = by_role.get(spec.parent) if spec.parent else None
                where = f"under {anchor.path}" if anchor else f"in part {instance}"
                raise UsdrigError(f"{ws.file}:{anchor.path if anchor else members[0].path}: missing widget "
                                  f"'{spec.name}' of part {instance} (expected {where})")
            if spec.parent:
                parent = by_role[spec.parent]
                if w.parent != parent.name:
                    raise UsdrigError(f"{ws.file}:{w.path}: hierarchy broken: '{w.name}' must be under "
                                      f"'{parent.name}', not '{w.parent}'")
            elif part.attach_role(ws.plan) is not None and w.parent is None:
                raise UsdrigError(f"{ws.file}:{w.path}: part root '{w.name}' has no parent widget")


# --------------------------------------------------------------------------- positions

def left_partner(ws: WidgetStage, w: Widget) -> Widget | None:
    """The left widget a right widget mirrors (None for left, centre and unpaired widgets)."""
    return ws.widgets.get(w.mirror) if w.side == "R" and w.mirror else None


def resolved_positions(ws: WidgetStage, keep_asymmetry: bool = False) -> dict[str, np.ndarray]:
    """World positions after mirroring: right widgets take their left partners' mirror image
    (MIRROR: x -> -x, the sagittal plane in both up-axis conventions)."""
    out = {}
    for w in ws.widgets.values():
        partner = left_partner(ws, w)
        keep = partner is None or (keep_asymmetry and w.own_opinion)
        out[w.name] = w.position.copy() if keep else MIRROR @ partner.position
    return out


def resolved_bends(ws: WidgetStage) -> dict[str, np.ndarray]:
    """Bend hints, the right side mirrored from the left so frames mirror exactly."""
    out = {}
    for w in ws.widgets.values():
        partner = left_partner(ws, w)
        out[w.name] = w.bend.copy() if partner is None else MIRROR @ partner.bend
    return out


def resolve(ws: WidgetStage, keep_asymmetry: bool = False) -> ResolvedWidgets:
    """The stage as the joint planner reads it, once: positions and bends after mirroring,
    and each widget's part declarations (deform, twist joints, limb plane)."""
    positions, bends = resolved_positions(ws, keep_asymmetry), resolved_bends(ws)
    specs = {}
    for members in part_instances(ws).values():
        _, layout = REGISTRY[members[0].part_type].layout_matching({m.role for m in members})
        by_role = {spec.name: spec for spec in layout}
        specs.update((m.name, by_role[m.role]) for m in members)
    out = []
    for w in ws.widgets.values():  # namespace order: parents first
        part, spec = REGISTRY[w.part_type], specs[w.name]
        out.append(ResolvedWidget(
            w.name, str(w.path), w.parent, w.part, w.part_type, w.side, w.role, w.kind,
            frozen_vector(positions[w.name]), frozen_vector(bends[w.name]), spec.deform, spec.twist,
            w.role in part.continues_parent, part.plane_of(w.role)))
    return ResolvedWidgets(ws.file, ws.plan, ws.conv, ws.scale, tuple(out))


# --------------------------------------------------------------------------- edit

def _set_world_position(stage: Usd.Stage, prim: Usd.Prim, target: np.ndarray) -> None:
    xformable = UsdGeom.Xformable(prim)
    parent_world = UsdGeom.Xformable(prim.GetParent()).ComputeLocalToWorldTransform(DEFAULT) \
        if prim.GetParent().IsA(UsdGeom.Xformable) else Gf.Matrix4d(1)
    local_target = parent_world.GetInverse().Transform(Gf.Vec3d(*map(float, target)))
    ops = xformable.GetOrderedXformOps()
    translate = next((op for op in ops if op.GetOpType() == UsdGeom.XformOp.TypeTranslate), None)
    if translate is None:
        translate = xformable.AddTranslateOp()
        xformable.SetXformOpOrder([translate] + ops)
    # The op's value moves the widget's origin by the part of the local matrix after it.
    local = xformable.GetLocalTransformation(DEFAULT)
    current = Gf.Vec3d(translate.Get(DEFAULT) or Gf.Vec3d(0))
    delta = local_target - local.ExtractTranslation()
    translate.Set(Gf.Vec3d(*(round(v, 12) + 0.0 for v in current + delta)))
    _refresh_link(stage, prim)


def _refresh_link(stage: Usd.Stage, prim: Usd.Prim) -> None:
    link = stage.GetPrimAtPath(prim.GetPath().AppendPath(Sdf.Path(f"{display.DISPLAY}/link")))
    parent = prim.GetParent()
    if not link or not schema.has_api(parent, schema.WIDGET_API):
        return
    world = UsdGeom.Xformable(prim).ComputeLocalToWorldTransform(DEFAULT)
    parent_origin = UsdGeom.Xformable(parent).ComputeLocalToWorldTransform(DEFAULT).ExtractTranslation()
    local = world.GetInverse().Transform(parent_origin)
    curves = UsdGeom.BasisCurves(link)
    curves.GetPointsAttr().Set([Gf.Vec3f(0, 0, 0), Gf.Vec3f(*(round(v, 9) + 0.0 for v in local))])
    extent = UsdGeom.Boundable.ComputeExtentFromPlugins(curves, DEFAULT)
    if extent:
        curves.GetExtentAttr().Set(extent)


def _save(ws: WidgetStage) -> None:
    with AtomicWriter() as writer:
        writer.add_layer(ws.stage.GetRootLayer().realPath, ws.stage.GetRootLayer())


def set_positions(file: str | os.PathLike, positions: dict[str, tuple[float, float, float]]) -> None:
    """Move widgets to world positions (parents first, so every named widget lands exactly)."""
    ws = read(file)
    place(ws, positions)
    _save(ws)


def place(ws: WidgetStage, positions: dict[str, tuple[float, float, float]]) -> None:
    """set_positions on a read stage, not saved: the edits are opinions in its root layer."""
    order = list(ws.widgets)
    targets = {}
    for name, pos in positions.items():
        ws.get(name)
        targets[name] = np.array(numbers_of(pos, f"{ws.file}: position of '{name}'", count=3))
    for name in sorted(targets, key=order.index):
        _set_world_position(ws.stage, ws.stage.GetPrimAtPath(ws.widgets[name].path), targets[name])
    read(ws.file, ws.stage)  # the edited stage must still be a valid widget stage


def read_positions(path: str | os.PathLike) -> dict[str, tuple[float, float, float]]:
    """A JSON object of widget name -> [x, y, z] (`widgets set --from-json`), every value checked."""
    path = Path(path)
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError:
        raise UsdrigError(f"{path}: file not found") from None
    except RecursionError:
        raise UsdrigError(f"{path}: not a JSON file of positions (nested too deeply)") from None
    except (OSError, UnicodeDecodeError, ValueError) as exc:  # ValueError: bad JSON, or a 4,300-digit number
        raise UsdrigError(f"{path}: not a JSON file ({exc})") from None
    if not isinstance(data, dict):
        raise UsdrigError(f"{path}: expected a JSON object mapping widget names to [x, y, z]")
    positions = {}
    for key, value in data.items():
        if not isinstance(value, list):
            raise UsdrigError(f"{path}: '{key}' must map to [x, y, z]")
        positions[key] = numbers_of(value, f"{path}: '{key}'", count=3)
    return positions


def mirror(file: str | os.PathLike) -> int:
    """Author the mirrored left positions on every right widget; returns how many moved."""
    ws = read(file)
    count = 0
    for w in ws.widgets.values():  # namespace order: parents first
        partner = left_partner(ws, w)
        if partner is None:
            continue
        _set_world_position(ws.stage, ws.stage.GetPrimAtPath(w.path), MIRROR @ partner.position)
        count += 1
    _save(ws)
    return count


def add_part(file: str | os.PathLike, type_name: str, side: str, parent: str, both_sides: bool = True) -> list[str]:
    """Add one body part's widgets under a widget (and its mirror twin for a sided part)."""
    from .parts import part_type

    part = part_type(type_name)
    ws = read(file)
    side = side.upper()
    if side not in naming.SIDES:
        raise UsdrigError(f"--side must be L, R or C, not '{side}'")
    if part.sided and side == "C":
        raise UsdrigError(f"part '{type_name}' is sided: give --side L or R")
    if not part.sided:
        side = "C"
    anchor = ws.get(parent)
    sides = [side]
    parents = [anchor]
    if part.sided and both_sides:
        twin_parent = ws.widgets.get(anchor.mirror) if anchor.side != "C" and anchor.mirror else anchor
        if twin_parent is not None:
            sides.append(naming.mirror_side(side))
            parents.append(twin_parent)
    index = _free_index(ws, part, sides)
    added = []
    for s, p in zip(sides, parents):
        added += _add_instance(ws, part, s, index, p)
    read(file, ws.stage)
    _save(ws)
    return added


def _free_index(ws: WidgetStage, part: PartType, sides: list[str]) -> int:
    used = set(part_instances(ws))
    index = 1
    while True:
        prefix = naming.instance_prefix(part.type_name, index)
        names = {spec.widget_name(s, prefix) for s in sides for spec in part.layout(ws.plan)}
        instances = {naming.part_instance(part.type_name, s, index) for s in sides}
        if not (instances & used) and not (names & set(ws.widgets)):
            return index
        index += 1


def _add_instance(ws: WidgetStage, part: PartType, side: str, index: int, anchor: Widget) -> list[str]:
    """Place the part's default layout so its attach point lands on the anchor widget."""
    layout_plan = ws.plan if ws.plan in part.layouts else next(iter(part.layouts))
    scale = ws.height / DEFAULT_HEIGHT[ws.plan]
    attach = default_attach_position(part, layout_plan, side)
    offset = anchor.position - ws.conv.to_stage(attach * scale)
    where = Placement(anchor.path, scale, offset, ws.conv)
    return [p.name for p in author_part_widgets(ws.stage, part, layout_plan, side, index, where)]


def listing(file: str | os.PathLike) -> list[dict]:
    """The widgets as plain data (the `widgets list --format json` objects)."""
    ws = read(file)
    return [
        {"name": w.name, "parent": w.parent, "side": w.side, "part": w.part, "partType": w.part_type,
         "kind": w.kind, "position": [float(v) for v in w.position]}
        for w in ws.widgets.values()
    ]
