"""Shots between USD and Blender: a shot's control values as keys JSON (for bpy_keys.py
to key a Blender rig with), and keys exported from Blender written as a USD shot layer.

The shot layer sublayers the rig and holds time samples on exactly the ops and attributes
that `usdrig eval` and `bake` read: each control's channels (`usdrig:control:channels`),
at the control's prim path, in the attribute's own value type.
"""
from __future__ import annotations

import json
import os
from pathlib import Path

from pxr import Usd

from ..errors import UsdrigError
from ..layers import AtomicWriter, apply_metadata, new_layer, open_stage, refuse_overwrite, stage_metadata
from ..shot import channel_size, channels, controls, relative_asset, typed_value, value_at


def keys_from_shot(file: str | os.PathLike, frames) -> dict:
    """Every control channel's value at each frame (USD values), as keys JSON."""
    stage = open_stage(file)
    out = {"frames": [float(f) for f in frames], "controls": {}}
    for name, prim in controls(stage).items():
        entry = {}
        for ch in channels(prim):
            attr = prim.GetAttribute(ch.attr)
            entry[ch.attr] = [list(value_at(attr, f) or ch.rest) for f in frames]
        out["controls"][name] = entry
    return out


def write_shot(keys: dict, rig: str | os.PathLike, out: str | os.PathLike) -> int:
    """A shot layer over `rig` with the keys' time samples; returns how many channels it keys."""
    rig_stage = open_stage(rig)
    refuse_overwrite(out, [l.realPath for l in rig_stage.GetLayerStack(includeSessionLayers=False) if l.realPath])
    prims = controls(rig_stage)
    frames = [float(f) for f in keys.get("frames", [])]
    layer = new_layer(out)
    layer.subLayerPaths.append(relative_asset(rig_stage.GetRootLayer().realPath, Path(out)))
    apply_metadata(layer, stage_metadata(rig_stage))
    if frames:
        layer.startTimeCode, layer.endTimeCode = min(frames), max(frames)
    if rig_stage.GetDefaultPrim():
        layer.defaultPrim = rig_stage.GetDefaultPrim().GetName()
    stage = Usd.Stage.Open(layer)
    count = 0
    for name in sorted(keys.get("controls", {})):
        prim = prims.get(name)
        if prim is None:
            raise UsdrigError(f"{out}: keys name control '{name}', which {rig} lacks")
        known = {ch.attr for ch in channels(prim)}
        for attr_name, values in sorted(keys["controls"][name].items()):
            if attr_name not in known:
                raise UsdrigError(f"{out}: {name} has no channel {attr_name} in {rig}")
            if len(values) != len(frames):
                raise UsdrigError(f"{out}: {name}.{attr_name} has {len(values)} values for {len(frames)} frames")
            source = prim.GetAttribute(attr_name)
            over = stage.OverridePrim(prim.GetPath())
            attr = over.GetAttribute(attr_name) or over.CreateAttribute(attr_name, source.GetTypeName(),
                                                                        custom=source.IsCustom())
            size = channel_size(source)
            for f, v in zip(frames, values):
                if len(v) < size:
                    raise UsdrigError(f"{out}: {name}.{attr_name} needs {size} numbers a frame")
                attr.Set(typed_value(source, v), Usd.TimeCode(f))
            count += 1
    with AtomicWriter(protected=[rig_stage.GetRootLayer().realPath]) as writer:
        writer.add_layer(out, layer)
    return count


def read_keys(file: str | os.PathLike) -> dict:
    try:
        with open(file, encoding="utf-8") as f:
            keys = json.load(f)
    except FileNotFoundError:
        raise UsdrigError(f"{file}: file not found") from None
    except (OSError, ValueError) as exc:
        raise UsdrigError(f"{file}: not a keys JSON file ({exc})") from None
    if not isinstance(keys, dict) or not isinstance(keys.get("controls"), dict):
        raise UsdrigError(f"{file}: not a keys JSON file (no 'controls')")
    return keys

