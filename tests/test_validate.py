"""usdrig validate: clean rigs pass; each rule fires on a rig broken in exactly that way."""
from __future__ import annotations

import json
import re
import shutil
from pathlib import Path

import numpy as np
import pytest
from pxr import Gf, Sdf, Usd, UsdGeom, UsdSkel, Vt

from conftest import run_ok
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


def nudge_offset(stage, name, delta):
    """Move a control's offset Xform (its one transform op) by delta."""
    op = UsdGeom.Xformable(prim(stage, name)).GetOrderedXformOps()[0]
    m = op.Get()
    m.SetTranslateOnly(m.ExtractTranslation() + Gf.Vec3d(*delta))
    op.Set(m)


def edit_mirror(stage):
    nudge_offset(stage, "pole_arm_R_offset", (0.05, 0, 0))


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


def test_mirror_placement_is_not_asked_of_a_rig_built_to_keep_asymmetry(tmp_path, cli):
    """A right knee moved on its own and built with --keep-asymmetry: the partners are still
    required, their mirror placement is not; the same rig read as an ordinary build fails."""
    layer = tmp_path / "w.usda"
    assert cli("init", "--biped", "-o", layer).code == 0
    assert cli("widgets", "set", layer, "knee_R", "-0.14", "0.5", "0.06").code == 0
    assert cli("build", layer, "-o", tmp_path / "rig.usda", "--keep-asymmetry").code == 0
    assert "mirror.partners" not in rules_fired(tmp_path / "rig.usda")[0]

    def ordinary(stage):
        data = dict(Sdf.Layer.FindOrOpen(str(tmp_path / "rig.usda")).customLayerData["usdrig"])
        stage.GetRootLayer().customLayerData = {"usdrig": data | {"keepAsymmetry": False}}

    fired, report = rules_fired(broken(tmp_path, "ordinary", ordinary), ["mirror.partners"])
    assert fired == {"mirror.partners"} and any("knee" in f.message or "leg" in f.message for f in report.findings)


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


# --------------------------------------------------------------------------- layer stack rules

def edit_present(stage):
    for op in [p for p in stage.Traverse() if p.GetTypeName().startswith("Usdrig")]:
        op.SetActive(False)  # every operator gone, as if the operators layer were lost


def edit_metadata(stage):
    stage.GetRootLayer().pseudoRoot.SetInfo("metersPerUnit", 0.01)


CASES["rig.present"] = edit_present
CASES["layers.metadata"] = edit_metadata


def sublayer_holding(rig: Path, predicate) -> Path:
    """The sublayer of a rig's root layer whose prims satisfy predicate (found by content,
    not by file name: build chooses the names)."""
    root = Sdf.Layer.FindOrOpen(str(rig))
    for sub in root.subLayerPaths:
        stage = Usd.Stage.Open(root.ComputeAbsolutePath(sub))
        if any(predicate(p) for p in stage.TraverseAll()):
            return Path(root.ComputeAbsolutePath(sub))
    raise AssertionError(f"no sublayer of {rig} holds such prims")


def findings(path, rule):
    return [f for f in validate(path, [rule]).findings if f.rule == rule]


def test_rig_present_flags_a_stack_that_lost_its_rig(rig_folder, cli):
    rig = rig_folder / "rig.usda"
    skeleton = sublayer_holding(rig, lambda p: p.IsA(UsdSkel.Skeleton))
    lost = findings(skeleton, "rig.present")  # the skeleton layer alone: parts, no controls, no operators
    assert [(f.severity, "no controls and operators" in f.message) for f in lost] == [("error", True)]
    # the root layer with its operators sublayer dropped
    operators = sublayer_holding(rig, lambda p: p.GetTypeName() == "UsdrigFkDriver")
    layer = Sdf.Layer.CreateNew(str(rig_folder / "no_operators.usda"))
    layer.TransferContent(Sdf.Layer.FindOrOpen(str(rig)))
    layer.subLayerPaths = [s for s in layer.subLayerPaths if Path(layer.ComputeAbsolutePath(s)) != operators]
    layer.Save()
    lost = findings(rig_folder / "no_operators.usda", "rig.present")
    assert [(f.severity, f.message.startswith("the rig has no operators")) for f in lost] == [("error", True)]
    assert cli("validate", rig_folder / "no_operators.usda", "--rules", "rig.present").code == 1


def test_rig_present_warns_on_a_plain_skeleton(rig_folder, tmp_path, cli):
    """A DCC's export of the deformation skeleton (SkelRoot and Skeleton only) is not a rig:
    a warning, so it passes unless --strict."""
    rig = Usd.Stage.Open(str(rig_folder / "rig.usda"))
    source = _skel(rig)
    path = tmp_path / "export.usda"
    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(stage, "Y")
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    root = UsdSkel.Root.Define(stage, "/Biped")
    stage.SetDefaultPrim(root.GetPrim())
    skel = UsdSkel.Skeleton.Define(stage, "/Biped/Skeleton")
    for name in ("joints", "bindTransforms", "restTransforms"):
        skel.GetPrim().GetAttribute(name).Set(source.GetAttribute(name).Get())
    stage.Save()
    report = validate(path)
    assert [(f.rule, f.severity) for f in report.findings] == [("rig.present", "warning")]
    assert "plain skeleton" in report.findings[0].message
    assert cli("validate", path).code == 0
    assert cli("validate", path, "--strict").code == 1


def shot_layer(folder, name, sublayers, **metadata):
    """A shot (or animation) layer over other layers, authoring only the metadata given."""
    layer = Sdf.Layer.CreateNew(str(folder / name))
    layer.subLayerPaths = [f"./{s}" for s in sublayers]
    for key, value in metadata.items():
        layer.pseudoRoot.SetInfo(key, value)
    layer.defaultPrim = "Biped"
    layer.Save()
    return folder / name


def test_layers_metadata_compares_shots_with_their_rig(rig_folder):
    rig = ["rig.usda"]
    # a README-style shot: authors no metadata, so a stage on it is in centimetres
    readme = shot_layer(rig_folder, "shot_readme.usda", rig)
    bad = findings(readme, "layers.metadata")
    assert len(bad) == 1 and bad[0].severity == "error"
    assert "shot_readme.usda: metersPerUnit 0.01 (not authored" in bad[0].message and "rig's 1 " in bad[0].message
    good = shot_layer(rig_folder, "shot_good.usda", rig, upAxis="Y", metersPerUnit=1.0, timeCodesPerSecond=24.0)
    assert findings(good, "layers.metadata") == []
    other_rate = shot_layer(rig_folder, "shot_30.usda", rig, upAxis="Y", metersPerUnit=1.0, timeCodesPerSecond=30.0)
    assert [f.severity for f in findings(other_rate, "layers.metadata")] == ["warning"]  # the rig has no samples to move
    z_up = shot_layer(rig_folder, "shot_z.usda", rig, upAxis="Z", metersPerUnit=1.0)
    assert [f.message.split(":")[:2] for f in findings(z_up, "layers.metadata")] == [["shot_z.usda", " upAxis Z differs from the rig's Y (rig.usda)"]]
    # an animation layer over the good shot, stamped with USD's fallback units
    anim = shot_layer(rig_folder, "shot_good.anim.usda", ["shot_good.usda"], upAxis="Y", metersPerUnit=0.01)
    assert [f.message.split(":")[0] for f in findings(anim, "layers.metadata")] == ["shot_good.anim.usda"]
    # an animation layer beside the rig (bake --no-sublayer) is judged by what it authors
    beside = shot_layer(rig_folder, "beside.anim.usda", [], metersPerUnit=0.01)
    quiet = shot_layer(rig_folder, "quiet.anim.usda", [])
    shot = shot_layer(rig_folder, "shot_beside.usda", [beside.name, quiet.name, "rig.usda"], upAxis="Y",
                      metersPerUnit=1.0)
    assert [f.message.split(":")[0] for f in findings(shot, "layers.metadata")] == ["beside.anim.usda"]


def test_layers_metadata_frame_rate_when_the_rig_records_one(rig_folder):
    root = Sdf.Layer.FindOrOpen(str(rig_folder / "rig.usda"))
    layer = Sdf.Layer.CreateNew(str(rig_folder / "rig24.usda"))
    layer.TransferContent(root)
    layer.pseudoRoot.SetInfo("timeCodesPerSecond", 24.0)
    layer.Save()
    assert findings(rig_folder / "rig24.usda", "layers.metadata") == []  # the rig itself is the reference
    shot = shot_layer(rig_folder, "shot30.usda", ["rig24.usda"], upAxis="Y", metersPerUnit=1.0,
                      timeCodesPerSecond=30.0)
    assert [(f.severity, f.message) for f in findings(shot, "layers.metadata")] == [
        ("warning", "shot30.usda: timeCodesPerSecond 30 differs from the rig's 24 (rig24.usda)")]
    plain = shot_layer(rig_folder, "shot_plain.usda", ["rig24.usda"], upAxis="Y", metersPerUnit=1.0)
    assert findings(plain, "layers.metadata") == []  # USD's fallback of 24 agrees with a rig at 24


# --------------------------------------------------------------------------- batched checks

def test_positive_ignores_shot_animation_away_from_time_zero(rig_folder):
    """control.positive tests each FK control on its own frame: the shot's animation at
    other times must not leak into it (it judges the pose at time 0, as one control at a
    time would)."""
    def animate(stage):
        edit_positive(stage)
        op = UsdGeom.Xformable(prim(stage, "fk_upperarm_L_offset")).GetOrderedXformOps()[0]
        rest = op.Get()
        op.Set(rest, 0.0)
        op.Set(Gf.Matrix4d().SetRotate(Gf.Rotation(Gf.Vec3d(1, 0, 0), 180)) * rest, 1.0)  # later: bent the other way
    still = {f.prim for f in validate(broken(rig_folder, "positive_still", edit_positive), ["control.positive"]).findings}
    moving = {f.prim for f in validate(broken(rig_folder, "positive_moving", animate), ["control.positive"]).findings}
    assert moving == still and any(p.endswith("fk_forearm_R") for p in still)


def isolation_part_by_part(path):
    """The definition of rig.isolation, part by part: deactivate one part, validate the whole
    stage with pxr, rebuild the evaluator, compare the rest pose with the bind pose."""
    from pxr import UsdValidation

    from usdrig import schema
    from usdrig.errors import UsdrigError
    from usdrig.solve import Evaluator

    registry = UsdValidation.ValidationRegistry()
    context = UsdValidation.ValidationContext(
        [registry.GetOrLoadValidatorByName(m.name) for m in registry.GetAllValidatorMetadata()])
    stage = Usd.Stage.Open(str(path))
    stage.SetEditTarget(stage.GetSessionLayer())
    out = {}
    for part in [p for p in stage.Traverse() if schema.has_api(p, schema.PART_API)]:
        part.SetActive(False)
        usd = sorted(" ".join(f"{e.GetValidator().GetMetadata().name}: {e.GetMessage()}".split())
                     for e in context.Validate(stage) if e.GetType() == UsdValidation.ValidationErrorType.Error)
        try:
            ev = Evaluator(stage, str(path))
            error = np.abs(ev.evaluate([0.0]).world[0] - ev.rig.bind_world).max(axis=(1, 2))
            rest = {ev.rig.tokens[i]: float(error[i]) for i in np.nonzero(error > 1e-6)[0]}
        except UsdrigError as exc:
            rest = {"<error>": str(exc)}
        stage.GetPrimAtPath(part.GetPath()).ClearActive()
        out[part.GetName()] = (usd, rest)
    return out


def isolation_findings(report):
    out = {}
    for f in report.findings:
        if f.rule != "rig.isolation" or not f.message.startswith("without "):
            continue
        part, rest = f.message[len("without "):].split(": [", 1)
        rule, message = rest.split("] ", 1)
        usd, joints = out.setdefault(part, ([], {}))
        if rule == "usd.validation":
            usd.append(message)
        else:
            assert rule == "rig.rest", f.message
            token, size = message.split("joint ", 1)[1].split(" is ")
            joints[token] = size.split(" ")[0]
    return out


def edit_isolation_everywhere(stage):
    """Defects that show only without a part: the head is turned by two driven keys that
    cancel (one driven from the left arm, one from the left leg), and a physics joint
    points into the left arm."""
    from pxr import UsdPhysics

    head = prim(stage, "ctl_head_C")
    scope = prim(stage, "neck_C_operators")
    for name, settings, turn in (("dk_probe_arm", "settings_arm_L", 10.0), ("dk_probe_leg", "settings_leg_L", -10.0)):
        driver = prim(stage, settings).GetAttribute("usdrig:attr:ikFk")
        dk = stage.DefinePrim(scope.GetPath().AppendChild(name), "UsdrigDrivenKey")
        dk.CreateRelationship("usdrig:driven").SetTargets([head.GetPath()])
        dk.CreateRelationship("usdrig:driver").SetTargets([driver.GetPath()])
        dk.CreateAttribute("usdrig:drivenChannel", Sdf.ValueTypeNames.Token).Set("rotateX")
        value = driver.Get()
        dk.CreateAttribute("usdrig:driverValues", Sdf.ValueTypeNames.FloatArray).Set([value - 1, value + 1])
        dk.CreateAttribute("usdrig:drivenValues", Sdf.ValueTypeNames.FloatArray).Set([turn, turn])
    joint = UsdPhysics.FixedJoint.Define(stage, "/Biped/Rig/probe_joint")
    joint.CreateBody0Rel().SetTargets([prim(stage, "arm_L_controls").GetPath()])


def test_isolation_by_groups_matches_part_by_part(rig_folder):
    path = broken(rig_folder, "isolation_everywhere", edit_isolation_everywhere)
    expected = isolation_part_by_part(path)
    found = isolation_findings(validate(path, ["rig.isolation"]))
    assert set(expected["arm_L"][1]) and set(expected["leg_L"][1])  # the seeded defects do show
    assert any("non existent prim" in m for m in expected["arm_L"][0])
    for part, (usd, rest) in expected.items():
        got_usd, got_rest = found.get(part, ([], {}))
        assert sorted(got_usd) == usd, part
        assert set(got_rest) == set(rest), part
        for token, size in rest.items():
            assert got_rest[token] == f"{size:.3g}", (part, token)


def test_isolation_group_that_fails_is_checked_part_by_part(rig_folder, monkeypatch):
    """When the rig without a group of parts does not load, each part of the group is tried
    alone, so the finding names the part that breaks it and no other."""
    from usdrig import validate as checks

    real = checks._evaluator

    def fails_without_arm(stage, report):
        if not stage.GetPrimAtPath("/Biped/Rig/arm_L").IsActive():
            report.add("schema.targets", "/Biped/Rig/neck_C", "injected: needs arm_L")
            return None
        return real(stage, report)

    monkeypatch.setattr(checks, "_evaluator", fails_without_arm)
    report = validate(rig_folder / "rig.usda", ["rig.isolation"])
    assert [(f.prim, f.message) for f in report.findings] == [
        ("/Biped/Rig/arm_L", "without arm_L: [schema.targets] injected: needs arm_L")]


# --------------------------------------------------------------------------- behaviour rules

def edit_mirror_key(stage):
    """The right foot's roll keyed unlike the left's away from rest (rest still the bind pose)."""
    prim(stage, "dk_foot_roll_ball_R").GetAttribute("usdrig:drivenValues").Set(Vt.FloatArray([0, 0, 20, 0, 0]))


def edit_mirror_offset(stage):
    """A right FK offset turned about its bone: still on its joint, no longer the left's mirror image."""
    op = UsdGeom.Xformable(prim(stage, "fk_forearm_R_offset")).GetOrderedXformOps()[0]
    op.Set(Gf.Matrix4d().SetRotate(Gf.Rotation(Gf.Vec3d(0, 1, 0), 10)) * op.Get())


def edit_wrong_driver(stage):
    """The elbow driven by the hand's control, whole transform: the elbow leaves the upper arm."""
    driver = prim(stage, "drive_forearm_L")
    driver.GetAttribute("usdrig:channels").Set("transform")
    driver.GetRelationship("usdrig:control").SetTargets([prim(stage, "fk_hand_L").GetPath()])


def edit_twist_fraction(stage):
    prim(stage, "twist_forearm_L").GetAttribute("usdrig:fractions").Set(Vt.FloatArray([1 / 3, 1.5]))


def edit_twist_flipped(stage):
    """Source and reference swapped: the twist joints turn against the hand."""
    twist = prim(stage, "twist_forearm_R")
    source, reference = (twist.GetAttribute(n).Get() for n in ("usdrig:source", "usdrig:reference"))
    twist.GetAttribute("usdrig:source").Set(reference)
    twist.GetAttribute("usdrig:reference").Set(source)


def edit_off_joint(stage):
    """An FK control's offset moved 3 cm off its joint (FK drivers keep the offset: rest still fine)."""
    nudge_offset(stage, "fk_forearm_L_offset", (0, 0, 0.03))


def edit_goal_on_pole(stage):
    """The arm's IK goal pointed at its pole: the hand follows the pole, away from the IK hand."""
    prim(stage, "ik_arm_L").GetRelationship("usdrig:goal").SetTargets([prim(stage, "pole_arm_L").GetPath()])


def edit_late_driver(stage):
    """The upper arm re-driven by its FK control after the IK (stack position 300): the IK hand
    is no longer reached, though the goal is in reach."""
    source = prim(stage, "drive_upperarm_L")
    late = stage.DefinePrim(source.GetPath().GetParentPath().AppendChild("drive_upperarm_L_late"), "UsdrigFkDriver")
    for name in ("usdrig:joint", "usdrig:channels", "usdrig:space", "usdrig:influence"):
        late.CreateAttribute(name, source.GetAttribute(name).GetTypeName()).Set(source.GetAttribute(name).Get())
    late.CreateAttribute("usdrig:order", Sdf.ValueTypeNames.Int).Set(300)
    for name in ("usdrig:control", "usdrig:controlSpace", "usdrig:skeleton"):
        late.CreateRelationship(name).SetTargets(source.GetRelationship(name).GetTargets())


def edit_shear(stage):
    """A non-uniform scale op on the body's space: what hangs from it shears as it turns."""
    space = UsdGeom.Xformable(prim(stage, "spine_space_C"))
    space.AddScaleOp(opSuffix="squash").Set(Gf.Vec3f(1.0, 1.3, 1.0))


BEHAVIOUR_CASES = {  # case: (rule, edit, words the finding names: part, control, joint)
    "mirror_key": ("behaviour.mirror", edit_mirror_key, ("part leg_L", "ik_foot_L", "thigh_R")),
    "mirror_offset": ("behaviour.mirror", edit_mirror_offset, ("part arm_L", "fk_forearm_L", "forearm_L")),
    "wrong_driver": ("behaviour.lengths", edit_wrong_driver, ("part arm_L", "fk_hand_L", "forearm_L")),
    "twist_fraction": ("behaviour.twist", edit_twist_fraction, ("part arm_L", "fk_hand_L", "forearm_twist_02_L")),
    "twist_flipped": ("behaviour.twist", edit_twist_flipped, ("part arm_R", "forearm_twist_01_R")),
    "off_joint": ("behaviour.on-joint", edit_off_joint, ("part arm_L", "fk_forearm_L", "forearm_L")),
    "goal_on_pole": ("behaviour.on-joint", edit_goal_on_pole, ("part arm_L", "pole_arm_L", "hand_L")),
    "late_driver": ("behaviour.reach", edit_late_driver, ("part arm_L", "ik_hand_L", "hand_L")),
    "shear": ("behaviour.shear", edit_shear, ("part spine_C", "ctl_hips_C")),
}


@pytest.mark.parametrize("case", sorted(BEHAVIOUR_CASES))
def test_behaviour_rules_flag_seeded_defects(rig_folder, case, cli):
    """Each defect shows only when the rig moves (the structural rules pass it, or catch
    only a side effect): the behaviour rule flags it, naming the part, the control and the
    joint, with a figure."""
    rule, edit, words = BEHAVIOUR_CASES[case]
    path = broken(rig_folder, f"behaviour_{case}", edit)
    report = validate(path)
    found = [f for f in report.findings if f.rule == rule]
    assert found and {f.severity for f in found} == {"error"}, [(f.rule, f.message) for f in report.findings][:5]
    assert any(all(w in f.message for w in words) and re.search(r"\d\.\d", f.message)
               for f in found), [f.message for f in found]
    result = cli("validate", path, "--rules", rule)
    assert result.code == 1 and rule in result.out


def test_behaviour_findings_are_the_same_every_run(rig_folder):
    path = broken(rig_folder, "behaviour_twice", lambda stage: (edit_mirror_key(stage), edit_twist_fraction(stage)))
    first, second = validate(path).as_dict(), validate(path).as_dict()
    assert first == second and {f["rule"] for f in first["findings"]} >= {"behaviour.mirror", "behaviour.twist"}


def test_behaviour_poses_leave_the_stage_as_they_found_it(rig_folder):
    """The seeded poses live on the session layer only while they are solved, and one
    evaluator call solves them all."""
    from usdrig import behaviour, schema
    from usdrig.solve import Evaluator
    from usdrig.validate import Report

    stage = Usd.Stage.Open(str(rig_folder / "rig.usda"))
    session = stage.GetSessionLayer()
    session.pseudoRoot.customData = {"probe": 1}
    before = session.ExportToString()
    evaluator = Evaluator(stage)
    calls = []
    solve = evaluator.evaluate
    evaluator.evaluate = lambda times, **kw: calls.append(len(times)) or solve(times, **kw)
    controls = [p for p in stage.Traverse() if schema.has_api(p, schema.CONTROL_API)]
    batch = behaviour.poses(stage, evaluator, controls, Report("rig.usda", set(RULES)))
    assert session.ExportToString() == before and len(calls) == 1 and calls[0] == len(batch.times) > 40
    assert all(not a.GetTimeSamples() for c in controls for a in c.GetAttributes())
    assert np.isfinite(batch.world).all() and len(batch.sweeps) == 6  # the biped's twist distributions


FITS = Path(__file__).parent / "fits"


@pytest.mark.parametrize("fit, init", [("cesiumman", ["--biped", "--height", "1.507"]),
                                       ("fox", ["--quadruped", "--meters-per-unit", "0.01", "--height", "0.6"])])
def test_fitted_rigs_pass_every_rule(tmp_path, cli, fit, init):
    """Rigs fitted to real characters (tests/fits) behave too: 0 findings, behaviour included."""
    widgets = tmp_path / "w.usda"
    for args in (["init", *init, "-o", widgets], ["widgets", "set", widgets, "--from-json", FITS / f"{fit}.json"],
                 ["build", widgets, "-o", tmp_path / "rig.usda"]):
        assert cli(*args).code == 0
    result = cli("validate", tmp_path / "rig.usda", "--format", "json", "--strict")
    assert result.code == 0 and json.loads(result.out)["findings"] == [], result.out[:2000]


def test_twist_rule_tells_a_flip_from_a_wrap():
    """A twist joint whose measure wraps at a half turn (fraction 1, the hand twisted past
    180) is continuous; one that jumps (the old forearm flip: 120 degrees at once) is not."""
    from types import SimpleNamespace

    from usdrig.behaviour import _twist_problems, _unwrapped
    from usdrig.seeded_poses import TWIST_ANGLES

    sweep = SimpleNamespace(angles=TWIST_ANGLES, joints=[1])
    who = SimpleNamespace(names=["hand", "twist_02"])
    middle = int(np.argmin(np.abs(TWIST_ANGLES)))

    def problems(joint):
        wrapped = (np.stack([TWIST_ANGLES, joint], axis=1) + 180.0) % 360.0 - 180.0  # as measured
        return _twist_problems(sweep, _unwrapped(wrapped, middle), who)

    assert problems(TWIST_ANGLES * 2 / 3) == [] and problems(TWIST_ANGLES * 0.999) == []
    flip = TWIST_ANGLES * 2 / 3 - np.where(TWIST_ANGLES > 100, 120.0, 0.0)
    assert re.match(r"twist_02 jumps by 11\d degrees between twists of 98.3 and 103", problems(flip)[0])
    assert "1.5 of the twist" in problems(TWIST_ANGLES * 1.5)[0]
    assert "-0.5 of the twist" in problems(-TWIST_ANGLES * 0.5)[0]


# --------------------------------------------------------------------------- shot.ranges, behaviour.soft-ik

def test_shot_ranges_warn_naming_control_attribute_time_and_value(rig_folder, tmp_path, cli):
    """A shot's keys beyond an attribute's documented range are warned about (the rig alone
    gives none), and what the warning says the evaluator does with them is what it does:
    ikFk 1.3 poses the arm as 1 does, curl 200 is extrapolated past 180."""
    from rigtools import Posed, shot_over_copy

    shot = shot_over_copy(rig_folder, tmp_path)
    layer = Sdf.Layer.FindOrOpen(str(shot))
    layer.defaultPrim = "Biped"
    layer.pseudoRoot.SetInfo("upAxis", "Y")
    layer.pseudoRoot.SetInfo("metersPerUnit", 1.0)
    stage = Usd.Stage.Open(layer)
    keys = {("settings_arm_L", "ikFk"): {1: 0.0, 5: 1.3, 9: 1.0}, ("settings_arm_L", "softness"): {1: 2.0, 3: 150.0},
            ("settings_hand_L", "curl"): {1: 0.0, 7: 200.0, 8: 30.0}, ("ik_hand_L", "followChest"): {1: -0.5}}
    for (control, attr), samples in keys.items():
        for time, value in samples.items():
            prim(stage, control).GetAttribute(f"usdrig:attr:{attr}").Set(value, time)
    prim(stage, "settings_leg_L").GetAttribute("usdrig:attr:volume").Set(1.5)  # a default, no keys
    layer.Save()

    report = validate(shot)
    found = {f.message.split(":")[0]: f for f in report.findings}
    assert all(f.rule == "shot.ranges" and f.severity == "warning" for f in report.findings), report.findings
    assert set(found) == {"control settings_arm_L (part arm_L), attribute ikFk",
                          "control settings_arm_L (part arm_L), attribute softness",
                          "control settings_hand_L (part hand_L), attribute curl",
                          "control ik_hand_L (part arm_L), attribute followChest",
                          "control settings_leg_L (part leg_L), attribute volume"}, list(found)
    says = {key.split("attribute ")[1]: f.message.split(": ", 1)[1] for key, f in found.items()}
    assert says["ikFk"].startswith("1.3 at time 5 is outside its range 0..1: the evaluator clamps it to 1 (")
    assert says["ikFk"].endswith("(1 of 3 keys out of range)")
    assert says["softness"].startswith("150 at time 3 is outside its range 0..100: the evaluator clamps it to 100")
    assert says["curl"].startswith("200 at time 7 is outside its range -180..180: the evaluator extrapolates")
    assert says["followChest"].startswith("-0.5 at time 1 is outside its range 0..1: the evaluator clamps it to 0")
    assert says["volume"].startswith("1.5 at every time (its default) is outside its range 0..1: the evaluator "
                                     "clamps it to 1")
    assert found["control settings_hand_L (part hand_L), attribute curl"].prim.endswith("/settings_hand_L")
    assert cli("validate", shot).code == 0 and cli("validate", shot, "--strict").code == 1
    assert validate(rig_folder / "rig.usda", ["shot.ranges"]).findings == []

    posed = Posed(shot)
    over = posed.pos(5)
    posed.set("settings_arm_L", "ikFk", 1.0, 5)
    at_one = posed.pos(5)
    assert max(np.linalg.norm(over[n] - at_one[n]) for n in ("forearm_L", "hand_L")) < 1e-9
    curl = posed.pos(7)["index_end_L"]
    posed.set("settings_hand_L", "curl", 180.0, 7)
    assert np.linalg.norm(curl - posed.pos(7)["index_end_L"]) > 1e-3


def _ankle_pulled(rig: Path, softness: float) -> np.ndarray:
    """The IK ankle with the IK foot pulled 3 cm down, past full extension."""
    from rigtools import Posed

    posed = Posed(rig)
    posed.set("settings_leg_L", "ikFk", 1.0)
    posed.set("settings_leg_L", "softness", softness)
    posed.translate("ik_foot_L", (0.0, -0.03, 0.0))
    return posed.pos()["ankle_L"]


def test_soft_ik_warns_on_a_nearly_straight_limb(fresh, default_rigs, cli):
    """A leg whose widgets are in a line but for 1 degree builds and passes every other rule,
    but its softness has almost no room to act: warned, naming the IK, part, control and the
    figure. Softness 0 and 50 then pull the ankle to within the room the warning states,
    while on the default (bent) leg they differ by millimetres."""
    folder = fresh("biped")
    for name, xyz in (("knee_L", (0.1, 0.52, -0.006)), ("ankle_L", (0.11, 0.09, -0.02))):
        assert cli("widgets", "set", folder / "w.usda", name, *map(str, xyz)).code == 0
    assert cli("build", folder / "w.usda", "-o", folder / "rig.usda").code == 0
    report = validate(folder / "rig.usda")
    assert {f.rule for f in report.findings} == {"behaviour.soft-ik"}, report.findings[:3]
    assert [f.prim.rsplit("/", 1)[-1] for f in report.findings] == ["ik_leg_L", "ik_leg_R"]
    message = report.findings[0].message
    assert message.startswith("ik_leg_L (part leg_L, control settings_leg_L, attribute softness): "
                              "thigh_L-knee_L-ankle_L is nearly straight at rest"), message
    room_mm = float(re.search(r"\(([\d.e-]+) mm\)", message).group(1))
    assert 0.0 < room_mm < 0.1 and report.findings[0].severity == "warning"
    straight = np.linalg.norm(_ankle_pulled(folder / "rig.usda", 0.0) - _ankle_pulled(folder / "rig.usda", 50.0))
    bent = np.linalg.norm(_ankle_pulled(default_rigs["biped"] / "rig.usda", 0.0)
                          - _ankle_pulled(default_rigs["biped"] / "rig.usda", 50.0))
    assert straight <= room_mm * 1e-3 * 1.01 and bent > 1e-3, (straight, bent)


def test_partial_influence_on_mirrored_frames_stays_mirrored(default_rigs):
    """A right-side control-rig frame is its left partner's reflection (determinant -1);
    blending one by a partial influence (autoClavicle 0.5 fades an aim constraint in) kept
    the left clavicle and turned the right one 90 degrees, at rest (behaviour.mirror found
    it). The blend of two reflections is the reflection of the blend of their rotations."""
    from rigtools import Posed
    from scipy.spatial.transform import Rotation

    from usdrig.solve.linalg import blend

    def frame(rotvec, t, reflect):
        m = np.eye(4)
        m[:3, :3] = Rotation.from_rotvec(rotvec).as_matrix().T * 1.3
        m[3, :3] = t
        if reflect:
            m[0, :3] *= -1.0
        return m

    a, b = ((0.3, -0.2, 0.9), (1, 2, 3)), ((-1.1, 0.4, 0.2), (0, -1, 2))
    proper, reflected = np.zeros((4, 4)), np.zeros((4, 4))
    blend(frame(*a, False), frame(*b, False), 0.3, proper)
    blend(frame(*a, True), frame(*b, True), 0.3, reflected)
    proper[0, :3] *= -1.0
    assert np.abs(reflected - proper).max() < 1e-12

    posed = Posed(default_rigs["biped"] / "rig.usda")
    D = np.diag([-1.0, 1.0, 1.0, 1.0])
    for rotation in ((0, 0, 0), (22.3, 34.8, 31.6)):
        for side in "LR":
            posed.set(f"settings_arm_{side}", "autoClavicle", 0.5)
            posed.rotate(f"ctl_clavicle_{side}", rotation)
        world = posed.world()
        for joint in ("clavicle", "upperarm", "hand"):
            assert np.abs(D @ world[f"{joint}_L"] @ D - world[f"{joint}_R"]).max() < 1e-9, (rotation, joint)


def rotate_name(stage, control):
    return next(a.GetName() for a in prim(stage, control).GetAttributes() if a.GetName().startswith("xformOp:rotate"))


def test_a_shot_is_judged_over_the_rigs_rest_not_its_first_key(rig_folder):
    """A shot whose first key is far from rest (USD holds that key before it, so time 0 is
    the first pose) passes the rest rules: they judge the rig's rest without the shot's
    animation; an unkeyed pose (control defaults) is named once per control (control.zero)
    instead of flooding rig.rest and rig.isolation; a layer that changes the rig (an offset)
    is still judged, and the shot's own keys are still read (shot.ranges)."""
    def animate(stage):
        bend = prim(stage, "fk_forearm_L").GetAttribute(rotate_name(stage, "fk_forearm_L"))
        for time, value in ((1, (40, 0, 0)), (12, (80, 10, 0)), (24, (20, 0, 0))):
            bend.Set(Gf.Vec3f(*value), time)
        prim(stage, "ik_hand_L").GetAttribute("xformOp:translate").Set(Gf.Vec3d(0.2, 0.3, 0.1), 1)
        prim(stage, "settings_arm_L").GetAttribute("usdrig:attr:ikFk").Set(1.4, 5)

    report = validate(broken(rig_folder, "shot_first_key_off_rest", animate))
    assert [f.severity for f in report.findings if f.severity == "error"] == [], report.findings[:3]
    assert [f.rule for f in report.findings] == ["shot.ranges"]
    fk = Usd.Stage.Open(str(rig_folder / "shot_first_key_off_rest.usda"))  # the shot itself is untouched
    assert prim(fk, "settings_arm_L").GetAttribute("usdrig:attr:ikFk").GetTimeSamples() == [5.0]

    def posed_by_default(stage):  # the same keys, and an unkeyed pose (what a DCC writes as defaults)
        animate(stage)
        prim(stage, "ctl_world_C").GetAttribute(rotate_name(stage, "ctl_world_C")).Set(Gf.Vec3f(0, 90, 0))
        prim(stage, "ctl_head_C").GetAttribute("xformOp:translate").Set(Gf.Vec3d(0, 0.1, 0))
    rules, report = rules_fired(broken(rig_folder, "shot_posed_by_default", posed_by_default))
    assert rules == {"control.zero"}, [f.message for f in report.findings][:4]  # before: 1,036 errors
    assert {f.prim.rsplit("/", 1)[-1] for f in report.findings if f.rule == "control.zero"} == {"ctl_world_C", "ctl_head_C"}
    assert all("a default value in shot_posed_by_default.usda" in f.message
               for f in report.findings if f.rule == "control.zero" and "xformOp" in f.message)

    def offset_moved(stage):  # a layer that changes the rig (an offset) is still judged at rest
        animate(stage)
        offset = UsdGeom.Xformable(prim(stage, "fk_forearm_L_offset")).GetOrderedXformOps()[0]
        offset.Set(Gf.Matrix4d(offset.Get()).SetTranslateOnly(Gf.Matrix4d(offset.Get()).ExtractTranslation()
                                                                + Gf.Vec3d(0, 0.05, 0)))
    rules, report = rules_fired(broken(rig_folder, "shot_offset_moved", offset_moved))
    assert {"behaviour.on-joint", "mirror.partners"} <= rules
    assert any("fk_forearm_L" in f.prim for f in report.findings if f.rule == "behaviour.on-joint")


def test_the_readmes_shot_validates_and_bakes(rig_folder, tmp_path, cli):
    """The shot the README shows, pasted beside a rig as written, is a clean shot."""
    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    text = re.search(r"```usda\n(#usda 1.0\n.*?subLayers = \[@./rig.usda@\].*?)```", readme, re.S).group(1)
    for f in rig_folder.glob("rig*.usda"):
        shutil.copy(f, tmp_path / f.name)
    (tmp_path / "shot.usda").write_text(text)
    report = validate(tmp_path / "shot.usda")
    assert [f for f in report.findings if f.severity == "error"] == [], report.findings[:3]
    run_ok(cli, "bake", tmp_path / "shot.usda", "-o", tmp_path / "shot.anim.usda")
    assert [f for f in validate(tmp_path / "shot.anim.usda").findings if f.severity == "error"] == []
