"""Bake to SkelAnimation, the pose library and FK/IK matching."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from pxr import Gf, Sdf, Usd, UsdGeom, UsdSkel

from conftest import run_ok
from rigtools import M, Posed
from usdrig.solve import Evaluator


def write_shot(folder: Path, rig: str = "rig.usda", name: str = "shot.usda", start=1, end=48) -> Path:
    layer = Sdf.Layer.CreateNew(str(folder / name))
    layer.subLayerPaths.append(rig if Path(rig).is_absolute() else f"./{rig}")
    layer.startTimeCode, layer.endTimeCode = start, end
    layer.Save()
    return folder / name


def animate(shot: Path) -> None:
    """An IK hand, a foot roll and a finger curl over 48 frames."""
    stage = Usd.Stage.Open(str(shot))
    ctl = {p.GetName(): p for p in stage.Traverse() if "UsdrigControlAPI" in p.GetAppliedSchemas()}
    ctl["settings_arm_L"].GetAttribute("usdrig:attr:ikFk").Set(1.0)
    translate = UsdGeom.Xformable(ctl["ik_hand_L"]).GetOrderedXformOps()[0]
    for t, v in ((1, (0, 0, 0)), (24, (-0.1, -0.1, 0.2)), (48, (0.0, -0.2, 0.1))):
        translate.Set(Gf.Vec3d(*v), t)
    roll = ctl["ik_foot_R"].GetAttribute("usdrig:attr:roll")
    for t, v in ((1, -20.0), (20, 0.0), (35, 40.0), (48, 80.0)):
        roll.Set(v, t)
    curl = ctl["settings_hand_L"].GetAttribute("usdrig:attr:curl")
    curl.Set(0.0, 1)
    curl.Set(100.0, 48)
    stage.GetRootLayer().Save()


@pytest.fixture
def shot(default_rigs, tmp_path):
    import shutil

    for f in default_rigs["biped"].glob("rig*.usda"):
        shutil.copy(f, tmp_path / f.name)
    path = write_shot(tmp_path)
    animate(path)
    return path


PLAIN_PXR = """
import json, sys
from pxr import Usd, UsdSkel, UsdGeom
stage = Usd.Stage.Open(sys.argv[1])
skel = next(UsdSkel.Skeleton(p) for p in stage.Traverse() if p.IsA(UsdSkel.Skeleton))
cache = UsdSkel.Cache()
query = cache.GetSkelQuery(skel)
out = {}
for t in (1.0, 12.0, 24.0, 37.0, 48.0):
    xf = query.ComputeJointWorldTransforms(UsdGeom.XformCache(t), False)
    out[str(t)] = [list(m.ExtractTranslation()) for m in xf]
print(json.dumps({"types": sorted({p.GetTypeName() for p in stage.Traverse()}), "pos": out}))
"""


def test_bake_plays_the_same_in_plain_pxr(shot, cli, tmp_path):
    run_ok(cli, "bake", shot, "-o", tmp_path / "shot.anim.usda", "--quiet")
    layer = Sdf.Layer.FindOrOpen(str(tmp_path / "shot.anim.usda"))
    assert layer.defaultPrim == "Biped"
    anim = layer.GetPrimAtPath("/Biped/Animation")
    assert anim.typeName == "SkelAnimation"
    n_joints = len(anim.attributes["joints"].default)
    for name in ("translations", "rotations", "scales"):
        samples = layer.ListTimeSamplesForPath(anim.attributes[name].path)
        assert len(samples) == 48
        assert len(layer.QueryTimeSample(anim.attributes[name].path, 12.0)) == n_joints
    # Evaluator vs baked SkelAnimation through UsdSkel, in a process without usdrig's plugin.
    result = subprocess.run([sys.executable, "-c", PLAIN_PXR, str(tmp_path / "shot.anim.usda")],
                            capture_output=True, text=True, check=True)
    data = json.loads(result.stdout)
    assert "UsdrigFkDriver" in data["types"]  # the unknown types load, without the plugin
    evaluator = Evaluator(Usd.Stage.Open(str(shot)))
    for t, positions in data["pos"].items():
        expected = evaluator.evaluate([float(t)]).world[0, :, 3, :3]
        assert np.abs(np.array(positions) - expected).max() < 1e-5, t
    moved = np.abs(np.array(data["pos"]["48.0"]) - np.array(data["pos"]["1.0"])).max()
    assert moved > 0.05


def test_bake_matches_evaluator_locals(shot, tmp_path):
    from usdrig.bake import bake

    result = bake(shot, tmp_path / "a.usda", start=1, end=48, step=1)
    assert result.frames == 48
    stage = Usd.Stage.Open(str(tmp_path / "a.usda"))
    from pxr import UsdSkel

    anim = UsdSkel.Animation(stage.GetPrimAtPath("/Biped/Animation"))
    evaluator = Evaluator(Usd.Stage.Open(str(shot)))
    local = evaluator.evaluate([30.0]).local[0]
    query = UsdSkel.Cache().GetAnimQuery(anim)
    baked = np.array([np.array(m) for m in query.ComputeJointLocalTransforms(30.0)])
    assert np.abs(baked[:, 3, :3] - local[:, 3, :3]).max() < 1e-5
    assert np.abs(baked[:, :3, :3] - local[:, :3, :3]).max() < 1e-4  # quatf precision


@pytest.mark.parametrize("ik", [0.25, 0.5, 0.8])
def test_a_half_blended_stretched_limb_bakes_as_it_evaluates(default_rigs, tmp_path, cli, ik):
    """ikFk between 0 and 1 with stretch 1 beyond reach blends an FK bone (scale 1) with a
    stretched IK one (its girth): the blended scale is put back on the half-float grid a
    SkelAnimation stores, so `usdrig bake`, played through UsdSkel, puts every joint where
    `usdrig eval` does (it was 2.8e-4 m off at ikFk 0.5)."""
    from rigtools import shot_over_copy

    shot = shot_over_copy(default_rigs["biped"], tmp_path, start=1, end=2)
    stage = Usd.Stage.Open(str(shot))
    ctl = {p.GetName(): p for p in stage.Traverse() if "UsdrigControlAPI" in p.GetAppliedSchemas()}
    for settings, goal, move in (("settings_arm_L", "ik_hand_L", (0.35, -0.25, 0.3)),
                                 ("settings_leg_R", "ik_foot_R", (0.05, -0.3, 0.1))):
        ctl[settings].GetAttribute("usdrig:attr:ikFk").Set(ik)
        ctl[settings].GetAttribute("usdrig:attr:stretch").Set(1.0)
        op = next(o for o in UsdGeom.Xformable(ctl[goal]).GetOrderedXformOps() if o.GetName() == "xformOp:translate")
        op.Set(Gf.Vec3d(*move))
    stage.GetRootLayer().Save()
    run_ok(cli, "bake", shot, "-o", tmp_path / "anim.usda", "--quiet")
    evaluated = json.loads(run_ok(cli, "eval", shot, "--time", "1").out)["joints"]
    baked = Usd.Stage.Open(str(tmp_path / "anim.usda"))
    skel = next(p for p in baked.Traverse() if p.GetTypeName() == "Skeleton")
    query = UsdSkel.Cache().GetSkelQuery(UsdSkel.Skeleton(skel))
    worlds = query.ComputeJointWorldTransforms(UsdGeom.XformCache(1.0), False)
    positions = np.array([list(m.ExtractTranslation()) for m in worlds])
    expected = np.array([evaluated[str(t)] for t in query.GetJointOrder()])
    joints = [str(t).rsplit("/", 1)[-1] for t in query.GetJointOrder()]
    bind = np.array([list(m.ExtractTranslation()) for m in query.ComputeJointWorldTransforms(
        UsdGeom.XformCache(1.0), True)])
    hand = joints.index("hand_L")
    assert np.linalg.norm(expected[hand] - bind[hand]) > 0.1  # the arm moved
    assert np.abs(positions - expected).max() < 1e-5


def test_bake_is_deterministic_on_any_number_of_threads(shot, tmp_path, monkeypatch):
    from usdrig.bake import bake

    monkeypatch.setenv("USDRIG_THREADS", "1")
    bake(shot, tmp_path / "one.usda", start=1, end=48, step=0.125)  # 377 frames: several chunks
    monkeypatch.setenv("USDRIG_THREADS", "4")
    bake(shot, tmp_path / "four.usda", start=1, end=48, step=0.125)
    assert (tmp_path / "one.usda").read_bytes() == (tmp_path / "four.usda").read_bytes()


def test_bake_errors(default_rigs, cli, tmp_path):
    rig = default_rigs["biped"] / "rig.usda"
    result = cli("bake", rig, "-o", tmp_path / "a.usda", "--quiet")
    assert result.code == 2 and "no time range" in result.err
    result = cli("bake", rig, "-o", tmp_path / "a.usda", "--start", "5", "--end", "1")
    assert result.code == 2 and "bad time range" in result.err
    assert list(tmp_path.iterdir()) == []


def test_pose_save_apply_roundtrip(shot, cli, tmp_path):
    run_ok(cli, "pose", "save", shot, "--time", "30", "-o", tmp_path / "pose.usda")
    text = Sdf.Layer.FindOrOpen(str(tmp_path / "pose.usda")).ExportToString()
    assert "ik_hand_L" in text and "fk_upperarm_L" in text  # every channel, rest ones too
    run_ok(cli, "pose", "save", shot, "--time", "30", "-o", tmp_path / "sparse.usda", "--only-changed")
    text = Sdf.Layer.FindOrOpen(str(tmp_path / "sparse.usda")).ExportToString()
    assert "ik_hand_L" in text and "fk_upperarm_L" not in text  # only the values off rest
    blank = write_shot(tmp_path, name="blank.usda")
    run_ok(cli, "pose", "apply", tmp_path / "pose.usda", "--to", blank, "--time", "5", "-o", tmp_path / "posed.usda")
    source = Evaluator(Usd.Stage.Open(str(shot))).evaluate([30.0]).world[0]
    posed = Evaluator(Usd.Stage.Open(str(tmp_path / "posed.usda"))).evaluate([5.0]).world[0]
    assert np.abs(source - posed).max() < 1e-6


def test_pose_transfer_to_longer_limbs(shot, cli, tmp_path, fresh):
    run_ok(cli, "pose", "save", shot, "--time", "24", "-o", tmp_path / "pose.usda")
    folder = fresh("biped")
    from usdrig import widgets

    positions = {w["name"]: np.array(w["position"]) for w in widgets.listing(folder / "w.usda")}
    longer = {}
    for chain in (("upperarm_L", "forearm_L", "hand_L"), ("thigh_L", "knee_L", "ankle_L")):
        root = positions[chain[0]]
        for name in chain[1:]:
            longer[name] = list(root + 1.2 * (positions[name] - root))
    (tmp_path / "long.json").write_text(json.dumps(longer))
    run_ok(cli, "widgets", "set", folder / "w.usda", "--from-json", tmp_path / "long.json")
    run_ok(cli, "build", folder / "w.usda", "-o", folder / "rig.usda")
    target = write_shot(folder)
    run_ok(cli, "pose", "apply", tmp_path / "pose.usda", "--to", target, "--time", "1", "-o", folder / "posed.usda")
    src = Posed(shot)
    dst = Posed(folder / "posed.usda")
    a = src.control("ik_hand_L").GetAttribute("xformOp:translate").Get(24)
    b = dst.control("ik_hand_L").GetAttribute("xformOp:translate").Get(1)
    ratio = np.linalg.norm(np.array(b)) / np.linalg.norm(np.array(a))
    assert ratio > 1.05  # translations scaled with the arm
    roll_a = src.control("ik_foot_R").GetAttribute("usdrig:attr:roll").Get(24)
    roll_b = dst.control("ik_foot_R").GetAttribute("usdrig:attr:roll").Get(1)
    assert roll_b == pytest.approx(roll_a)  # attributes and rotations carry over


def test_pose_with_a_tail_wave_saves_and_mirrors_its_sign(quadruped, tmp_path, cli, default_rigs):
    """Centre attributes whose meaning flips in a mirror (the tail's sideways wave)."""
    rig = str(default_rigs["quadruped"] / "rig.usda")
    shot = write_shot(tmp_path, rig=rig, name="s.usda")
    stage = Usd.Stage.Open(str(shot))
    tail = next(p for p in stage.Traverse() if p.GetName() == "settings_tail_C")
    tail.GetAttribute("usdrig:attr:wave").Set(50.0, 1.0)
    stage.GetRootLayer().Save()
    run_ok(cli, "pose", "save", shot, "--time", "1", "-o", tmp_path / "p.usda")
    run_ok(cli, "pose", "mirror", tmp_path / "p.usda", "-o", tmp_path / "m.usda")
    from usdrig.pose import read

    values = {(v.control, v.attr): v.value for v in read(tmp_path / "m.usda").values}
    assert np.allclose(values[("settings_tail_C", "usdrig:attr:wave")], -50.0)


def test_pose_mirror_twice_is_identity_and_mirrors_joints(biped, tmp_path, cli, default_rigs):
    biped.rotate("fk_upperarm_L", (20, 30, -10))
    biped.rotate("fk_forearm_L", (45, 0, 0))
    biped.rotate("ctl_chest_C", (10, 25, 5))
    biped.translate("ctl_cog_C", (0.05, -0.02, 0.03))
    biped.set("settings_hand_R", "spread", 40.0)
    shot_layer = Sdf.Layer.CreateNew(str(tmp_path / "s.usda"))
    shot_layer.subLayerPaths.append(str(default_rigs["biped"] / "rig.usda"))
    shot_layer.TransferContent(biped.stage.GetSessionLayer())
    shot_layer.subLayerPaths = [str(default_rigs["biped"] / "rig.usda")]
    shot_layer.Save()
    run_ok(cli, "pose", "save", tmp_path / "s.usda", "--time", "0", "-o", tmp_path / "p.usda")
    run_ok(cli, "pose", "mirror", tmp_path / "p.usda", "-o", tmp_path / "m.usda")
    run_ok(cli, "pose", "mirror", tmp_path / "m.usda", "-o", tmp_path / "mm.usda")
    from usdrig.pose import read

    first = {(v.control, v.attr): v.value for v in read(tmp_path / "p.usda").values}
    twice = {(v.control, v.attr): v.value for v in read(tmp_path / "mm.usda").values}
    assert first.keys() == twice.keys()
    for key in first:
        assert np.allclose(first[key], twice[key], atol=1e-6), key
    blank = write_shot(tmp_path, rig=str(default_rigs["biped"] / "rig.usda"), name="b.usda")
    run_ok(cli, "pose", "apply", tmp_path / "p.usda", "--to", blank, "--time", "0", "-o", tmp_path / "a.usda")
    run_ok(cli, "pose", "apply", tmp_path / "m.usda", "--to", blank, "--time", "0", "-o", tmp_path / "b2.usda")
    original, mirrored = Posed(tmp_path / "a.usda"), Posed(tmp_path / "b2.usda")
    p, q = original.pos(), mirrored.pos()
    for name in p:
        partner = name[:-2] + {"_L": "_R", "_R": "_L", "_C": "_C"}[name[-2:]]
        assert np.allclose(q[partner], M @ p[name], atol=1e-6), name


def match_fk_to_ik(rig, tmp_path, cli, part, settings, rotations, time):
    """A shot with the part in FK, its FK controls rotated at time, matched to IK: the
    shot, and joint world positions (before, after)."""
    shot = write_shot(tmp_path, rig=str(rig))
    stage = Usd.Stage.Open(str(shot))
    ctl = {p.GetName(): p for p in stage.Traverse() if "UsdrigControlAPI" in p.GetAppliedSchemas()}
    ctl[settings].GetAttribute("usdrig:attr:ikFk").Set(0.0, time)
    for name, rot in rotations:
        op = next(o for o in UsdGeom.Xformable(ctl[name]).GetOrderedXformOps() if "rotate" in o.GetName())
        op.Set(Gf.Vec3f(*rot), time)
    stage.GetRootLayer().Save()
    before = Evaluator(Usd.Stage.Open(str(shot))).evaluate([time]).world[0, :, 3, :3]
    run_ok(cli, "match", shot, "--part", part, "--to", "ik", "--time", str(time), "-o", tmp_path / "ik.usda")
    after = Evaluator(Usd.Stage.Open(str(tmp_path / "ik.usda"))).evaluate([time]).world[0, :, 3, :3]
    return shot, before, after


@pytest.mark.parametrize("part,fk_controls,tolerance", [
    ("arm_L", {"fk_upperarm_L": (20, 10, 30), "fk_forearm_L": (50, 0, 0), "fk_hand_L": (10, 20, 0)}, 1e-5),
    ("leg_R", {"fk_thigh_R": (30, -10, 5), "fk_knee_R": (40, 0, 0), "fk_ankle_R": (10, 0, 5)}, 1e-5),
    # a bent FK toe becomes toeLift; the toe-lift pivot's axis is within a degree of the toe
    # joint's bend axis, so the toe tip lands within 0.2 mm (it was 39 mm off before)
    ("leg_L", {"fk_thigh_L": (20, 5, 0), "fk_knee_L": (30, 0, 0), "fk_ball_L": (30, 0, 0)}, 2e-4),
])
def test_match_fk_to_ik_and_back(default_rigs, tmp_path, cli, part, fk_controls, tolerance):
    settings = f"settings_{part.split('_')[0]}_{part[-1]}"
    shot, before, after = match_fk_to_ik(default_rigs["biped"] / "rig.usda", tmp_path, cli, part, settings,
                                         fk_controls.items(), 10.0)
    stage = Usd.Stage.Open(str(shot))
    settings_path = next(p for p in stage.Traverse() if p.GetName() == settings).GetPath()
    assert Usd.Stage.Open(str(tmp_path / "ik.usda")).GetPrimAtPath(settings_path).GetAttribute(
        "usdrig:attr:ikFk").Get(10) == 1.0
    assert np.abs(after - before).max() < tolerance
    # and back: IK -> FK with the FK controls cleared first
    stage = Usd.Stage.Open(str(tmp_path / "ik.usda"))
    for name in fk_controls:
        prim = next(p for p in stage.Traverse() if p.GetName() == name)
        op = next(o for o in UsdGeom.Xformable(prim).GetOrderedXformOps() if "rotate" in o.GetName())
        op.Set(Gf.Vec3f(0, 0, 0), 10)
    stage.GetRootLayer().Save()
    run_ok(cli, "match", tmp_path / "ik.usda", "--part", part, "--to", "fk", "--time", "10", "-o", tmp_path / "fk.usda")
    back = Evaluator(Usd.Stage.Open(str(tmp_path / "fk.usda"))).evaluate([10.0]).world[0, :, 3, :3]
    assert np.abs(back - before).max() < tolerance


def test_pose_apply_reports_missing_controls(default_rigs, fresh, cli, tmp_path):
    folder = fresh("biped")
    run_ok(cli, "widgets", "add", folder / "w.usda", "tail", "--parent", "hips_C")
    run_ok(cli, "build", folder / "w.usda", "-o", folder / "rig.usda")
    shot = write_shot(folder)
    stage = Usd.Stage.Open(str(shot))
    tail = next(p for p in stage.Traverse() if p.GetName() == "settings_tail_C")
    tail.GetAttribute("usdrig:attr:curl").Set(40.0, 1)
    knee = next(p for p in stage.Traverse() if p.GetName() == "ik_foot_L")
    knee.GetAttribute("usdrig:attr:roll").Set(15.0, 1)
    stage.GetRootLayer().Save()
    run_ok(cli, "pose", "save", shot, "--time", "1", "-o", tmp_path / "p.usda")
    target = write_shot(tmp_path, rig=str(default_rigs["biped"] / "rig.usda"))
    result = run_ok(cli, "pose", "apply", tmp_path / "p.usda", "--to", target, "--time", "3", "-o", tmp_path / "o.usda")
    assert "settings_tail_C.usdrig:attr:curl" in result.err
    posed = Usd.Stage.Open(str(tmp_path / "o.usda"))
    foot = next(p for p in posed.Traverse() if p.GetName() == "ik_foot_L")
    assert foot.GetAttribute("usdrig:attr:roll").Get(3) == pytest.approx(15.0)


def test_pose_for_another_template_is_refused(default_rigs, tmp_path, cli):
    shot = write_shot(tmp_path, rig=str(default_rigs["quadruped"] / "rig.usda"))
    stage = Usd.Stage.Open(str(shot))
    next(p for p in stage.Traverse() if p.GetName() == "fk_ear_01_L").GetAttribute(
        "xformOp:rotateYZX").Set(Gf.Vec3f(10, 0, 0), 1)
    stage.GetRootLayer().Save()
    run_ok(cli, "pose", "save", shot, "--time", "1", "-o", tmp_path / "p.usda")
    target = write_shot(tmp_path, rig=str(default_rigs["biped"] / "rig.usda"), name="b.usda")
    result = cli("pose", "apply", tmp_path / "p.usda", "--to", target, "-o", tmp_path / "o.usda")
    assert result.code == 2 and "quadruped pose" in result.err and not (tmp_path / "o.usda").exists()


@pytest.mark.parametrize("part,settings,rotations,joints", [
    ("front_leg_L", "settings_front_leg_L",
     (("fk_upperarm_L", (20, 0, 5)), ("fk_forearm_L", (30, 0, 0)), ("fk_carpus_L", (-20, 0, 0))),
     ("upperarm_L", "forearm_L", "carpus_L")),
    ("hind_leg_R", "settings_hind_leg_R",
     (("fk_thigh_R", (15, 0, 0)), ("fk_shin_R", (20, 0, 0)), ("fk_metatarsus_R", (-10, 0, 0))),
     ("thigh_R", "shin_R", "metatarsus_R")),
])
def test_match_quadruped_legs(default_rigs, tmp_path, cli, part, settings, rotations, joints):
    shot, before, after = match_fk_to_ik(default_rigs["quadruped"] / "rig.usda", tmp_path, cli, part, settings,
                                         rotations, 3.0)
    tokens = Evaluator(Usd.Stage.Open(str(shot))).rig.tokens
    leg = [i for i, t in enumerate(tokens) if t.rsplit("/", 1)[-1] in joints]
    assert len(leg) == 3 and np.abs(after[leg] - before[leg]).max() < 1e-5
