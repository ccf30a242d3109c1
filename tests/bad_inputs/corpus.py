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

from pxr import Gf, Sdf, Usd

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
    stage.SetEditTarget(Sdf.Layer.FindOrOpen(str(folder / "rig.operators.usda")))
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
    Case("output-folder-missing", widgets, lambda f: ["build", f / "w.usda", "-o", f / "no" / "o.usda"], ("o", "folder does not exist")),
    Case("output-is-directory", lambda f: (widgets(f), (f / "o.usda").mkdir()), lambda f: ["build", f / "w.usda", "-o", f / "o.usda"], ("o.usda", "directory")),
    Case("output-extension", widgets, lambda f: ["build", f / "w.usda", "-o", f / "o.txt"], ("o.txt",)),
    # ---- rigs and shots
    Case("operator-missing-joint", lambda f: (rig(f), edit_rig_stage(f, lambda s: find(s, "drive_forearm_L").GetAttribute("usdrig:joint").Set("root_C/nobody_L"))), lambda f: ["eval", f / "rig.usda"], ("rig.usda", "drive_forearm_L", "nobody_L")),
    Case("constraint-cycle", lambda f: (rig(f), edit_rig_stage(f, lambda s: find(s, "spine_space_C_constraint").GetRelationship("usdrig:targets").SetTargets([find(s, "ctl_head_C").GetPath()]))), lambda f: ["eval", f / "rig.usda"], ("rig.usda", "cycle")),
    Case("no-skeleton", lambda f: (widgets(f)), lambda f: ["eval", f / "w.usda"], ("w.usda", "Skeleton")),
    Case("wrong-sample-type", lambda f: _shot_edit(f, _string_samples), lambda f: ["eval", f / "shot.usda", "--time", "3"], ("fk_forearm_L", "not numeric")),
    Case("zero-scale-eval", lambda f: _shot_edit(f, _zero_scale), lambda f: ["eval", f / "shot.usda", "--time", "6"], ("shot.usda", "ctl_world_C", "(0, 0, 0) at time 5 is not positive")),
    Case("zero-scale-bake", lambda f: _shot_edit(f, _zero_scale), lambda f: ["bake", f / "shot.usda", "-o", f / "a.usda"], ("shot.usda", "ctl_world_C", "time 5")),
    Case("uneven-scale-bake", lambda f: _shot_edit(f, _uneven_scale), lambda f: ["bake", f / "shot.usda", "-o", f / "a.usda"], ("shot.usda", "ctl_world_C", "(1, 0.5, 1) at time 3 is not uniform")),
    Case("uneven-scale-eval", lambda f: _shot_edit(f, _uneven_scale), lambda f: ["eval", f / "shot.usda"], ("shot.usda", "ctl_world_C", "xformOp:scale", "not uniform")),
    Case("negative-scale-eval", lambda f: _shot_edit(f, _negative_scale), lambda f: ["eval", f / "shot.usda", "--controls"], ("shot.usda", "ctl_world_C", "(-1, -1, -1) is not positive")),
    Case("negative-scale-bake", lambda f: _shot_edit(f, _negative_scale), lambda f: ["bake", f / "shot.usda", "-o", f / "a.usda"], ("shot.usda", "ctl_world_C", "not positive")),
    Case("bake-huge-range", shot, lambda f: ["bake", f / "shot.usda", "-o", f / "a.usda", "--end", "1e9"], ("shot.usda", "frames")),
    Case("bake-no-range", lambda f: shot(f, ranged=False), lambda f: ["bake", f / "shot.usda", "-o", f / "a.usda"], ("shot.usda", "no time range")),
    Case("bake-reversed-range", shot, lambda f: ["bake", f / "shot.usda", "-o", f / "a.usda", "--start", "9", "--end", "2"], ("bad time range",)),
    Case("bake-zero-step", shot, lambda f: ["bake", f / "shot.usda", "-o", f / "a.usda", "--step", "0"], ("--step",)),
    Case("bake-onto-input", shot, lambda f: ["bake", f / "shot.usda", "-o", f / "rig.controls.usda"], ("rig.controls.usda", "overwrite an input")),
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


