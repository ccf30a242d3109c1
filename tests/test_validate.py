"""usdrig validate: clean rigs pass; each rule fires on a rig broken in exactly that way."""
from __future__ import annotations

import json
import shutil

import numpy as np
import pytest
from pxr import Gf, Sdf, Usd, UsdGeom, Vt

from usdrig.validate import RULES, validate


@pytest.fixture(scope="module")
def rig_folder(tmp_path_factory, default_rigs):
    folder = tmp_path_factory.mktemp("validate")
    for f in default_rigs["biped"].glob("rig*.usda"):
        shutil.copy(f, folder / f.name)
    return folder


def broken(folder, name, edit, defaults=True):
    """A layer over rig.usda holding one deliberate mistake."""
    layer = Sdf.Layer.CreateNew(str(folder / f"{name}.usda"))
    layer.subLayerPaths.append("./rig.usda")
    if defaults:
        layer.defaultPrim = "Biped"
        layer.pseudoRoot.SetInfo("upAxis", "Y")
        layer.pseudoRoot.SetInfo("metersPerUnit", 1.0)
    stage = Usd.Stage.Open(layer)
    edit(stage)
    layer.Save()
    return folder / f"{name}.usda"


def prim(stage, name):
    return next(p for p in stage.Traverse() if p.GetName() == name)


def rules_fired(path, rules=None):
    report = validate(path, rules)
    return {f.rule for f in report.findings if f.severity == "error"}, report


@pytest.mark.parametrize("plan", ["biped", "quadruped"])
def test_fresh_rigs_pass_strictly(default_rigs, plan, cli):
    result = cli("validate", default_rigs[plan] / "rig.usda", "--format", "json", "--strict")
    assert result.code == 0, result.out
    data = json.loads(result.out)
    assert data["ok"] and data["counts"] == {"error": 0, "warning": 0} and data["findings"] == []
    assert set(data["rules"]) == set(RULES)


def _skel(stage):
    return prim(stage, "Skeleton")


def edit_topology(stage):
    attr = _skel(stage).GetAttribute("joints")
    tokens = list(attr.Get())
    tokens[1], tokens[2] = tokens[2], tokens[1]  # a child before its parent
    attr.Set(Vt.TokenArray(tokens))


def edit_leaf_names(stage):
    attr = _skel(stage).GetAttribute("joints")
    tokens = [t.replace("/knee_R", "/knee_L") if t.endswith("/knee_R") else t for t in attr.Get()]
    attr.Set(Vt.TokenArray(tokens))


def edit_rest_bind(stage):
    attr = _skel(stage).GetAttribute("restTransforms")
    rest = list(attr.Get())
    m = Gf.Matrix4d(rest[5])
    m.SetTranslateOnly(m.ExtractTranslation() + Gf.Vec3d(0, 0.01, 0))
    rest[5] = m
    attr.Set(Vt.Matrix4dArray(rest))


def edit_skinning(stage):
    from pxr import UsdSkel

    mesh = UsdGeom.Mesh.Define(stage, "/Biped/Body")
    mesh.CreatePointsAttr([(0, 0, 0), (1, 0, 0), (0, 1, 0)])
    mesh.CreateFaceVertexCountsAttr([3])
    mesh.CreateFaceVertexIndicesAttr([0, 1, 2])
    binding = UsdSkel.BindingAPI.Apply(mesh.GetPrim())
    binding.CreateSkeletonRel().SetTargets(["/Biped/Skeleton"])
    binding.CreateJointIndicesPrimvar(False, 1).Set([0, 1, 500])
    binding.CreateJointWeightsPrimvar(False, 1).Set([1.0, 1.0, 1.0])


def edit_targets(stage):
    prim(stage, "drive_forearm_L").GetRelationship("usdrig:control").SetTargets(["/Biped/Rig/nowhere"])


def edit_cycle(stage):
    spine = prim(stage, "spine_space_C_constraint")
    spine.GetRelationship("usdrig:targets").SetTargets([prim(stage, "ctl_head_C").GetPath()])


def edit_structure(stage):
    prim(stage, "fk_forearm_L_shape").SetActive(False)


def edit_zero(stage):
    prim(stage, "fk_forearm_L").GetAttribute("xformOp:rotateYZX").Set(Gf.Vec3f(5, 0, 0))


def edit_rotation_order(stage):
    xf = UsdGeom.Xformable(prim(stage, "pole_arm_L"))
    op = xf.AddRotateXOp()
    op.Set(0.0)


def edit_unique_look(stage):
    pole = prim(stage, "pole_arm_L")
    fk = prim(stage, "fk_forearm_L")
    pole.GetAttribute("usdrig:control:shape").Set("circle")
    colour = fk.GetChild("fk_forearm_L_shape").GetAttribute("primvars:displayColor").Get()
    pole.GetChild("pole_arm_L_shape").GetAttribute("primvars:displayColor").Set(colour)


def edit_redundant(stage):
    source = prim(stage, "drive_forearm_L")
    twin = stage.DefinePrim(source.GetPath().GetParentPath().AppendChild("drive_forearm_L_again"), "UsdrigFkDriver")
    for name in ("usdrig:joint", "usdrig:order", "usdrig:channels", "usdrig:influence"):
        twin.CreateAttribute(name, source.GetAttribute(name).GetTypeName()).Set(source.GetAttribute(name).Get())
    twin.CreateRelationship("usdrig:control").SetTargets(source.GetRelationship("usdrig:control").GetTargets())
    twin.CreateRelationship("usdrig:skeleton").SetTargets(source.GetRelationship("usdrig:skeleton").GetTargets())


def edit_ranges(stage):
    attr = prim(stage, "settings_arm_L").GetAttribute("usdrig:attr:ikFk")
    attr.GetHardLimits().SetMaximum(180.0)


def edit_positive(stage):
    offset = prim(stage, "fk_forearm_R_offset")
    op = UsdGeom.Xformable(offset).GetOrderedXformOps()[0]
    turned = Gf.Matrix4d().SetRotate(Gf.Rotation(Gf.Vec3d(0, 1, 0), 180)) * op.Get()
    op.Set(turned)


def edit_mirror(stage):
    op = UsdGeom.Xformable(prim(stage, "pole_arm_R_offset")).GetOrderedXformOps()[0]
    m = op.Get()
    m.SetTranslateOnly(m.ExtractTranslation() + Gf.Vec3d(0.05, 0, 0))
    op.Set(m)


def edit_rest(stage):
    dk = prim(stage, "dk_foot_roll_ball_L")
    dk.GetAttribute("usdrig:drivenValues").Set(Vt.FloatArray([10, 10, 30, 0, 0]))


def edit_isolation(stage):
    driver = prim(stage, "drive_ankle_L")
    driver.GetAttribute("usdrig:space").Set("parent")
    driver.CreateRelationship("usdrig:controlSpace").SetTargets([prim(stage, "fk_upperarm_L").GetPath()])


CASES = {
    "skel.topology": edit_topology,
    "skel.leaf-names": edit_leaf_names,
    "skel.rest-bind": edit_rest_bind,
    "skel.skinning": edit_skinning,
    "schema.targets": edit_targets,
    "schema.cycle": edit_cycle,
    "control.structure": edit_structure,
    "control.zero": edit_zero,
    "control.rotation-order": edit_rotation_order,
    "control.unique-look": edit_unique_look,
    "control.redundant": edit_redundant,
    "control.ranges": edit_ranges,
    "mirror.partners": edit_mirror,
    "rig.rest": edit_rest,
    "rig.isolation": edit_isolation,
}


@pytest.mark.parametrize("rule", sorted(CASES))
def test_each_rule_fires(rig_folder, rule, cli):
    path = broken(rig_folder, rule.replace(".", "_"), CASES[rule])
    fired, report = rules_fired(path)
    assert rule in fired, [(f.rule, f.message) for f in report.findings][:5]
    result = cli("validate", path)
    assert result.code == 1 and rule in result.out


def test_usd_validation_rule(rig_folder):
    path = broken(rig_folder, "metadata", lambda stage: None, defaults=False)
    fired, _ = rules_fired(path, ["usd.validation"])
    assert fired == {"usd.validation"}


def test_positive_rule_warns_and_strict_fails(rig_folder, cli):
    path = broken(rig_folder, "positive", edit_positive)
    report = validate(path, ["control.positive"])
    assert report.findings and {f.rule for f in report.findings} == {"control.positive"}
    assert {f.severity for f in report.findings} == {"warning"}
    assert any(f.prim.endswith("fk_forearm_R") for f in report.findings)
    assert cli("validate", path, "--rules", "control.positive").code == 0
    assert cli("validate", path, "--rules", "control.positive", "--strict").code == 1


def test_rules_option_and_listing(default_rigs, cli):
    result = cli("validate", "--list-rules")
    assert result.code == 0 and all(rule in result.out for rule in RULES)
    result = cli("validate", default_rigs["biped"] / "rig.usda", "--rules", "control.zero,nonsense")
    assert result.code == 2 and "nonsense" in result.err
    result = cli("validate", default_rigs["biped"] / "missing.usda")
    assert result.code == 2


def test_validation_json_is_stable(default_rigs, cli):
    a = cli("validate", default_rigs["quadruped"] / "rig.usda", "--format", "json").out
    b = cli("validate", default_rigs["quadruped"] / "rig.usda", "--format", "json").out
    assert a == b and json.loads(a)["file"].endswith("rig.usda")
    _ = np
