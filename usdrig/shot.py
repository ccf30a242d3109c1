"""Shots: the animator's layer over a rig. Reading control channels, writing values back.

A shot is a layer that sublayers rig.usda (directly or through other layers) and holds
opinions on control prims: time samples on their xformOps and custom attributes. Commands
that change control values (pose apply, match) write a copy of the shot's root layer with
the new samples merged in, so the shot's other animation is kept, and never touch the input.
"""
from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pxr import Gf, Sdf, Usd, UsdGeom, UsdUtils

from . import schema, shot_typos
from .errors import UsdrigError
from .layers import AtomicWriter, apply_metadata, new_layer, open_stage, refuse_overwrite, stage_metadata
from .rotations import convert_rotation, rotation_channel, rotation_kind, rotation_size


@dataclass(frozen=True)
class Channel:
    """One animatable value of a control: an xformOp attribute or a custom attribute."""

    control: str  # control prim name (unique in a rig)
    attr: str  # attribute name
    rest: tuple  # the value at rest (zero, or one for scale, or the attribute's rig default)


def controls(stage: Usd.Stage) -> dict[str, Usd.Prim]:
    """Control prims by name (control names are unique in a rig)."""
    return {p.GetName(): p for p in stage.Traverse() if schema.has_api(p, schema.CONTROL_API)}


def channels(prim: Usd.Prim) -> list[Channel]:
    out = []
    for name in prim.GetAttribute(schema.CONTROL_CHANNELS).Get() or []:
        attr = prim.GetAttribute(str(name))
        if not attr:
            continue
        if str(name).startswith("xformOp:scale"):
            rest = (1.0, 1.0, 1.0)
        elif str(name).startswith("xformOp:"):
            rest = (0.0, 0.0, 0.0)
        else:
            rest = (_rig_default(attr),)
        out.append(Channel(prim.GetName(), str(name), rest))
    return out


def _rig_default(attr: Usd.Attribute) -> float:
    """An attribute's rest value: the weakest default (the rig's), not the shot's."""
    stack = attr.GetPropertyStack(Usd.TimeCode.Default())
    for spec in reversed(stack):
        if spec.HasDefaultValue():
            return float(spec.default)
    return 0.0


def value_at(attr: Usd.Attribute, time: float) -> tuple:
    """The value as numbers (a quaternion as x, y, z, w)."""
    v = attr.Get(time)
    if v is None:
        return ()
    if isinstance(v, (int, float)):
        return (float(v),)
    if isinstance(v, _QUATERNION_TYPES):
        return (*map(float, v.GetImaginary()), float(v.GetReal()))
    return tuple(float(c) for c in v)


def channel_value(prim: Usd.Prim, name: str, time: float, file: str = "<shot>") -> tuple:
    """A control channel's value at a time, in the form its declared name gives (a shot may
    rotate the control through another rotate op: its rotation is converted)."""
    kind = rotation_kind(name)
    op = rotate_op(prim, file) if kind is not None else None
    if op is None or op.GetName() == name:
        return value_at(prim.GetAttribute(name), time)
    return convert_rotation(op.GetName(), value_at(op.GetAttr(), time), name)


# the value types of control channels: how many numbers each holds, and its Python type
CHANNEL_TYPES = {Sdf.ValueTypeNames.Float: (1, float), Sdf.ValueTypeNames.Double: (1, float),
                 Sdf.ValueTypeNames.Float3: (3, Gf.Vec3f), Sdf.ValueTypeNames.Double3: (3, Gf.Vec3d)}
# orient ops' types (Gf's constructors take the real part first; values here are x, y, z, w)
QUATERNION_TYPES = {Sdf.ValueTypeNames.Quatf: Gf.Quatf, Sdf.ValueTypeNames.Quatd: Gf.Quatd,
                    Sdf.ValueTypeNames.Quath: Gf.Quath}
_QUATERNION_TYPES = tuple(QUATERNION_TYPES.values())


def channel_size(attr: Usd.Attribute) -> int:
    """How many numbers the attribute's value holds (1 or 3, 4 for an orient)."""
    if attr.GetTypeName() in QUATERNION_TYPES:
        return 4
    entry = CHANNEL_TYPES.get(attr.GetTypeName())
    if entry is None:
        raise UsdrigError(f"{attr.GetPath()}: cannot write a value of type {attr.GetTypeName()}")
    return entry[0]


def typed_value(attr: Usd.Attribute, values) -> object:
    """A Python tuple -> the attribute's own value type."""
    size = channel_size(attr)
    if size == 4:
        x, y, z, w = map(float, values[:4])
        return QUATERNION_TYPES[attr.GetTypeName()](w, x, y, z)
    return CHANNEL_TYPES[attr.GetTypeName()][1](*map(float, values[:size]))


class ShotCopy:
    """A copy of a shot's root layer, opened as a stage, to write values into."""

    def __init__(self, shot_file: str | os.PathLike, out_file: str | os.PathLike, inputs=()):
        """`inputs`: other files the command reads (a pose), which the output must not replace either."""
        self.shot_file, self.out = Path(shot_file), Path(out_file)
        source = open_stage(shot_file)
        shot_typos.refuse(source, str(shot_file))  # values written beside a misspelt name would be lost
        self.inputs = [l.realPath for l in source.GetLayerStack(includeSessionLayers=False) if l.realPath]
        self.inputs += [str(Path(p).resolve()) for p in inputs]
        refuse_overwrite(self.out, self.inputs)  # before any work, not after it
        root = source.GetRootLayer()
        self.layer = new_layer(self.out)
        self.layer.TransferContent(root)
        rebase_assets(self.layer, root, self.out)
        apply_metadata(self.layer, stage_metadata(source))  # explicit, as the rig has them
        self.stage = Usd.Stage.Open(self.layer)
        self.controls = controls(self.stage)

    def set(self, control: str, attr: str, value, time: float) -> None:
        """Set a channel at a time; a rotation goes through the rotate op the control
        carries in this shot (converted when `attr` names another rotate op)."""
        prim = self.controls[control]
        if rotation_kind(attr) is not None:
            op = rotate_op(prim, str(self.shot_file))
            if op is not None and op.GetName() != attr:
                value, attr = convert_rotation(attr, value, op.GetName()), op.GetName()
        a = prim.GetAttribute(attr)
        a.Set(typed_value(a, value), Usd.TimeCode(time))

    def takes(self, control: str, attr: str) -> int | None:
        """How many numbers set() takes for the channel (a rotation: as many as `attr`'s
        op holds, whatever op the control rotates through); None: the control lacks it."""
        prim = self.controls.get(control)
        if prim is None:
            return None
        if rotation_kind(attr) is not None and rotate_op(prim, str(self.shot_file)) is not None:
            return rotation_size(attr)
        found = prim.GetAttribute(attr)
        return channel_size(found) if found else None

    def save(self) -> None:
        with AtomicWriter(protected=self.inputs) as writer:
            writer.add_layer(self.out, self.layer)


def rebase_assets(layer: Sdf.Layer, source: Sdf.Layer, out: Path) -> None:
    """Relative asset paths copied from `source` (sublayers, references, payloads, asset
    values) rewritten to resolve the same from the folder of `out`."""
    def rebase(asset: str) -> str:
        if not asset or os.path.isabs(asset) or ":" in asset:
            return asset  # absolute or resolver-specific: unchanged
        anchored = source.ComputeAbsolutePath(asset)
        return relative_asset(anchored, out) if os.path.exists(anchored) else asset

    UsdUtils.ModifyAssetPaths(layer, rebase)


def relative_asset(path: str, out: Path) -> str:
    """An asset path to `path` from the folder of the layer `out`: './x.usda', '../a/x.usda'."""
    rel = Path(os.path.relpath(path, out.resolve().parent)).as_posix()
    return rel if rel.startswith("..") else f"./{rel}"


def rotate_axes(prim: Usd.Prim) -> np.ndarray:
    """The rotation (3x3 rows) of the frame a control's rotate channel turns in, relative to
    its rest frame: its fixed `xformOp:orient:axes` (a world-aligned IK goal turning about
    its joint's axes), identity without one. Its local rotation is inverse(A) R A, so a
    wanted local rotation L is keyed as R = A L inverse(A)."""
    for op in UsdGeom.Xformable(prim).GetOrderedXformOps():
        if op.GetOpType() == UsdGeom.XformOp.TypeOrient and op.GetName() == "xformOp:orient:axes" \
                and not op.IsInverseOp():
            return np.array(op.GetOpTransform(Usd.TimeCode.Default()), float)[:3, :3]
    return np.eye(3)


def rotate_op(prim: Usd.Prim, file: str = "<shot>") -> UsdGeom.XformOp | None:
    """The op a control rotates through in this shot, by the evaluator's rule
    (rotations.rotation_channel): its one rotate op without a suffix, of any type; None for
    a control that does not rotate. A control with two, or an inverted one, is refused."""
    return rotation_channel(prim, [str(c) for c in prim.GetAttribute(schema.CONTROL_CHANNELS).Get() or []], file)

