"""Run inside Blender's Python (bpy, never beside pxr): import a glTF with Blender's own
importer and print what it made as JSON, in glTF's space (+Y up).

    python blender_probe.py FILE.glb SAMPLES.json OUT.json

SAMPLES.json: {"clip name": [seconds, ...]}. OUT.json gets the armatures, the bones
(name, parent), each mesh's rest vertices and, per clip and second, every bone's world head
and every mesh's deformed vertices (the armature modifier evaluated by the depsgraph).
"""
import json
import sys

import bpy
import numpy as np


def to_gltf(points: np.ndarray) -> np.ndarray:
    """Blender's +Z up -> glTF's +Y up (the importer's conversion, inverted)."""
    return np.stack([points[:, 0], points[:, 2], -points[:, 1]], axis=1)


def world_vertices(obj, depsgraph) -> list:
    evaluated = obj.evaluated_get(depsgraph)
    mesh = evaluated.to_mesh()
    co = np.empty(len(mesh.vertices) * 3)
    mesh.vertices.foreach_get("co", co)
    matrix = np.array(evaluated.matrix_world)
    points = co.reshape(-1, 3) @ matrix[:3, :3].T + matrix[:3, 3]
    evaluated.to_mesh_clear()
    return to_gltf(points).tolist()


def main(glb: str, samples_file: str, out: str) -> None:
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.import_scene.gltf(filepath=glb)
    scene = bpy.context.scene
    armatures = [o for o in bpy.data.objects if o.type == "ARMATURE"]
    meshes = sorted((o for o in bpy.data.objects if o.type == "MESH" and o.find_armature() is not None),
                    key=lambda o: o.name)
    result = {"armatures": len(armatures), "fps": scene.render.fps, "samples": {},
              "actions": sorted(a.name for a in bpy.data.actions)}
    armature = armatures[0]
    result["bones"] = [[b.name, b.parent.name if b.parent else None] for b in armature.data.bones]
    rest = {}
    for obj in meshes:
        co = np.empty(len(obj.data.vertices) * 3)
        obj.data.vertices.foreach_get("co", co)
        matrix = np.array(obj.matrix_world)
        rest[obj.name] = to_gltf(co.reshape(-1, 3) @ matrix[:3, :3].T + matrix[:3, 3]).tolist()
    result["rest"] = rest
    data = armature.animation_data
    for track in list(data.nla_tracks) if data else []:
        data.nla_tracks.remove(track)
    with open(samples_file) as f:
        samples = json.load(f)
    for clip, seconds in samples.items():
        action = bpy.data.actions[clip]
        data.action = action
        if getattr(action, "slots", None):
            data.action_slot = action.slots[0]
        per_second = {}
        for second in seconds:
            frame = second * scene.render.fps  # the importer keys second s at frame s * fps
            scene.frame_set(int(np.floor(frame)), subframe=float(frame - np.floor(frame)))
            depsgraph = bpy.context.evaluated_depsgraph_get()
            matrix = np.array(armature.matrix_world)
            heads = {b.name: to_gltf((matrix[:3, :3] @ np.array(b.head) + matrix[:3, 3])[None])[0].tolist()
                     for b in armature.pose.bones}
            per_second[repr(second)] = {"heads": heads,
                                        "meshes": {obj.name: world_vertices(obj, depsgraph) for obj in meshes}}
        result["samples"][clip] = per_second
    with open(out, "w") as f:
        json.dump(result, f)


if __name__ == "__main__":
    main(*sys.argv[-3:])
