"""Bad input: a one-line error naming file and prim, exit code 2, no output, inputs untouched."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from pxr import Gf, Sdf

from conftest import run_ok

LEG = "/Widgets/root_C/hips_C/thigh_L"


def snapshot(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir()) if p.is_file()}


def assert_fails_cleanly(cli, folder: Path, *args, expect: tuple[str, ...]):
    before = snapshot(folder)
    result = cli(*args)
    assert result.code == 2, result.err
    lines = result.err.strip().splitlines()
    assert len(lines) == 1, result.err
    assert "Traceback" not in result.err
    for text in expect:
        assert text in lines[0], lines[0]
    assert snapshot(folder) == before  # no output, no temporary files, inputs byte-identical
    return lines[0]


def user_prim(folder: Path, path: str) -> tuple[Sdf.Layer, Sdf.PrimSpec]:
    """A prim spec in the user's widget layer (overs above it), as a DCC would author it."""
    layer = Sdf.Layer.FindOrOpen(str(folder / "w.usda"))
    return layer, Sdf.CreatePrimInLayer(layer, path)


def define_widget(folder: Path, path: str, **fields) -> None:
    layer, spec = user_prim(folder, path)
    spec.specifier = Sdf.SpecifierDef
    spec.typeName = "Xform"
    spec.SetInfo("apiSchemas", Sdf.TokenListOp.Create(prependedItems=["UsdrigWidgetAPI"]))
    for name, value in fields.items():
        attr = Sdf.AttributeSpec(spec, f"usdrig:widget:{name}",
                                 Sdf.ValueTypeNames.String if name == "part" else Sdf.ValueTypeNames.Token,
                                 Sdf.VariabilityUniform)
        attr.default = value
    layer.Save()


def build_args(folder: Path):
    return ("build", folder / "w.usda", "-o", folder / "rig.usda")


def test_missing_file(cli, tmp_path):
    assert_fails_cleanly(cli, tmp_path, "build", tmp_path / "nope.usda", "-o", tmp_path / "rig.usda",
                         expect=("nope.usda", "not found"))


def test_directory_is_not_a_file(cli, tmp_path):
    (tmp_path / "d.usda").mkdir()
    assert_fails_cleanly(cli, tmp_path, "build", tmp_path / "d.usda", "-o", tmp_path / "rig.usda",
                         expect=("d.usda", "not a file"))


@pytest.mark.parametrize("name,data", [
    ("garbage.usda", b"this is not usd at all {{{"),
    ("truncated.usda", b"#usda 1.0\n(\n    defaultPrim = \"Widgets\"\n"),
    ("binary.usdc", bytes(range(256)) * 4),
    ("notes.txt", b"hello"),
])
def test_not_a_usd_layer(cli, tmp_path, name, data):
    (tmp_path / name).write_bytes(data)
    assert_fails_cleanly(cli, tmp_path, "build", tmp_path / name, "-o", tmp_path / "rig.usda", expect=(name,))


def test_plain_usd_without_widgets(cli, tmp_path):
    (tmp_path / "plain.usda").write_text('#usda 1.0\ndef Xform "World" {}\n')
    assert_fails_cleanly(cli, tmp_path, "build", tmp_path / "plain.usda", "-o", tmp_path / "rig.usda",
                         expect=("plain.usda", "template"))


def test_unknown_template_at_init(cli, tmp_path):
    assert_fails_cleanly(cli, tmp_path, "init", "--template", "dragon", "-o", tmp_path / "w.usda",
                         expect=("unknown template 'dragon'",))


def test_unknown_template_in_widget_layer(cli, fresh):
    folder = fresh("biped")
    path = folder / "w.template.usda"
    path.write_text(path.read_text().replace('string plan = "biped"', 'string plan = "dragon"'))
    assert_fails_cleanly(cli, folder, *build_args(folder), expect=("w.template.usda", "unknown template 'dragon'"))


def test_missing_template_copy(cli, fresh):
    folder = fresh("biped")
    (folder / "w.template.usda").unlink()
    assert_fails_cleanly(cli, folder, *build_args(folder), expect=("w.usda", "w.template.usda"))


def test_missing_required_widget(cli, fresh):
    folder = fresh("biped")
    layer, spec = user_prim(folder, f"{LEG}/knee_L")
    spec.active = False
    layer.Save()
    assert_fails_cleanly(cli, folder, *build_args(folder),
                         expect=("w.usda", f"{LEG}", "missing widget 'knee'", "leg_L"))


def test_zero_length_bone(cli, fresh):
    folder = fresh("biped")
    run_ok(cli, "widgets", "set", folder / "w.usda", "knee_L", 0.09, 0.95, 0.0)  # onto the thigh
    assert_fails_cleanly(cli, folder, *build_args(folder),
                         expect=("w.usda", f"{LEG}/knee_L", "zero-length bone", "thigh_L"))


@pytest.mark.parametrize("value", ["nan", "inf", "-inf"])
def test_non_finite_position(cli, fresh, value):
    folder = fresh("quadruped")
    layer, spec = user_prim(folder, "/Widgets/root_C/pelvis_C/tail_01_C")
    attr = Sdf.AttributeSpec(spec, "xformOp:translate", Sdf.ValueTypeNames.Double3)
    attr.default = Gf.Vec3d(0.0, float(value), 0.0)
    layer.Save()
    assert_fails_cleanly(cli, folder, *build_args(folder),
                         expect=("w.usda", "/Widgets/root_C/pelvis_C/tail_01_C", "not finite"))


def test_widgets_set_refuses_nan(cli, fresh):
    folder = fresh("biped")
    assert_fails_cleanly(cli, folder, "widgets", "set", folder / "w.usda", "knee_L", "nan", "0", "0",
                         expect=("knee_L", "finite"))


def test_cyclic_hierarchy_by_override(cli, fresh):
    folder = fresh("biped")
    layer, spec = user_prim(folder, "/Widgets/root_C/hips_C")
    spec.referenceList.Prepend(Sdf.Reference(primPath="/Widgets/root_C"))
    layer.Save()
    assert_fails_cleanly(cli, folder, *build_args(folder), expect=("w.usda", "/Widgets/root_C/hips_C", "cyclic hierarchy"))


def test_widget_claimed_by_another_part(cli, fresh):
    folder = fresh("biped")
    define_widget(folder, f"{LEG}/knee_L/ankle_L/heel_L2", name="heel", part="arm_L", partType="arm",
                  side="L", kind="pivot")
    assert_fails_cleanly(cli, folder, *build_args(folder),
                         expect=("w.usda", f"{LEG}/knee_L/ankle_L/heel_L2", "not a widget of a arm part"))


def test_hierarchy_broken_by_override(cli, fresh):
    folder = fresh("biped")
    # The left shin widget is deactivated and re-made directly under the hips: the left leg
    # part now has a knee whose parent is not its thigh.
    layer, spec = user_prim(folder, f"{LEG}/knee_L")
    spec.active = False
    layer.Save()
    define_widget(folder, "/Widgets/root_C/hips_C/knee_L", name="knee", part="leg_L", partType="leg",
                  side="L", kind="joint")
    assert_fails_cleanly(cli, folder, *build_args(folder),
                         expect=("w.usda", "/Widgets/root_C/hips_C/knee_L", "hierarchy broken", "thigh_L"))


def test_duplicate_widget_name(cli, fresh):
    folder = fresh("biped")
    define_widget(folder, "/Widgets/root_C/knee_L", name="knee", part="leg_L", partType="leg",
                  side="L", kind="joint")
    assert_fails_cleanly(cli, folder, *build_args(folder), expect=("w.usda", "duplicate widget name 'knee_L'"))


def test_up_axis_mismatch(cli, fresh):
    folder = fresh("biped")
    path = folder / "w.usda"
    path.write_text(path.read_text().replace('upAxis = "Y"', 'upAxis = "Z"'))
    assert_fails_cleanly(cli, folder, *build_args(folder), expect=("w.usda", "up-axis mismatch", "/Widgets"))


def test_units_mismatch(cli, fresh):
    folder = fresh("biped")
    path = folder / "w.usda"
    path.write_text(path.read_text().replace("metersPerUnit = 1", "metersPerUnit = 0.01"))
    assert_fails_cleanly(cli, folder, *build_args(folder), expect=("w.usda", "metersPerUnit mismatch"))


def test_colinear_limb(cli, fresh, tmp_path):
    folder = fresh("biped")
    # Knee exactly between hip and ankle: the leg has no bend plane.
    (tmp_path / "p.json").write_text('{"knee_L": [0.10, 0.52, -0.01], "ankle_L": [0.11, 0.09, -0.02]}')
    run_ok(cli, "widgets", "set", folder / "w.usda", "--from-json", tmp_path / "p.json")
    assert_fails_cleanly(cli, folder, *build_args(folder), expect=("w.usda", f"{LEG}/knee_L", "colinear"))


@pytest.mark.parametrize("target", ["w.usda", "w.template.usda"])
def test_output_may_not_overwrite_an_input(cli, fresh, target):
    folder = fresh("biped")
    assert_fails_cleanly(cli, folder, "build", folder / "w.usda", "-o", folder / target,
                         expect=(target, "overwrite an input"))


def test_output_folder_is_a_file(cli, fresh):
    folder = fresh("biped")  # (a missing output folder is created: tests/test_writes.py)
    assert_fails_cleanly(cli, folder, "build", folder / "w.usda", "-o", folder / "w.usda" / "sub" / "rig.usda",
                         expect=("w.usda is not a folder",))


def test_bad_arguments_exit_2(cli, tmp_path):
    assert cli("init", "-o", tmp_path / "w.usda").code == 2  # no template chosen
    assert cli("init", "--biped", "--up-axis", "X", "-o", tmp_path / "w.usda").code == 2
    assert cli("init", "--biped", "--height", "-1", "-o", tmp_path / "w.usda").code == 2
    assert cli("build").code == 2
    assert list(tmp_path.iterdir()) == []


def test_unknown_part_for_add(cli, fresh):
    folder = fresh("biped")
    assert_fails_cleanly(cli, folder, "widgets", "add", folder / "w.usda", "wing", "--parent", "chest_C",
                         expect=("unknown body part type 'wing'",))
    assert_fails_cleanly(cli, folder, "widgets", "add", folder / "w.usda", "tail", "--parent", "nobody_C",
                         expect=("w.usda", "no widget named 'nobody_C'"))


def _delete_part(folder: Path, part: str) -> None:
    """Remove a body part from every rig layer, as a hand edit that deletes it (not deactivates)."""
    for layer_file in folder.glob("rig*.usda"):
        layer = Sdf.Layer.FindOrOpen(str(layer_file))
        rig_group = layer.GetPrimAtPath("/Biped/Rig")
        if rig_group is not None and part in rig_group.nameChildren:
            del rig_group.nameChildren[part]
            layer.Save()


@pytest.mark.parametrize("part", ["arm_L", "spine_C", "root_C"])
def test_deleted_part_still_evaluates(cli, default_rigs, tmp_path, part):
    """Targets gone with a deleted part drop out (isolation), unlike a target missing inside a
    part that is still there (the bad-input corpus): the rest still evaluates to the bind pose."""
    import json
    import shutil

    folder = tmp_path / "rig"
    shutil.copytree(default_rigs["biped"], folder)
    _delete_part(folder, part)
    from pxr import Usd

    assert not Usd.Stage.Open(str(folder / "rig.usda")).GetPrimAtPath(f"/Biped/Rig/{part}")
    result = run_ok(cli, "eval", folder / "rig.usda", "--matrices")
    full = json.loads(run_ok(cli, "eval", default_rigs["biped"] / "rig.usda", "--matrices").out)
    joints = json.loads(result.out)["joints"]
    for token, matrix in joints.items():  # rest = bind, with or without the part
        assert abs(np.array(matrix) - np.array(full["joints"][token])).max() < 1e-6, token
