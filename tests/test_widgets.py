"""init and the widget editing commands: layers, set, mirror, add, list, conventions."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from pxr import Sdf

from conftest import M, leaf, run_ok, widget_positions, world_joints

REPO = Path(__file__).resolve().parents[1]


def joint_positions(rig: Path) -> dict[str, np.ndarray]:
    tokens, world = world_joints(rig)
    return {leaf(t): world[i, 3, :3] for i, t in enumerate(tokens)}


def test_committed_templates_are_current(tmp_path):
    from usdrig.template import regenerate

    for written in regenerate(tmp_path):
        committed = REPO / "templates" / Path(written).name
        assert Path(written).read_text() == committed.read_text(), "run python -m usdrig.template"


def test_user_layer_is_sparse_and_self_contained(default_rigs):
    folder = default_rigs["biped"]
    user = Sdf.Layer.FindOrOpen(str(folder / "w.usda"))
    assert list(user.subLayerPaths) == ["./w.template.usda"]
    assert list(user.rootPrims) == []  # no opinions until the user makes some
    assert user.defaultPrim == "Widgets"
    # Opens with plain pxr, without usdrig (or its plugin), and sees every widget move.
    code = (
        "import sys; from pxr import Usd, UsdGeom\n"
        "s = Usd.Stage.Open(sys.argv[1])\n"
        "p = s.GetPrimAtPath('/Widgets/root_C/hips_C/thigh_L/knee_L')\n"
        "print(UsdGeom.Xformable(p).ComputeLocalToWorldTransform(0).ExtractTranslation()[1])\n"
        "print(all(l.realPath.startswith(sys.argv[2]) for l in s.GetLayerStack(False)))\n"
    )
    out = subprocess.run([sys.executable, "-c", code, str(folder / "w.usda"), str(folder)],
                         capture_output=True, text=True, check=True).stdout.split()
    assert float(out[0]) == pytest.approx(0.519) and out[1] == "True"


def test_widget_has_api_schema_and_display_geometry(default_rigs):
    from pxr import Usd, UsdGeom

    stage = Usd.Stage.Open(str(default_rigs["biped"] / "w.usda"))
    prim = stage.GetPrimAtPath("/Widgets/root_C/hips_C/spine_01_C/spine_02_C/spine_03_C/chest_C/clavicle_L")
    assert prim.GetTypeName() == "Xform" and prim.HasAPI("UsdrigWidgetAPI")
    assert prim.GetAttribute("usdrig:widget:side").Get() == "L"
    assert prim.GetAttribute("usdrig:widget:part").Get() == "arm_L"
    assert prim.GetRelationship("usdrig:widget:mirror").GetTargets()[0].name == "clavicle_R"
    display = prim.GetChild("display")
    assert display.GetTypeName() == "Scope"
    kinds = {c.GetName(): c.GetTypeName() for c in display.GetChildren()}
    assert kinds == {"sphere": "Sphere", "rings": "BasisCurves", "link": "BasisCurves"}
    link = UsdGeom.BasisCurves(display.GetChild("link")).GetPointsAttr().Get()
    chest = stage.GetPrimAtPath(prim.GetPath().GetParentPath())
    to_parent = np.array(UsdGeom.Xformable(chest).ComputeLocalToWorldTransform(0).ExtractTranslation()) - \
        np.array(UsdGeom.Xformable(prim).ComputeLocalToWorldTransform(0).ExtractTranslation())
    assert np.allclose(np.array(link[1]), to_parent, atol=1e-6)


def test_biped_has_every_design_widget(default_rigs):
    names = set(widget_positions(default_rigs["biped"]))
    required = ["root_C", "hips_C", "spine_01_C", "spine_02_C", "spine_03_C", "chest_C", "neck_01_C",
                "neck_02_C", "head_C", "head_end_C", "jaw_C"]
    for side in "LR":
        required += [f"{n}_{side}" for n in ("clavicle", "upperarm", "forearm", "hand", "thigh", "knee",
                                              "ankle", "ball", "toe", "heel", "bank_in", "bank_out",
                                              "thumb_01", "thumb_02", "thumb_03")]
        for f in ("index", "middle", "ring", "pinky"):
            required += [f"{f}_{j}_{side}" for j in ("meta", "01", "02", "03")]
    assert not set(required) - names
    positions = widget_positions(default_rigs["biped"])
    assert positions["head_end_C"][1] == pytest.approx(1.8)


def test_quadruped_has_every_design_widget(default_rigs):
    names = set(widget_positions(default_rigs["quadruped"]))
    required = ["root_C", "pelvis_C", "spine_01_C", "chest_C", "neck_01_C", "head_C", "jaw_C"]
    required += [f"tail_0{i}_C" for i in range(1, 6)]
    for side in "LR":
        required += [f"{n}_{side}" for n in ("scapula", "upperarm", "forearm", "carpus", "metacarpus",
                                              "front_toe", "front_toe_end", "thigh", "shin", "metatarsus",
                                              "hind_toe", "hind_toe_end", "hind_heel", "hind_bank_in",
                                              "hind_bank_out", "ear_01", "ear_02")]
    assert not set(required) - names
    assert widget_positions(default_rigs["quadruped"])["scapula_L"][1] == pytest.approx(0.62)


def test_set_moves_left_joint_and_its_mirror(fresh, cli):
    folder = fresh("biped")
    template_before = (folder / "w.template.usda").read_bytes()
    run_ok(cli, "widgets", "set", folder / "w.usda", "forearm_L", 0.45, 1.25, -0.06)
    assert (folder / "w.template.usda").read_bytes() == template_before
    run_ok(cli, "build", folder / "w.usda", "-o", folder / "rig.usda")
    joints = joint_positions(folder / "rig.usda")
    assert np.allclose(joints["forearm_L"], [0.45, 1.25, -0.06], atol=1e-9)
    assert np.allclose(joints["forearm_R"], [-0.45, 1.25, -0.06], atol=1e-9)
    user = Sdf.Layer.FindOrOpen(str(folder / "w.usda"))
    assert "xformOp:translate" in user.ExportToString()


def test_moving_hips_moves_everything_beneath(fresh, cli):
    folder = fresh("biped")
    before = widget_positions(folder)
    run_ok(cli, "widgets", "set", folder / "w.usda", "hips_C", 0.0, 1.1, 0.05)
    after = widget_positions(folder)
    delta = np.array([0.0, 0.1, 0.05])
    for name in ("knee_L", "head_C", "index_02_R", "toe_R"):
        assert np.allclose(after[name], before[name] + delta, atol=1e-9), name
    assert np.allclose(after["root_C"], before["root_C"])
    run_ok(cli, "build", folder / "w.usda", "-o", folder / "rig.usda")
    joints = joint_positions(folder / "rig.usda")
    assert np.allclose(joints["head_end_C"], before["head_end_C"] + delta, atol=1e-9)


def test_set_from_json_places_every_named_widget(fresh, cli, tmp_path):
    folder = fresh("biped")
    targets = {"hips_C": [0.0, 0.9, 0.0], "knee_L": [0.12, 0.5, 0.04], "ankle_L": [0.13, 0.08, -0.03]}
    (tmp_path / "p.json").write_text(json.dumps(targets))
    run_ok(cli, "widgets", "set", folder / "w.usda", "--from-json", tmp_path / "p.json")
    after = widget_positions(folder)
    for name, pos in targets.items():
        assert np.allclose(after[name], pos, atol=1e-9), name


def test_mirror_writes_right_side_and_keep_asymmetry(fresh, cli):
    folder = fresh("biped")
    run_ok(cli, "widgets", "set", folder / "w.usda", "hand_L", 0.65, 1.1, 0.02)
    run_ok(cli, "widgets", "set", folder / "w.usda", "knee_R", -0.2, 0.5, 0.05)
    # Without --keep-asymmetry the right knee follows the left one.
    run_ok(cli, "build", folder / "w.usda", "-o", folder / "rig.usda")
    joints = joint_positions(folder / "rig.usda")
    left_knee = widget_positions(folder)["knee_L"]
    assert np.allclose(joints["knee_R"], M @ left_knee, atol=1e-9)
    run_ok(cli, "build", folder / "w.usda", "-o", folder / "asym.usda", "--keep-asymmetry")
    assert np.allclose(joint_positions(folder / "asym.usda")["knee_R"], [-0.2, 0.5, 0.05], atol=1e-9)
    # `widgets mirror` authors the mirrored right side for viewing.
    run_ok(cli, "widgets", "mirror", folder / "w.usda")
    after = widget_positions(folder)
    for name in ("hand_R", "knee_R", "index_03_R", "bank_out_R"):
        assert np.allclose(after[name], M @ after[name[:-2] + "_L"], atol=1e-9), name


def test_list_json(default_rigs, cli):
    result = run_ok(cli, "widgets", "list", default_rigs["quadruped"] / "w.usda", "--format", "json")
    rows = json.loads(result.out)
    by_name = {r["name"]: r for r in rows}
    assert set(rows[0]) >= {"name", "parent", "side", "part", "position"}
    assert by_name["shin_L"]["parent"] == "thigh_L" and by_name["shin_L"]["side"] == "L"
    assert by_name["shin_L"]["part"] == "hind_leg_L"
    assert by_name["root_C"]["parent"] is None
    assert by_name["tail_03_C"]["position"] == pytest.approx([0.0, 0.515, -0.46])


def test_add_tail_to_biped_and_second_pair_of_arms(fresh, cli):
    folder = fresh("biped")
    result = run_ok(cli, "widgets", "add", folder / "w.usda", "tail", "--parent", "hips_C")
    assert "tail_01_C" in result.out
    run_ok(cli, "widgets", "add", folder / "w.usda", "arm", "--side", "L", "--parent", "chest_C")
    positions = widget_positions(folder)
    assert {"arm2_upperarm_L", "arm2_upperarm_R", "tail_end_C"} <= set(positions)
    assert positions["tail_01_C"][2] < positions["hips_C"][2]  # the tail hangs behind
    run_ok(cli, "widgets", "set", folder / "w.usda", "arm2_forearm_L", 0.42, 1.15, 0.0)
    run_ok(cli, "build", folder / "w.usda", "-o", folder / "rig.usda")
    joints = joint_positions(folder / "rig.usda")
    assert len(joints) == 94 + 6 + 2 * 8
    assert np.allclose(joints["arm2_forearm_R"], [-0.42, 1.15, 0.0], atol=1e-9)
    assert np.allclose(joints["tail_01_C"], positions["tail_01_C"], atol=1e-9)


def test_init_parts_biped_without_legs(tmp_path, cli):
    run_ok(cli, "init", "--biped", "--parts", "root,spine,neck,arm", "-o", tmp_path / "w.usda")
    run_ok(cli, "build", tmp_path / "w.usda", "-o", tmp_path / "rig.usda")
    joints = joint_positions(tmp_path / "rig.usda")
    assert "thigh_L" not in joints and "hand_R" in joints and "index_01_L" not in joints
    assert len(joints) == 1 + 5 + 4 + 2 * 8


def test_init_refuses_to_overwrite(tmp_path, cli):
    run_ok(cli, "init", "--quadruped", "-o", tmp_path / "w.usda")
    before = (tmp_path / "w.usda").read_bytes()
    result = cli("init", "--biped", "-o", tmp_path / "w.usda")
    assert result.code == 2 and "already exists" in result.err and str(tmp_path / "w.usda") in result.err
    assert (tmp_path / "w.usda").read_bytes() == before
    run_ok(cli, "init", "--biped", "-o", tmp_path / "w.usda", "--force")
    assert Sdf.Layer.FindOrOpen(str(tmp_path / "w.usda")).customLayerData["usdrig"]["plan"] == "biped"


def test_height_scales_the_character(tmp_path, cli):
    run_ok(cli, "init", "--biped", "--height", "1.5", "-o", tmp_path / "w.usda")
    run_ok(cli, "build", tmp_path / "w.usda", "-o", tmp_path / "rig.usda")
    joints = joint_positions(tmp_path / "rig.usda")
    assert joints["head_end_C"][1] == pytest.approx(1.5)
    assert joints["knee_L"][1] == pytest.approx(0.519 * 1.5 / 1.8)


def test_z_up_centimetres(tmp_path, cli, default_rigs):
    run_ok(cli, "init", "--biped", "--up-axis", "Z", "--meters-per-unit", "0.01", "-o", tmp_path / "w.usda")
    run_ok(cli, "build", tmp_path / "w.usda", "-o", tmp_path / "rig.usda")
    from pxr import Usd, UsdGeom

    stage = Usd.Stage.Open(str(tmp_path / "rig.usda"))
    assert UsdGeom.GetStageUpAxis(stage) == "Z" and UsdGeom.GetStageMetersPerUnit(stage) == 0.01
    tokens_z, world_z = world_joints(tmp_path / "rig.usda")
    tokens_y, world_y = world_joints(default_rigs["biped"] / "rig.usda")
    assert tokens_z == tokens_y
    C = np.array([[1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0]])  # Y-up -> Z-up, facing -Y
    for i in range(len(tokens_y)):
        assert np.allclose(world_z[i, 3, :3], C @ world_y[i, 3, :3] * 100.0, atol=1e-6), tokens_y[i]
        assert np.allclose(world_z[i, :3, :3], world_y[i, :3, :3] @ C.T, atol=1e-9), tokens_y[i]
    head = world_z[tokens_z.index(next(t for t in tokens_z if t.endswith("head_end_C"))), 3, :3]
    assert head[2] == pytest.approx(180.0)


def test_console_script_and_module_entry(tmp_path):
    out = subprocess.run([sys.executable, "-m", "usdrig", "schema-path"], capture_output=True, text=True,
                         check=True, cwd=tmp_path).stdout.strip()
    assert (Path(out) / "plugInfo.json").is_file() and (Path(out) / "generatedSchema.usda").is_file()


def test_schema_is_registered():
    from pxr import Usd

    from usdrig import schema

    assert schema.is_registered()
    definition = Usd.SchemaRegistry().FindAppliedAPIPrimDefinition("UsdrigPartAPI")
    assert "usdrig:part:joints" in definition.GetPropertyNames()


def test_every_package_is_installed():
    """pyproject lists packages explicitly (templates and schemas are mapped in): keep it whole."""
    import tomllib

    listed = set(tomllib.loads((REPO / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"])
    found = {".".join(p.parent.relative_to(REPO).parts) for p in (REPO / "usdrig").rglob("__init__.py")}
    assert found <= listed, sorted(found - listed)
