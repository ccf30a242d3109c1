"""The skeleton `build` writes: positions, frames, mirroring, layering, compliance."""
from __future__ import annotations

import re

import numpy as np
import pytest
from pxr import Sdf, Usd, UsdSkel, UsdValidation, Vt

from conftest import M, leaf, run_ok, skeleton_of, widget_positions, world_joints
from usdrig.layerstack import layers_of_build

PLANS = ("biped", "quadruped")


@pytest.mark.parametrize("plan", PLANS)
def test_output_has_no_validation_errors(default_rigs, plan):
    stage = Usd.Stage.Open(str(default_rigs[plan] / "rig.usda"))
    registry = UsdValidation.ValidationRegistry()
    validators = [registry.GetOrLoadValidatorByName(m.name) for m in registry.GetAllValidatorMetadata()]
    assert len(validators) > 20
    errors = UsdValidation.ValidationContext(validators).Validate(stage)
    assert [str(e.GetMessage()) for e in errors] == []


@pytest.mark.parametrize("plan", PLANS)
def test_joints_sit_at_mirrored_widget_positions(default_rigs, plan):
    tokens, world = world_joints(default_rigs[plan] / "rig.usda")
    widgets = widget_positions(default_rigs[plan])
    joint_widgets = {leaf(t): world[i, 3, :3] for i, t in enumerate(tokens) if "_twist_" not in t}
    pivots = {"heel", "bank_in", "bank_out", "front_heel", "front_bank_in", "front_bank_out",
              "hind_heel", "hind_bank_in", "hind_bank_out"}
    expected = {n: p for n, p in widgets.items() if n.rsplit("_", 1)[0] not in pivots}
    assert set(joint_widgets) == set(expected)
    for name, pos in expected.items():
        if name.endswith("_R"):
            pos = M @ widgets[name[:-2] + "_L"]
        assert np.allclose(joint_widgets[name], pos, atol=1e-6), name


@pytest.mark.parametrize("plan", PLANS)
def test_joint_y_axis_points_at_its_child(default_rigs, plan):
    tokens, world = world_joints(default_rigs[plan] / "rig.usda")
    index = {t: i for i, t in enumerate(tokens)}
    checked = 0
    for t, i in index.items():
        kids = [c for c in tokens if "/" in c and c.rsplit("/", 1)[0] == t and "_twist_" not in c]
        if not kids:
            continue
        y = world[i, 1, :3]
        assert np.isclose(np.linalg.norm(y), 1.0, atol=1e-9)
        directions = [world[index[c], 3, :3] - world[i, 3, :3] for c in kids]
        cosines = [float(np.dot(y, d / np.linalg.norm(d))) for d in directions]
        # +Y aims exactly at one child (its aim child); every single child is aimed at.
        assert max(cosines) == pytest.approx(1.0, abs=1e-9), t
        checked += 1
    assert checked > 20


@pytest.mark.parametrize("plan", PLANS)
def test_left_and_right_joints_are_exact_mirrors(default_rigs, plan):
    tokens, world = world_joints(default_rigs[plan] / "rig.usda")
    by_name = {leaf(t): world[i] for i, t in enumerate(tokens)}
    pairs = [(n, n[:-2] + "_R") for n in by_name if n.endswith("_L")]
    assert len(pairs) > 10
    for left, right in pairs:
        L, R = by_name[left], by_name[right]
        assert np.allclose(R[3, :3], M @ L[3, :3], atol=1e-9), left
        assert np.allclose(R[0, :3], -(M @ L[0, :3]), atol=1e-9), left  # X_R = -M X_L
        assert np.allclose(R[1, :3], M @ L[1, :3], atol=1e-9), left  # Y_R = M Y_L
        assert np.allclose(R[2, :3], M @ L[2, :3], atol=1e-9), left  # Z_R = M Z_L
        assert np.linalg.det(R[:3, :3]) == pytest.approx(1.0, abs=1e-9)


@pytest.mark.parametrize("plan", PLANS)
def test_centre_joints_bend_about_the_character_x_axis(default_rigs, plan):
    tokens, world = world_joints(default_rigs[plan] / "rig.usda")
    centre = [i for i, t in enumerate(tokens) if leaf(t).endswith("_C")]
    for i in centre:
        assert abs(abs(world[i, 0, 0]) - 1.0) < 1e-9, tokens[i]


@pytest.mark.parametrize("plan", PLANS)
def test_topology_names_and_rest_bind_consistency(default_rigs, plan):
    stage, skel = skeleton_of(default_rigs[plan] / "rig.usda")
    tokens = skel.GetJointsAttr().Get()
    ok, reason = UsdSkel.Topology(tokens).Validate()
    assert ok, reason
    leaves = [leaf(str(t)) for t in tokens]
    assert len(set(leaves)) == len(leaves)
    assert all(len(n.encode()) <= 63 and Sdf.Path.IsValidIdentifier(n) for n in leaves)
    assert list(skel.GetJointNamesAttr().Get()) == leaves
    topo = UsdSkel.Topology(tokens)
    bind = np.array([np.array(m) for m in skel.GetBindTransformsAttr().Get()])
    rest = np.array([np.array(m) for m in skel.GetRestTransformsAttr().Get()])
    for i in range(len(tokens)):
        parent = topo.GetParent(i)
        composed = rest[i] @ bind[parent] if parent >= 0 else rest[i]
        assert np.allclose(composed, bind[i], atol=1e-9), tokens[i]
        assert np.allclose(bind[i, :3, :3] @ bind[i, :3, :3].T, np.eye(3), atol=1e-9)


def test_biped_knee_and_elbow_bend_forward_positively(default_rigs):
    """A positive rotation about +X moves the forearm forward and the shin backward."""
    tokens, world = world_joints(default_rigs["biped"] / "rig.usda")
    by_name = {leaf(t): world[i] for i, t in enumerate(tokens)}
    for name, forward in (("forearm_L", 1.0), ("forearm_R", 1.0), ("knee_L", -1.0), ("knee_R", -1.0),
                          ("spine_01_C", 1.0), ("thigh_L", 1.0), ("upperarm_R", 1.0)):
        z = by_name[name][2, :3]
        assert np.sign(z[2]) == forward, name


def test_generated_twist_joints(default_rigs):
    tokens, world = world_joints(default_rigs["biped"] / "rig.usda")
    by_name = {leaf(t): (t, world[i]) for i, t in enumerate(tokens)}
    for side in "LR":
        for bone, child in (("upperarm", "forearm"), ("forearm", "hand"), ("thigh", "knee")):
            twists = [n for n in by_name if n.startswith(f"{bone}_twist_") and n.endswith(f"_{side}")]
            assert len(twists) >= 2
            a = by_name[f"{bone}_{side}"][1][3, :3]
            b = by_name[f"{child}_{side}"][1][3, :3]
            for n in twists:
                token, m = by_name[n]
                assert token.rsplit("/", 1)[0].endswith(f"{bone}_{side}")
                p = m[3, :3]
                t = np.dot(p - a, b - a) / np.dot(b - a, b - a)
                assert 0.0 < t < 1.0 and np.allclose(a + t * (b - a), p, atol=1e-9)
                assert np.allclose(m[:3, :3], by_name[f"{bone}_{side}"][1][:3, :3], atol=1e-12)


def test_joint_counts(default_rigs):
    for plan, count in (("biped", 94), ("quadruped", 48)):
        _, skel = skeleton_of(default_rigs[plan] / "rig.usda")
        assert len(skel.GetJointsAttr().Get()) == count


@pytest.mark.parametrize("plan", PLANS)
def test_layered_output_and_part_groups(default_rigs, plan):
    folder = default_rigs[plan]
    root = Sdf.Layer.FindOrOpen(str(folder / "rig.usda"))
    data = root.customLayerData["usdrig"]
    build = data["build"]
    assert re.fullmatch("[0-9a-f]{12}", build)
    assert list(root.subLayerPaths) == [f"./rig.{name}.{build}.usda" for name in ("operators", "controls", "skeleton")]
    for name in ("operators", "controls", "skeleton"):  # each layer opens on its own, stamped with the build
        layer = Sdf.Layer.FindOrOpen(str(folder / f"rig.{name}.{build}.usda"))
        assert dict(layer.customLayerData["usdrig"]) == {"build": build, "role": name}
    assert sorted(p.name for p in folder.glob("rig*")) == sorted(
        ["rig.usda"] + [f"rig.{name}.{build}.usda" for name in ("operators", "controls", "skeleton")])
    assert root.defaultPrim == plan.capitalize()
    assert data["template"] == plan and len(data["inputHash"]) == 64
    stage = Usd.Stage.Open(root)
    skel_root = stage.GetDefaultPrim()
    assert skel_root.IsA(UsdSkel.Root)
    extent = skel_root.GetAttribute("extent").Get()
    _, world = world_joints(folder / "rig.usda")
    assert np.allclose(np.array(extent[0]), world[:, 3, :3].min(axis=0), atol=1e-6)
    parts = [p for p in stage.Traverse() if "UsdrigPartAPI" in p.GetAppliedSchemas()]
    assert {p.GetTypeName() for p in parts} == {"Xform"}
    skel_stage, skel = skeleton_of(folder / "rig.usda")
    joints = set(str(t) for t in skel.GetJointsAttr().Get())
    claimed = [str(t) for p in parts for t in p.GetAttribute("usdrig:part:joints").Get()]
    assert sorted(claimed) == sorted(joints)  # every joint belongs to exactly one part


def test_build_is_deterministic(fresh, cli):
    folder = fresh("biped")
    run_ok(cli, "build", folder / "w.usda", "-o", folder / "a.usda")
    run_ok(cli, "build", folder / "w.usda", "-o", folder / "b.usda")
    a_layers, b_layers = layers_of_build(folder / "a.usda"), layers_of_build(folder / "b.usda")
    assert sorted(a_layers) == ["controls", "operators", "skeleton"]
    for role in a_layers:  # the build hash is the content's, not the output name's
        assert a_layers[role].name.replace("a.", "b.", 1) == b_layers[role].name
        assert a_layers[role].read_bytes() == b_layers[role].read_bytes()
    a = (folder / "a.usda").read_text().replace("./a.", "./X.")
    b = (folder / "b.usda").read_text().replace("./b.", "./X.")
    assert a == b
    before = {p.name: p.read_bytes() for p in folder.glob("a*")}
    run_ok(cli, "build", folder / "w.usda", "-o", folder / "a.usda")
    assert {p.name: p.read_bytes() for p in folder.glob("a*")} == before


def test_build_does_not_touch_inputs(fresh, cli):
    folder = fresh("quadruped")
    before = {p.name: p.read_bytes() for p in folder.iterdir()}
    run_ok(cli, "build", folder / "w.usda", "-o", folder / "rig.usda")
    for name, data in before.items():
        assert (folder / name).read_bytes() == data


def test_usdc_output(fresh, cli):
    folder = fresh("biped")
    run_ok(cli, "build", folder / "w.usda", "-o", folder / "rig.usdc")
    tokens, world = world_joints(folder / "rig.usdc")
    layers = layers_of_build(folder / "rig.usdc")
    assert len(tokens) == 94 and sorted(layers) == ["controls", "operators", "skeleton"]
    build = Sdf.Layer.FindOrOpen(str(folder / "rig.usdc")).customLayerData["usdrig"]["build"]
    for role, path in layers.items():  # binary layers: stamped through the layer, not the text
        assert path.suffix == ".usdc" and Sdf.Layer.FindOrOpen(str(path)).customLayerData["usdrig"]["build"] == build


def test_vt_types_are_explicit(default_rigs):
    _, skel = skeleton_of(default_rigs["biped"] / "rig.usda")
    assert isinstance(skel.GetBindTransformsAttr().Get(), Vt.Matrix4dArray)


@pytest.mark.parametrize("plan", PLANS)
def test_rig_prim_leaf_names_are_unique(default_rigs, plan):
    """Blender names objects by leaf name: a repeated name silently renames and misparents."""
    from pxr import UsdGeom

    stage = Usd.Stage.Open(str(default_rigs[plan] / "rig.usda"))
    names = [p.GetName() for p in stage.Traverse() if p.IsA(UsdGeom.Imageable)]
    duplicates = sorted({n for n in names if names.count(n) > 1})
    assert duplicates == []
    assert all(p.GetTypeName() for p in stage.Traverse())  # no typeless defs
