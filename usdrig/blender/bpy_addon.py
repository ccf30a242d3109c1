"""usdrig's Blender add-on: File > Import > usdrig rig, File > Export > usdrig shot, and the
picker (a sidebar panel laid out like the character).

Shipped by `usdrig blender --addon -o usdrig_blender.zip` as the package usdrig_blender
(this file is its __init__.py, beside bpy_keys.py). Pure bpy: importing a rig and exporting
a shot run the usdrig command (its path in the add-on's preferences) as a subprocess,
which reads and writes USD with pxr in its own process. A rig built by usdrig plays
without this add-on: its constraints and drivers are Blender's own.
"""
from __future__ import annotations

import json
import os
import subprocess
import tempfile

import bpy
from bpy.props import StringProperty
from bpy_extras.io_utils import ExportHelper, ImportHelper
from mathutils import Matrix

from . import bpy_keys

bl_info = {
    "name": "usdrig",
    "author": "usdrig",
    "version": (0, 1, 0),
    "blender": (5, 0, 0),
    "location": "File > Import/Export, View3D > Sidebar > usdrig",
    "description": "usdrig rigs from USD: import, animate with the picker, export shots to USD",
    "category": "Rigging",
}

PICKER_ROWS = 14


class UsdrigPreferences(bpy.types.AddonPreferences):
    bl_idname = __package__

    usdrig: StringProperty(name="usdrig command", default="usdrig",
                           description="The usdrig executable (its Python has usd-core)")

    def draw(self, context):
        self.layout.prop(self, "usdrig")


def _usdrig() -> str:
    prefs = bpy.context.preferences.addons.get(__package__)
    return prefs.preferences.usdrig if prefs else "usdrig"


def _run(args) -> None:
    done = subprocess.run([_usdrig(), *args], capture_output=True, text=True)
    if done.returncode != 0:
        raise RuntimeError((done.stderr or done.stdout).strip().splitlines()[-1])


class IMPORT_OT_usdrig_rig(bpy.types.Operator, ImportHelper):
    """Build the live rig of a usdrig USD rig and add it to this scene"""

    bl_idname = "import_scene.usdrig_rig"
    bl_label = "Import usdrig rig"
    filter_glob: StringProperty(default="*.usda;*.usdc;*.usd", options={"HIDDEN"})

    def execute(self, context):
        with tempfile.TemporaryDirectory() as tmp:
            blend = os.path.join(tmp, "rig.blend")
            try:
                _run(["blender", self.filepath, "-o", blend])
            except (OSError, RuntimeError) as exc:
                self.report({"ERROR"}, str(exc))
                return {"CANCELLED"}
            with bpy.data.libraries.load(blend, link=False) as (source, target):
                target.objects = list(source.objects)
                target.texts = list(source.texts)
        for ob in target.objects:
            if ob is not None:
                context.scene.collection.objects.link(ob) if ob.type == "ARMATURE" else None
        return {"FINISHED"}


class EXPORT_OT_usdrig_shot(bpy.types.Operator, ExportHelper):
    """Write the animation of the active usdrig rig as a USD shot layer over its rig"""

    bl_idname = "export_scene.usdrig_shot"
    bl_label = "Export usdrig shot"
    filename_ext = ".usda"
    rig: StringProperty(name="USD rig", subtype="FILE_PATH", description="The rig.usda the shot sublayers")

    def execute(self, context):
        ob = context.active_object
        if ob is None or ob.type != "ARMATURE" or "usdrig" not in ob.data:
            self.report({"ERROR"}, "select a usdrig rig")
            return {"CANCELLED"}
        rig = self.rig or bpy_keys.mapping(ob).get("source", "")
        with tempfile.TemporaryDirectory() as tmp:
            keys = os.path.join(tmp, "keys.json")
            with open(keys, "w", encoding="utf-8") as f:
                json.dump(bpy_keys.export_keys(ob), f)
            try:
                _run(["blender", rig, "--import-keys", keys, "-o", self.filepath])
            except (OSError, RuntimeError) as exc:
                self.report({"ERROR"}, str(exc))
                return {"CANCELLED"}
        return {"FINISHED"}


def _rig(context):
    ob = context.active_object
    if ob is not None and ob.type == "ARMATURE" and "usdrig" in ob.data:
        return ob
    return None


class USDRIG_OT_select(bpy.types.Operator):
    """Select this control"""

    bl_idname = "usdrig.select"
    bl_label = "Select control"
    bl_options = {"REGISTER", "UNDO"}
    bone: StringProperty()

    def execute(self, context):
        ob = _rig(context)
        if ob is None:
            return {"CANCELLED"}
        for b in ob.data.bones:
            b.select = False
        bone = ob.data.bones[self.bone]
        bone.select = True
        ob.data.bones.active = bone
        return {"FINISHED"}


class USDRIG_OT_switch(bpy.types.Operator):
    """Set a space or switch attribute without a pop: the control keeps its world transform"""

    bl_idname = "usdrig.switch"
    bl_label = "Switch without pop"
    bl_options = {"REGISTER", "UNDO"}
    bone: StringProperty()
    prop: StringProperty()
    value: bpy.props.FloatProperty()

    def execute(self, context):
        ob = _rig(context)
        if ob is None:
            return {"CANCELLED"}
        pb = ob.pose.bones[self.bone]
        held = pb.matrix.copy()
        pb[self.prop] = self.value
        context.view_layer.update()
        pb.matrix = held
        return {"FINISHED"}


class USDRIG_OT_match(bpy.types.Operator):
    """Pose the part's other controls (FK from IK, IK from FK) so the limb stays, then flip ikFk"""

    bl_idname = "usdrig.match"
    bl_label = "Match"
    bl_options = {"REGISTER", "UNDO"}
    part: StringProperty()
    to: StringProperty()  # 'fk' or 'ik'

    def execute(self, context):
        ob = _rig(context)
        info = bpy_keys.mapping(ob)
        part = info["parts"].get(self.part)
        if not part or not part.get("settings"):
            return {"CANCELLED"}
        joints = part["joints"]
        held = {j: ob.pose.bones[j].matrix.copy() for j in joints}
        settings = ob.pose.bones[part["settings"]]
        settings["ikFk"] = 1.0 if self.to == "ik" else 0.0
        controls = part["fk"] if self.to == "fk" else part["ik"]
        for _ in range(4):  # follow the joints down the chain: each control by the joint it drives
            for control, joint in controls:
                context.view_layer.update()
                pb, target = ob.pose.bones[control], ob.pose.bones[joint]
                delta = held[joint] @ target.matrix.inverted()
                if self.to == "ik":
                    moved = Matrix.Translation(held[joint].translation - target.matrix.translation)
                    pb.matrix = moved @ pb.matrix
                else:
                    rotation = delta.to_3x3().normalized().to_4x4()
                    head = pb.matrix.translation.copy()
                    m = rotation @ pb.matrix
                    m.translation = head
                    pb.matrix = m
        return {"FINISHED"}


class VIEW3D_PT_usdrig_picker(bpy.types.Panel):
    """The picker: one button per control, placed as on the character seen from the front"""

    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "usdrig"
    bl_label = "usdrig picker"

    @classmethod
    def poll(cls, context):
        return _rig(context) is not None

    def draw(self, context):
        ob = _rig(context)
        info = bpy_keys.mapping(ob)
        for row in picker_rows(info):
            line = self.layout.row(align=True)
            for name in row:
                if name is None:
                    line.label(text="")
                else:
                    line.operator("usdrig.select", text=name).bone = name
        active = context.active_pose_bone
        if active is not None and active.name in info["controls"]:
            box = self.layout.box()
            box.label(text=active.name)
            for key in active.keys():
                if key.startswith("_"):
                    continue
                box.prop(active, f'["{key}"]')
                if key.startswith("follow"):
                    row = box.row(align=True)
                    for value in (0.0, 1.0):
                        op = row.operator("usdrig.switch", text=f"{key} {value:g} (no pop)")
                        op.bone, op.prop, op.value = active.name, key, value
            part = info["parts"].get(info["controls"][active.name]["part"])
            if part and part.get("settings") and part.get("ik"):
                row = box.row(align=True)
                for to in ("fk", "ik"):
                    op = row.operator("usdrig.match", text=f"Match {to.upper()}")
                    op.part, op.to = info["controls"][active.name]["part"], to


def picker_rows(info, rows: int = PICKER_ROWS):
    """Controls in a grid as seen from the front: rows by height (top first), columns by the
    character's right to left, so the picker reads like the character facing you."""
    items = []
    for name, c in info["controls"].items():
        x, y = c["rest"][3][0], c["rest"][3][1]
        items.append((name, x, y))
    if not items:
        return []
    ys = [y for _, _, y in items]
    lo, hi = min(ys), max(ys)
    grid: dict[int, list] = {}
    for name, x, y in items:
        band = int((hi - y) / ((hi - lo) or 1.0) * (rows - 1) + 0.5)
        grid.setdefault(band, []).append((x, name))
    return [[name for _, name in sorted(grid[b])] for b in sorted(grid)]


def menu_import(self, context):
    self.layout.operator(IMPORT_OT_usdrig_rig.bl_idname, text="usdrig rig (.usda)")


def menu_export(self, context):
    self.layout.operator(EXPORT_OT_usdrig_shot.bl_idname, text="usdrig shot (.usda)")


CLASSES = (UsdrigPreferences, IMPORT_OT_usdrig_rig, EXPORT_OT_usdrig_shot, USDRIG_OT_select, USDRIG_OT_switch,
           USDRIG_OT_match, VIEW3D_PT_usdrig_picker)


def register():
    for cls in CLASSES:
        bpy.utils.register_class(cls)
    bpy.types.TOPBAR_MT_file_import.append(menu_import)
    bpy.types.TOPBAR_MT_file_export.append(menu_export)


def unregister():
    bpy.types.TOPBAR_MT_file_export.remove(menu_export)
    bpy.types.TOPBAR_MT_file_import.remove(menu_import)
    for cls in reversed(CLASSES):
        bpy.utils.unregister_class(cls)
