"""usdrig bind on the shared meshes: valid skinning, rest = input, smooth deformation."""
from __future__ import annotations

import json

import numpy as np
import pytest
from pxr import Usd, UsdGeom, UsdSkel, UsdValidation

from conftest import data_file
from rigtools import Posed, fitted_rig
from usdrig.bind import bind
from usdrig.bind.quality import dominant_is_nearest, edge_jump, edges, skin, vertex_jump

CASES = {
    "cesiumman": ("cesiumman_body.usda", ["init", "--biped", "--height", "1.507"],
                  [("fk_knee_L", "knee_L", "ankle_L", "settings_leg_L"),
                   ("fk_forearm_L", "forearm_L", "hand_L", "settings_arm_L")]),
    "fox": ("fox_body.usda", ["init", "--quadruped", "--meters-per-unit", "0.01", "--height", "0.6"],
            [("fk_shin_L", "shin_L", "metatarsus_L", "settings_hind_leg_L"),
             ("fk_forearm_L", "forearm_L", "carpus_L", "settings_front_leg_L")]),
}


@pytest.fixture(scope="module")
def characters(tmp_path_factory):
    out = {}
    for name, (mesh, _, _) in CASES.items():
        folder = tmp_path_factory.mktemp(name)
        rig = fitted_rig(folder, name)
        result = bind(rig, data_file(mesh), folder / "character.usda")
        out[name] = (folder, result)
    return out


def validation_errors(stage):
    registry = UsdValidation.ValidationRegistry()
    validators = [registry.GetOrLoadValidatorByName(m.name) for m in registry.GetAllValidatorMetadata()]
    return [str(e.GetMessage()) for e in UsdValidation.ValidationContext(validators).Validate(stage)
            if e.GetType() == UsdValidation.ValidationErrorType.Error]


@pytest.mark.parametrize("name", sorted(CASES))
def test_weights_are_well_formed(characters, name):
    folder, result = characters[name]
    stage = Usd.Stage.Open(str(folder / "character.usda"))
    mesh = next(p for p in stage.Traverse() if p.IsA(UsdGeom.Mesh))
    binding = UsdSkel.BindingAPI(mesh)
    assert binding.GetSkeletonRel().GetTargets()[0].name == "Skeleton"
    indices, weights = binding.GetJointIndicesPrimvar(), binding.GetJointWeightsPrimvar()
    assert indices.GetInterpolation() == "vertex" and indices.GetElementSize() == 4
    w = np.array(weights.Get()).reshape(-1, 4)
    i = np.array(indices.Get()).reshape(-1, 4)
    points = UsdGeom.Mesh(mesh).GetPointsAttr().Get()
    assert len(w) == len(points)
    assert np.all(np.isfinite(w)) and np.all(w >= 0)
    assert np.abs(w.sum(axis=1) - 1.0).max() < 1e-6
    assert np.all((w > 0).sum(axis=1) >= 1)
    skel = UsdSkel.Skeleton(stage.GetPrimAtPath(binding.GetSkeletonRel().GetTargets()[0]))
    deform = np.array(skel.GetPrim().GetAttribute("usdrig:deform").Get())
    assert np.all(deform[i[w > 0]])  # ends, tips and the root take no weight
    assert validation_errors(stage) == []
    # the mesh file is referenced, not copied or changed
    assert "references" in (folder / "character.usda").read_text()


@pytest.mark.parametrize("name", sorted(CASES))
def test_rest_skinning_equals_input_and_bake_deforms(characters, name, tmp_path):
    folder, result = characters[name]
    mesh_file = data_file(CASES[name][0])
    source = Usd.Stage.Open(str(mesh_file))
    original_prim = next(p for p in source.Traverse() if p.IsA(UsdGeom.Mesh))
    original = np.array(UsdGeom.Mesh(original_prim).GetPointsAttr().Get())
    # rest: UsdSkel's own skinning of the bound character reproduces the mesh
    flat = Usd.Stage.Open(str(folder / "character.usda")).Flatten()
    flat.Export(str(tmp_path / "flat.usda"))
    stage = Usd.Stage.Open(str(tmp_path / "flat.usda"))
    mesh = next(p for p in stage.Traverse() if p.IsA(UsdGeom.Mesh))
    assert UsdSkel.BakeSkinning(stage.Traverse())
    baked = np.array(UsdGeom.Mesh(mesh).GetPointsAttr().Get(Usd.TimeCode.Default()))
    xf = np.array(UsdGeom.Xformable(mesh).ComputeLocalToWorldTransform(0))
    world_original = (np.concatenate([original, np.ones((len(original), 1))], 1) @ xf)[:, :3]
    baked_world = (np.concatenate([baked, np.ones((len(baked), 1))], 1) @ xf)[:, :3]
    assert np.abs(baked_world - world_original).max() < 1e-6 * max(1.0, np.abs(world_original).max())


@pytest.mark.parametrize("name", sorted(CASES))
def test_posing_knee_and_elbow_90_keeps_the_mesh_smooth(characters, name):
    """Quality: after 90 degree bends no vertex a bone length away drifts more than 20 % of the
    bone from its side's rigid motion; the dominant joint is the nearest visible bone for >= 95 %."""
    folder, result = characters[name]
    posed = Posed(folder / "rig.usda")
    bind_world = posed.evaluator.rig.bind_world
    stage = Usd.Stage.Open(str(folder / "character.usda"))
    mesh = next(p for p in stage.Traverse() if p.IsA(UsdGeom.Mesh))
    gb = np.array(UsdSkel.BindingAPI(mesh).GetGeomBindTransformAttr().Get())
    pts = np.array(UsdGeom.Mesh(mesh).GetPointsAttr().Get())
    rest = (np.concatenate([pts, np.ones((len(pts), 1))], 1) @ gb)[:, :3]
    faces = np.array(UsdGeom.Mesh(mesh).GetFaceVertexIndicesAttr().Get()).reshape(-1, 3)
    edge_list = edges(faces)
    report = {}
    for control, joint, child, settings in CASES[name][2]:
        posed.set(settings, "ikFk", 0.0)
        posed.rotate(control, (90, 0, 0))
        world = posed.evaluator.evaluate([0.0]).world[0]
        j, c = posed.names.index(joint), posed.names.index(child)
        bone = np.linalg.norm(bind_world[c, 3, :3] - bind_world[j, 3, :3])
        moved = skin(rest, result.joint_indices, result.joint_weights, bind_world, world)
        jump = vertex_jump(rest, moved, bind_world, world, j, posed.evaluator.rig.parents[j], bone,
                           result.nearest_bone, posed.evaluator.rig.parents)
        report[joint] = {"vertex_jump": round(jump, 4), "edge_stretch": round(edge_jump(rest, moved, edge_list, bone), 4)}
        report[joint]["vertex_jump_half_bone"] = round(vertex_jump(
            rest, moved, bind_world, world, j, posed.evaluator.rig.parents[j], bone, result.nearest_bone,
            posed.evaluator.rig.parents, reach=0.5), 4)
        assert jump < 0.2, (joint, jump)
        assert np.abs(moved - rest).max() > 0.2 * bone  # it did bend
        posed.rotate(control, (0, 0, 0))
    fraction = dominant_is_nearest(result.joint_indices, result.joint_weights, result.nearest_bone)
    report["dominant_is_nearest"] = round(fraction, 4)
    print(json.dumps({name: report}))
    assert fraction >= 0.95


def test_multi_piece_mesh_gets_weights_everywhere(default_rigs, tmp_path):
    """A character made of rigid pieces: every piece bound, mostly to the bone inside it."""
    from pxr import Sdf

    rig = default_rigs["biped"] / "rig.usda"
    stage = Usd.Stage.CreateNew(str(tmp_path / "pieces.usda"))
    UsdGeom.SetStageUpAxis(stage, "Y")
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    root = UsdGeom.Xform.Define(stage, "/Pieces")
    stage.SetDefaultPrim(root.GetPrim())
    posed = Posed(rig)
    bw = posed.evaluator.rig.bind_world
    pieces = [("thigh_L", "knee_L"), ("knee_L", "ankle_L"), ("upperarm_L", "forearm_L"), ("spine_01_C", "chest_C")]
    points, faces, owner = [], [], []
    import trimesh

    for a, b in pieces:
        pa, pb = bw[posed.names.index(a), 3, :3], bw[posed.names.index(b), 3, :3]
        length = np.linalg.norm(pb - pa)
        cyl = trimesh.creation.cylinder(radius=0.05, height=0.8 * length, sections=12)
        axis = (pb - pa) / length
        align = trimesh.geometry.align_vectors([0, 0, 1], axis)
        cyl.apply_transform(align)
        cyl.apply_translation((pa + pb) / 2)
        faces.append(cyl.faces + sum(len(p) for p in points))
        points.append(cyl.vertices)
        owner += [a] * len(cyl.vertices)
    mesh = UsdGeom.Mesh.Define(stage, "/Pieces/body")
    allp = np.concatenate(points)
    allf = np.concatenate(faces)
    mesh.CreatePointsAttr(allp.tolist())
    mesh.CreateFaceVertexCountsAttr([3] * len(allf))
    mesh.CreateFaceVertexIndicesAttr(allf.reshape(-1).tolist())
    stage.GetRootLayer().Save()
    result = bind(rig, tmp_path / "pieces.usda", tmp_path / "character.usda")
    assert np.all(result.joint_weights.sum(axis=1) > 0.999)
    dominant = result.joint_indices[np.arange(len(allp)), np.argmax(result.joint_weights, axis=1)]
    names = [posed.names[d] for d in dominant]
    hits = np.mean([n == o or n.startswith(o.split("_")[0] + "_twist") or n.startswith(o.rsplit("_", 1)[0])
                    for n, o in zip(names, owner)])
    assert hits > 0.8
    _ = Sdf


def test_bind_bad_inputs(default_rigs, tmp_path, cli):
    rig = default_rigs["biped"] / "rig.usda"
    assert cli("bind", rig, "--mesh", tmp_path / "none.usda", "-o", tmp_path / "c.usda").code == 2
    (tmp_path / "empty.usda").write_text('#usda 1.0\ndef Xform "X" {}\n')
    result = cli("bind", rig, "--mesh", tmp_path / "empty.usda", "-o", tmp_path / "c.usda")
    assert result.code == 2 and "no Mesh" in result.err
    result = cli("bind", rig, "--mesh", data_file("fox_body.usda"), "-o", tmp_path / "c.usda", "--max-influences", "9")
    assert result.code == 2 and "max-influences" in result.err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["empty.usda"]


def test_baked_animation_deforms_the_bound_mesh(characters, tmp_path):
    """UsdSkel.BakeSkinning of a baked knee bend moves the mesh (a copy), rest stays put."""
    from pxr import Gf, Sdf

    from usdrig.bake import bake

    folder, _ = characters["cesiumman"]
    shot = Sdf.Layer.CreateNew(str(folder / "bend.usda"))
    shot.subLayerPaths.append("./character.usda")
    shot.startTimeCode, shot.endTimeCode = 1, 2
    shot.Save()
    stage = Usd.Stage.Open(str(folder / "bend.usda"))
    ctl = {p.GetName(): p for p in stage.Traverse() if "UsdrigControlAPI" in p.GetAppliedSchemas()}
    ctl["settings_leg_L"].GetAttribute("usdrig:attr:ikFk").Set(0.0)
    knee = next(o for o in UsdGeom.Xformable(ctl["fk_knee_L"]).GetOrderedXformOps() if "rotate" in o.GetName())
    knee.Set(Gf.Vec3f(0, 0, 0), 1)
    knee.Set(Gf.Vec3f(90, 0, 0), 2)
    stage.GetRootLayer().Save()
    bake(folder / "bend.usda", folder / "bend.anim.usda")
    flat = Usd.Stage.Open(str(folder / "bend.anim.usda")).Flatten()
    flat.Export(str(tmp_path / "flat.usda"))
    copy = Usd.Stage.Open(str(tmp_path / "flat.usda"))
    assert UsdSkel.BakeSkinning(copy.Traverse(), Gf.Interval(1, 2))
    mesh = UsdGeom.Mesh(next(p for p in copy.Traverse() if p.IsA(UsdGeom.Mesh)))
    rest, bent = (np.array(mesh.GetPointsAttr().Get(t)) for t in (1.0, 2.0))
    moved = np.linalg.norm(bent - rest, axis=1)
    assert moved.max() > 0.2  # the lower left leg swung back
    left_shin = (rest[:, 0] > 0.03) & (rest[:, 1] < 0.35)
    assert moved[left_shin].mean() > 0.1 and moved[rest[:, 1] > 1.2].max() < 1e-6  # the head stays
