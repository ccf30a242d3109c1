"""The pose library: save, apply (and transfer between characters), mirror.

A pose is a layer of control values: overs on control prims with default values. By
default it holds every channel of the controls it covers, rest values too, so applying it
reproduces the saved pose whatever the target frame held; `only_changed` keeps a sparse
pose (the channels off rest only), which layers onto whatever the target holds. A pose
covers every control of the rig unless `parts` / `control_names` choose some (a hand pose,
a face pose). Its customLayerData records the template, the source time, which channels
it holds and each part's size (the sum of its bone lengths), which `apply` uses to scale
translations when the pose goes to a character of other proportions. Controls are matched
by identity (their unique control name, with its part checked).
"""
from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from pxr import Sdf, Usd

from . import naming, schema, shot_typos
from .checks import number, numbers_of
from .errors import UsdrigError
from .layers import AtomicWriter, apply_metadata, new_layer, open_layer, open_stage, stage_metadata, usdrig_data
from .shot import CHANNEL_TYPES, ShotCopy, channel_value, channels, controls, typed_value
from .solve.rigdata import find_skeleton

REST_TOLERANCE = 1e-9
MAX_VALUE = 1e7  # degrees, stage units or an attribute's value: beyond this a pose value is a typo
MAX_DEPTH = 256  # prim nesting in a pose file: controls sit a few dozen levels deep, no rig's at 256


def part_sizes(stage: Usd.Stage, file: str) -> dict[str, float]:
    """Each part's size: the summed length of the bones that start at its joints."""
    skel = find_skeleton(stage, file)
    tokens = [str(t) for t in skel.GetJointsAttr().Get()]
    bind = np.array([np.array(m) for m in skel.GetBindTransformsAttr().Get()])
    index = {t: i for i, t in enumerate(tokens)}
    sizes = {}
    rig = stage.GetPrimAtPath(skel.GetPath().GetParentPath().AppendChild("Rig"))
    for part in (rig.GetChildren() if rig else []):
        joints = part.GetAttribute(schema.PART_JOINTS)
        total = 0.0
        for t in (joints.Get() if joints else []) or []:
            t = str(t)
            parent = t.rsplit("/", 1)[0] if "/" in t else None
            if parent in index:
                total += float(np.linalg.norm(bind[index[t], 3, :3] - bind[index[parent], 3, :3]))
        sizes[part.GetName()] = total
    return sizes


def select(parts_of: dict[str, str], parts: list[str] | None, names: list[str] | None, where: str) -> set[str]:
    """The controls (of `parts_of`: control name -> part) that `parts` and `names` choose
    together (all when both are None); a part or control not there is an error, never an
    empty pose."""
    if parts is None and names is None:
        return set(parts_of)
    if not (parts or names):
        raise UsdrigError(f"{where}: --parts and --controls name no control")
    known = set(parts_of.values())
    for part in parts or []:
        if part not in known:
            raise UsdrigError(f"{where}: no part '{part}' (parts: {', '.join(sorted(known))})")
    for name in names or []:
        if name not in parts_of:
            raise UsdrigError(f"{where}: no control '{name}'")
    return {c for c, part in parts_of.items() if part in (parts or []) or c in (names or [])}


def _is_rest(value: tuple, rest: tuple) -> bool:
    return np.allclose(value, rest, atol=REST_TOLERANCE, rtol=0)


def save(shot_file: str | os.PathLike, time: float, out: str | os.PathLike, parts: list[str] | None = None,
         control_names: list[str] | None = None, only_changed: bool = False) -> int:
    """Write the chosen controls' values at a time (every channel, or with `only_changed`
    those off rest); returns how many channels."""
    time = number(time, "--time")
    stage = open_stage(shot_file)
    shot_typos.refuse(stage, str(shot_file))  # a pose of a shot whose keys are ignored is not its pose
    layer = new_layer(out)
    apply_metadata(layer, stage_metadata(stage))
    found = controls(stage)
    chosen = select({name: _part_of(prim.GetPath()) for name, prim in found.items()}, parts, control_names,
                    str(shot_file))
    count = 0
    for name, prim in found.items():  # namespace order
        if name not in chosen:
            continue
        for ch in channels(prim):
            attr = prim.GetAttribute(ch.attr)
            value = numbers_of(channel_value(prim, ch.attr, time, str(shot_file)), f"{shot_file}:{attr.GetPath()}",
                               limit=MAX_VALUE)
            if not value or (only_changed and _is_rest(value, ch.rest)):
                continue
            spec = Sdf.CreatePrimInLayer(layer, prim.GetPath())
            attr_spec = Sdf.AttributeSpec(spec, ch.attr, attr.GetTypeName(),
                                          Sdf.VariabilityVarying, declaresCustom=attr.IsCustom())
            attr_spec.default = typed_value(attr, [v + 0.0 for v in value])  # -0.0 written as 0
            sign = attr.GetCustomDataByKey(schema.MIRROR_SIGN)  # a key path: customData usdrig.mirrorSign
            if sign is not None:
                attr_spec.customData = {"usdrig": {"mirrorSign": float(sign)}}
            count += 1
    data = {"role": "pose", "time": float(time), "channels": "changed" if only_changed else "all",
            "sizes": part_sizes(stage, str(shot_file))}
    template = _template(stage)
    if template:
        data["template"] = template
    layer.customLayerData = {"usdrig": data}
    with AtomicWriter(protected=[l.realPath for l in stage.GetLayerStack(False) if l.realPath]) as writer:
        writer.add_layer(out, layer)
    return count


def _template(stage: Usd.Stage) -> str | None:
    for layer in stage.GetLayerStack(includeSessionLayers=False):
        data = usdrig_data(layer)
        if "template" in data:
            return str(data["template"])
    return None


@dataclass
class PoseValue:
    control: str
    part: str
    attr: str
    value: tuple
    path: Sdf.Path  # the control's prim path in the pose layer
    sign: float = 1.0  # customData usdrig.mirrorSign: -1 flips in a mirror


@dataclass
class Pose:
    file: str
    values: list[PoseValue]
    sizes: dict[str, float] = field(default_factory=dict)
    template: str | None = None


def read(pose_file: str | os.PathLike) -> Pose:
    """A pose file's values and metadata, every field checked (the file may come from anywhere)."""
    layer = open_layer(pose_file)
    data = usdrig_data(layer)
    if data.get("role") != "pose":
        raise UsdrigError(f"{pose_file}: not a usdrig pose (written by `usdrig pose save`)")
    sizes = data.get("sizes", {})
    if not isinstance(sizes, dict):
        raise UsdrigError(f"{pose_file}: customLayerData usdrig.sizes must be a dictionary of part sizes")
    sizes = {str(k): number(v, f"{pose_file}: customLayerData usdrig.sizes.{k}", limit=MAX_VALUE)
             for k, v in sizes.items()}
    if any(v < 0.0 for v in sizes.values()):
        raise UsdrigError(f"{pose_file}: customLayerData usdrig.sizes has a negative part size")
    template = data.get("template")
    if template is not None and not isinstance(template, str):
        raise UsdrigError(f"{pose_file}: customLayerData usdrig.template must be a string")
    values = []
    stack = [(root, 1) for root in reversed(layer.rootPrims)]  # depth first, in namespace order
    while stack:
        spec, depth = stack.pop()
        if depth > MAX_DEPTH:
            raise UsdrigError(f"{pose_file}:{str(spec.path)[:60]}...: prims nested over {MAX_DEPTH} deep "
                              f"(not a pose of any rig)")
        for prop in spec.properties:
            if isinstance(prop, Sdf.AttributeSpec) and prop.HasDefaultValue():
                values.append(_pose_value(pose_file, spec, prop))
        stack.extend((child, depth + 1) for child in reversed(spec.nameChildren))
    return Pose(str(pose_file), values, sizes, template)


def _pose_value(pose_file, spec: Sdf.PrimSpec, prop: Sdf.AttributeSpec) -> PoseValue:
    where = f"{pose_file}:{prop.path}"
    size = CHANNEL_TYPES.get(prop.typeName, (None,))[0]
    if size is None:
        raise UsdrigError(f"{where}: a pose value is a float or double, or three of them, not {prop.typeName}")
    custom = prop.customData.get("usdrig", {})
    if not isinstance(custom, dict):
        raise UsdrigError(f"{where}: customData 'usdrig' must be a dictionary")
    return PoseValue(spec.name, _part_of(spec.path), prop.name, numbers_of(prop.default, where, size, MAX_VALUE),
                     spec.path, number(custom.get("mirrorSign", 1.0), f"{where}: customData usdrig.mirrorSign"))


def _part_of(path: Sdf.Path) -> str:
    elements = path.pathString.split("/")
    return elements[3] if len(elements) > 3 and elements[2] == "Rig" else ""


def apply(pose_file: str | os.PathLike, shot_file: str | os.PathLike, time: float, out: str | os.PathLike,
          parts: list[str] | None = None, control_names: list[str] | None = None,
          only_changed: bool = False) -> list[str]:
    """Write a pose (or the chosen parts / controls of it) onto a rig at a time, translations
    scaled by part size; `only_changed` skips the pose's rest values, so the target keeps its
    own there. Returns the channels the target lacks."""
    time = number(time, "--time")
    pose = read(pose_file)
    copy = ShotCopy(shot_file, out, inputs=[pose_file])
    if pose.template and _template(copy.stage) and pose.template != _template(copy.stage):
        raise UsdrigError(f"{pose_file}: a {pose.template} pose cannot go on a {_template(copy.stage)} rig "
                          f"({shot_file})")
    chosen = select({pv.control: pv.part for pv in pose.values}, parts, control_names, str(pose_file))
    sizes = part_sizes(copy.stage, str(shot_file))
    missing = []
    for pv in pose.values:
        if pv.control not in chosen:
            continue
        size = copy.takes(pv.control, pv.attr)  # a rotation: through the control's rotate op in this shot
        if size is None:
            missing.append(f"{pv.control}.{pv.attr}")
            continue
        where = f"{pose_file}:{pv.path.AppendProperty(pv.attr)}"
        if len(pv.value) != size:
            raise UsdrigError(f"{where}: {len(pv.value)} value(s), but {pv.control}.{pv.attr} of {shot_file} "
                              f"takes {size}")
        if only_changed and _is_rest(pv.value, _rest_of(copy.controls[pv.control], pv.attr, size)):
            continue
        value = pv.value
        if pv.attr.startswith("xformOp:translate"):  # scaled to the target's proportions: check again
            ratio = _ratio(pose.sizes, sizes, pv.part)
            value = numbers_of([v * ratio for v in value], where, limit=MAX_VALUE)
        copy.set(pv.control, pv.attr, value, time)
    copy.save()
    return missing


def _rest_of(prim: Usd.Prim, attr: str, size: int) -> tuple:
    """A channel's rest value; a rotation the shot turns through another op rests at zero."""
    return next((ch.rest for ch in channels(prim) if ch.attr == attr), (0.0,) * size)


def _ratio(source: dict[str, float], target: dict[str, float], part: str) -> float:
    if source.get(part, 0.0) > 0.0 and target.get(part, 0.0) > 0.0:
        return target[part] / source[part]
    total_s, total_t = sum(source.values()), sum(target.values())
    return total_t / total_s if total_s > 0 and total_t > 0 else 1.0


def mirror_value(attr: str, value: tuple, side: str, sign: float) -> tuple:
    """Centre controls reflect (translate x, rotate y and z change sign); L/R values carry
    over unchanged, because right-side controls are reflections of the left ones."""
    if side != "C":
        return value
    if attr.startswith("xformOp:translate"):
        return (-value[0], value[1], value[2])
    if attr.startswith("xformOp:rotate"):
        return (value[0], -value[1], -value[2])
    return tuple(sign * v for v in value)


def mirror(pose_file: str | os.PathLike, out: str | os.PathLike | None = None) -> int:
    """Swap L and R and reflect the centre; mirroring twice gives the pose back, byte for byte.

    The mirrored layer is the pose layer with every prim renamed to its partner's, in the
    same order, and each value mirrored: metadata, customData (the mirror signs) and
    documentation carry over, and the part sizes swap sides with their parts. Without `out`
    the pose file is mirrored in place (through a symbolic link, the file it points to); an
    `out` that is the pose file, by any path or link, is refused."""
    pose_path = Path(pose_file)
    pose = read(pose_file)
    source = Sdf.Layer.FindOrOpen(str(pose_path))  # read() above opened it safely
    layer = new_layer(out or pose_path)
    _copy_info(source.pseudoRoot, layer.pseudoRoot)
    layer.customLayerData = _mirrored_layer_data(source.customLayerData)
    values = {pv.path.AppendProperty(pv.attr): pv for pv in pose.values}
    stack = list(reversed(source.rootPrims))  # depth first, in namespace order: parents first
    while stack:
        spec = stack.pop()
        target = layer.GetPrimAtPath(_mirrored_path(spec.path)) or \
            Sdf.CreatePrimInLayer(layer, _mirrored_path(spec.path))
        _copy_info(spec, target)
        for prop in spec.properties:
            Sdf.CopySpec(source, prop.path, layer, target.path.AppendProperty(prop.name))
            pv = values.get(prop.path)
            if pv is not None:
                attr = layer.GetAttributeAtPath(target.path.AppendProperty(prop.name))
                side = pv.control[-1] if pv.control[-2:] in ("_L", "_R", "_C") else "C"
                value = mirror_value(pv.attr, pv.value, side, pv.sign)
                attr.default = type(prop.default)(*value) if not isinstance(prop.default, (int, float)) \
                    else float(value[0])
        stack.extend(reversed(spec.nameChildren))
    with AtomicWriter(protected=[] if out is None else [str(pose_path)]) as writer:
        writer.add_layer(out or pose_path, layer)
    return len(pose.values)


def _mirrored_path(path: Sdf.Path) -> Sdf.Path:
    return Sdf.Path("/" + "/".join(naming.mirror_name(e) for e in path.pathString.strip("/").split("/")))


def _copy_info(source: Sdf.Spec, target: Sdf.Spec) -> None:
    """Every metadata field of a spec (its children and properties aside)."""
    for key in source.ListInfoKeys():
        target.SetInfo(key, source.GetInfo(key))


def _mirrored_layer_data(data: dict) -> dict:
    """customLayerData with the part sizes under their mirrored parts (a character built
    with --keep-asymmetry has different sides); everything else as it was."""
    data = dict(data)
    usdrig = dict(data.get("usdrig", {}))
    if isinstance(usdrig.get("sizes"), dict):
        usdrig["sizes"] = {naming.mirror_name(k): v for k, v in usdrig["sizes"].items()}
        data["usdrig"] = usdrig
    return data
