"""Blender rig costs, as ratios measured in the same run (python benchmarks/bench_blender.py):

- building the biped's Blender rig (usdrig/blender/bpy_build.py on the rig's description)
  beyond Blender's own start (the same interpreter importing bpy and saving an empty
  file): target < 3 s;
- one frame_set of the live biped, keyed on every control, against one frame_set of
  Rigify's generated human rig (bpy.ops.pose.rigify_generate on the human metarig), keyed
  on every control too, in the same Blender process, the two played in turn five times
  (best of each): target ratio <= 1.
"""
from __future__ import annotations

import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from _biped import default_biped  # noqa: E402

FRAMES = 48
PLAYBACK = """
import bpy, sys, time, math, random, addon_utils
def key_all(ob, names):
    random.seed(1)
    for f in (1, 24, 48):
        for n in names:
            pb = ob.pose.bones[n]
            if not all(pb.lock_rotation):
                pb.rotation_mode = pb.rotation_mode if pb.rotation_mode != 'QUATERNION' else 'XYZ'
                pb.rotation_euler = [random.uniform(-0.3, 0.3) for _ in range(3)]
                pb.keyframe_insert('rotation_euler', frame=f)
def play():
    scene = bpy.context.scene
    scene.frame_set(1)
    t = time.perf_counter()
    for f in range(1, %(frames)d + 1):
        scene.frame_set(f)
    return (time.perf_counter() - t) / %(frames)d
ours_file, rigify_file = sys.argv[-2], sys.argv[-1]
bpy.ops.wm.open_mainfile(filepath=ours_file)
ob = next(o for o in bpy.data.objects if o.type == 'ARMATURE')
key_all(ob, [b.name for b in ob.data.bones if not b.name.startswith('MCH') and not b.use_deform
             and b.collections and b.collections[0].is_visible])
bones = len(ob.data.bones)
bpy.ops.wm.save_as_mainfile(filepath=ours_file)
bpy.ops.wm.read_factory_settings(use_empty=True)
addon_utils.enable('rigify', default_set=True, persistent=True)
bpy.ops.object.armature_human_metarig_add()
bpy.ops.pose.rigify_generate()
rig = next(o for o in bpy.data.objects if o.type == 'ARMATURE' and o.name != 'metarig')
bpy.data.objects.remove(bpy.data.objects['metarig'])
key_all(rig, [b.name for b in rig.data.bones if not b.name.startswith(('MCH', 'ORG', 'DEF'))])
rigify_bones = len(rig.data.bones)
bpy.ops.wm.save_as_mainfile(filepath=rigify_file)
ours, rigify = [], []
for _ in range(5):  # interleaved, so that the machine's load weighs on both alike; best of five
    bpy.ops.wm.open_mainfile(filepath=ours_file)
    ours.append(play())
    bpy.ops.wm.open_mainfile(filepath=rigify_file)
    rigify.append(play())
print('RESULT', min(ours), min(rigify), bones, rigify_bones)
"""


def main() -> None:
    import usdrig  # noqa: F401
    from usdrig.blender.describe import describe
    from usdrig.blender.environment import bpy_python
    from usdrig.blender.run import HERE

    python = str(bpy_python())
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        rig = default_biped(folder)
        (folder / "rig.json").write_text(json.dumps(describe(rig)))
        empty = folder / "empty.py"
        empty.write_text("import bpy, sys\nbpy.ops.wm.read_factory_settings(use_empty=True)\n"
                         "bpy.ops.wm.save_as_mainfile(filepath=sys.argv[-1])\n")
        starts, builds = [], []
        for _ in range(3):  # interleaved, best of three
            t = time.perf_counter()
            subprocess.run([python, str(empty), str(folder / "empty.blend")], check=True, capture_output=True)
            starts.append(time.perf_counter() - t)
            t = time.perf_counter()
            subprocess.run([python, str(HERE / "bpy_build.py"), "--", str(folder / "rig.json"),
                            str(folder / "rig.blend")], check=True, capture_output=True)
            builds.append(time.perf_counter() - t)
        start, build = min(starts), min(builds)
        print(f"Blender start (bpy import, empty file saved): {start:.2f} s")
        print(f"biped rig built: {build:.2f} s, {build - start:.2f} s beyond Blender's start (target < 3 s)")
        script = folder / "play.py"
        script.write_text(PLAYBACK % {"frames": FRAMES})
        done = subprocess.run([python, str(script), str(folder / "rig.blend"), str(folder / "rigify.blend")],
                              capture_output=True, text=True)
        if done.returncode != 0:
            raise SystemExit(done.stderr[-3000:])
        line = next(l for l in done.stdout.splitlines() if l.startswith("RESULT"))
        _, ours, rigify, bones, rigify_bones = line.split()
        ours, rigify = float(ours), float(rigify)
        print(f"frame_set: usdrig biped {ours * 1e3:.2f} ms ({bones} bones), Rigify human {rigify * 1e3:.2f} ms "
              f"({rigify_bones} bones): ratio {ours / rigify:.2f} (target <= 1)")


if __name__ == "__main__":
    main()
