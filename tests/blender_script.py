"""Blender's side of the bind tests and benchmarks: run by Blender's own Python (the `bpy`
package in its own virtual environment), never imported next to pxr.

    python blender_script.py import CHARACTER.usda OUT.json
    python blender_script.py auto CHARACTER.usda OUT.json [--no-deform J1,J2,...] [--no-weights]

`import` imports a bound character with Blender's USD importer and writes, per mesh object,
its vertex count, how many vertices carry weight and the armatures its Armature modifiers
target (what a user of the file gets). `auto` imports it, drops the imported skinning (vertex groups, Armature modifiers)
and binds every mesh again with Blender's automatic weights (`parent_set(type=
'ARMATURE_AUTO')`, bone heat) on the same skeleton, bones named by `--no-deform` marked
non-deforming as usdrig's ends and tips are; it writes the operator's time and, unless
`--no-weights`, every vertex's weights by bone name. Blender keeps USD's point order, so
vertex i is point i of the mesh prim.
"""
from __future__ import annotations

import argparse
import contextlib
import json
import os
import sys
import tempfile
import time


@contextlib.contextmanager
def quiet():
    """Blender's C logging goes to fd 1 and 2: keep it out of the caller's output."""
    sys.stdout.flush()
    sys.stderr.flush()
    saved = [os.dup(1), os.dup(2)]
    with tempfile.TemporaryFile() as sink:
        os.dup2(sink.fileno(), 1)
        os.dup2(sink.fileno(), 2)
        try:
            yield
        finally:
            sys.stdout.flush()
            sys.stderr.flush()
            os.dup2(saved[0], 1)
            os.dup2(saved[1], 2)
            for fd in saved:
                os.close(fd)


def load(path: str):
    import bpy

    with quiet():
        bpy.ops.wm.read_factory_settings(use_empty=True)
        result = bpy.ops.wm.usd_import(filepath=os.path.abspath(path))
    if "FINISHED" not in result:
        raise SystemExit(f"blender: USD import of {path} returned {sorted(result)}")
    meshes = sorted((o for o in bpy.data.objects if o.type == "MESH"), key=lambda o: o.name)
    armatures = [o for o in bpy.data.objects if o.type == "ARMATURE"]
    return meshes, armatures


def weights_of(obj) -> list[dict[str, float]]:
    names = {g.index: g.name for g in obj.vertex_groups}
    return [{names[g.group]: round(g.weight, 6) for g in v.groups if g.weight > 0} for v in obj.data.vertices]


def auto(meshes, armature, no_deform: set[str]) -> float:
    import bpy

    for bone in armature.data.bones:
        bone.use_deform = bone.name not in no_deform
    for obj in meshes:
        for modifier in [m for m in obj.modifiers if m.type == "ARMATURE"]:
            obj.modifiers.remove(modifier)
        obj.vertex_groups.clear()
        world = obj.matrix_world.copy()
        obj.parent = None
        obj.matrix_world = world
    bpy.ops.object.select_all(action="DESELECT")
    for obj in meshes:
        obj.select_set(True)
    armature.select_set(True)
    bpy.context.view_layer.objects.active = armature
    start = time.perf_counter()
    with quiet():
        bpy.ops.object.parent_set(type="ARMATURE_AUTO")
    return time.perf_counter() - start


def main(argv=None) -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("mode", choices=["import", "auto"])
    parser.add_argument("file")
    parser.add_argument("out")
    parser.add_argument("--no-deform", default="")
    parser.add_argument("--no-weights", action="store_true")
    args = parser.parse_args(argv)
    import bpy

    meshes, armatures = load(args.file)
    report = {"blender": bpy.app.version_string, "armatures": [a.name for a in armatures], "meshes": []}
    if args.mode == "auto":
        if len(armatures) != 1:
            raise SystemExit(f"blender: {len(armatures)} armatures in {args.file}, not one")
        report["seconds"] = auto(meshes, armatures[0], set(filter(None, args.no_deform.split(","))))
    for obj in meshes:
        entry = {"name": obj.name, "vertices": len(obj.data.vertices),
                 "weighted": sum(1 for v in obj.data.vertices if any(g.weight > 0 for g in v.groups)),
                 "armature_modifiers": [m.object.name if m.object else None for m in obj.modifiers
                                        if m.type == "ARMATURE"]}
        if args.mode == "auto" and not args.no_weights:
            entry["weights"] = weights_of(obj)
        report["meshes"].append(entry)
    with open(args.out, "w") as f:
        json.dump(report, f)


if __name__ == "__main__":
    main()
