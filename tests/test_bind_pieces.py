"""usdrig bind on whole characters: several meshes, rigid pieces, overhangs, sides, warnings,
and the weights against the artists' (tests/data/*_truth.json), with loose bounds."""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from pxr import Gf, Usd, UsdGeom, UsdShade, UsdSkel

import externals
from conftest import data_file, outside_tool
from rigtools import fitted_rig, usdrig_steps
from usdrig.bind import bind
from usdrig.bind.artist import Artist, compare

HERE = Path(__file__).resolve().parent
# usdrig's region agreement before whole-character binding (the rule: no region drops)
BEFORE = {"cesiumman": {"arm": 0.491, "foot": 0.432, "hand": 1.0, "head": 0.980, "leg": 0.746, "torso": 0.308},
          "fox": {"arm": 0.697, "foot": 0.680, "hand": 0.937, "head": 0.979, "leg": 0.730, "tail": 0.678,
                  "torso": 0.503}}
ARM = ("clavicle", "upperarm", "forearm", "hand", "thumb", "index", "middle", "ring", "pinky")


BODIES = {"cesiumman": "cesiumman_body.usda", "fox": "fox_body.usda"}
MISFIT = "the meshes do not fit the skeleton"


@pytest.fixture(scope="module")
def fitted(tmp_path_factory) -> dict[str, Path]:
    """The two shared meshes' rigs, fitted with tests/fits."""
    return {name: fitted_rig(tmp_path_factory.mktemp(name), name) for name in BODIES}


@pytest.fixture(scope="module")
def cesiumman_rig(fitted):
    return fitted["cesiumman"]


def eye_centre() -> np.ndarray:
    """Where the test character's left eye sphere sits: half inside CesiumMan's face."""
    points, _ = body_arrays("cesiumman_body.usda")
    return np.array([0.033, 1.395, points[points[:, 1] > 1.2][:, 2].max() - 0.03])


@pytest.fixture(scope="module")
def hero_rig(fitted, tmp_path_factory):
    """CesiumMan's fit with its eye widgets moved into the eye spheres (the eyes fitted)."""
    folder = tmp_path_factory.mktemp("hero_rig")
    shutil.copy(fitted["cesiumman"].with_name("w.usda"), folder / "w.usda")
    shutil.copy(fitted["cesiumman"].with_name("w.template.usda"), folder / "w.template.usda")
    centre = eye_centre()
    usdrig_steps(["widgets", "set", folder / "w.usda", "eye_L", *centre],
                 ["widgets", "set", folder / "w.usda", "eye_end_L", *(centre + (0, 0, 0.025))],
                 ["build", folder / "w.usda", "-o", folder / "rig.usda"])
    return folder / "rig.usda"


def joint_names(rig: Path) -> list[str]:
    stage = Usd.Stage.Open(str(rig))
    skel = next(UsdSkel.Skeleton(p) for p in stage.Traverse() if p.IsA(UsdSkel.Skeleton))
    return [str(t).rsplit("/", 1)[-1] for t in skel.GetJointsAttr().Get()]


def add_mesh(stage, path: str, points: np.ndarray, faces: np.ndarray):
    mesh = UsdGeom.Mesh.Define(stage, path)
    mesh.CreatePointsAttr([Gf.Vec3f(*map(float, p)) for p in points])
    mesh.CreateFaceVertexCountsAttr([3] * len(faces))
    mesh.CreateFaceVertexIndicesAttr([int(i) for i in np.asarray(faces).reshape(-1)])
    return mesh


def body_arrays(name: str) -> tuple[np.ndarray, np.ndarray]:
    stage = Usd.Stage.Open(str(data_file(name)))
    mesh = UsdGeom.Mesh(next(p for p in stage.Traverse() if p.IsA(UsdGeom.Mesh)))
    return (np.array(mesh.GetPointsAttr().Get(), float),
            np.array(mesh.GetFaceVertexIndicesAttr().Get()).reshape(-1, 3))


def character_file(path: Path) -> dict[str, str]:
    """CesiumMan's body, two eye spheres half in the head, a closed helmet shell over the
    skull, and a prop (the fox, shrunk) floating beside the hand; the body has a material."""
    import trimesh

    points, faces = body_arrays("cesiumman_body.usda")
    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(stage, "Y")
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    root = UsdGeom.Xform.Define(stage, "/Hero")
    stage.SetDefaultPrim(root.GetPrim())
    for group in ("Geo", "Props"):  # UsdSkel skins meshes under imageable prims only
        UsdGeom.Xform.Define(stage, f"/Hero/{group}")
    body = add_mesh(stage, "/Hero/Geo/body", points, faces)
    material = UsdShade.Material.Define(stage, "/Hero/Looks/Skin")
    UsdShade.MaterialBindingAPI.Apply(body.GetPrim()).Bind(material)
    head = points[points[:, 1] > 1.2]
    centre = eye_centre()
    for side, name in ((1, "eye_L"), (-1, "eye_R")):
        eye = trimesh.creation.icosphere(subdivisions=2, radius=0.018)
        eye.apply_translation(centre * (side, 1, 1))
        add_mesh(stage, f"/Hero/Geo/{name}", eye.vertices, eye.faces)
    top = head[:, 1].max()
    # a cap 13 cm in radius, 1.3 cm thick, down to 10 degrees above its centre: a closed
    # profile from the top of the outer surface round the rim to the top of the inner one
    angles = np.radians(np.linspace(90, 10, 12))
    profile = np.concatenate([np.stack([np.cos(angles), np.sin(angles)], 1) * 0.13,
                              np.stack([np.cos(angles[::-1]), np.sin(angles[::-1])], 1) * 0.117])
    profile[0, 0] = profile[-1, 0] = 0.0
    shell = trimesh.creation.revolve(profile, sections=32)
    shell.apply_transform(trimesh.transformations.rotation_matrix(-np.pi / 2, (1, 0, 0)))  # z up -> y up
    shell.merge_vertices()
    shell.apply_translation((0, top - 0.115, 0.01))
    add_mesh(stage, "/Hero/Geo/helmet", shell.vertices, shell.faces)
    fox, fox_faces = body_arrays("fox_body.usda")
    fox = fox * 0.0012 + (0.75, 0.8, 0.1)  # 9 cm long, 20 cm beyond the hand
    add_mesh(stage, "/Hero/Props/toy", fox, fox_faces)
    stage.GetRootLayer().Save()
    return {"helmet_closed": bool(shell.is_watertight)}


PLAIN_PXR = r'''
import json, sys
import numpy as np
from pxr import Gf, Usd, UsdGeom, UsdShade, UsdSkel, UsdValidation
stage = Usd.Stage.Open(sys.argv[1])
registry = UsdValidation.ValidationRegistry()
validators = [registry.GetOrLoadValidatorByName(m.name) for m in registry.GetAllValidatorMetadata()]
errors = [str(e.GetMessage()) for e in UsdValidation.ValidationContext(validators).Validate(stage)
          if e.GetType() == UsdValidation.ValidationErrorType.Error]
meshes = [p for p in stage.Traverse() if p.IsA(UsdGeom.Mesh)]
materials = {str(p.GetPath()): str(UsdShade.MaterialBindingAPI(p).ComputeBoundMaterial()[0].GetPath())
             for p in meshes}
flat = stage.Flatten()
flat.Export(sys.argv[2])
copy = Usd.Stage.Open(sys.argv[2])
ok = UsdSkel.BakeSkinning(copy.Traverse(), Gf.Interval(1, 2))
moved = {}
for p in copy.Traverse():
    if p.IsA(UsdGeom.Mesh):
        points = UsdGeom.Mesh(p).GetPointsAttr()
        moved[str(p.GetPath())] = float(np.abs(np.array(points.Get(2.0)) - np.array(points.Get(1.0))).max())
print(json.dumps({"errors": errors, "materials": materials, "baked": bool(ok), "moved": moved}))
'''


def test_character_file_with_several_meshes(hero_rig, tmp_path, cli):
    """Body, eyes, helmet and a floating prop bind in one command: every point weighted,
    each eye rigid on its eye joint, the helmet on the head, the body skinned and never by
    the eyes; plain pxr validates and bakes it."""
    cesiumman_rig = hero_rig
    made = character_file(tmp_path / "hero.usda")
    assert made["helmet_closed"]
    result = cli("bind", cesiumman_rig, "--mesh", tmp_path / "hero.usda", "-o", tmp_path / "character.usda",
                 "--quiet")
    assert result.code == 0, result.err
    stage = Usd.Stage.Open(str(tmp_path / "character.usda"))
    names = joint_names(cesiumman_rig)
    by_name = {}
    for prim in stage.Traverse():
        if prim.IsA(UsdGeom.Mesh):
            api = UsdSkel.BindingAPI(prim)
            k = api.GetJointIndicesPrimvar().GetElementSize()
            indices = np.array(api.GetJointIndicesPrimvar().Get()).reshape(-1, k)
            weights = np.array(api.GetJointWeightsPrimvar().Get()).reshape(-1, k)
            assert len(weights) == len(UsdGeom.Mesh(prim).GetPointsAttr().Get())
            assert np.abs(weights.sum(axis=1) - 1).max() < 1e-6 and np.all(weights.max(axis=1) > 0)
            by_name[prim.GetName()] = (indices, weights)
    assert sorted(by_name) == ["body", "eye_L", "eye_R", "helmet", "toy"]
    for piece, joint in (("eye_L", "eye_L"), ("eye_R", "eye_R"), ("helmet", "head_C")):
        indices, weights = by_name[piece]
        strongest = indices[np.arange(len(indices)), weights.argmax(axis=1)]
        assert np.all(weights.max(axis=1) > 1 - 1e-6) and {names[j] for j in strongest} == {joint}, piece
        assert f"Geo/{piece} island 0 -> {joint} (" in result.out
    indices, weights = by_name["body"]
    assert np.mean((weights > 0.05).sum(axis=1) > 1) > 0.3  # skinned: blended across joints
    eyes = np.isin(indices, [names.index("eye_L"), names.index("eye_R")])
    assert (weights * eyes).max() == 0.0  # the face does not turn with the gaze
    assert "rigid: /Biped/Hero/Geo/body" not in result.out
    # the prop touches nothing: bound to one joint, and the warning says so
    assert "fall back to a rigid joint" in result.err and "toy" in result.err
    assert MISFIT not in result.err  # a prop 20 cm beyond the hand is within reach
    # plain pxr (no usdrig plugin): validation, the material binding, skinning a bent head
    from pxr import Sdf

    from usdrig.bake import bake

    shot = Sdf.Layer.CreateNew(str(tmp_path / "nod.usda"))
    shot.subLayerPaths.append("./character.usda")
    shot.startTimeCode, shot.endTimeCode = 1, 2
    shot.Save()
    posed = Usd.Stage.Open(str(tmp_path / "nod.usda"))
    head = next(p for p in posed.Traverse() if p.GetName() == "ctl_head_C")
    rotate = next(o for o in UsdGeom.Xformable(head).GetOrderedXformOps() if "rotate" in o.GetName())
    rotate.Set(Gf.Vec3f(0, 0, 0), 1)
    rotate.Set(Gf.Vec3f(40, 0, 0), 2)
    posed.GetRootLayer().Save()
    bake(tmp_path / "nod.usda", tmp_path / "nod.anim.usda")
    assert run_plain(tmp_path / "character.usda", tmp_path / "flat0.usda")["errors"] == []
    plain = run_plain(tmp_path / "nod.anim.usda", tmp_path / "flat.usda")
    assert plain["materials"]["/Biped/Hero/Geo/body"] == "/Biped/Hero/Looks/Skin"
    assert plain["baked"]
    moved = {k.rsplit("/", 1)[-1]: v for k, v in plain["moved"].items()}
    assert moved["eye_L"] > 0.02 and moved["helmet"] > 0.02 and moved["body"] > 0.02 and moved["toy"] < 1e-6
    # the source file is referenced, not copied: editing it reaches the character
    text = (tmp_path / "character.usda").read_text()
    assert "references = @./hero.usda@" in text


def run_plain(file: Path, flat: Path) -> dict:
    """check a file with pxr alone (a process that never imports usdrig)."""
    run = subprocess.run([sys.executable, "-c", PLAIN_PXR, str(file), str(flat)], capture_output=True, text=True,
                         env={**os.environ, "PYTHONPATH": ""})
    assert run.returncode == 0, run.stderr
    return json.loads(run.stdout.strip().splitlines()[-1])


def test_blender_imports_every_mesh_with_its_armature(cesiumman_rig, tmp_path):
    python = outside_tool(externals.bpy_python)
    character_file(tmp_path / "hero.usda")
    bind(cesiumman_rig, tmp_path / "hero.usda", tmp_path / "character.usda")
    run = subprocess.run([str(python), str(HERE / "blender_script.py"), "import", str(tmp_path / "character.usda"),
                          str(tmp_path / "blender.json")], capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr[-2000:]
    report = json.loads((tmp_path / "blender.json").read_text())
    meshes = {m["name"]: m for m in report["meshes"]}
    assert sorted(meshes) == ["body", "eye_L", "eye_R", "helmet", "toy"]
    assert len(report["armatures"]) == 1
    source = Usd.Stage.Open(str(tmp_path / "hero.usda"))
    for name, m in meshes.items():
        points = len(UsdGeom.Mesh(next(p for p in source.Traverse() if p.GetName() == name)).GetPointsAttr().Get())
        assert m["armature_modifiers"] == report["armatures"], name
        assert m["vertices"] == m["weighted"] == points, (name, m, points)


def brim_character(path: Path, rig: Path) -> np.ndarray:
    """A revolved torso, neck and head with a wide brim over the shoulders (one closed
    piece), and closed arms along the default biped's arm bones; returns the brim's points."""
    import trimesh

    stage = Usd.Stage.Open(str(rig))
    skel = next(UsdSkel.Skeleton(p) for p in stage.Traverse() if p.IsA(UsdSkel.Skeleton))
    names = [str(t).rsplit("/", 1)[-1] for t in skel.GetJointsAttr().Get()]
    at = {n: np.array(m)[3, :3] for n, m in zip(names, skel.GetBindTransformsAttr().Get())}
    hips, shoulder, neck, head, top = (at["hips_C"][1] - 0.1, at["upperarm_L"][1], at["neck_01_C"][1],
                                       at["head_C"][1], at["head_end_C"][1])
    reach = at["upperarm_L"][0] + 0.15
    brim = head - 0.02
    profile = [(0, hips), (0.15, hips), (0.16, shoulder), (0.06, neck), (0.06, brim), (reach, brim),
               (reach, brim + 0.015), (0.07, brim + 0.015), (0.1, (head + top) / 2), (0.05, top), (0, top + 0.01)]
    column = trimesh.creation.revolve(np.array(profile), sections=48)
    column.apply_transform(trimesh.transformations.rotation_matrix(-np.pi / 2, (1, 0, 0)))  # z up -> y up
    column.merge_vertices()
    out = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(out, "Y")
    UsdGeom.SetStageMetersPerUnit(out, 1.0)
    out.SetDefaultPrim(UsdGeom.Xform.Define(out, "/Figure").GetPrim())
    add_mesh(out, "/Figure/column", column.vertices, column.faces)
    for side in "LR":  # a tube per bone, each a closed piece, overlapping at the joints
        chain = [at[f"{j}_{side}"] for j in ("upperarm", "forearm", "hand")]
        chain.append(chain[-1] + (chain[-1] - chain[-2]) * 0.5)
        tubes = []
        for a, b in zip(chain[:-1], chain[1:]):
            grow = (b - a) * 0.06
            tubes.append(trimesh.creation.cylinder(radius=0.045, segment=[a - grow, b + grow], sections=16))
        arm = trimesh.util.concatenate(tubes)
        add_mesh(out, f"/Figure/arm_{side}", arm.vertices, arm.faces)
    out.GetRootLayer().Save()
    radial = np.linalg.norm(column.vertices[:, [0, 2]], axis=1)
    return column.vertices[(radial > 0.2) & (np.abs(column.vertices[:, 1] - brim - 0.0075) < 0.01)]


@pytest.mark.parametrize("rigid", ["none", "auto"])
def test_brim_over_the_shoulders_takes_no_arm_weight(default_rigs, tmp_path, rigid):
    """The brim sees none of its nearest bones (the shoulders', hidden by the arms): it is
    heated through the head, not by the hidden arm bones."""
    rig = default_rigs["biped"] / "rig.usda"
    brim = brim_character(tmp_path / "figure.usda", rig)
    assert len(brim) > 50
    result = bind(rig, tmp_path / "figure.usda", tmp_path / "character.usda", rigid=rigid)
    names = joint_names(rig)
    column = next(m for m in result.meshes if m.prim_path.endswith("column"))
    stage = Usd.Stage.Open(str(tmp_path / "figure.usda"))
    points = np.array(UsdGeom.Mesh(stage.GetPrimAtPath("/Figure/column")).GetPointsAttr().Get())
    on_brim = (np.linalg.norm(points[:, None] - brim[None], axis=2) < 1e-6).any(axis=1)
    assert on_brim.sum() >= len(brim)
    arm = np.array([names[j].startswith(ARM) for j in range(len(names))])
    weight = (column.joint_weights * arm[column.joint_indices])[on_brim].sum(axis=1)
    assert weight.max() < 1e-6, weight.max()
    # the arms themselves are skinned to the arm, not to the brim's joints
    left = next(m for m in result.meshes if m.prim_path.endswith("arm_L"))
    strongest = left.joint_indices[np.arange(len(left.joint_indices)), left.joint_weights.argmax(axis=1)]
    assert np.mean(arm[strongest]) > 0.8


@pytest.fixture(scope="module")
def measured(fitted, tmp_path_factory):
    out = {}
    for name, body in BODIES.items():
        folder = tmp_path_factory.mktemp(f"q_{name}")
        rig = fitted[name]
        result = bind(rig, data_file(body), folder / "character.usda")
        stage = Usd.Stage.Open(str(rig))
        skel = next(UsdSkel.Skeleton(p) for p in stage.Traverse() if p.IsA(UsdSkel.Skeleton))
        tokens = [str(t) for t in skel.GetJointsAttr().Get()]
        topology = UsdSkel.Topology(tokens)
        parents = np.array([topology.GetParent(i) for i in range(len(tokens))])
        points, _ = body_arrays(body)
        artist = Artist.load(data_file(f"{name}_truth.json"), data_file(f"{name}_roles.json"))
        out[name] = compare(points, result.joint_indices, result.joint_weights,
                            [t.rsplit("/", 1)[-1] for t in tokens], parents, artist)
        out[name]["warnings"] = result.warnings
        eyes = np.isin(result.joint_indices, [i for i, t in enumerate(tokens) if t.rsplit("/", 1)[-1] in
                                              ("eye_L", "eye_R")])
        out[name]["eye_weight"] = float((result.joint_weights * eyes).max())
    return out


@pytest.mark.parametrize("name", ["cesiumman", "fox"])
def test_weights_stay_on_their_side_and_near_the_artists(measured, name):
    m = measured[name]
    print(json.dumps({name: m}))
    assert m["wrong_side"] <= m["artist_wrong_side"] + 0.005
    assert m["far"] == 0.0  # no point takes > 1 % from a joint 3 or more from the artist's influences
    assert m["unweighted"] == 0.0
    assert not any(line.startswith(MISFIT) for line in m["warnings"])  # each mesh fits its own rig
    # the eye joints deform eyeballs only: none here, so no skin follows the gaze, unwarned
    assert m["eye_weight"] == 0.0 and not any("eye_L" in line for line in m["warnings"])


@pytest.mark.parametrize("name", ["cesiumman", "fox"])
def test_region_agreement_does_not_drop_and_rises_on_the_torso(measured, name):
    regions = measured[name]["regions"]
    for region, before in BEFORE[name].items():
        assert regions[region] >= before - 0.01, (region, regions[region], before)
    assert regions["torso"] >= BEFORE[name]["torso"] + 0.02


KINDS = (MISFIT, "lie outside every mesh", "get no weight", "fall back to a rigid joint")


def warning_kinds(err: str) -> list[str]:
    """The kind of each warning line on stderr (every line must be of a known kind)."""
    lines = [line[len("usdrig: warning: "):] for line in err.splitlines() if line.startswith("usdrig: warning:")]
    return [next(k for k in KINDS if k in line) for line in lines]


def test_warnings_and_strict(default_rigs, tmp_path, cli):
    """CesiumMan on the unfitted quadruped: a mesh that does not fit, joints outside the
    mesh and joints with no weight, one line each; --strict fails with exit 1 and writes nothing."""
    rig = default_rigs["quadruped"] / "rig.usda"
    result = cli("bind", rig, "--mesh", data_file("cesiumman_body.usda"), "-o", tmp_path / "c.usda", "--quiet")
    assert result.code == 0
    kinds = warning_kinds(result.err)
    assert sorted(kinds) == sorted(KINDS[:3])  # one line per kind
    strict = cli("bind", rig, "--mesh", data_file("cesiumman_body.usda"), "-o", tmp_path / "s.usda", "--strict")
    assert strict.code == 1 and "--strict" in strict.err
    assert not (tmp_path / "s.usda").exists()


@pytest.mark.parametrize("rig_of, body", [("cesiumman", "fox"), ("fox", "cesiumman")])
def test_another_characters_mesh_is_warned_of(fitted, tmp_path, cli, rig_of, body):
    """The fox's mesh on CesiumMan's fitted rig (and CesiumMan's on the fox's): most of its
    area is beyond every bone's reach; a warning, and under --strict exit 1, nothing written."""
    args = ("bind", fitted[rig_of], "--mesh", data_file(BODIES[body]), "--quiet")
    result = cli(*args, "-o", tmp_path / "c.usda")
    assert result.code == 0
    line = next(l for l in result.err.splitlines() if MISFIT in l)
    share = int(line.split("% of their area")[0].rsplit(" ", 1)[-1])
    assert share > 20, line  # measured: 39 % (fox on CesiumMan), 58 % (CesiumMan on the fox)
    strict = cli(*args, "-o", tmp_path / "s.usda", "--strict")
    assert strict.code == 1 and MISFIT in strict.err
    assert not [p.name for p in tmp_path.iterdir() if p.name.startswith("s.")]


def test_an_output_over_an_input_fails_before_any_warning(fitted, tmp_path, cli):
    """The mesh that would be warned of, written over itself: one error line, nothing else."""
    (tmp_path / "fox.usda").write_bytes(data_file("fox_body.usda").read_bytes())
    result = cli("bind", fitted["cesiumman"], "--mesh", tmp_path / "fox.usda", "-o", tmp_path / "fox.usda", "--quiet")
    assert result.code == 2 and result.err.strip().splitlines() == [
        f"usdrig: error: {tmp_path / 'fox.usda'}: output would overwrite an input file"]
    assert (tmp_path / "fox.usda").read_bytes() == data_file("fox_body.usda").read_bytes()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fox.usda"]


@pytest.mark.parametrize("meters_per_unit, factor", [("1", 100.0), ("0.0001", 0.01)])
def test_a_mesh_in_the_wrong_units_is_warned_of(fitted, tmp_path, cli, meters_per_unit, factor):
    """The fox's mesh whose file claims metres (or tenths of a millimetre) instead of
    centimetres: about 100 times (a hundredth of) the skeleton's size."""
    text = data_file("fox_body.usda").read_text()
    assert "metersPerUnit = 0.01" in text
    (tmp_path / "fox.usda").write_text(text.replace("metersPerUnit = 0.01", f"metersPerUnit = {meters_per_unit}"))
    result = cli("bind", fitted["fox"], "--mesh", tmp_path / "fox.usda", "-o", tmp_path / "c.usda", "--quiet")
    assert result.code == 0
    line = next(l for l in result.err.splitlines() if MISFIT in l)
    ratio = float(line.split("they are ")[1].split(" times")[0])
    assert factor / 2 < ratio < factor * 2, line  # the fox fits its rig at 1.02 times


def test_rigid_option(cesiumman_rig, tmp_path, cli):
    character_file(tmp_path / "hero.usda")
    named = cli("bind", cesiumman_rig, "--mesh", tmp_path / "hero.usda", "-o", tmp_path / "a.usda", "--quiet",
                "--rigid", "toy")
    assert named.code == 0 and "toy island 0 -> " in named.out and "eye_L" not in named.out
    none = cli("bind", cesiumman_rig, "--mesh", tmp_path / "hero.usda", "-o", tmp_path / "b.usda", "--quiet",
               "--rigid", "none")
    assert none.code == 0 and [l for l in none.out.splitlines() if l.startswith("rigid:")] == [
        "rigid: /Biped/Hero/Props/toy island 0 -> " + named.out.split("toy island 0 -> ")[1].split(" ")[0] + " (floats)"]
    bad = cli("bind", cesiumman_rig, "--mesh", tmp_path / "hero.usda", "-o", tmp_path / "c.usda", "--rigid",
              "none,auto")
    assert bad.code == 2 and "--rigid" in bad.err


def test_bind_is_deterministic_across_meshes(cesiumman_rig, tmp_path):
    character_file(tmp_path / "hero.usda")
    texts = []
    for run in range(2):
        result = bind(cesiumman_rig, tmp_path / "hero.usda", tmp_path / f"c{run}" / "character.usda") \
            if (tmp_path / f"c{run}").mkdir() is None else None
        texts.append([f.read_bytes() for f in result.files])
    assert texts[0] == texts[1]
