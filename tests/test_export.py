"""usdrig export: glTF files that the Khronos validator passes and Blender plays as USD does.

CesiumMan and the fox are fitted (tests/fits), built, bound with the shared meshes and
given a seeded random 48-frame shot (every rotation keyed, IK goals and body moved, the
spine stretched in the middle, so girth scales ride along), baked, then exported.
"""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from pxr import Gf, Sdf, Usd, UsdGeom, UsdSkel

import externals
from conftest import data_file, outside_tool as tool, run_ok
from gltftools import Gltf
from usdrig.export import export
from usdrig.export.profiles import PROFILES, TABLES
from usdrig import Evaluator

FITS = Path(__file__).resolve().parent / "fits"
DOCS = Path(__file__).resolve().parents[1] / "docs" / "export.md"
CHARACTERS = {  # mesh, init options, size in stage units (for the shot's moves), metres per unit
    "cesiumman": ("cesiumman_body.usda", ["--biped", "--height", "1.507"], 1.5, 1.0),
    "fox": ("fox_body.usda", ["--quadruped", "--meters-per-unit", "0.01", "--height", "0.6"], 60.0, 0.01),
}
KEYS = (1, 12, 24, 36, 48)
SAMPLED = (0, 11, 23, 36, 47)  # the five keys (frames 1, 12, 24, 37, 48) Blender is compared at
TOLERANCE = 1e-4  # metres


def usdrig_main(*args) -> None:
    from usdrig.cli import main

    try:
        main([str(a) for a in args])
    except SystemExit as exc:
        assert exc.code in (0, None), args


def random_shot(folder: Path, seed: int, size: float) -> Path:
    shot = Sdf.Layer.CreateNew(str(folder / "shot.usda"))
    shot.subLayerPaths.append("./character.usda")
    shot.startTimeCode, shot.endTimeCode = 1, 48
    shot.Save()
    stage = Usd.Stage.Open(str(folder / "shot.usda"))
    rng = np.random.default_rng(seed)
    for prim in stage.Traverse():
        if "UsdrigControlAPI" not in prim.GetAppliedSchemas():
            continue
        name = prim.GetName()
        for op in UsdGeom.Xformable(prim).GetOrderedXformOps():
            if op.GetOpType().name.startswith("TypeRotate") and name != "ctl_world_C":
                for t in KEYS:
                    op.Set(Gf.Vec3f(*rng.uniform(-25, 25, 3)), t)
            elif (op.GetOpType() == UsdGeom.XformOp.TypeTranslate and not op.IsInverseOp()
                  and "pivot" not in op.GetName() and name.startswith(("ik_", "ctl_cog", "ctl_chest"))):
                for t in KEYS:
                    lift = 0.15 * size if (name == "ctl_chest_C" and t == 24) else 0.0
                    op.Set(Gf.Vec3d(*(rng.uniform(-0.05, 0.05, 3) * size + [0, lift, 0])), t)
        if name == "settings_spine_C":
            for t, v in zip(KEYS, (0, 0.5, 1, 1, 0)):
                prim.GetAttribute("usdrig:attr:stretch").Set(float(v), t)
    stage.GetRootLayer().Save()
    return folder / "shot.usda"


def bound(folder: Path, name: str, max_influences: int = 4) -> Path:
    from usdrig.bind import bind

    mesh, init, _, _ = CHARACTERS[name]
    usdrig_main("init", *init, "-o", folder / "w.usda")
    usdrig_main("widgets", "set", folder / "w.usda", "--from-json", FITS / f"{name}.json")
    usdrig_main("build", folder / "w.usda", "-o", folder / "rig.usda")
    bind(folder / "rig.usda", data_file(mesh), folder / "character.usda", max_influences)
    return folder / "character.usda"


@pytest.fixture(scope="module")
def built(tmp_path_factory) -> dict[str, Path]:
    """name -> folder: character.usda, shot.usda, shot.anim.usda, character.glb (default options)."""
    out = {}
    for seed, name in enumerate(CHARACTERS):
        folder = tmp_path_factory.mktemp(name)
        bound(folder, name)
        random_shot(folder, seed + 1, CHARACTERS[name][2])
        usdrig_main("bake", folder / "shot.usda", "-o", folder / "shot.anim.usda", "--quiet")
        export(folder / "character.usda", folder / "character.glb", [folder / "shot.anim.usda"])
        out[name] = folder
    return out


@pytest.fixture(scope="module")
def validator():
    return tool(externals.gltf_validator)


@pytest.fixture
def checked(validator, cli, monkeypatch):
    """Run `usdrig export --check FILE` -> (exit code, {severity: count}, output lines)."""
    monkeypatch.setenv("USDRIG_GLTF_VALIDATOR", str(validator))

    def run(path: Path):
        result = cli("export", "--check", path)
        lines = result.out.strip().splitlines()
        summary = lines[-1].split(": ", 1)[1].split(" (")[0]
        counts = {part.split()[1].rstrip("s"): int(part.split()[0]) for part in summary.split(", ")}
        return result.code, counts, lines

    return run


@pytest.fixture(scope="module")
def blender(built, tmp_path_factory) -> dict[str, dict]:
    """name -> what Blender's glTF importer made of character.glb (blender_probe.py)."""
    python = tool(externals.bpy_python)
    out = {}
    for name, folder in built.items():
        gltf = Gltf(folder / "character.glb")
        samples = folder / "samples.json"
        samples.write_text(json.dumps({"shot": [float(gltf.seconds("shot")[k]) for k in SAMPLED]}))
        result = folder / "blender.json"
        run = subprocess.run([str(python), str(Path(__file__).with_name("blender_probe.py")), str(folder / "character.glb"),
                              str(samples), str(result)], capture_output=True, text=True, timeout=600)
        assert run.returncode == 0, run.stderr[-2000:]
        out[name] = json.loads(result.read_text())
    return out


def deform_names(character: Path) -> list[str]:
    stage = Usd.Stage.Open(str(character))
    skel = next(UsdSkel.Skeleton(p) for p in stage.Traverse() if p.IsA(UsdSkel.Skeleton))
    deform = skel.GetPrim().GetAttribute("usdrig:deform").Get()
    return [str(t).rsplit("/", 1)[-1] for t, d in zip(skel.GetJointsAttr().Get(), deform) if d]


def evaluator_worlds(folder: Path, name: str, frames) -> tuple[list[str], np.ndarray]:
    """The evaluator's joint worlds of the shot, in glTF space (metres; these rigs are Y-up)."""
    evaluator = Evaluator(Usd.Stage.Open(str(folder / "shot.usda")))
    worlds = evaluator.evaluate(list(frames)).joint_worlds("world")
    return list(evaluator.names), worlds[:, :, 3, :3] * CHARACTERS[name][3]


def skinned(folder: Path, name: str, frames) -> list[np.ndarray]:
    """UsdSkel.BakeSkinning of the baked shot: the mesh's world points (metres) per frame."""
    flat = folder / "flat.usda"
    Usd.Stage.Open(str(folder / "shot.anim.usda")).Export(str(flat))
    stage = Usd.Stage.Open(str(flat))
    assert UsdSkel.BakeSkinning(stage.Traverse())
    mesh = UsdGeom.Mesh(next(p for p in stage.Traverse() if p.IsA(UsdGeom.Mesh)))
    mpu = CHARACTERS[name][3]
    out = []
    for f in frames:
        world = np.array(mesh.ComputeLocalToWorldTransform(f))
        out.append((np.array(mesh.GetPointsAttr().Get(f), float) @ world[:3, :3] + world[3, :3]) * mpu)
    return out


# ----------------------------------------------------------------------------- validity


@pytest.mark.parametrize("name", sorted(CHARACTERS))
def test_the_khronos_validator_reports_no_errors(built, checked, name):
    code, counts, lines = checked(built[name] / "character.glb")
    print("\n".join(lines))  # the warnings, if any, for the record (pytest -s)
    assert code == 0 and counts["error"] == 0, lines
    assert "Khronos glTF Validator" in lines[-1]


def test_check_reports_errors_with_exit_1(built, checked, tmp_path):
    broken = tmp_path / "broken.gltf"
    doc = json.loads(json.dumps({"asset": {"version": "2.0"}, "nodes": [{"mesh": 5}], "scenes": [{"nodes": [0]}]}))
    broken.write_text(json.dumps(doc))
    code, counts, lines = checked(broken)
    assert code == 1 and counts["error"] >= 1
    assert any(line.startswith("error") and "/nodes/0/mesh" in line for line in lines)


# ----------------------------------------------------------------------------- Blender


@pytest.mark.parametrize("name", sorted(CHARACTERS))
def test_blender_imports_one_armature_of_the_deform_joints(built, blender, name):
    probe = blender[name]
    assert probe["armatures"] == 1
    bones = {b: p for b, p in probe["bones"]}
    assert sorted(bones) == sorted(deform_names(built[name] / "character.usda"))
    assert [b for b, p in bones.items() if p is None] == [("hips_C" if name == "cesiumman" else "pelvis_C")]
    assert probe["actions"] == ["shot"]


@pytest.mark.parametrize("name", sorted(CHARACTERS))
def test_blender_bone_heads_follow_the_evaluator(built, blender, name):
    gltf = Gltf(built[name] / "character.glb")
    seconds = gltf.seconds("shot")
    names, worlds = evaluator_worlds(built[name], name, [1 + k for k in SAMPLED])
    worst = 0.0
    for i, k in enumerate(SAMPLED):
        heads = blender[name]["samples"]["shot"][repr(float(seconds[k]))]["heads"]
        for bone, head in heads.items():
            worst = max(worst, float(np.abs(np.array(head) - worlds[i, names.index(bone)]).max()))
    print(f"{name}: Blender bone heads vs the evaluator, worst {worst:.2e} m")
    assert worst < TOLERANCE


@pytest.mark.parametrize("name", sorted(CHARACTERS))
def test_blender_skins_as_usdskel_bakes(built, blender, name):
    gltf = Gltf(built[name] / "character.glb")
    seconds = gltf.seconds("shot")
    expected = skinned(built[name], name, [1 + k for k in SAMPLED])
    (mesh_name, rest), = blender[name]["rest"].items()
    assert np.abs(np.array(rest) - gltf.attribute(0, "POSITION")).max() < 1e-6  # the same vertices, in order
    worst, moved = 0.0, 0.0
    for i, k in enumerate(SAMPLED):
        deformed = np.array(blender[name]["samples"]["shot"][repr(float(seconds[k]))]["meshes"][mesh_name])
        worst = max(worst, float(np.abs(deformed - expected[i]).max()))
        moved = max(moved, float(np.abs(deformed - np.array(rest)).max()))
    print(f"{name}: Blender's skinned vertices vs UsdSkel.BakeSkinning, worst {worst:.2e} m (moved up to {moved:.2f} m)")
    assert worst < TOLERANCE
    assert moved > 0.1  # the shot really moves the mesh


# ----------------------------------------------------------------------------- the file itself


def test_the_clip_samples_every_frame_with_scales(built):
    gltf = Gltf(built["cesiumman"] / "character.glb")
    assert np.allclose(gltf.seconds("shot"), np.arange(48) / 24.0)
    assert gltf.has_scale("shot")
    names, worlds = evaluator_worlds(built["cesiumman"], "cesiumman", range(1, 49))
    for key in (0, 23, 47):  # the file's own node worlds, composed from its TRS
        nodes = gltf.worlds("shot", key)
        for k, name in enumerate(gltf.names):
            assert np.abs(nodes[k, 3, :3] - worlds[key, names.index(name)]).max() < 1e-5
    scales = np.array([gltf.trs("shot", 23)[j][2] for j in gltf.joints])
    assert np.abs(scales - 1).max() > 1e-3  # the stretched spine's girth is in the file


def test_export_is_deterministic(built, tmp_path, cli):
    folder = built["cesiumman"]
    for out in (tmp_path / "a" / "c.glb", tmp_path / "b" / "c.glb"):
        run_ok(cli, "export", folder / "character.usda", "--anim", folder / "shot.anim.usda", "-o", out)
    assert (tmp_path / "a" / "c.glb").read_bytes() == (tmp_path / "b" / "c.glb").read_bytes()
    assert (tmp_path / "a" / "c.glb").read_bytes() == (folder / "character.glb").read_bytes()
    for sub in ("a", "b"):
        run_ok(cli, "export", folder / "character.usda", "--anim", folder / "shot.anim.usda", "-o",
               tmp_path / sub / "c.gltf")
    for name in ("c.gltf", "c.bin"):
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes()


def test_gltf_and_bin_hold_the_glb_content(built, tmp_path, checked):
    folder = built["fox"]
    export(folder / "character.usda", tmp_path / "fox.gltf", [folder / "shot.anim.usda"])
    assert json.loads((tmp_path / "fox.gltf").read_text())["buffers"][0]["uri"] == "fox.bin"
    a, b = Gltf(tmp_path / "fox.gltf"), Gltf(folder / "character.glb")
    assert a.blob == b.blob
    code, counts, _ = checked(tmp_path / "fox.gltf")
    assert code == 0 and counts["error"] == 0


# ----------------------------------------------------------------------------- profiles

UNREAL_BIPED = (["pelvis", "spine_01", "spine_02", "spine_03", "spine_04", "neck_01", "neck_02", "head", "jaw"] +
                [f"{n}_{s}" for s in "lr" for n in
                 ["eye", "clavicle", "upperarm", "upperarm_twist_01", "upperarm_twist_02", "lowerarm", "lowerarm_twist_01",
                  "lowerarm_twist_02", "hand", "thumb_01", "thumb_02", "thumb_03"] +
                 [f"{f}_{p}" for f in ("index", "middle", "ring", "pinky") for p in ("metacarpal", "01", "02", "03")] +
                 ["thigh", "thigh_twist_01", "thigh_twist_02", "calf", "foot", "ball"]])


def test_unreal_naming_gives_the_mannequin_names(built, tmp_path, checked):
    folder = built["cesiumman"]
    out = tmp_path / "unreal.glb"
    export(folder / "character.usda", out, [folder / "shot.anim.usda"], naming="unreal")
    renamed, plain = Gltf(out), Gltf(folder / "character.glb")
    assert sorted(renamed.names) == sorted(UNREAL_BIPED)  # every joint of the biped is mapped
    assert renamed.names[:2] == ["pelvis", "spine_01"] and "calf_l" in renamed.names
    assert renamed.blob == plain.blob  # only the names change
    assert checked(out)[1]["error"] == 0


def test_mixamo_and_unity_map_the_humanoid_joints(built, tmp_path):
    folder = built["cesiumman"]
    export(folder / "character.usda", tmp_path / "m.glb", naming="mixamo")
    export(folder / "character.usda", tmp_path / "u.glb", naming="unity")
    mixamo, unity = Gltf(tmp_path / "m.glb").names, Gltf(tmp_path / "u.glb").names
    for expected in ("mixamorig:Hips", "mixamorig:Spine2", "mixamorig:LeftForeArm", "mixamorig:RightUpLeg",
                     "mixamorig:LeftHandIndex1", "mixamorig:LeftToeBase"):
        assert expected in mixamo
    for expected in ("Hips", "UpperChest", "LeftLowerArm", "RightUpperLeg", "LeftLittleProximal", "Jaw"):
        assert expected in unity
    assert "upperarm_twist_01_L" in unity and "spine_03_C" in mixamo  # no slot in their conventions: kept


def test_docs_print_the_naming_tables():
    text = DOCS.read_text()
    for template, table in TABLES.items():
        for role, names in table.items():
            cells = [f"`{n}`" if n else "–" for n in names]
            assert f"| `{role}` | {' | '.join(cells)} |" in text, (template, role)
    assert all(p in text for p in PROFILES)


def test_merge_twist_moves_twist_weights_to_their_parents(built, tmp_path, checked):
    folder = built["cesiumman"]
    out = tmp_path / "merged.glb"
    export(folder / "character.usda", out, [folder / "shot.anim.usda"], merge_twist=True)
    merged, plain = Gltf(out), Gltf(folder / "character.glb")
    assert not [n for n in merged.names if "twist" in n]
    assert len(merged.names) == len(plain.names) - 12
    weights = merged.attribute(0, "WEIGHTS_0").astype(float)
    assert np.abs(weights.sum(axis=1) - 1).max() < 1e-6
    # per point, each joint's weight is its own plus its twist joints' in the plain export
    def dense(gltf, rename=lambda n: n):
        joints, w = gltf.attribute(0, "JOINTS_0"), gltf.attribute(0, "WEIGHTS_0").astype(float)
        out = {}
        for k, name in enumerate(gltf.names):
            out.setdefault(rename(name), np.zeros(len(w)))
            out[rename(name)] += (w * (joints == k)).sum(axis=1)
        return out

    owner = lambda n: n.replace("_twist_01", "").replace("_twist_02", "")  # twist joints hang from their limb joint
    expected, got = dense(plain, owner), dense(merged)
    assert set(expected) == set(got)
    assert max(np.abs(expected[n] - got[n]).max() for n in got) < 1e-6
    assert checked(out)[1]["error"] == 0


def test_root_motion_puts_the_hips_ground_motion_on_the_root(built, tmp_path, checked):
    folder = built["cesiumman"]
    out = tmp_path / "root.glb"
    export(folder / "character.usda", out, [folder / "shot.anim.usda"], root_motion=True, naming="unreal")
    moved, plain = Gltf(out), Gltf(folder / "character.glb")
    assert moved.names[0] == "root" and moved.names[1] == "pelvis"
    assert [k for k in moved.joints if k not in moved.parent] == [0]  # one root
    bind_hips = np.linalg.inv(plain.accessor(plain.doc.skins[0].inverseBindMatrices)[0].reshape(4, 4))[3, :3]
    travelled = 0.0
    for key in range(0, 48, 5):
        root_t = moved.trs("shot", key)[0][0]
        hips_world = plain.worlds("shot", key)[0, 3, :3]
        assert abs(root_t[1]) < 1e-9
        assert np.abs(root_t[[0, 2]] - (hips_world - bind_hips)[[0, 2]]).max() < 1e-6
        hips_local = moved.trs("shot", key)[1][0]
        assert np.abs(hips_local[[0, 2]] - bind_hips[[0, 2]]).max() < 1e-6  # no ground motion left on the hips
        assert np.abs(moved.worlds("shot", key)[1:, 3, :3] - plain.worlds("shot", key)[:, 3, :3]).max() < 1e-6
        travelled = max(travelled, float(np.linalg.norm(root_t[[0, 2]])))
    assert travelled > 0.01
    assert checked(out)[1]["error"] == 0


def test_no_scale_refuses_a_stretched_shot_in_one_line(built, tmp_path, cli):
    folder = built["cesiumman"]
    out = tmp_path / "noscale.glb"
    result = cli("export", folder / "character.usda", "--anim", folder / "shot.anim.usda", "-o", out, "--no-scale")
    assert result.code == 2 and not out.exists() and list(tmp_path.iterdir()) == []
    assert len(result.err.strip().splitlines()) == 1
    line = result.err.strip()
    assert "shot.anim.usda:/Biped/Animation" in line and "joint " in line and "at frame " in line
    joint, frame = line.split("joint ")[1].split()[0], float(line.split("at frame ")[1].split(";")[0])
    stage = Usd.Stage.Open(str(folder / "shot.anim.usda"))
    anim = UsdSkel.Animation(stage.GetPrimAtPath("/Biped/Animation"))
    index = [str(t).rsplit("/", 1)[-1] for t in anim.GetJointsAttr().Get()].index(joint)
    assert abs(float(anim.GetScalesAttr().Get(frame)[index][0]) - 1) > 1e-3  # it does scale there
    assert not any(abs(float(s[0]) - 1) > 1e-5 for f in range(1, int(frame))  # and it is the first frame that does
                   for s in anim.GetScalesAttr().Get(f))


def test_no_scale_strip_drops_scales_and_keeps_joint_positions(built, tmp_path, checked):
    folder = built["cesiumman"]
    out = tmp_path / "strip.glb"
    export(folder / "character.usda", out, [folder / "shot.anim.usda"], no_scale="strip")
    stripped, plain = Gltf(out), Gltf(folder / "character.glb")
    assert not stripped.has_scale("shot")
    for key in (0, 23, 30, 47):
        a, b = stripped.worlds("shot", key), plain.worlds("shot", key)
        assert np.abs(a[:, 3, :3] - b[:, 3, :3]).max() < 1e-5
        rotation = b[:, :3, :3] / np.linalg.norm(b[:, :3, :3], axis=2, keepdims=True)
        assert np.abs(a[:, :3, :3] - rotation).max() < 1e-5
    assert checked(out)[1]["error"] == 0


def test_eight_influences_go_in_a_second_set(tmp_path, checked):
    character = bound(tmp_path, "cesiumman", max_influences=8)
    out = tmp_path / "eight.glb"
    export(character, out, max_influences=8)
    gltf = Gltf(out)
    weights = np.concatenate([gltf.attribute(0, "WEIGHTS_0"), gltf.attribute(0, "WEIGHTS_1")], axis=1).astype(float)
    assert np.abs(weights.sum(axis=1) - 1).max() < 1e-6
    assert (weights[:, 4:] > 0).any()
    stage = Usd.Stage.Open(str(character))
    mesh = next(p for p in stage.Traverse() if p.IsA(UsdGeom.Mesh))
    usd = np.array(UsdSkel.BindingAPI(mesh).GetJointWeightsPrimvar().Get()).reshape(-1, 8)
    assert np.abs(np.sort(weights, axis=1) - np.sort(usd, axis=1)).max() < 1e-6  # the bind's own weights
    assert checked(out)[1]["error"] == 0
    export(character, tmp_path / "four.glb")  # the default keeps the strongest four, renormalised
    four = Gltf(tmp_path / "four.glb").attribute(0, "WEIGHTS_0").astype(float)
    top = -np.sort(-usd, axis=1)[:, :4]
    assert np.abs(-np.sort(-four, axis=1) - top / top.sum(axis=1, keepdims=True)).max() < 1e-6


def test_non_deforming_joints_between_fold_into_their_children(built, tmp_path, checked):
    """spine_02 marked non-deforming (and the root joint, as always): spine_03 hangs from spine_01
    with spine_02's transform folded into its local, every joint's world as before, and
    spine_02's weight on spine_01."""
    folder = built["cesiumman"]
    layer = Sdf.Layer.CreateNew(str(tmp_path / "folded.usda"))
    layer.subLayerPaths.append(str(folder / "character.usda"))
    layer.Save()
    stage = Usd.Stage.Open(str(tmp_path / "folded.usda"))
    skel = next(p for p in stage.Traverse() if p.IsA(UsdSkel.Skeleton))
    names = [str(t).rsplit("/", 1)[-1] for t in UsdSkel.Skeleton(skel).GetJointsAttr().Get()]
    deform = list(skel.GetAttribute("usdrig:deform").Get())
    deform[names.index("spine_02_C")] = False
    skel.GetAttribute("usdrig:deform").Set(deform)
    stage.GetRootLayer().Save()
    out = tmp_path / "folded.glb"
    export(tmp_path / "folded.usda", out, [folder / "shot.anim.usda"])
    folded, plain = Gltf(out), Gltf(folder / "character.glb")
    assert "spine_02_C" not in folded.names and len(folded.names) == len(plain.names) - 1
    spine_03 = folded.joints[folded.names.index("spine_03_C")]
    assert folded.doc.nodes[folded.parent[spine_03]].name == "spine_01_C"
    keep = [plain.names.index(n) for n in folded.names]
    for key in (0, 23, 47):
        assert np.abs(folded.worlds("shot", key) - plain.worlds("shot", key)[keep]).max() < 1e-5
    weights = folded.attribute(0, "WEIGHTS_0").astype(float)
    assert np.abs(weights.sum(axis=1) - 1).max() < 1e-6
    def on(gltf, joint):
        k = gltf.names.index(joint)
        return (gltf.attribute(0, "WEIGHTS_0") * (gltf.attribute(0, "JOINTS_0") == k)).sum(axis=1)

    assert np.abs(on(folded, "spine_01_C") - on(plain, "spine_01_C") - on(plain, "spine_02_C")).max() < 1e-6
    assert checked(out)[1]["error"] == 0


# ----------------------------------------------------------------------------- conventions and attributes


def test_z_up_rig_exports_the_same_character(built, tmp_path):
    """A Z-up rig of CesiumMan lands in glTF's +Y up exactly as the Y-up one does."""
    from usdrig.bind import bind

    fit = json.loads((FITS / "cesiumman.json").read_text())
    (tmp_path / "fit.json").write_text(json.dumps({k: [x, -z, y] for k, (x, y, z) in fit.items()}))
    usdrig_main("init", "--biped", "--height", "1.507", "--up-axis", "Z", "-o", tmp_path / "w.usda")
    usdrig_main("widgets", "set", tmp_path / "w.usda", "--from-json", tmp_path / "fit.json")
    usdrig_main("build", tmp_path / "w.usda", "-o", tmp_path / "rig.usda")
    bind(tmp_path / "rig.usda", data_file("cesiumman_body.usda"), tmp_path / "character.usda")
    export(tmp_path / "character.usda", tmp_path / "z.glb")
    z, y = Gltf(tmp_path / "z.glb"), Gltf(built["cesiumman"] / "character.glb")
    assert z.names == y.names
    assert np.abs(z.worlds() - y.worlds()).max() < 1e-5  # joint frames and positions
    assert np.abs(z.attribute(0, "POSITION") - y.attribute(0, "POSITION")).max() < 1e-5
    assert np.abs(z.attribute(0, "NORMAL") - y.attribute(0, "NORMAL")).max() < 1e-5


def test_face_varying_uvs_split_vertices_at_seams(built, tmp_path):
    """UVs per face corner: one glTF vertex per distinct (point, uv), each corner keeping its
    point and its uv (v flipped: glTF's image origin is the top left)."""
    folder = built["cesiumman"]
    layer = Sdf.Layer.CreateNew(str(tmp_path / "uv.usda"))
    layer.subLayerPaths.append(str(folder / "character.usda"))
    layer.Save()
    stage = Usd.Stage.Open(str(tmp_path / "uv.usda"))
    mesh = UsdGeom.Mesh(next(p for p in stage.Traverse() if p.IsA(UsdGeom.Mesh)))
    corners = np.array(mesh.GetFaceVertexIndicesAttr().Get())
    uv = np.random.default_rng(3).integers(0, 3, (len(corners), 2)) / 2.0  # few values: corners of a point share some
    st = UsdGeom.PrimvarsAPI(mesh).CreatePrimvar("st", Sdf.ValueTypeNames.TexCoord2fArray, UsdGeom.Tokens.faceVarying)
    st.Set([Gf.Vec2f(*row) for row in uv])
    stage.GetRootLayer().Save()
    export(tmp_path / "uv.usda", tmp_path / "uv.glb")
    gltf = Gltf(tmp_path / "uv.glb")
    indices = gltf.accessor(gltf.doc.meshes[0].primitives[0].indices).reshape(-1, 3)
    texcoords, positions = gltf.attribute(0, "TEXCOORD_0"), gltf.attribute(0, "POSITION")
    points = np.array(mesh.GetPointsAttr().Get())  # metres, Y-up, placed at the origin
    triangles = corners.reshape(-1, 3)  # CesiumMan is triangles
    assert len(indices) == len(triangles)
    assert np.abs(texcoords[indices] - np.stack([uv[:, 0], 1 - uv[:, 1]], -1).reshape(-1, 3, 2)).max() < 1e-6
    assert np.abs(positions[indices] - points[triangles]).max() < 1e-6
    distinct = len({(c, *uv[i]) for i, c in enumerate(corners)})
    assert len(positions) == distinct > len(points)


# ----------------------------------------------------------------------------- bad input


@pytest.mark.parametrize("args, message", [
    (["-o", "{tmp}/x.obj"], "must be a .glb or .gltf file"),
    (["-o", "{tmp}/x.glb", "--max-influences", "5"], "--max-influences must be 4 or 8"),
    (["-o", "{tmp}/x.glb", "--naming", "godot"], "--naming must be one of unreal, unity, mixamo"),
    (["-o", "{tmp}/x.glb", "--no-scale", "squash"], "--no-scale must be refuse or strip"),
    (["-o", "{tmp}/x.glb", "--anim", "{folder}/character.usda"], "no SkelAnimation bound"),
    (["-o", "{tmp}/x.glb", "--anim", "{folder}/shot.usda"], "bake the shot with usdrig bake"),
    (["-o", "{tmp}/x.glb", "--anim", "{fox}/shot.anim.usda"], "a shot of another character"),
    (["-o", "{tmp}/x.glb", "--anim", "{folder}/none.anim.usda"], "file not found"),
    (["-o", "{tmp}/x.glb", "--anim", "{folder}/w.template.usda"], "no SkelAnimation"),
    (["-o", "{tmp}/x.glb", "--anim", "{folder}/shot.anim.usda", "--anim", "{folder}/shot.anim.usda"],
     "clip name 'shot' is taken"),
    (["-o", "{folder}/shot.anim.usda"], "must be a .glb or .gltf"),
])
def test_bad_input_is_one_line_and_writes_nothing(built, tmp_path, capfd, args, message):
    """One line on the terminal (USD's own C++ diagnostics included: capfd), exit 2, no file."""
    from usdrig.cli import main

    folder = built["cesiumman"]
    before = sorted(folder.iterdir())
    capfd.readouterr()
    argv = ["export", folder / "character.usda", *[a.format(tmp=tmp_path, folder=folder, fox=built["fox"])
                                                    for a in args]]
    with pytest.raises(SystemExit) as exc:
        main([str(a) for a in argv])
    err = capfd.readouterr().err
    assert exc.value.code == 2, err
    assert len(err.strip().splitlines()) == 1 and message in err and err.startswith("usdrig: error: "), err
    assert list(tmp_path.iterdir()) == [] and sorted(folder.iterdir()) == before


def test_check_needs_a_file_and_no_character(built, cli, tmp_path):
    assert "file not found" in cli("export", "--check", tmp_path / "none.glb").err
    result = cli("export", built["fox"] / "character.usda", "--check", built["fox"] / "character.glb")
    assert result.code == 2 and "takes no character" in result.err
    assert "give the character and -o" in cli("export", built["fox"] / "character.usda").err


def test_export_loads_neither_the_evaluator_nor_the_binder(built, tmp_path):
    """A pipeline step: export reads USD and writes glTF; numba, scipy and trimesh stay unloaded."""
    folder = built["fox"]
    code = ("import json, sys\nfrom usdrig.cli import main\nmain(sys.argv[1:])\n"
            "print(json.dumps(sorted({m.split('.')[0] for m in sys.modules})))")
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[1])}
    run = subprocess.run([sys.executable, "-c", code, "export", str(folder / "character.usda"), "--anim",
                          str(folder / "shot.anim.usda"), "-o", str(tmp_path / "f.glb")], capture_output=True,
                         text=True, env=env)
    assert run.returncode == 0, run.stderr
    modules = set(json.loads(run.stdout.strip().splitlines()[-1]))
    assert "pygltflib" in modules and not modules & {"numba", "scipy", "trimesh", "matplotlib", "llvmlite"}
