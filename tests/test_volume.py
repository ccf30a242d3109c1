"""Squash and stretch that keep the volume, measured on a bound character's mesh, and a
stretched shot that bakes to exactly what the evaluator gives (no half-precision loss)."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from pxr import Gf, Sdf, Usd, UsdGeom, UsdSkel, Vt
from scipy.spatial import ConvexHull

from conftest import data_file, run_ok
from rigtools import Posed

FITS = Path(__file__).resolve().parent / "fits"


@pytest.fixture(scope="module")
def cesiumman(tmp_path_factory):
    """CesiumMan fitted (tests/fits), built and bound with usdrig's own commands."""
    from usdrig.bind import bind
    from usdrig.cli import main

    folder = tmp_path_factory.mktemp("volume")
    for args in (["init", "--biped", "--height", "1.507", "-o", folder / "w.usda"],
                 ["widgets", "set", folder / "w.usda", "--from-json", FITS / "cesiumman.json"],
                 ["build", folder / "w.usda", "-o", folder / "rig.usda"]):
        try:
            main([str(a) for a in args])
        except SystemExit as exc:
            assert exc.code in (0, None)
    bind(folder / "rig.usda", data_file("cesiumman_body.usda"), folder / "character.usda")
    return folder


class Skin:
    """The character's mesh as UsdSkel skins it for the evaluator's joint worlds."""

    def __init__(self, posed: Posed):
        self.posed = posed
        stage = posed.stage
        root = UsdSkel.Root(stage.GetDefaultPrim())
        cache = UsdSkel.Cache()
        cache.Populate(root, Usd.PrimDefaultPredicate)
        binding = cache.ComputeSkelBindings(root, Usd.PrimDefaultPredicate)[0]
        self.query = binding.GetSkinningTargets()[0]
        mesh = self.query.GetPrim()
        self.rest = UsdGeom.Mesh(mesh).GetPointsAttr().Get()
        self.faces = np.array(UsdGeom.Mesh(mesh).GetFaceVertexIndicesAttr().Get()).reshape(-1, 3)
        self.inverse_bind = np.linalg.inv(posed.evaluator.rig.bind_world)

    def points(self) -> tuple[np.ndarray, dict]:
        world = self.posed.evaluator.evaluate([0.0]).world[0]
        points = Vt.Vec3fArray(self.rest)
        assert self.query.ComputeSkinnedPoints(Vt.Matrix4dArray.FromNumpy(self.inverse_bind @ world), points, 0)
        return np.array(points, float), {n: world[i] for i, n in enumerate(self.posed.names)}


def section_area(points: np.ndarray, faces: np.ndarray, centre, axis, radius: float) -> float:
    """Area of the convex hull of the mesh's cross-section by the plane across the axis at
    centre, within radius of the axis (the limb or trunk itself, not a neighbour it cuts)."""
    import trimesh

    axis = axis / np.linalg.norm(axis)
    lines = trimesh.intersections.mesh_plane(trimesh.Trimesh(points, faces, process=False), axis, centre)
    cut = lines.reshape(-1, 3)
    off = cut - centre
    cut = cut[np.linalg.norm(off - (off @ axis)[:, None] * axis, axis=1) < radius]
    u = np.cross(axis, [1.0, 0.0, 0.0] if abs(axis[0]) < 0.9 else [0.0, 1.0, 0.0])
    u /= np.linalg.norm(u)
    v = np.cross(axis, u)
    flat = np.stack([(cut - centre) @ u, (cut - centre) @ v], axis=1)
    assert len(flat) >= 8, len(flat)
    return float(ConvexHull(flat).volume)  # in 2D, 'volume' is the area


def measure(skin: Skin, joints: list[str], radius: float) -> tuple[float, float]:
    """(length of the chain, cross-section area of the mesh at its middle)."""
    points, world = skin.points()
    pos = np.array([world[n][3, :3] for n in joints])
    seg = np.linalg.norm(np.diff(pos, axis=0), axis=1)
    half = seg.sum() / 2
    k = int(np.searchsorted(np.cumsum(seg), half))
    t = (half - np.cumsum(seg)[k - 1] if k else half) / seg[k]
    centre = pos[k] + t * (pos[k + 1] - pos[k])
    return float(seg.sum()), section_area(points, skin.faces, centre, pos[k + 1] - pos[k], radius)


@pytest.mark.parametrize("amount", [0.3, -0.3])
def test_spine_squash_and_stretch_keep_the_volume(cesiumman, amount):
    posed = Posed(cesiumman / "character.usda")
    skin = Skin(posed)
    joints = ["spine_01_C", "spine_02_C", "spine_03_C", "chest_C"]
    length0, area0 = measure(skin, joints, 0.2)
    posed.set("settings_spine_C", "stretch", 1.0)
    up = posed.pos()["chest_C"] - posed.pos()["spine_01_C"]
    posed.translate("ctl_chest_C", up / np.linalg.norm(up) * amount * length0)
    for volume in (1.0, 0.0):
        posed.set("settings_spine_C", "volume", volume)
        length, area = measure(skin, joints, 0.2)
        assert length / length0 == pytest.approx(1 + amount, rel=0.05)
        kept = (length * area) / (length0 * area0) if volume else area / area0
        assert kept == pytest.approx(1.0, abs=0.1), (volume, length / length0, area / area0)


def test_arm_stretch_keeps_the_volume(cesiumman):
    posed = Posed(cesiumman / "character.usda")
    skin = Skin(posed)
    joints = ["upperarm_L", "forearm_L"]
    length0, area0 = measure(skin, joints, 0.08)
    posed.set("settings_arm_L", "ikFk", 1.0)
    posed.set("settings_arm_L", "stretch", 1.0)
    rest = posed.pos()
    reach = np.linalg.norm(rest["forearm_L"] - rest["upperarm_L"]) + np.linalg.norm(rest["hand_L"] - rest["forearm_L"])
    out = (rest["hand_L"] - rest["upperarm_L"]) / np.linalg.norm(rest["hand_L"] - rest["upperarm_L"])
    parent = posed.control_world(posed.control("ik_hand_L").GetParent().GetName())
    target = rest["upperarm_L"] + out * 1.3 * reach
    posed.translate("ik_hand_L", (np.append(target, 1.0) @ np.linalg.inv(parent))[:3])
    for volume in (1.0, 0.0):
        posed.set("settings_arm_L", "volume", volume)
        length, area = measure(skin, joints, 0.08 * 1.3)
        assert length / length0 == pytest.approx(1.3, rel=0.01)
        kept = (length * area) / (length0 * area0) if volume else area / area0
        assert kept == pytest.approx(1.0, abs=0.1), (volume, area / area0)


def shear(m: np.ndarray) -> float:
    rot = m[..., :3, :3]
    gram = rot @ np.swapaxes(rot, -1, -2)
    s2 = np.trace(gram, axis1=-2, axis2=-1)[..., None, None] / 3
    return float(np.abs(gram / s2 - np.eye(3)).max())


def test_a_stretched_shot_bakes_to_what_the_evaluator_gives(default_rigs, tmp_path, cli):
    import shutil

    for f in default_rigs["biped"].glob("rig*.usda"):
        shutil.copy(f, tmp_path / f.name)
    shot = Sdf.Layer.CreateNew(str(tmp_path / "shot.usda"))
    shot.subLayerPaths.append("./rig.usda")
    shot.startTimeCode, shot.endTimeCode = 1, 24
    shot.Save()
    stage = Usd.Stage.Open(str(tmp_path / "shot.usda"))
    ctl = {p.GetName(): p for p in stage.Traverse() if "UsdrigControlAPI" in p.GetAppliedSchemas()}

    def key(name, attr, values):
        a = ctl[name].GetAttribute(attr)
        for t, v in values:
            a.Set(v, t)

    for side in ("L", "R"):
        key(f"settings_arm_{side}", "usdrig:attr:ikFk", [(1, 1.0)])
        for limb in ("arm", "leg"):
            key(f"settings_{limb}_{side}", "usdrig:attr:stretch", [(1, 1.0)])
            key(f"settings_{limb}_{side}", "usdrig:attr:volume", [(1, 1.0), (24, 0.3)])
        key(f"ik_hand_{side}", "xformOp:translate", [(1, Gf.Vec3d(0, 0, 0)), (24, Gf.Vec3d(0.1, -0.35, 0.1))])
        key(f"ik_foot_{side}", "xformOp:translate", [(1, Gf.Vec3d(0, 0, 0)), (24, Gf.Vec3d(0.05, -0.3, 0.1))])
    key("settings_spine_C", "usdrig:attr:stretch", [(1, 1.0)])
    key("ctl_chest_C", "xformOp:translate", [(1, Gf.Vec3d(0, 0, 0)), (24, Gf.Vec3d(0, 0.15, 0.05))])
    key("ctl_head_C", "usdrig:attr:neckStretch", [(1, 1.0)])
    key("ctl_head_C", "xformOp:translate", [(1, Gf.Vec3d(0, 0, 0)), (24, Gf.Vec3d(0, 0.06, 0.02))])
    stage.GetRootLayer().Save()
    run_ok(cli, "bake", tmp_path / "shot.usda", "-o", tmp_path / "shot.anim.usda", "--quiet")
    posed = Posed(tmp_path / "shot.usda")
    times = np.arange(1.0, 25.0)
    evaluated = posed.evaluator.evaluate(times).world
    leg = posed.names.index("thigh_L")
    assert np.linalg.norm(evaluated[-1, leg, 0, :3]) < 0.99  # really stretched: the girth shrank
    assert shear(evaluated) < 1e-9
    anim = Usd.Stage.Open(str(tmp_path / "shot.anim.usda"))
    skel = next(UsdSkel.Skeleton(p) for p in anim.Traverse() if p.IsA(UsdSkel.Skeleton))
    query = UsdSkel.Cache().GetSkelQuery(skel)
    for f, t in enumerate(times):
        baked = np.array([np.array(m) for m in query.ComputeJointSkelTransforms(Usd.TimeCode(t))])
        assert np.abs(baked[:, 3, :3] - evaluated[f, :, 3, :3]).max() < 1e-6, t
