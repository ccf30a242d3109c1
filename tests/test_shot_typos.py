"""Misspelt names in a shot (shot_typos.py): a control, op or attribute the rig lacks is
refused by every command that evaluates or rewrites the shot (one line naming file and
prim, exit 2, nothing written) and reported by validate as shot.unknown; what a shot may
legitimately say (overs on prims other layers define, a DCC's attributes, suffixed ops, a
rotate op of another order it names in xformOpOrder) still evaluates. Also the file in the
evaluator's value errors, and argparse's errors in one line."""
from __future__ import annotations

import math
import shutil
from pathlib import Path

import numpy as np
import pytest
from pxr import Gf, Sdf, Usd

import usdrig
from usdrig import shot_typos
from usdrig.errors import UsdrigError
from usdrig.layers import apply_metadata, stage_metadata
from usdrig.solve import Evaluator
from usdrig.validate import validate

F, D3, F3, S = Sdf.ValueTypeNames.Float, Sdf.ValueTypeNames.Double3, Sdf.ValueTypeNames.Float3, Sdf.ValueTypeNames.String


@pytest.fixture(scope="module")
def paths(default_rigs):
    """Control (and offset) paths of the default biped by name."""
    stage = Usd.Stage.Open(str(default_rigs["biped"] / "rig.usda"))
    return {p.GetName(): p.GetPath() for p in stage.Traverse()}


def new_shot(default_rigs, folder: Path, sublayers=("./rig.usda",)) -> Sdf.Layer:
    for f in default_rigs["biped"].glob("rig*.usda"):
        shutil.copy(f, folder / f.name)
    layer = Sdf.Layer.CreateNew(str(folder / "shot.usda"))
    layer.subLayerPaths[:] = list(sublayers)
    layer.startTimeCode, layer.endTimeCode = 1, 2
    apply_metadata(layer, stage_metadata(Usd.Stage.Open(str(folder / "rig.usda"))))
    layer.defaultPrim = "Biped"
    return layer


def author(layer: Sdf.Layer, path, name: str, type_name, value, time: float | None = None) -> None:
    spec = Sdf.CreatePrimInLayer(layer, Sdf.Path(str(path)))  # overs down to the prim
    attr = layer.GetAttributeAtPath(spec.path.AppendProperty(name)) or Sdf.AttributeSpec(spec, name, type_name)
    if time is None:
        attr.default = value
    else:
        layer.SetTimeSample(attr.path, time, value)


def _misplaced(p):  # the control under a misspelt offset: an over-only prim path
    offset = p["settings_arm_L_offset"]
    return offset.GetParentPath().AppendChild("settings_arm_L_offsett").AppendChild("settings_arm_L"), \
        "usdrig:attr:ikFk", F, 1.0


def _control(p):  # a misspelt control (and its offset)
    offset = p["ik_hand_L_offset"]
    return offset.GetParentPath().AppendChild("ik_hnd_L_offset").AppendChild("ik_hnd_L"), \
        "xformOp:translate", D3, Gf.Vec3d(0, 1, 0)


TYPOS = {
    "misplaced-control": (_misplaced, ("settings_arm_L_offsett/settings_arm_L", "no control settings_arm_L at this "
                                       "path", str(Sdf.Path("settings_arm_L_offset/settings_arm_L")))),
    "control": (_control, ("ik_hnd_L_offset/ik_hnd_L", "no control ik_hnd_L in the rig (did you mean ik_hand_L?)")),
    "op-name": (lambda p: (p["ik_hand_L"], "xformOp:translat", D3, Gf.Vec3d(0, 1, 0)),
                ("ik_hand_L", "xformOp:translat", "(did you mean xformOp:translate?)")),
    "op-not-in-order": (lambda p: (p["ik_hand_L"], "xformOp:rotateXYZ", F3, Gf.Vec3f(10, 0, 0)),
                        ("ik_hand_L", "does not name xformOp:rotateXYZ", "(did you mean xformOp:rotateZXY?)")),
    "attribute": (lambda p: (p["settings_arm_L"], "usdrig:attr:ikfk", F, 1.0),
                  ("settings_arm_L", "no attribute usdrig:attr:ikfk", "(did you mean usdrig:attr:ikFk?)")),
}


def typo_shot(default_rigs, folder, paths, kind) -> tuple[Path, str]:
    """A shot holding one typo of `kind`; returns it and the prim its error names."""
    make, _ = TYPOS[kind]
    prim, name, type_name, value = make(paths)
    layer = new_shot(default_rigs, folder)
    author(layer, prim, name, type_name, value)
    layer.Save()
    return folder / "shot.usda", str(prim)


def snapshot(folder: Path) -> dict:
    return {p.name: p.read_bytes() for p in folder.iterdir()}


def assert_refused(result, shot: Path, prim: str, expect) -> None:
    assert result.code == 2, (result.code, result.err)
    assert result.out == "" and len(result.err.splitlines()) == 1, result.err
    assert result.err.startswith(f"usdrig: error: {shot}:{prim}: "), result.err
    for text in expect:
        assert text in result.err, result.err


@pytest.mark.parametrize("kind", sorted(TYPOS))
def test_eval_and_bake_refuse_a_typo(default_rigs, tmp_path, paths, cli, kind):
    shot, prim = typo_shot(default_rigs, tmp_path, paths, kind)
    before = snapshot(tmp_path)
    assert_refused(cli("eval", shot, "--time", "1"), shot, prim, TYPOS[kind][1])
    assert_refused(cli("bake", shot, "-o", tmp_path / "baked.usda"), shot, prim, TYPOS[kind][1])
    assert snapshot(tmp_path) == before  # nothing written, the shot untouched


@pytest.mark.parametrize("kind", sorted(TYPOS))
def test_validate_reports_a_typo_as_shot_unknown(default_rigs, tmp_path, paths, cli, kind):
    shot, prim = typo_shot(default_rigs, tmp_path, paths, kind)
    report = validate(shot, ["shot.unknown", "shot.ranges"])
    assert [(f.rule, f.severity, f.prim) for f in report.findings] == [("shot.unknown", "error", prim)]
    for text in TYPOS[kind][1][1:]:
        assert text in report.findings[0].message
    result = cli("validate", shot, "--rules", "shot.unknown")
    assert result.code == 1 and "shot.unknown" in result.out and "Traceback" not in result.err


def test_validate_of_an_undeclared_attribute_runs_every_rule(default_rigs, tmp_path, paths, cli):
    """The reviewer's shot: `float usdrig:attr:ikfk = 1` crashed shot.ranges (an attribute
    without limits); now every rule runs and shot.unknown names it."""
    shot, prim = typo_shot(default_rigs, tmp_path, paths, "attribute")
    result = cli("validate", shot, "--format", "json")
    assert result.code == 1 and "Traceback" not in result.err, result.err
    import json
    findings = json.loads(result.out)["findings"]
    assert [(f["rule"], f["prim"]) for f in findings] == [("shot.unknown", prim)], findings


def test_pose_save_and_the_api_refuse_a_typo(default_rigs, tmp_path, paths, cli):
    shot, prim = typo_shot(default_rigs, tmp_path, paths, "control")
    assert_refused(cli("pose", "save", shot, "--time", "1", "-o", tmp_path / "p.usda"), shot, prim, ("ik_hnd_L",))
    assert not (tmp_path / "p.usda").exists()
    with pytest.raises(UsdrigError, match="did you mean ik_hand_L"):
        usdrig.Evaluator(str(shot))


def _joints(shot: Path, time: float = 1.0) -> np.ndarray:
    return Evaluator(Usd.Stage.Open(str(shot)), str(shot)).evaluate([time]).world[0]


def test_legitimate_shot_opinions_evaluate(default_rigs, tmp_path, paths, cli):
    """Overs on prims another layer defines (a prop under the rig group, the skeleton), a
    DCC's own attributes (on controls too), a suffixed op the shot adds to a control's
    xformOpOrder, and a part the shot deactivates with keys left under it: no finding, and
    the shot evaluates to the pose its real keys give."""
    props = Sdf.Layer.CreateNew(str(tmp_path / "props.usda"))
    prop = Sdf.CreatePrimInLayer(props, paths["arm_L"].GetParentPath().AppendChild("prop_C"))
    prop.specifier, prop.typeName = Sdf.SpecifierDef, "Xform"
    props.Save()
    layer = new_shot(default_rigs, tmp_path, ("./props.usda", "./rig.usda"))
    author(layer, prop.path, "xformOp:translate", D3, Gf.Vec3d(1, 0, 0))
    author(layer, prop.path, "usdrig:attr:anything", F, 1.0)  # not a control: none of the rig's business
    author(layer, paths["Skeleton"], "maya:notes", S, "hi")
    author(layer, paths["ik_hand_L_offset"], "maya:locked", Sdf.ValueTypeNames.Bool, True)
    author(layer, paths["ik_hand_L"], "userProperties:note", S, "take 3")
    hand = paths["fk_hand_L"]
    author(layer, hand, "xformOp:rotateXYZ:rotateAxis", F3, Gf.Vec3f(0, 0, 0))
    author(layer, hand, "xformOpOrder", Sdf.ValueTypeNames.TokenArray, ["xformOp:rotateYZX", "xformOp:rotateXYZ:rotateAxis"])
    author(layer, paths["fk_forearm_L"], "xformOp:rotateYZX", F3, Gf.Vec3f(0, 0, 30), 1.0)
    layer.Save()
    shot = tmp_path / "shot.usda"
    assert shot_typos.find(Usd.Stage.Open(str(shot)), str(shot)) == []
    assert cli("eval", shot, "--time", "1").code == 0
    keyed = _joints(shot)

    # the same key on a plain shot: the legitimate extras change nothing
    plain = tmp_path / "plain"
    plain.mkdir()
    other = new_shot(default_rigs, plain)
    author(other, paths["fk_forearm_L"], "xformOp:rotateYZX", F3, Gf.Vec3f(0, 0, 30), 1.0)
    other.Save()
    np.testing.assert_allclose(keyed, _joints(plain / "shot.usda"), atol=1e-9)
    rest = _joints(default_rigs["biped"] / "rig.usda")
    assert np.abs(keyed[:, 3, :3] - rest[:, 3, :3]).max() > 1e-3  # the key moved the hand

    # a part deactivated by the shot: what it keys below is not read, by intent
    layer = Sdf.Layer.FindOrOpen(str(shot))
    Sdf.CreatePrimInLayer(layer, paths["arm_L"]).active = False
    layer.Save()
    assert shot_typos.find(Usd.Stage.Open(str(shot)), str(shot)) == []


def test_a_rotate_op_the_shot_names_in_xform_op_order_evaluates(default_rigs, tmp_path, paths, cli):
    """docs/rig.md: a shot may turn a control through another rotate op by naming it in
    xformOpOrder. 30 degrees about Z alone is the same turn in either order."""
    forearm = paths["fk_forearm_L"]
    layer = new_shot(default_rigs, tmp_path)
    author(layer, forearm, "xformOpOrder", Sdf.ValueTypeNames.TokenArray, ["xformOp:rotateXYZ"])
    author(layer, forearm, "xformOp:rotateXYZ", F3, Gf.Vec3f(0, 0, 30), 1.0)
    layer.Save()
    shot = tmp_path / "shot.usda"
    assert validate(shot, ["shot.unknown"]).findings == []
    assert cli("bake", shot, "-o", tmp_path / "baked.usda").code == 0
    plain = tmp_path / "plain"
    plain.mkdir()
    other = new_shot(default_rigs, plain)
    author(other, forearm, "xformOp:rotateYZX", F3, Gf.Vec3f(0, 0, 30), 1.0)
    other.Save()
    np.testing.assert_allclose(_joints(shot), _joints(plain / "shot.usda"), atol=1e-9)


def test_a_shot_keying_the_old_op_after_changing_the_order_is_told(default_rigs, tmp_path, paths):
    """The shot names rotateXYZ in the order but keys rotateYZX: those keys would be lost."""
    forearm = paths["fk_forearm_L"]
    layer = new_shot(default_rigs, tmp_path)
    author(layer, forearm, "xformOpOrder", Sdf.ValueTypeNames.TokenArray, ["xformOp:rotateXYZ"])
    author(layer, forearm, "xformOp:rotateXYZ", F3, Gf.Vec3f(0, 0, 0))
    author(layer, forearm, "xformOp:rotateYZX", F3, Gf.Vec3f(0, 0, 30), 1.0)
    layer.Save()
    shot = tmp_path / "shot.usda"
    with pytest.raises(UsdrigError, match=r"shot.usda:.*fk_forearm_L: .*does not name xformOp:rotateYZX"):
        Evaluator(Usd.Stage.Open(str(shot)), str(shot))


def test_a_typo_in_an_animation_sublayer_names_that_layer(default_rigs, tmp_path, paths, cli):
    """shot.usda -> anim.usda -> rig.usda: the misspelt attribute is in anim.usda, and the error says so."""
    for f in default_rigs["biped"].glob("rig*.usda"):
        shutil.copy(f, tmp_path / f.name)
    anim = Sdf.Layer.CreateNew(str(tmp_path / "anim.usda"))
    anim.subLayerPaths.append("./rig.usda")
    author(anim, paths["settings_arm_L"], "usdrig:attr:stretchh", F, 1.0)
    anim.Save()
    shot = Sdf.Layer.CreateNew(str(tmp_path / "shot.usda"))
    shot.subLayerPaths.append("./anim.usda")
    shot.Save()
    result = cli("eval", tmp_path / "shot.usda")
    assert result.code == 2 and result.err.startswith(f"usdrig: error: {tmp_path / 'anim.usda'}:"), result.err
    assert "did you mean usdrig:attr:stretch?" in result.err


@pytest.mark.parametrize("value, type_name, expect", [
    ({1.0: 0.0, 2.0: math.nan}, F, "usdrig:attr:stretch: time samples are not finite"),
    ("one", S, "usdrig:attr:stretch: value of type str is not numeric"),
])
def test_value_errors_name_the_file(default_rigs, tmp_path, paths, cli, value, type_name, expect):
    layer = new_shot(default_rigs, tmp_path)
    if isinstance(value, dict):
        for t, v in value.items():
            author(layer, paths["settings_arm_L"], "usdrig:attr:stretch", type_name, v, t)
    else:
        author(layer, paths["settings_arm_L"], "usdrig:attr:stretch", type_name, value)
    layer.Save()
    shot = tmp_path / "shot.usda"
    for args in (("eval", shot, "--time", "1"), ("bake", shot, "-o", tmp_path / "b.usda")):
        result = cli(*args)
        assert result.code == 2 and len(result.err.splitlines()) == 1, result.err
        assert result.err == f"usdrig: error: {shot}:{paths['settings_arm_L']}.{expect}\n"
    assert not (tmp_path / "b.usda").exists()
