"""Keys between a usdrig Blender rig and USD values (pure bpy; run as a file, no pxr).

The rig's text block 'usdrig.json' (written by bpy_build.py) maps every control channel to
its Blender property and the conversion between the two frames: a translate channel is
t * M in Blender (M the diagonal of the USD frame over the bone's rest), a rotate channel
is in radians with the signs (x, -y, -z) where M reflects, scales and custom attributes
are the same numbers. Keys JSON (USD values, one entry per frame):

    {"frames": [1, 2, ...], "controls": {"ik_foot_L": {"xformOp:translate": [[x, y, z], ...],
                                                        "usdrig:attr:roll": [[v], ...]}}}

    python bpy_keys.py -- apply RIG.blend KEYS.json OUT.blend   # key the rig (linear keys)
    python bpy_keys.py -- export RIG.blend KEYS.json [--per-key] # what the animator keyed
    python bpy_keys.py -- pose RIG.blend POSE.json               # every bone's head and matrix per frame
"""
from __future__ import annotations

import json
import math
import sys

import bpy
from mathutils import Matrix, Vector


def rig_object():
    for ob in bpy.data.objects:
        if ob.type == "ARMATURE" and "usdrig" in ob.data:
            return ob
    raise SystemExit("usdrig: error: no usdrig rig in this file (an armature built by `usdrig blender`)")


def mapping(ob) -> dict:
    return json.loads(bpy.data.texts[ob.data["usdrig"]].as_string())


def _signs(ch) -> list[float]:
    if ch["kind"] == "rotate" and ch["m"][0] < 0:
        return [1.0, -1.0, -1.0]
    return [1.0, 1.0, 1.0]


def to_blender(ch, value: list[float]) -> list[float]:
    if ch["kind"] == "translate" and ch["rna"] == "location":
        if "n" in ch:  # into turned axes: l = t N (row vector)
            return list(Vector(value) @ Matrix(ch["n"]))
        return [v * m for v, m in zip(value, ch["m"])]
    if ch["kind"] == "rotate":
        return [math.radians(v) * s for v, s in zip(value, _signs(ch))]
    return list(value)


def to_usd(ch, value: list[float]) -> list[float]:
    if ch["kind"] == "translate" and ch["rna"] == "location":
        if "n" in ch:
            return list(Vector(value) @ Matrix(ch["n"]).inverted())
        return [v / m for v, m in zip(value, ch["m"])]
    if ch["kind"] == "rotate":
        return [math.degrees(v) * s for v, s in zip(value, _signs(ch))]
    return list(value)


def _path(name: str, ch) -> str:
    rna = ch["rna"]
    return f'pose.bones["{name}"]{rna}' if rna.startswith("[") else f'pose.bones["{name}"].{rna}'


def apply_keys(ob, keys: dict) -> None:
    """Linear keys at every listed frame, in an action of its own."""
    info = mapping(ob)["controls"]
    action = bpy.data.actions.new("usdrig_shot")
    ob.animation_data_create()
    ob.animation_data.action = action
    frames = keys["frames"]
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = int(min(frames)), int(max(frames))
    for name, channels in keys["controls"].items():
        pb = ob.pose.bones[name]
        for ch in info[name]["channels"]:
            values = channels.get(ch["attr"])
            if values is None:
                continue
            converted = [to_blender(ch, v) for v in values]
            size = len(converted[0])
            path = _path(name, ch)
            for c in range(size):
                fc = _fcurve(ob, action, path, c if (size > 1 or ch["kind"] != "attr") else 0, name)
                fc.keyframe_points.add(len(frames))
                co = []
                for f, v in zip(frames, converted):
                    co += [float(f), v[c]]
                fc.keyframe_points.foreach_set("co", co)
                fc.keyframe_points.foreach_set("interpolation", [1] * len(frames))  # LINEAR
                fc.update()
        del pb


def _fcurve(ob, action, path, index, group):
    """An F-curve of the action (Blender 5 keeps them in the action's layered channelbag)."""
    if hasattr(action, "fcurve_ensure_for_datablock"):
        return action.fcurve_ensure_for_datablock(ob, path, index=index, group_name=group)
    return action.fcurves.new(path, index=index, action_group=group)


def keyed_channels(ob):
    """(control, channel info, path) for every control channel that has an F-curve."""
    info = mapping(ob)["controls"]
    animation = ob.animation_data
    action = animation.action if animation else None
    curves = {}
    if action is not None:
        for fc in _action_fcurves(ob, action):
            curves.setdefault(fc.data_path, []).append(fc)
    for name, control in sorted(info.items()):
        for ch in control["channels"]:
            path = _path(name, ch)
            if path in curves:
                yield name, ch, path, curves[path]


def _action_fcurves(ob, action):
    slot = getattr(ob.animation_data, "action_slot", None)
    if hasattr(action, "layers") and action.layers:
        for layer in action.layers:
            for strip in layer.strips:
                bag = strip.channelbag(slot) if slot is not None else None
                if bag is not None:
                    yield from bag.fcurves
        return
    yield from getattr(action, "fcurves", [])


def export_keys(ob, per_key: bool = False) -> dict:
    """The keyed channels' values in USD terms: at every frame of the scene range (what the
    F-curves give there, whatever their interpolation), or only at the keyed frames."""
    scene = bpy.context.scene
    channels = list(keyed_channels(ob))
    if per_key:
        frames = sorted({round(k.co[0]) for *_, curves in channels for fc in curves for k in fc.keyframe_points})
    else:
        frames = list(range(scene.frame_start, scene.frame_end + 1))
    out = {"frames": frames, "fps": scene.render.fps / scene.render.fps_base, "controls": {}}
    for name, ch, path, curves in channels:
        pb = ob.pose.bones[name]
        values = []
        for f in frames:
            if ch["kind"] == "attr":
                v = [curves[0].evaluate(f)]
            else:
                current = list(_read(pb, ch))
                for fc in curves:
                    current[fc.array_index] = fc.evaluate(f)
                v = current
            values.append(to_usd(ch, v))
        out["controls"].setdefault(name, {})[ch["attr"]] = values
    return out


def _read(pb, ch):
    rna = ch["rna"]
    if rna.startswith("["):
        value = pb[rna[2:-2]]
        return list(value) if hasattr(value, "__len__") else [value]
    return list(getattr(pb, rna))


def pose(ob, frames) -> dict:
    """Every bone's armature-space head and matrix at each frame."""
    scene = bpy.context.scene
    out = {"frames": list(frames), "bones": {}, "matrices": {}}
    names = [b.name for b in ob.pose.bones]
    heads = {n: [] for n in names}
    matrices = {n: [] for n in names}
    for f in frames:
        scene.frame_set(int(f))
        for pb in ob.pose.bones:
            heads[pb.name].append(list(pb.head))
            matrices[pb.name].append([list(r) for r in pb.matrix])
    out["bones"], out["matrices"] = heads, matrices
    out["objectMatrix"] = [list(r) for r in ob.matrix_world]
    return out


def inspect(ob) -> dict:
    """What a test checks without pxr: bones, custom properties with their UI data, drivers
    (and whether each is a simple expression), constraints, the picker's rows."""
    props = {}
    for pb in ob.pose.bones:
        for key in pb.keys():
            ui = pb.id_properties_ui(key).as_dict()
            props.setdefault(pb.name, {})[key] = {"value": pb[key] if not hasattr(pb[key], "__len__") else
                                                  list(pb[key]), "min": ui.get("min"), "max": ui.get("max"),
                                                  "soft_min": ui.get("soft_min"), "soft_max": ui.get("soft_max"),
                                                  "default": ui.get("default"), "description": ui.get("description")}
    drivers = [{"path": fc.data_path, "index": fc.array_index, "expression": fc.driver.expression,
                "simple": fc.driver.is_simple_expression, "valid": fc.driver.is_valid}
               for fc in ob.animation_data.drivers] if ob.animation_data else []
    shapes = {pb.name: pb.custom_shape.name for pb in ob.pose.bones if pb.custom_shape}
    colors = {b.name: list(b.color.custom.normal) for b in ob.data.bones if b.color.palette == "CUSTOM"}
    return {"bones": {b.name: {"parent": b.parent.name if b.parent else None, "deform": b.use_deform,
                               "head": list(b.head_local), "tail": list(b.tail_local),
                               "collections": [c.name for c in b.collections]} for b in ob.data.bones},
            "rotation_modes": {pb.name: pb.rotation_mode for pb in ob.pose.bones},
            "locks": {pb.name: [list(pb.lock_location), list(pb.lock_rotation), list(pb.lock_scale)]
                      for pb in ob.pose.bones},
            "props": props, "drivers": drivers, "shapes": shapes, "colors": colors,
            "constraints": sum(len(pb.constraints) for pb in ob.pose.bones),
            "addons": sorted(bpy.context.preferences.addons.keys()),
            "scripts_auto_execute": bpy.context.preferences.filepaths.use_scripts_auto_execute}


def main(argv: list[str]) -> None:
    args = argv[argv.index("--") + 1:] if "--" in argv else argv[1:]
    command, blend = args[0], args[1]
    bpy.ops.wm.open_mainfile(filepath=blend)
    ob = rig_object()
    if command == "apply":
        with open(args[2], encoding="utf-8") as f:
            apply_keys(ob, json.load(f))
        bpy.ops.wm.save_as_mainfile(filepath=args[3], compress=False)
    elif command == "export":
        with open(args[2], "w", encoding="utf-8") as f:
            json.dump(export_keys(ob, per_key="--per-key" in args), f)
    elif command == "pose":
        scene = bpy.context.scene
        frames = range(scene.frame_start, scene.frame_end + 1)
        with open(args[2], "w", encoding="utf-8") as f:
            json.dump(pose(ob, frames), f)
    elif command == "inspect":
        with open(args[2], "w", encoding="utf-8") as f:
            json.dump(inspect(ob), f)
    else:
        raise SystemExit(f"usdrig: error: unknown command {command}")


if __name__ == "__main__":
    main(sys.argv)
