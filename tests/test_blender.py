"""The live Blender rig (usdrig blender): built from the USD rig, it poses every deform bone
where the evaluator puts its joint, its animation exports back to a USD shot that bakes to
Blender's pose, every control and attribute is there, and no driver needs Python.

Blender's side runs in its own bpy interpreter (usdrig.blender.environment); these tests
skip, with one line, only where bpy cannot be installed, and never in CI."""
from __future__ import annotations

import json
import os
import zipfile
from pathlib import Path

import numpy as np
import pytest
from pxr import Usd, UsdGeom, UsdSkel, UsdValidation

import externals
from blendertools import load, random_shot, run_bpy
from conftest import run_ok
from usdrig.blender.keys import keys_from_shot
from usdrig.solve import Evaluator

SPLINE_CONTROLS = ("ctl_neck_C", "ctl_head_C", "ctl_tail_base_C", "ctl_tail_mid_C", "ctl_tail_tip_C",
                   "ctl_spine_mid_C", "ctl_chest_C", "ctl_hips_C")
TOLERANCE = 1e-4  # metres
FITS = Path(__file__).resolve().parent / "fits"
FITTED = {"cesiumman": ["--biped", "--height", "1.507"],
          "fox": ["--quadruped", "--meters-per-unit", "0.01", "--height", "0.6"]}


@pytest.fixture(scope="session")
def bpy_python():
    try:
        return str(externals.bpy_python())
    except externals.Unavailable as exc:
        if os.environ.get("CI"):
            raise
        pytest.skip(f"no bpy for the Blender tests: {exc}")


def usdrig_main(*args) -> None:
    from usdrig.cli import main

    try:
        main([str(a) for a in args])
    except SystemExit as exc:
        assert exc.code in (0, None), args


@pytest.fixture(scope="session")
def blends(bpy_python, default_rigs, tmp_path_factory):
    """{plan: (rig.usda, rig.blend)} built with `usdrig blender`: the default biped and
    quadruped, and CesiumMan and the fox as fitted (tests/fits)."""
    os.environ.setdefault("USDRIG_BPY_PYTHON", bpy_python)
    folders = dict(default_rigs)
    for name, init in FITTED.items():
        folder = folders[name] = tmp_path_factory.mktemp(name)
        usdrig_main("init", *init, "-o", folder / "w.usda")
        usdrig_main("widgets", "set", folder / "w.usda", "--from-json", FITS / f"{name}.json")
        usdrig_main("build", folder / "w.usda", "-o", folder / "rig.usda")
    out = {}
    for plan, folder in folders.items():
        blend = tmp_path_factory.mktemp(f"blend_{plan}") / "rig.blend"
        usdrig_main("blender", folder / "rig.usda", "-o", blend)
        out[plan] = (folder / "rig.usda", blend)
    return out


def posed(bpy_python, blend, shot, folder, frames):
    """Blender's pose of a .blend keyed with a USD shot's values, opened in a fresh process
    without the add-on: {bone: (frames, 3) heads}."""
    keys = folder / "keys.json"
    keys.write_text(json.dumps(keys_from_shot(shot, frames)))
    run_bpy(bpy_python, "bpy_keys.py", "apply", blend, keys, folder / "posed.blend")
    run_bpy(bpy_python, "bpy_keys.py", "pose", folder / "posed.blend", folder / "pose.json")
    pose = load(folder / "pose.json")
    return {n: np.array(v) for n, v in pose["bones"].items()}, folder / "posed.blend"


def worst_by_part(stage_file, heads, frames, over=None) -> dict:
    """{part: the largest distance (metres) of a joint's Blender head from the evaluator's};
    over (a list) gets every joint-frame's distance."""
    stage = Usd.Stage.Open(str(stage_file))
    ev = Evaluator(stage)
    world = ev.evaluate(np.array(frames, float)).world
    metres = UsdGeom.GetStageMetersPerUnit(stage)
    parts = {}
    for prim in ev.stage.Traverse():
        tokens = prim.GetAttribute("usdrig:part:joints").Get() if prim.HasAttribute("usdrig:part:joints") else None
        for t in tokens or []:
            parts[str(t)] = prim.GetName()
    worst = {}
    for i, token in enumerate(ev.rig.tokens):
        name = token.rsplit("/", 1)[-1]
        errs = np.linalg.norm(heads[name] - world[:, i, 3, :3], axis=1) * metres
        if over is not None:
            over.append(errs)
        err = float(errs.max())
        part = parts.get(token, "?")
        worst[part] = max(worst.get(part, 0.0), err)
    return worst


def assert_agrees(errors, detail) -> None:
    """errors (frames, joints), metres: every joint within TOLERANCE of the evaluator but in
    at most one frame of the shot, where a float32 girth may land one half-float step away
    (docs/blender.md), which moves the joints below the flipped one by 2^-11 of their
    distance from it: < 5e-4 m on these characters."""
    frames_over = int(np.sum(np.any(errors > TOLERANCE, axis=1)))
    assert frames_over <= 1 and errors.max() < 5 * TOLERANCE, (frames_over, float(errors.max()), detail)


@pytest.mark.parametrize("plan", ["biped", "quadruped", "cesiumman", "fox"])
def test_random_shot_poses_every_deform_bone_as_the_evaluator(plan, blends, bpy_python, tmp_path):
    """Every control channel and custom attribute keyed over 48 frames (IK and FK blended,
    stretch, lock, softness, volume, the hind legs' springBlend, spaces, foot roll, fingers),
    the spline chains' controls left at rest and the spine and tail in FK: every deform
    bone's head within 1e-4 m of the evaluator's joint at every frame but where a half-float
    girth rounds the other way: Blender's float32 bones put an IK or FK girth within a few
    1e-7 of a rounding midpoint on either side of it now and then, and the flipped step
    (2^-11, times the blend's share) moves the joints below by 2^-11 of their distance from
    the flipped joint (docs/blender.md: 2.6e-4 m on another seed's fox front leg): see
    assert_agrees."""
    rig, blend = blends[plan]
    shot = random_shot(rig, tmp_path / "shot.usda", 11, skip=SPLINE_CONTROLS, fixed={"ikFk": None})
    poses_as_the_evaluator(plan, blend, shot, bpy_python, tmp_path)


@pytest.mark.parametrize("plan", ["biped", "quadruped", "cesiumman", "fox"])
def test_random_shot_with_the_spline_chains_posed(plan, blends, bpy_python, tmp_path):
    """The same with nothing held: the spline chains' controls keyed too (the spine's and
    neck's mid, chest, head and tail controls, their spaces), the spine and tail blended
    between FK and spline IK (random ikFk, stretch, volume): Blender's rebuilt spline
    (bpy_spline.py) holds the same bound as every other part."""
    rig, blend = blends[plan]
    shot = random_shot(rig, tmp_path / "shot.usda", 17)
    poses_as_the_evaluator(plan, blend, shot, bpy_python, tmp_path)


def poses_as_the_evaluator(plan, blend, shot, bpy_python, tmp_path) -> None:
    """The shot played in the .blend (without the add-on) against usdrig's evaluator, over
    48 frames; prints the worst per part."""
    frames = list(range(1, 49))
    heads, _ = posed(bpy_python, blend, shot, tmp_path, frames)
    errors = []
    worst = worst_by_part(shot, heads, frames, errors)
    print(plan, {k: f"{v:.1e}" for k, v in sorted(worst.items())})
    assert_agrees(np.array(errors).T, worst)


@pytest.mark.parametrize("plan", ["quadruped", "fox"])
def test_spring_in_full_ik_poses_the_hind_legs_as_the_evaluator(plan, blends, bpy_python, tmp_path):
    """The hind legs in full IK (ikFk 1) with springBlend keyed over 0..1: the spring turns
    the hock goal by centimetres (measured against the same shot with springBlend 0), and
    Blender's rebuilt spring puts every deform bone within 1e-4 m of the evaluator's."""
    rig, blend = blends[plan]
    shot = random_shot(rig, tmp_path / "shot.usda", 5, skip=SPLINE_CONTROLS, fixed={"ikFk": 1.0})
    frames = list(range(1, 49))
    heads, _ = posed(bpy_python, blend, shot, tmp_path, frames)
    worst = worst_by_part(shot, heads, frames)
    print(plan, {k: f"{v:.1e}" for k, v in sorted(worst.items()) if "leg" in k})
    assert max(worst.values()) < TOLERANCE, worst
    stage = Usd.Stage.Open(str(shot))
    sprung = Evaluator(stage).evaluate(np.array(frames, float)).world
    with Usd.EditContext(stage, stage.GetSessionLayer()):
        for prim in stage.Traverse():
            if prim.HasAttribute("usdrig:attr:springBlend"):
                prim.GetAttribute("usdrig:attr:springBlend").Set(0.0)
    unsprung = Evaluator(stage).evaluate(np.array(frames, float)).world
    moved = np.linalg.norm(sprung[:, :, 3, :3] - unsprung[:, :, 3, :3], axis=2) * UsdGeom.GetStageMetersPerUnit(stage)
    print(plan, f"springBlend moves joints up to {moved.max():.3f} m")
    assert moved.max() > 0.01


def test_fk_shot_of_the_biped_to_rounding(blends, bpy_python, tmp_path):
    """FK only: Blender's float32 bones agree with the evaluator to a few micrometres."""
    rig, blend = blends["biped"]
    shot = random_shot(rig, tmp_path / "shot.usda", 5, skip=SPLINE_CONTROLS, fixed={"ikFk": 0.0})
    frames = list(range(1, 49))
    heads, _ = posed(bpy_python, blend, shot, tmp_path, frames)
    assert max(worst_by_part(shot, heads, frames).values()) < 2e-5


def test_round_trip_exported_shot_bakes_to_blenders_pose(blends, bpy_python, tmp_path, cli):
    """Blender's animation exported as a USD shot (usdrig blender --export-shot), baked by
    usdrig bake: every joint where Blender's bone is; the shot validates clean in pxr. The
    world control keeps scale one: a SkelAnimation stores the root's scale as a half float,
    so a baked world scale of 1.0532 is off by up to 2^-11 of the character's size (0.8 mm
    on the biped) whatever produced the shot. IK stretch, lock and FK length are keyed: a
    partial IK/FK blend puts its girth back on the half-float grid (the evaluator, and the
    Blender rig after it), so the bake stores what was evaluated."""
    rig, blend = blends["biped"]
    shot = random_shot(rig, tmp_path / "source.usda", 23, scale=False)  # the spine in spline IK too
    frames = list(range(1, 49))
    heads, animated = posed(bpy_python, blend, shot, tmp_path, frames)
    out = tmp_path / "exported.usda"
    run_ok(cli, "blender", rig, "--export-shot", animated, "-o", out)
    run_ok(cli, "bake", out, "-o", tmp_path / "exported.anim.usda", "--quiet")
    stage = Usd.Stage.Open(str(tmp_path / "exported.anim.usda"))
    skel = next(UsdSkel.Skeleton(p) for p in stage.Traverse() if p.IsA(UsdSkel.Skeleton))
    cache = UsdSkel.Cache()
    cache.Populate(UsdSkel.Root(stage.GetDefaultPrim()), Usd.PrimDefaultPredicate)
    query = cache.GetSkelQuery(skel)
    assert query.GetAnimQuery()  # the baked animation drives the skeleton
    names = [str(t).rsplit("/", 1)[-1] for t in query.GetJointOrder()]
    source = Evaluator(Usd.Stage.Open(str(shot)))
    evaluated = source.evaluate(np.array(frames, float)).world
    index = {t.rsplit("/", 1)[-1]: i for i, t in enumerate(source.rig.tokens)}
    off_blender, off_source = np.zeros((len(frames), len(names))), 0.0
    for k, f in enumerate(frames):
        worlds = np.array(query.ComputeJointSkelTransforms(f), float)
        for i, n in enumerate(names):
            off_blender[k, i] = float(np.linalg.norm(worlds[i, 3, :3] - heads[n][k]))
            off_source = max(off_source, float(np.linalg.norm(worlds[i, 3, :3] - evaluated[k, index[n], 3, :3])))
    # the export and the bake lose nothing: the baked shot is the source shot's evaluation
    assert off_source < 1e-5, off_source
    # and Blender's bones are where it bakes, but where a float32 IK girth lands a rounding
    # step away (docs/blender.md: one half-float step of the limb below the flipped joint)
    assert_agrees(off_blender, "bake against Blender")
    registry = UsdValidation.ValidationRegistry()
    context = UsdValidation.ValidationContext([registry.GetOrLoadValidatorByName(m.name)
                                               for m in registry.GetAllValidatorMetadata()])
    errors = [e for e in context.Validate(Usd.Stage.Open(str(out)))
              if e.GetType() == UsdValidation.ValidationErrorType.Error]
    assert errors == []


@pytest.fixture(scope="module")
def inspected(blends, bpy_python, tmp_path_factory):
    out = {}
    for plan, (_, blend) in blends.items():
        path = tmp_path_factory.mktemp(f"inspect_{plan}") / "inspect.json"
        run_bpy(bpy_python, "bpy_keys.py", "inspect", blend, path)
        out[plan] = load(path)
    return out


@pytest.mark.parametrize("plan", ["biped", "quadruped", "cesiumman", "fox"])
def test_every_control_and_attribute_is_in_blender(plan, blends, inspected, cli):
    """Each USD control is a bone of its own name with its shape, colour and rotation order;
    each custom attribute a custom property with the USD limits, default and doc (the hind
    legs' springBlend too: Blender rebuilds it over its 0..1)."""
    rig, _ = blends[plan]
    listing = json.loads(run_ok(cli, "controls", rig, "--format", "json").out)["controls"]
    got = inspected[plan]
    assert len(listing) > 50
    springs = [got["props"][c["name"]]["springBlend"] for c in listing for a in c["attributes"]
               if a["name"] == "springBlend"]
    assert len(springs) == (2 if plan in ("quadruped", "fox") else 0)
    assert all((p["min"], p["max"]) == (0.0, 1.0) for p in springs), springs
    for c in listing:
        name = c["name"]
        assert name in got["bones"], name
        assert name in got["shapes"] and name in got["colors"], name
        if c["rotationOrder"]:
            assert got["rotation_modes"][name] == c["rotationOrder"], name
        for a in c["attributes"]:
            prop = got["props"][name][a["name"]]
            assert prop["min"] == pytest.approx(a["min"]) and prop["max"] == pytest.approx(a["max"]), (name, a)
            assert prop["default"] == pytest.approx(a["default"]) and prop["description"] == a["doc"]


@pytest.mark.parametrize("plan", ["biped", "quadruped", "cesiumman", "fox"])
def test_every_driver_is_a_simple_expression(plan, inspected):
    """No driver needs Python ('Auto Run Python Scripts' stays off): all simple expressions."""
    drivers = inspected[plan]["drivers"]
    assert len(drivers) > 100
    assert [d for d in drivers if not d["simple"] or not d["valid"]] == []
    assert inspected[plan]["addons"] == [] or "usdrig_blender" not in inspected[plan]["addons"]


def test_deform_bones_reach_their_real_child(blends, inspected):
    """Twist joints are bones of their own; the upper arm's and thigh's bones end at the
    elbow and knee, not at the twist joints."""
    bones = inspected["biped"]["bones"]
    for parent, child in (("upperarm_L", "forearm_L"), ("thigh_R", "knee_R"), ("forearm_L", "hand_L")):
        assert np.allclose(bones[parent]["tail"], bones[child]["head"], atol=1e-6)
    assert bones["upperarm_twist_01_L"]["deform"] and bones["upperarm_twist_01_L"]["parent"] == "upperarm_L"
    stage = Usd.Stage.Open(str(blends["biped"][0]))
    joints = next(UsdSkel.Skeleton(p) for p in stage.Traverse() if p.IsA(UsdSkel.Skeleton)).GetJointsAttr().Get()
    assert sum(b["deform"] for b in bones.values()) == len(joints) > 90


def test_addon_zip_is_the_add_on_and_its_picker_has_every_control(tmp_path, cli, inspected):
    first, second = tmp_path / "a.zip", tmp_path / "b.zip"
    run_ok(cli, "blender", "--addon", "-o", first)
    run_ok(cli, "blender", "--addon", "-o", second)
    assert first.read_bytes() == second.read_bytes()
    with zipfile.ZipFile(first) as z:
        assert sorted(z.namelist()) == ["usdrig_blender/__init__.py", "usdrig_blender/bpy_keys.py"]


@pytest.mark.parametrize("plan", ["biped", "quadruped", "cesiumman", "fox"])
def test_picker_lays_out_a_button_for_every_control(plan, blends, bpy_python, tmp_path):
    """The add-on installs and registers in Blender, and its picker rows hold every control once."""
    rig, blend = blends[plan]
    from usdrig.blender.addon import write_addon

    write_addon(tmp_path / "usdrig_blender.zip")
    script = tmp_path / "picker.py"
    script.write_text(f"""
import bpy, json, sys, zipfile
zipfile.ZipFile({str(tmp_path / 'usdrig_blender.zip')!r}).extractall({str(tmp_path / 'addons')!r})
sys.path.insert(0, {str(tmp_path / 'addons')!r})
import usdrig_blender
usdrig_blender.register()
bpy.ops.wm.open_mainfile(filepath={str(blend)!r})
ob = usdrig_blender.bpy_keys.rig_object()
rows = usdrig_blender.picker_rows(usdrig_blender.bpy_keys.mapping(ob))
json.dump({{"rows": rows, "ops": hasattr(bpy.ops.usdrig, "match")}}, open({str(tmp_path / 'rows.json')!r}, "w"))
""")
    import subprocess

    done = subprocess.run([bpy_python, str(script)], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr[-2000:]
    rows = load(tmp_path / "rows.json")["rows"]
    buttons = [n for row in rows for n in row]
    from pxr import Usd as _Usd

    from usdrig.shot import controls

    assert sorted(buttons) == sorted(controls(_Usd.Stage.Open(str(rig))))
