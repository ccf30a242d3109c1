"""The bad-input corpus: each case makes broken inputs in a folder and names the command.

Every case must end in a one-line error that names the file (and the prim, where there
is one), exit code 2, no traceback, no output, and inputs left byte-identical. The cases
are generated here (not checked in) from a default widget layer and rig, so they follow
the project as it changes.
"""
from __future__ import annotations

import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from pxr import Gf, Sdf, Usd, UsdGeom

from usdrig.layerstack import layers_of_build

LEG = "/Widgets/root_C/hips_C/thigh_L"
ARM = "/Widgets/root_C/hips_C/spine_01_C/spine_02_C/spine_03_C/chest_C/clavicle_L/upperarm_L"


@dataclass
class Case:
    name: str
    setup: Callable[[Path], None]  # makes the inputs in the folder
    args: Callable[[Path], list]  # the command line
    expect: tuple[str, ...]  # texts the error line must contain


def widgets(folder: Path, plan: str = "biped") -> None:
    from usdrig.widgets import init

    init(folder / "w.usda", plan)


def rig(folder: Path, plan: str = "biped") -> None:
    from usdrig.build import build

    widgets(folder, plan)
    build(folder / "w.usda", folder / "rig.usda")


def shot(folder: Path, plan: str = "biped", ranged: bool = True) -> None:
    rig(folder, plan)
    layer = Sdf.Layer.CreateNew(str(folder / "shot.usda"))
    layer.subLayerPaths.append("./rig.usda")
    if ranged:
        layer.startTimeCode, layer.endTimeCode = 1, 10
    layer.Save()


def user_spec(folder: Path, path: str, name: str = "w.usda") -> tuple[Sdf.Layer, Sdf.PrimSpec]:
    layer = Sdf.Layer.FindOrOpen(str(folder / name))
    return layer, Sdf.CreatePrimInLayer(layer, path)


def set_translate(folder: Path, path: str, value) -> None:
    layer, spec = user_spec(folder, path)
    attr = Sdf.AttributeSpec(spec, "xformOp:translate", Sdf.ValueTypeNames.Double3)
    attr.default = Gf.Vec3d(*value)
    layer.Save()


def set_widget_attr(folder: Path, path: str, attr: str, value, type_name=Sdf.ValueTypeNames.Token) -> None:
    layer, spec = user_spec(folder, path)
    a = Sdf.AttributeSpec(spec, attr, type_name, Sdf.VariabilityUniform)
    a.default = value
    layer.Save()


def deactivate(folder: Path, path: str) -> None:
    layer, spec = user_spec(folder, path)
    spec.active = False
    layer.Save()


def set_world(folder: Path, **positions) -> None:
    from usdrig.widgets import set_positions

    set_positions(folder / "w.usda", positions)


def write(folder: Path, name: str, data: bytes) -> None:
    (folder / name).write_bytes(data)


def edit_rig_stage(folder: Path, edit) -> None:
    """Author on the rig's operator layer (a broken rig, as a hand edit would make it)."""
    stage = Usd.Stage.Open(str(folder / "rig.usda"))
    stage.SetEditTarget(Sdf.Layer.FindOrOpen(str(layers_of_build(folder / "rig.usda")["operators"])))
    edit(stage)
    stage.GetEditTarget().GetLayer().Save()


def find(stage: Usd.Stage, name: str) -> Usd.Prim:
    return next(p for p in stage.Traverse() if p.GetName() == name)


def build_args(folder: Path) -> list:
    return ["build", folder / "w.usda", "-o", folder / "out.usda"]


def _shot_edit(folder: Path, edit) -> None:
    shot(folder)
    stage = Usd.Stage.Open(str(folder / "shot.usda"))
    edit(stage)
    stage.GetRootLayer().Save()


def _string_samples(stage):
    """The shot re-declares a rotate op as a string: samples of the wrong type."""
    prim = find(stage, "fk_forearm_L")
    spec = Sdf.CreatePrimInLayer(stage.GetRootLayer(), prim.GetPath())
    bad = Sdf.AttributeSpec(spec, "xformOp:rotateYZX", Sdf.ValueTypeNames.String)
    stage.GetRootLayer().SetTimeSample(bad.path, 1.0, "forty")
    stage.GetRootLayer().SetTimeSample(bad.path, 5.0, "fifty")


def _misspelt_control(stage):
    """`over "ik_hnd_L"` beside the real ik_hand_L: a prim no layer defines."""
    real = find(stage, "ik_hand_L").GetPath()
    typo = real.GetParentPath().GetParentPath().AppendChild("ik_hnd_L_offset").AppendChild("ik_hnd_L")
    stage.OverridePrim(typo).CreateAttribute("xformOp:translate", Sdf.ValueTypeNames.Double3).Set(Gf.Vec3d(0, 1, 0))


def _misspelt_attribute(stage):
    """`usdrig:attr:ikfk` for the rig's ikFk: an attribute the rig does not declare."""
    find(stage, "settings_arm_L").CreateAttribute("usdrig:attr:ikfk", Sdf.ValueTypeNames.Float).Set(1.0)


def _zero_scale(stage):
    """The shot scales the world control to zero from frame 5: a degenerate transform."""
    attr = find(stage, "ctl_world_C").GetAttribute("xformOp:scale")
    attr.Set(Gf.Vec3f(1, 1, 1), 1.0)
    attr.Set(Gf.Vec3f(0, 0, 0), 5.0)


def _uneven_scale(stage):
    """The shot squashes the world control along one axis."""
    find(stage, "ctl_world_C").GetAttribute("xformOp:scale").Set(Gf.Vec3f(1, 0.5, 1), 3.0)


def _negative_scale(stage):
    """The shot mirrors the character through its world control: a uniform negative scale."""
    find(stage, "ctl_world_C").GetAttribute("xformOp:scale").Set(Gf.Vec3f(-1, -1, -1))


def _rotate_ops(stage, name: str, ops) -> None:
    """The shot gives a control these rotate ops (op type, '!invert!'?) in its xformOpOrder,
    after its translate if it has one."""
    xformable = UsdGeom.Xformable(find(stage, name))
    kept = [op for op in xformable.GetOrderedXformOps() if op.GetOpType() == UsdGeom.XformOp.TypeTranslate]
    added = [xformable.AddXformOp(kind, UsdGeom.XformOp.PrecisionFloat, "", inverse) for kind, inverse in ops]
    xformable.SetXformOpOrder(kept + added)


def _two_rotate_ops(stage):
    """The shot adds a second rotate op beside the control's own: which one is animated?"""
    xformable = UsdGeom.Xformable(find(stage, "fk_hand_L"))
    xformable.SetXformOpOrder(xformable.GetOrderedXformOps() + [xformable.AddRotateXZYOp()])


def _driven_key_other_axis(stage):
    """The shot turns a finger's driven layer into a single-axis rotate about Y, which the
    curl keys (rotateX) cannot drive."""
    xformable = UsdGeom.Xformable(find(stage, "fk_index_02_L_driven"))
    xformable.SetXformOpOrder([xformable.AddRotateYOp(UsdGeom.XformOp.PrecisionFloat, "driven")])


def _pose_for_quadruped(folder: Path) -> None:
    from usdrig import pose

    quad = folder / "quad"
    quad.mkdir()
    shot(quad, "quadruped")
    stage = Usd.Stage.Open(str(quad / "shot.usda"))
    find(stage, "fk_ear_01_L").GetAttribute("xformOp:rotateYZX").Set(Gf.Vec3f(10, 0, 0), 1)
    stage.GetRootLayer().Save()
    pose.save(quad / "shot.usda", 1, folder / "pose.usda")
    shutil.rmtree(quad)
    shot(folder)


# ---- helpers of the cases of issue 18 (metadata, JSON, rigs, poses, meshes, renders)

def set_layer_data(folder: Path, name: str, **fields) -> None:
    """Replace fields of a layer's customLayerData 'usdrig' (or the whole entry: usdrig=...)."""
    layer = Sdf.Layer.FindOrOpen(str(folder / name))
    data = dict(layer.customLayerData)
    if "usdrig" in fields:
        data["usdrig"] = fields.pop("usdrig")
    data["usdrig"] = {**data["usdrig"], **fields} if fields else data["usdrig"]
    layer.customLayerData = data
    layer.Save()


def set_metadata(folder: Path, key: str, value, names=("w.usda", "w.template.usda")) -> None:
    """Author stage metadata on the widget layer and its template alike (so they agree)."""
    for name in names:
        layer = Sdf.Layer.FindOrOpen(str(folder / name))
        layer.pseudoRoot.SetInfo(key, value)
        layer.Save()


def deep_json(folder: Path) -> None:
    depth = 100_000
    write(folder, "p.json", b'{"knee_L": ' + b"[" * depth + b"]" * depth + b"}")


def edit_skeleton(folder: Path, attr: str, joint: int, matrix) -> None:
    """Replace one joint's rest or bind matrix in the rig's skeleton layer."""
    from pxr import UsdSkel, Vt

    layer = Sdf.Layer.FindOrOpen(str(layers_of_build(folder / "rig.usda")["skeleton"]))
    stage = Usd.Stage.Open(layer)
    skel = next(UsdSkel.Skeleton(p) for p in stage.Traverse() if p.IsA(UsdSkel.Skeleton))
    values = list(skel.GetPrim().GetAttribute(attr).Get())
    values[joint] = Gf.Matrix4d(*matrix)
    skel.GetPrim().GetAttribute(attr).Set(Vt.Matrix4dArray(values))
    layer.Save()


ZERO_ROTATION = (0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0.5, 0, 1)  # scale 0, translated


def missing_target(stage: Usd.Stage, op: str, rel: str, gone: str) -> None:
    """An operator's target replaced by a sibling of it that does not exist (a deleted prim)."""
    prim = find(stage, op)
    target = prim.GetRelationship(rel).GetTargets()[0]
    prim.GetRelationship(rel).SetTargets([target.GetParentPath().AppendChild(gone)])


def missing_attr(stage: Usd.Stage) -> None:
    """A driven key's driver attribute that its (existing) control lacks."""
    key = next(p for p in stage.Traverse() if p.GetTypeName() == "UsdrigDrivenKey")
    driver = key.GetRelationship("usdrig:driver").GetTargets()[0]
    key.GetRelationship("usdrig:driver").SetTargets([driver.GetPrimPath().AppendProperty("usdrig:attr:gone")])


def _dcc_scale(stage):
    """The shot scales a control to zero as a DCC does: with a scale op of its own (not a channel)."""
    from pxr import UsdGeom

    UsdGeom.Xformable(find(stage, "fk_forearm_L")).AddScaleOp(opSuffix="dcc").Set(Gf.Vec3f(0, 0, 0))


def _nan_sample(stage):
    find(stage, "fk_forearm_L").GetAttribute("xformOp:rotateYZX").Set(Gf.Vec3f(NAN, 0, 0), 1)


def _singular_offset(stage):
    """The rig's offset Xform of a control (its rest placement) scaled to zero by a hand edit."""
    from pxr import UsdGeom

    op = UsdGeom.Xformable(find(stage, "fk_forearm_L_offset")).GetOrderedXformOps()[0]
    op.Set(Gf.Matrix4d(*ZERO_ROTATION))


def pose_file(folder: Path) -> None:
    """shot.usda with the left forearm bent and the left foot moved at time 1, saved as pose.usda."""
    from usdrig import pose

    shot(folder)
    stage = Usd.Stage.Open(str(folder / "shot.usda"))
    find(stage, "fk_forearm_L").GetAttribute("xformOp:rotateYZX").Set(Gf.Vec3f(10, 0, 0), 1)
    find(stage, "ik_foot_L").GetAttribute("xformOp:translate").Set(Gf.Vec3d(0, 0.1, 0.2), 1)
    stage.GetRootLayer().Save()
    pose.save(folder / "shot.usda", 1, folder / "pose.usda")


def pose_attr(layer: Sdf.Layer, control: str, attr: str) -> Sdf.AttributeSpec:
    found = []
    layer.Traverse("/", lambda path: found.append(path) if path.name == attr and path.GetPrimPath().name == control
                   else None)
    return layer.GetAttributeAtPath(found[0])


def edit_pose(folder: Path, edit) -> None:
    pose_file(folder)
    layer = Sdf.Layer.FindOrOpen(str(folder / "pose.usda"))
    edit(layer)
    layer.Save()


def pose_value(control: str, attr: str, value):
    return lambda layer: setattr(pose_attr(layer, control, attr), "default", value)


def pose_retyped(type_name, value):
    """The forearm's rotation re-authored in the pose with another value type."""
    def edit(layer):
        old = pose_attr(layer, "fk_forearm_L", "xformOp:rotateYZX")
        owner = layer.GetPrimAtPath(old.path.GetPrimPath())
        owner.RemoveProperty(old)
        Sdf.AttributeSpec(owner, "xformOp:rotateYZX", type_name).default = value
    return edit


def pose_custom_data(**data):
    return lambda layer: setattr(pose_attr(layer, "fk_forearm_L", "xformOp:rotateYZX"), "customData", data)


def pose_data(**fields):
    def edit(layer):
        data = dict(layer.customLayerData)
        data["usdrig"] = fields["usdrig"] if "usdrig" in fields else {**data["usdrig"], **fields}
        layer.customLayerData = data
    return edit


def deep_pose(layer: Sdf.Layer) -> None:
    path = Sdf.Path("/Biped")
    for i in range(3000):
        path = path.AppendChild(f"n{i}")
    spec = Sdf.CreatePrimInLayer(layer, path)
    Sdf.AttributeSpec(spec, "xformOp:rotateYZX", Sdf.ValueTypeNames.Float3).default = Gf.Vec3f(1, 0, 0)


def pose_args(folder: Path, out: str = "o.usda") -> list:
    return ["pose", "apply", folder / "pose.usda", "--to", folder / "shot.usda", "-o", folder / out]


def mesh(folder: Path, name: str = "m.usda", counts=(3, 3), points=None, translate=None, meters_per_unit=None) -> None:
    """A small mesh file (a tetrahedron's two faces) with what a case breaks."""
    from pxr import UsdGeom

    stage = Usd.Stage.CreateNew(str(folder / name))
    m = UsdGeom.Mesh.Define(stage, "/Body/mesh")
    stage.SetDefaultPrim(stage.GetPrimAtPath("/Body"))
    m.GetPointsAttr().Set(points or [(0, 0, 0), (0.3, 0, 0), (0, 1.5, 0), (0, 0, 0.3)])
    m.GetFaceVertexCountsAttr().Set(list(counts))
    m.GetFaceVertexIndicesAttr().Set([0, 1, 2, 0, 2, 3][:max(0, sum(counts))] or [0, 1])
    if translate is not None:
        UsdGeom.Xformable(m).AddTranslateOp().Set(Gf.Vec3d(*translate))
    if meters_per_unit is not None:
        stage.GetRootLayer().pseudoRoot.SetInfo("metersPerUnit", meters_per_unit)
    stage.GetRootLayer().Save()


def curves_only(folder: Path) -> None:
    from pxr import UsdGeom

    stage = Usd.Stage.CreateNew(str(folder / "m.usda"))
    curves = UsdGeom.BasisCurves.Define(stage, "/Body/lines")
    curves.GetPointsAttr().Set([(0, 0, 0), (0, 1, 0)])
    curves.GetCurveVertexCountsAttr().Set([2])
    stage.GetRootLayer().Save()


def bind_args(folder: Path) -> list:
    return ["bind", folder / "rig.usda", "--mesh", folder / "m.usda", "-o", folder / "c.usda"]


def render_args(folder: Path, *extra) -> list:
    return ["render", folder / "shot.usda", "-o", folder / "r.png", "--size", "200x200", *extra]


NAN = float("nan")


CASES: list[Case] = [
    # ---- unreadable and foreign files
    Case("missing-file", lambda f: None, lambda f: ["build", f / "nope.usda", "-o", f / "o.usda"], ("nope.usda", "not found")),
    Case("directory", lambda f: (f / "d.usda").mkdir(), lambda f: ["build", f / "d.usda", "-o", f / "o.usda"], ("d.usda",)),
    Case("garbage-text", lambda f: write(f, "g.usda", b"garbage {{{"), lambda f: ["build", f / "g.usda", "-o", f / "o.usda"], ("g.usda",)),
    Case("truncated", lambda f: write(f, "t.usda", b'#usda 1.0\n(\n  defaultPrim = "W"\n'), lambda f: ["build", f / "t.usda", "-o", f / "o.usda"], ("t.usda",)),
    Case("binary-garbage", lambda f: write(f, "b.usdc", bytes(range(256)) * 8), lambda f: ["build", f / "b.usdc", "-o", f / "o.usda"], ("b.usdc",)),
    Case("empty-file", lambda f: write(f, "e.usda", b""), lambda f: ["build", f / "e.usda", "-o", f / "o.usda"], ("e.usda",)),
    Case("wrong-extension", lambda f: write(f, "n.txt", b"hi"), lambda f: ["build", f / "n.txt", "-o", f / "o.usda"], ("n.txt", "not a USD file")),
    Case("json-as-usda", lambda f: write(f, "j.usda", b'{"a": 1}'), lambda f: ["build", f / "j.usda", "-o", f / "o.usda"], ("j.usda",)),
    Case("no-widgets", lambda f: write(f, "p.usda", b'#usda 1.0\ndef Xform "World" {}\n'), lambda f: ["build", f / "p.usda", "-o", f / "o.usda"], ("p.usda", "template")),
    # ---- widget layers
    Case("template-copy-missing", lambda f: (widgets(f), (f / "w.template.usda").unlink()), build_args, ("w.usda", "w.template.usda")),
    Case("template-copy-garbage", lambda f: (widgets(f), write(f, "w.template.usda", b"xx")), build_args, ("w.template.usda",)),
    Case("unknown-plan", lambda f: (widgets(f), (f / "w.template.usda").write_text((f / "w.template.usda").read_text().replace('"biped"', '"dragon"'))), build_args, ("w.template.usda", "dragon")),
    Case("deleted-widget", lambda f: (widgets(f), deactivate(f, f"{LEG}/knee_L")), build_args, ("w.usda", LEG, "missing widget 'knee'")),
    Case("renamed-role", lambda f: (widgets(f), set_widget_attr(f, f"{LEG}/knee_L", "usdrig:widget:name", "kneecap")), build_args, ("w.usda", f"{LEG}/knee_L", "kneecap")),
    Case("nan", lambda f: (widgets(f), set_translate(f, f"{LEG}/knee_L", (0, float("nan"), 0))), build_args, ("w.usda", f"{LEG}/knee_L", "not finite")),
    Case("inf", lambda f: (widgets(f), set_translate(f, f"{LEG}/knee_L", (float("inf"), 0, 0))), build_args, ("w.usda", f"{LEG}/knee_L", "not finite")),
    Case("huge", lambda f: (widgets(f), set_translate(f, f"{LEG}/knee_L", (1e200, 0, 0))), build_args, ("w.usda", f"{LEG}/knee_L", "too large")),
    Case("zero-length", lambda f: (widgets(f), set_world(f, knee_L=(0.09, 0.95, 0.0))), build_args, ("w.usda", f"{LEG}/knee_L", "zero-length")),
    Case("colinear-leg", lambda f: (widgets(f), set_world(f, knee_L=(0.10, 0.52, -0.01), ankle_L=(0.11, 0.09, -0.02))), build_args, ("w.usda", f"{LEG}/knee_L", "colinear")),
    Case("colinear-arm", lambda f: (widgets(f), set_world(f, forearm_L=(0.3905, 1.2935, -0.005), hand_L=(0.601, 1.117, 0.0))), build_args, ("w.usda", f"{ARM}/forearm_L", "colinear")),
    Case("cyclic-reference", lambda f: (widgets(f), _reference(f)), build_args, ("w.usda", "/Widgets/root_C/hips_C", "cyclic")),
    Case("reparented", lambda f: (widgets(f), _reparent(f)), build_args, ("w.usda", "/Widgets/root_C/hips_C/knee_L", "hierarchy broken")),
    Case("duplicate-name", lambda f: (widgets(f), _duplicate(f)), build_args, ("w.usda", "duplicate widget name")),
    Case("up-axis-mismatch", lambda f: (widgets(f), _replace(f, "w.usda", 'upAxis = "Y"', 'upAxis = "Z"')), build_args, ("w.usda", "/Widgets", "up-axis")),
    Case("units-mismatch", lambda f: (widgets(f), _replace(f, "w.usda", "metersPerUnit = 1", "metersPerUnit = 0.01")), build_args, ("w.usda", "metersPerUnit")),
    Case("bad-side", lambda f: (widgets(f), set_widget_attr(f, f"{LEG}/knee_L", "usdrig:widget:side", "X")), build_args, ("w.usda", f"{LEG}/knee_L", "side")),
    Case("bad-kind", lambda f: (widgets(f), set_widget_attr(f, f"{LEG}/knee_L", "usdrig:widget:kind", "bone")), build_args, ("w.usda", f"{LEG}/knee_L", "kind")),
    Case("unknown-part-type", lambda f: (widgets(f), set_widget_attr(f, f"{LEG}/knee_L", "usdrig:widget:partType", "wing")), build_args, ("w.usda", "wing")),
    # ---- outputs
    Case("output-is-input", widgets, lambda f: ["build", f / "w.usda", "-o", f / "w.usda"], ("w.usda", "overwrite an input")),
    Case("output-is-template", widgets, lambda f: ["build", f / "w.usda", "-o", f / "w.template.usda"], ("w.template.usda", "overwrite an input")),
    Case("output-folder-is-a-file", widgets, lambda f: ["build", f / "w.usda", "-o", f / "w.usda" / "o.usda"], ("w.usda is not a folder",)),
    Case("output-name-245-bytes", widgets, lambda f: ["build", f / "w.usda", "-o", f / ("n" * 240 + ".usda")], ("longer than the file system allows",)),
    Case("output-name-newline", shot, lambda f: ["bake", f / "shot.usda", "-o", f / "a\nb.usda"], ("a\\nb.usda", "control character")),
    Case("output-path-over-path-max", shot, lambda f: ["pose", "save", f / "shot.usda", "-o", f.joinpath(*["d" * 250] * 17, "p.usda")], ("longer than the system allows",)),
    Case("pose-mirror-onto-link-to-input", lambda f: (pose_file(f), (f / "l.usda").symlink_to("pose.usda")), lambda f: ["pose", "mirror", f / "pose.usda", "-o", f / "l.usda"], ("l.usda", "overwrite an input")),
    Case("output-is-directory", lambda f: (widgets(f), (f / "o.usda").mkdir()), lambda f: ["build", f / "w.usda", "-o", f / "o.usda"], ("o.usda", "directory")),
    Case("output-extension", widgets, lambda f: ["build", f / "w.usda", "-o", f / "o.txt"], ("o.txt",)),
    # ---- rigs and shots
    Case("operator-missing-joint", lambda f: (rig(f), edit_rig_stage(f, lambda s: find(s, "drive_forearm_L").GetAttribute("usdrig:joint").Set("root_C/nobody_L"))), lambda f: ["eval", f / "rig.usda"], ("rig.usda", "drive_forearm_L", "nobody_L")),
    Case("constraint-cycle", lambda f: (rig(f), edit_rig_stage(f, lambda s: find(s, "spine_space_C_constraint").GetRelationship("usdrig:targets").SetTargets([find(s, "ctl_head_C").GetPath()]))), lambda f: ["eval", f / "rig.usda"], ("rig.usda", "cycle")),
    Case("no-skeleton", lambda f: (widgets(f)), lambda f: ["eval", f / "w.usda"], ("w.usda", "Skeleton")),
    Case("wrong-sample-type", lambda f: _shot_edit(f, _string_samples), lambda f: ["eval", f / "shot.usda", "--time", "3"], ("shot.usda:/Biped/", "fk_forearm_L", "not numeric")),
    Case("shot-misspelt-control", lambda f: _shot_edit(f, _misspelt_control), lambda f: ["eval", f / "shot.usda", "--time", "1"], ("shot.usda:/Biped/", "ik_hnd_L", "did you mean ik_hand_L?")),
    Case("shot-misspelt-attribute", lambda f: _shot_edit(f, _misspelt_attribute), lambda f: ["bake", f / "shot.usda", "-o", f / "a.usda"], ("shot.usda:/Biped/", "settings_arm_L", "usdrig:attr:ikfk", "did you mean usdrig:attr:ikFk?")),
    Case("zero-scale-eval", lambda f: _shot_edit(f, _zero_scale), lambda f: ["eval", f / "shot.usda", "--time", "6"], ("shot.usda", "ctl_world_C", "(0, 0, 0) at time 5 is not positive")),
    Case("zero-scale-bake", lambda f: _shot_edit(f, _zero_scale), lambda f: ["bake", f / "shot.usda", "-o", f / "a.usda"], ("shot.usda", "ctl_world_C", "time 5")),
    Case("uneven-scale-bake", lambda f: _shot_edit(f, _uneven_scale), lambda f: ["bake", f / "shot.usda", "-o", f / "a.usda"], ("shot.usda", "ctl_world_C", "(1, 0.5, 1) at time 3 is not uniform")),
    Case("uneven-scale-eval", lambda f: _shot_edit(f, _uneven_scale), lambda f: ["eval", f / "shot.usda"], ("shot.usda", "ctl_world_C", "xformOp:scale", "not uniform")),
    Case("negative-scale-eval", lambda f: _shot_edit(f, _negative_scale), lambda f: ["eval", f / "shot.usda", "--controls"], ("shot.usda", "ctl_world_C", "(-1, -1, -1) is not positive")),
    Case("negative-scale-bake", lambda f: _shot_edit(f, _negative_scale), lambda f: ["bake", f / "shot.usda", "-o", f / "a.usda"], ("shot.usda", "ctl_world_C", "not positive")),
    Case("two-rotate-ops", lambda f: _shot_edit(f, _two_rotate_ops), lambda f: ["eval", f / "shot.usda"], ("shot.usda", "fk_hand_L", "2 rotate ops", "xformOp:rotateYZX, xformOp:rotateXZY")),
    Case("inverted-rotate-op", lambda f: _shot_edit(f, lambda s: _rotate_ops(s, "fk_forearm_L", [(UsdGeom.XformOp.TypeRotateZXY, True)])), lambda f: ["bake", f / "shot.usda", "-o", f / "a.usda"], ("shot.usda", "fk_forearm_L", "inverted")),
    Case("no-rotate-op", lambda f: _shot_edit(f, lambda s: _rotate_ops(s, "ik_hand_L", [])), lambda f: ["eval", f / "shot.usda"], ("shot.usda", "ik_hand_L", "no rotate op")),
    Case("rotate-op-on-pole", lambda f: _shot_edit(f, lambda s: _rotate_ops(s, "pole_arm_L", [(UsdGeom.XformOp.TypeRotateXYZ, False)])), lambda f: ["eval", f / "shot.usda"], ("shot.usda", "pole_arm_L", "does not rotate")),
    Case("driven-key-other-axis", lambda f: _shot_edit(f, _driven_key_other_axis), lambda f: ["eval", f / "shot.usda"], ("shot.usda", "index_02_L", "rotateX", "xformOp:rotateY:driven")),
    Case("match-two-rotate-ops", lambda f: _shot_edit(f, _two_rotate_ops), lambda f: ["match", f / "shot.usda", "--part", "arm_L", "--to", "fk", "-o", f / "o.usda"], ("shot.usda", "fk_hand_L", "2 rotate ops")),
    Case("bake-huge-range", shot, lambda f: ["bake", f / "shot.usda", "-o", f / "a.usda", "--end", "1e9"], ("shot.usda", "frames")),
    Case("bake-no-range", lambda f: shot(f, ranged=False), lambda f: ["bake", f / "shot.usda", "-o", f / "a.usda"], ("shot.usda", "no time range")),
    Case("bake-reversed-range", shot, lambda f: ["bake", f / "shot.usda", "-o", f / "a.usda", "--start", "9", "--end", "2"], ("bad time range",)),
    Case("bake-zero-step", shot, lambda f: ["bake", f / "shot.usda", "-o", f / "a.usda", "--step", "0"], ("--step",)),
    Case("bake-onto-input", shot, lambda f: ["bake", f / "shot.usda", "-o", layers_of_build(f / "rig.usda")["controls"]], ("rig.controls.", "overwrite an input")),
    # ---- poses and matching
    Case("pose-other-template", _pose_for_quadruped, lambda f: ["pose", "apply", f / "pose.usda", "--to", f / "shot.usda", "-o", f / "o.usda"], ("pose.usda", "quadruped")),
    Case("pose-not-a-pose", shot, lambda f: ["pose", "apply", f / "rig.usda", "--to", f / "shot.usda", "-o", f / "o.usda"], ("rig.usda", "not a usdrig pose")),
    Case("pose-mirror-garbage", lambda f: write(f, "p.usda", b"nope"), lambda f: ["pose", "mirror", f / "p.usda", "-o", f / "m.usda"], ("p.usda",)),
    Case("pose-save-onto-input", shot, lambda f: ["pose", "save", f / "shot.usda", "-o", f / "shot.usda"], ("shot.usda", "overwrite an input")),
    Case("match-unknown-part", shot, lambda f: ["match", f / "shot.usda", "--part", "wing_L", "--to", "ik", "-o", f / "o.usda"], ("shot.usda", "wing_L")),
    Case("match-bad-target", shot, lambda f: ["match", f / "shot.usda", "--part", "arm_L", "--to", "sideways", "-o", f / "o.usda"], ("--to",)),
    Case("validate-garbage", lambda f: write(f, "v.usda", b"{"), lambda f: ["validate", f / "v.usda"], ("v.usda",)),
    # ---- widget commands and init
    Case("set-unknown-widget", widgets, lambda f: ["widgets", "set", f / "w.usda", "elbow_Q", "0", "0", "0"], ("w.usda", "elbow_Q")),
    Case("set-bad-json", lambda f: (widgets(f), write(f, "p.json", b"{not json")), lambda f: ["widgets", "set", f / "w.usda", "--from-json", f / "p.json"], ("p.json", "JSON")),
    Case("set-nan", widgets, lambda f: ["widgets", "set", f / "w.usda", "knee_L", "nan", "0", "0"], ("knee_L", "finite")),
    Case("add-unknown-part", widgets, lambda f: ["widgets", "add", f / "w.usda", "wing", "--parent", "chest_C"], ("wing",)),
    Case("init-unknown-template", lambda f: None, lambda f: ["init", "--template", "dragon", "-o", f / "w.usda"], ("dragon",)),
    Case("init-exists", widgets, lambda f: ["init", "--quadruped", "-o", f / "w.usda"], ("w.usda", "already exists")),
    Case("init-bad-axis", lambda f: None, lambda f: ["init", "--biped", "--up-axis", "X", "-o", f / "w.usda"], ("up-axis",)),
    Case("init-bad-height", lambda f: None, lambda f: ["init", "--biped", "--height", "-2", "-o", f / "w.usda"], ("height",)),
    Case("init-unknown-part", lambda f: None, lambda f: ["init", "--biped", "--parts", "root,wing", "-o", f / "w.usda"], ("wing",)),
    # ---- widget-layer metadata, read where every command reads widgets (issue 18)
    Case("template-usdrig-string", lambda f: (widgets(f), set_layer_data(f, "w.template.usda", usdrig="template")), build_args, ("w.template.usda", "customLayerData", "dictionary")),
    Case("widgets-usdrig-string", lambda f: (widgets(f), set_layer_data(f, "w.usda", usdrig="widgets")), build_args, ("w.usda", "customLayerData", "dictionary")),
    Case("template-height-string", lambda f: (widgets(f), set_layer_data(f, "w.template.usda", height="tall")), build_args, ("w.template.usda", "height", "number")),
    Case("template-height-zero", lambda f: (widgets(f), set_layer_data(f, "w.template.usda", height=0.0)), build_args, ("w.template.usda", "height", "positive")),
    Case("template-height-negative", lambda f: (widgets(f), set_layer_data(f, "w.template.usda", height=-1.8)), lambda f: ["widgets", "list", f / "w.usda"], ("w.template.usda", "height", "positive")),
    Case("template-height-nan", lambda f: (widgets(f), set_layer_data(f, "w.template.usda", height=NAN)), lambda f: ["widgets", "set", f / "w.usda", "knee_L", "0.1", "0.5", "0"], ("w.template.usda", "height", "finite")),
    Case("template-height-huge", lambda f: (widgets(f), set_layer_data(f, "w.template.usda", height=1e308)), build_args, ("w.template.usda", "height", "too large")),
    Case("widgets-mpu-zero", lambda f: (widgets(f), set_metadata(f, "metersPerUnit", 0.0)), build_args, ("w.usda", "metersPerUnit", "positive")),
    Case("widgets-mpu-negative", lambda f: (widgets(f), set_metadata(f, "metersPerUnit", -1.0)), lambda f: ["widgets", "mirror", f / "w.usda"], ("w.usda", "metersPerUnit", "positive")),
    Case("widgets-mpu-nan", lambda f: (widgets(f), set_metadata(f, "metersPerUnit", NAN)), build_args, ("w.usda", "metersPerUnit", "finite")),
    Case("widgets-up-x", lambda f: (widgets(f), set_metadata(f, "upAxis", "X")), build_args, ("w.usda", "upAxis", "'X'")),
    Case("widgets-up-x-render", lambda f: (widgets(f), set_metadata(f, "upAxis", "X")), lambda f: ["render", f / "w.usda", "-o", f / "r.png"], ("w.usda", "upAxis")),
    Case("init-huge-height", lambda f: None, lambda f: ["init", "--biped", "--height", "1e308", "-o", f / "w.usda"], ("--height", "too large")),
    Case("init-nan-height", lambda f: None, lambda f: ["init", "--biped", "--height", "nan", "-o", f / "w.usda"], ("--height", "finite")),
    Case("init-tiny-height", lambda f: None, lambda f: ["init", "--quadruped", "--height", "1e-300", "-o", f / "w.usda"], ("--height", "too small")),
    Case("init-huge-units", lambda f: None, lambda f: ["init", "--biped", "--meters-per-unit", "1e300", "-o", f / "w.usda"], ("--height", "too small")),
    Case("init-tiny-units", lambda f: None, lambda f: ["init", "--biped", "--meters-per-unit", "1e-300", "-o", f / "w.usda"], ("--height", "too large")),
    # ---- widgets set --from-json
    Case("set-json-booleans", lambda f: (widgets(f), write(f, "p.json", b'{"knee_L": [true, false, 0]}')), lambda f: ["widgets", "set", f / "w.usda", "--from-json", f / "p.json"], ("p.json", "knee_L", "number")),
    Case("set-json-huge-integer", lambda f: (widgets(f), write(f, "p.json", b'{"knee_L": [1' + b"0" * 400 + b', 0, 0]}')), lambda f: ["widgets", "set", f / "w.usda", "--from-json", f / "p.json"], ("p.json", "knee_L", "too large")),
    Case("set-json-deep", lambda f: (widgets(f), deep_json(f)), lambda f: ["widgets", "set", f / "w.usda", "--from-json", f / "p.json"], ("p.json", "nested too deeply")),
    Case("set-json-two-numbers", lambda f: (widgets(f), write(f, "p.json", b'{"knee_L": [0.1, 0.5]}')), lambda f: ["widgets", "set", f / "w.usda", "--from-json", f / "p.json"], ("p.json", "knee_L", "3 numbers")),
    # ---- broken rigs: singular transforms, missing targets, controls scaled to zero
    Case("singular-rest", lambda f: (rig(f), edit_skeleton(f, "restTransforms", 5, ZERO_ROTATION)), lambda f: ["eval", f / "rig.usda"], ("rig.usda", "/Biped/Skeleton", "restTransforms", "chest_C", "singular")),
    Case("singular-bind", lambda f: (rig(f), edit_skeleton(f, "bindTransforms", 0, ZERO_ROTATION)), lambda f: ["eval", f / "rig.usda"], ("rig.usda", "bindTransforms", "root_C", "singular")),
    Case("nan-rest", lambda f: (rig(f), edit_skeleton(f, "restTransforms", 3, (NAN,) * 16)), lambda f: ["bake", f / "rig.usda", "-o", f / "a.usda", "--start", "1", "--end", "2"], ("rig.usda", "restTransforms", "not finite")),
    Case("missing-target-control", lambda f: (rig(f), edit_rig_stage(f, lambda s: missing_target(s, "drive_forearm_L", "usdrig:control", "fk_gone_L"))), lambda f: ["eval", f / "rig.usda"], ("rig.usda", "drive_forearm_L", "fk_gone_L", "does not exist")),
    Case("missing-target-goal", lambda f: (rig(f), edit_rig_stage(f, lambda s: missing_target(s, "ik_leg_L", "usdrig:goal", "gone_L"))), lambda f: ["eval", f / "rig.usda"], ("rig.usda", "ik_leg_L", "usdrig:goal", "does not exist")),
    Case("missing-target-constraint", lambda f: (rig(f), edit_rig_stage(f, lambda s: missing_target(s, "spine_space_C_constraint", "usdrig:targets", "gone_C"))), lambda f: ["eval", f / "rig.usda"], ("rig.usda", "spine_space_C_constraint", "does not exist")),
    Case("missing-driver-attr", lambda f: (rig(f), edit_rig_stage(f, missing_attr)), lambda f: ["eval", f / "rig.usda"], ("rig.usda", "usdrig:driver", "usdrig:attr:gone", "lacks")),
    Case("singular-offset", lambda f: (rig(f), edit_rig_stage(f, _singular_offset)), lambda f: ["eval", f / "rig.usda"], ("rig.usda", "fk_forearm_L_offset", "rest transform is degenerate")),
    Case("dcc-scale-zero-eval", lambda f: _shot_edit(f, _dcc_scale), lambda f: ["eval", f / "shot.usda", "--time", "3"], ("shot.usda", "fk_forearm_L", "rest transform is degenerate")),
    Case("dcc-scale-zero-render", lambda f: _shot_edit(f, _dcc_scale), lambda f: render_args(f), ("shot.usda", "fk_forearm_L", "degenerate")),
    # ---- bake
    Case("bake-inf-step", shot, lambda f: ["bake", f / "shot.usda", "-o", f / "a.usda", "--step", "inf"], ("--step", "finite")),
    Case("bake-nan-start", shot, lambda f: ["bake", f / "shot.usda", "-o", f / "a.usda", "--start", "nan"], ("shot.usda", "start", "finite")),
    Case("bake-overflowing-range", shot, lambda f: ["bake", f / "shot.usda", "-o", f / "a.usda", "--start", "-1e308", "--end", "1e308"], ("shot.usda", "frames")),
    Case("bake-text-output", shot, lambda f: ["bake", f / "shot.usda", "-o", f / "a.txt"], ("a.txt", ".usda")),
    # ---- pose files
    Case("pose-save-nan-time", shot, lambda f: ["pose", "save", f / "shot.usda", "--time", "nan", "-o", f / "p.usda"], ("--time", "finite")),
    Case("pose-save-nan-sample", lambda f: _shot_edit(f, _nan_sample), lambda f: ["pose", "save", f / "shot.usda", "--time", "1", "-o", f / "p.usda"], ("shot.usda", "fk_forearm_L.xformOp:rotateYZX", "finite")),
    Case("pose-apply-nan-time", pose_file, lambda f: pose_args(f) + ["--time", "nan"], ("--time", "finite")),
    Case("pose-nan-value", lambda f: edit_pose(f, pose_value("fk_forearm_L", "xformOp:rotateYZX", Gf.Vec3f(NAN, 0, 0))), pose_args, ("pose.usda", "fk_forearm_L.xformOp:rotateYZX", "finite")),
    Case("pose-huge-value", lambda f: edit_pose(f, pose_value("ik_foot_L", "xformOp:translate", Gf.Vec3d(1e308, 0, 0))), pose_args, ("pose.usda", "ik_foot_L.xformOp:translate", "too large")),
    Case("pose-string-value", lambda f: edit_pose(f, pose_retyped(Sdf.ValueTypeNames.String, "ten")), pose_args, ("pose.usda", "fk_forearm_L.xformOp:rotateYZX", "string")),
    Case("pose-matrix-value", lambda f: edit_pose(f, pose_retyped(Sdf.ValueTypeNames.Matrix4d, Gf.Matrix4d(1))), pose_args, ("pose.usda", "fk_forearm_L.xformOp:rotateYZX", "matrix4d")),
    Case("pose-float2-value", lambda f: edit_pose(f, pose_retyped(Sdf.ValueTypeNames.Float2, Gf.Vec2f(10, 0))), pose_args, ("pose.usda", "fk_forearm_L.xformOp:rotateYZX", "float2")),
    Case("pose-asset-value", lambda f: edit_pose(f, pose_retyped(Sdf.ValueTypeNames.Asset, Sdf.AssetPath("x.usda"))), lambda f: ["pose", "mirror", f / "pose.usda", "-o", f / "m.usda"], ("pose.usda", "fk_forearm_L.xformOp:rotateYZX", "asset")),
    Case("pose-scalar-for-vector", lambda f: edit_pose(f, pose_retyped(Sdf.ValueTypeNames.Float, 10.0)), pose_args, ("pose.usda", "fk_forearm_L.xformOp:rotateYZX", "takes 3")),
    Case("pose-usdrig-string", lambda f: edit_pose(f, pose_data(usdrig="pose")), pose_args, ("pose.usda", "customLayerData", "dictionary")),
    Case("pose-sizes-string", lambda f: edit_pose(f, pose_data(sizes="big")), pose_args, ("pose.usda", "usdrig.sizes")),
    Case("pose-size-string", lambda f: edit_pose(f, pose_data(sizes={"arm_L": "long"})), pose_args, ("pose.usda", "usdrig.sizes.arm_L", "number")),
    Case("pose-size-negative", lambda f: edit_pose(f, pose_data(sizes={"leg_L": -1.0})), pose_args, ("pose.usda", "negative")),
    Case("pose-template-number", lambda f: edit_pose(f, pose_data(template=5)), pose_args, ("pose.usda", "usdrig.template")),
    Case("pose-attr-usdrig-string", lambda f: edit_pose(f, pose_custom_data(usdrig="flip")), lambda f: ["pose", "mirror", f / "pose.usda", "-o", f / "m.usda"], ("pose.usda", "fk_forearm_L.xformOp:rotateYZX", "customData")),
    Case("pose-mirror-sign-string", lambda f: edit_pose(f, pose_custom_data(usdrig={"mirrorSign": "minus"})), lambda f: ["pose", "mirror", f / "pose.usda", "--flip"], ("pose.usda", "mirrorSign", "number")),
    Case("pose-deep-nesting", lambda f: edit_pose(f, deep_pose), pose_args, ("pose.usda", "nested over 256 deep")),
    Case("pose-apply-onto-pose", pose_file, lambda f: pose_args(f, "pose.usda"), ("pose.usda", "overwrite an input")),
    # ---- bind
    Case("bind-lines-mesh", lambda f: (rig(f), mesh(f, counts=(2, 2, 2))), bind_args, ("m.usda", "/Body/mesh", "only points or lines")),
    Case("bind-curves-only", lambda f: (rig(f), curves_only(f)), bind_args, ("m.usda", "no Mesh")),
    Case("bind-negative-count", lambda f: (rig(f), mesh(f, counts=(-1, 4, 3))), bind_args, ("m.usda", "/Body/mesh", "negative")),
    Case("bind-nan-points", lambda f: (rig(f), mesh(f, points=[(0, 0, 0), (NAN, 0, 0), (0, 1.5, 0), (0, 0, 0.3)])), bind_args, ("m.usda", "/Body/mesh", "not finite")),
    Case("bind-nan-transform", lambda f: (rig(f), mesh(f, translate=(0, NAN, 0))), bind_args, ("m.usda", "/Body/mesh", "transform is not finite")),
    Case("bind-nan-units", lambda f: (rig(f), mesh(f, meters_per_unit=NAN)), bind_args, ("m.usda", "metersPerUnit", "finite")),
    Case("bind-zero-units", lambda f: (rig(f), mesh(f, meters_per_unit=0.0)), bind_args, ("m.usda", "metersPerUnit", "positive")),
    # ---- render
    Case("render-frames-nan", shot, lambda f: render_args(f, "--frames", "nan:10:1"), ("--frames", "finite")),
    Case("render-frames-inf", shot, lambda f: render_args(f, "--frames", "1:inf:1"), ("--frames", "finite")),
    Case("render-frames-huge", shot, lambda f: render_args(f, "--frames", "1:1e9:1"), ("--frames", "frames", "more than 64")),
    Case("render-frames-huge-step", shot, lambda f: render_args(f, "--frames", "1:2:1e309"), ("--frames", "finite")),
    Case("render-mesh-nan", lambda f: (shot(f), mesh(f, points=[(0, 0, 0), (NAN, 0, 0), (0, 1.5, 0), (0, 0, 0.3)])), lambda f: render_args(f, "--mesh", f / "m.usda"), ("m.usda", "/Body/mesh", "not finite")),
    Case("render-mesh-bad-index", lambda f: (shot(f), mesh(f, counts=(3, 4))), lambda f: render_args(f, "--mesh", f / "m.usda"), ("m.usda", "/Body/mesh", "do not match")),
    Case("render-widgets-nan", lambda f: (widgets(f), set_translate(f, f"{LEG}/knee_L", (0, NAN, 0))), lambda f: ["render", f / "w.usda", "-o", f / "r.png"], ("w.usda", f"{LEG}/knee_L", "not finite")),
]


def _replace(folder: Path, name: str, old: str, new: str) -> None:
    path = folder / name
    path.write_text(path.read_text().replace(old, new))


def _reference(folder: Path) -> None:
    layer, spec = user_spec(folder, "/Widgets/root_C/hips_C")
    spec.referenceList.Prepend(Sdf.Reference(primPath="/Widgets/root_C"))
    layer.Save()


def _define(folder: Path, path: str, role: str, part: str, side: str) -> None:
    layer, spec = user_spec(folder, path)
    spec.specifier = Sdf.SpecifierDef
    spec.typeName = "Xform"
    spec.SetInfo("apiSchemas", Sdf.TokenListOp.Create(prependedItems=["UsdrigWidgetAPI"]))
    for name, value, vtype in (("name", role, Sdf.ValueTypeNames.Token), ("part", part, Sdf.ValueTypeNames.String),
                               ("partType", "leg", Sdf.ValueTypeNames.Token), ("side", side, Sdf.ValueTypeNames.Token),
                               ("kind", "joint", Sdf.ValueTypeNames.Token)):
        Sdf.AttributeSpec(spec, f"usdrig:widget:{name}", vtype, Sdf.VariabilityUniform).default = value
    layer.Save()


def _reparent(folder: Path) -> None:
    deactivate(folder, f"{LEG}/knee_L")
    _define(folder, "/Widgets/root_C/hips_C/knee_L", "knee", "leg_L", "L")


def _duplicate(folder: Path) -> None:
    _define(folder, "/Widgets/root_C/knee_L", "knee", "leg_L", "L")


