"""usdrig fit on the shared characters, measured against the artists' rigs.

The figures (each role's distance to the artist's joint, in % of the character's height)
and the bind agreement come from benchmarks/_roles.py, the measuring code the benchmark
uses too. The artists' joints only measure; nothing in usdrig reads them.
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest
from pxr import Usd, UsdGeom

from conftest import data_file

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "benchmarks"))
import _roles  # noqa: E402  (the measuring code lives with the benchmark)

MEAN, MAX = 4.0, 10.0  # % of height: loose bounds (the benchmark's targets are 2.5/6 and 3/8)


def check_bounds(layer, truth, keep_asymmetry=False):
    errors = _roles.role_errors(layer, truth, keep_asymmetry)
    mean, worst = _roles.summary(errors)
    table = ", ".join(f"{role} {e:.1f}" for role, _, e in errors)
    assert mean <= MEAN and worst <= MAX, f"mean {mean:.2f} %, max {worst:.2f} %: {table}"
    return mean, worst


# --------------------------------------------------------------------------- meshes made in the test

def body_arrays(name: str):
    """The shared mesh's points and triangles."""
    stage = Usd.Stage.Open(str(data_file(f"{name}_body.usda")))
    mesh = next(UsdGeom.Mesh(p) for p in stage.Traverse() if p.IsA(UsdGeom.Mesh))
    points = np.array(mesh.GetPointsAttr().Get(), float)
    faces = np.array(mesh.GetFaceVertexIndicesAttr().Get(), int).reshape(-1, 3)
    return points, faces


def write_meshes(path: Path, pieces, up_axis="Y", meters_per_unit=1.0) -> Path:
    """A stage holding one Mesh per (name, points, triangles)."""
    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(stage, up_axis)
    UsdGeom.SetStageMetersPerUnit(stage, meters_per_unit)
    root = UsdGeom.Xform.Define(stage, "/Character")
    stage.SetDefaultPrim(root.GetPrim())
    for name, points, faces in pieces:
        mesh = UsdGeom.Mesh.Define(stage, f"/Character/{name}")
        mesh.CreatePointsAttr([tuple(map(float, p)) for p in points])
        mesh.CreateFaceVertexCountsAttr([3] * len(faces))
        mesh.CreateFaceVertexIndicesAttr([int(i) for i in np.asarray(faces).reshape(-1)])
    stage.GetRootLayer().Save()
    return path


def box(centre, size):
    import trimesh

    b = trimesh.creation.box(extents=[size] * 3)
    return np.asarray(b.vertices) + centre, np.asarray(b.faces)


def sphere(centre, radius):
    import trimesh

    s = trimesh.creation.icosphere(subdivisions=2, radius=radius)
    return np.asarray(s.vertices) + centre, np.asarray(s.faces)


def fitted(cli, folder: Path, name: str, mesh: Path, *extra, init=None) -> Path:
    layer = folder / f"{name}.usda"
    options = _roles.INIT[name] if init is None else init
    args = ["init", "--" + options["plan"], "-o", layer]
    if "meters_per_unit" in options:
        args += ["--meters-per-unit", options["meters_per_unit"]]
    if "up_axis" in options:
        args += ["--up-axis", options["up_axis"]]
    assert cli(*args).code == 0
    result = cli("fit", layer, "--mesh", mesh, *extra)
    assert result.code == 0, result.err
    return layer


@pytest.fixture(scope="module")
def shared_fits(tmp_path_factory):
    """Both characters fitted once by the library call the CLI makes."""
    folder = tmp_path_factory.mktemp("fits")
    return {name: _roles.fitted_layer(folder, name) for name in _roles.CHARACTERS}


# --------------------------------------------------------------------------- accuracy

@pytest.mark.parametrize("name", sorted(_roles.CHARACTERS))
def test_every_role_lies_near_the_artists_joint(shared_fits, name):
    check_bounds(shared_fits[name], _roles.truth(name))


@pytest.mark.parametrize("name", sorted(_roles.CHARACTERS))
def test_fit_binds_about_as_well_as_the_artists_joints(shared_fits, tmp_path, name):
    """Fit, build and bind: the strongest joint agrees with the artist's weights nearly as
    often as when the joints sit exactly where the artist put them (measured here; the roles
    the roles files call doubtful stay where the fit put them, see _roles.DOUBTFUL)."""
    t = _roles.truth(name)
    fit = _roles.agreement(tmp_path, shared_fits[name], t)
    artist = _roles.agreement(tmp_path, shared_fits[name], t, artist=True)
    assert fit >= artist - 2.0, f"fit {fit:.1f} % vs artist's joints {artist:.1f} %"


@pytest.fixture(scope="module")
def cesiumman_binds(shared_fits, tmp_path_factory):
    """CesiumMan's fit and its strict artist-joint copy (every role, the doubtful ball too),
    each built and bound: per mesh point, the artist joint its strongest joint stands for."""
    folder, t = tmp_path_factory.mktemp("strict"), _roles.truth("cesiumman")
    layer = shared_fits["cesiumman"]
    return t, {"fit": _roles.bound(folder, layer, t), "strict": _roles.bound(folder, layer, t, artist=True, strict=True)}


def share_agreeing(t, ours, points=None):
    theirs = _roles.artist_strongest(t)
    points = np.ones(len(theirs), bool) if points is None else points
    return 100.0 * float(np.mean(ours[points] == theirs[points]))


@pytest.mark.xfail(strict=True, reason="CesiumMan's artist split the foot at a 'ball' 41 % along it (doubtful in "
                   "the roles file), usdrig's ball is the ball of the foot (66 %): 90.7 % against 94.1 % with every "
                   "joint moved; 2.3 of the 3.3 points are the feet, and only a ball at <= 50 % of the foot meets it")
def test_fit_binds_as_well_as_every_artist_joint(cesiumman_binds):
    """The issue's measure read strictly on CesiumMan (the doubtful ball moved to the artist's
    joint too): not met; the fox meets it either way (test above). Strict xfail: passing fails.
    Where the points go: benchmarks/bench_fit.py's per-role table and ball sweep, docs/fit.md."""
    t, bound = cesiumman_binds
    fit, strict = share_agreeing(t, bound["fit"]), share_agreeing(t, bound["strict"])
    assert fit >= strict - 2.0, f"fit {fit:.1f} % vs every artist joint {strict:.1f} %"


def test_strict_gap_off_the_feet_is_within_the_measure(cesiumman_binds):
    """The strict reading holds on the points the artist's ball does not own (the whole body
    but the fronts of the feet, where the two skeletons define the ball differently: see the
    xfail above): there the fit is within 2 points of every artist joint."""
    t, bound = cesiumman_binds
    theirs = _roles.artist_strongest(t)
    ball = np.isin(theirs, [t.joint_order.index(j) for j, r in t.roles.items() if r.startswith("ball_")])
    fit, strict = share_agreeing(t, bound["fit"], ~ball), share_agreeing(t, bound["strict"], ~ball)
    assert fit >= strict - 2.0, f"off the feet: fit {fit:.1f} % vs every artist joint {strict:.1f} %"


def builds_clean(layer: Path, keep_asymmetry: bool = False) -> None:
    """The fitted layer builds, and the rig validates with no error."""
    from usdrig.build import build
    from usdrig.validate import validate

    rig = layer.with_name(layer.stem + ".rig.usda")
    build(layer, rig, keep_asymmetry=keep_asymmetry)
    errors = [f for f in validate(rig).findings if f.severity == "error"]
    assert not errors, errors[:3]


@pytest.mark.parametrize("name", sorted(_roles.CHARACTERS))
def test_fitted_rig_builds_and_validates(shared_fits, name):
    builds_clean(shared_fits[name])


def test_report_says_how_the_character_stands(cli, tmp_path):
    layer = fitted(cli, tmp_path, "cesiumman", data_file("cesiumman_body.usda"), "--report", tmp_path / "fit.json")
    report = json.loads((tmp_path / "fit.json").read_text())
    assert report["facing"]["axis"] == "+Z" and report["facing"]["yaw_degrees"] == 0.0
    assert np.allclose(report["mirror_plane"]["normal"], [1, 0, 0]) and report["mirror_plane"]["offset"] == 0.0
    assert report["mirror_plane"]["symmetry"] > 0.98
    assert abs(report["height"] - 1.50655) < 0.02
    from usdrig import widgets

    ws = widgets.read(layer)
    assert set(report["widgets"]) == set(ws.widgets)
    for name, entry in report["widgets"].items():
        assert np.allclose(entry["position"], ws.widgets[name].position, atol=1e-9)
        assert entry["how"] and 0 < entry["confidence"] <= 1
    # the right side is the left's mirror image, as the build makes it
    assert np.allclose(ws.widgets["knee_R"].position, [-1, 1, 1] * ws.widgets["knee_L"].position)


def test_same_input_same_bytes(cli, tmp_path):
    outs = []
    for run in ("a", "b"):
        folder = tmp_path / run
        folder.mkdir()
        layer = fitted(cli, folder, "fox", data_file("fox_body.usda"), "--report", folder / "fit.json")
        outs.append((layer.read_bytes(), (folder / "fit.json").read_bytes()))
    assert outs[0] == outs[1]


def test_widget_layer_conventions_win(cli, tmp_path):
    """A Z-up centimetre widget layer fitted to the Y-up metre mesh: positions in the layer's frame."""
    layer = fitted(cli, tmp_path, "cesiumman", data_file("cesiumman_body.usda"),
                   init={"plan": "biped", "up_axis": "Z", "meters_per_unit": 0.01})
    check_bounds(layer, _roles.truth("cesiumman"))
    builds_clean(layer)


# --------------------------------------------------------------------------- robustness

def variant(folder: Path, name: str, kind: str) -> Path:
    points, faces = body_arrays(name)
    t = _roles.truth(name)
    height = t.height
    if kind == "z-up":  # y -> z, z -> -y: the same character in a Z-up file
        turned = np.stack([points[:, 0], -points[:, 2], points[:, 1]], axis=1)
        return write_meshes(folder / "zup.usda", [("body", turned, faces)], "Z", t.meters_per_unit)
    if kind == "centimetres":
        return write_meshes(folder / "cm.usda", [("body", points * 100.0, faces)], "Y", t.meters_per_unit / 100.0)
    if kind == "prop":  # a box floating beside the character's head
        top = points[:, 1].max()
        prop = box([points[:, 0].max() + 0.3 * height, top - 0.2 * height, 0.0], 0.15 * height)
        return write_meshes(folder / "prop.usda", [("body", points, faces), ("prop", *prop)], "Y", t.meters_per_unit)
    if kind == "eyes":  # two spheres half sunk into the front of the head
        head = points[points[:, 1] > points[:, 1].max() - 0.15 * height]
        front = head[:, 2].max()
        y = float(np.median(head[:, 1]))
        r = 0.02 * height
        eyes = [(f"eye_{s}", *sphere([sign * 0.03 * height, y, front - 0.5 * r], r))
                for s, sign in (("L", 1), ("R", -1))]
        return write_meshes(folder / "eyes.usda", [("body", points, faces)] + eyes, "Y", t.meters_per_unit)
    if kind == "fingers":  # four finger boxes beyond each mitten: the wrist must stay at the wrist
        pieces = [("body", points, faces)]
        for j, role in t.roles.items():
            if role.startswith("hand_"):
                wrist = t.joints[j]
                tip = points[np.argmax(np.sign(wrist[0]) * points[:, 0])]
                along = (tip - wrist) / np.linalg.norm(tip - wrist)
                across = np.cross(along, [0.0, 1.0, 0.0])
                across /= np.linalg.norm(across)
                frame = np.stack([across, np.cross(along, across), along], axis=1)
                for k, offset in enumerate((-0.02, -0.007, 0.007, 0.02)):
                    b = box([0, 0, 0], 1.0)
                    finger = (b[0] * [0.008 * height, 0.008 * height, 0.05 * height]) @ frame.T
                    pieces.append((f"finger_{role[-1]}{k}", finger + tip + (0.02 * along + offset * across) * height,
                                   b[1]))
        return write_meshes(folder / "fingers.usda", pieces, "Y", t.meters_per_unit)
    raise ValueError(kind)


@pytest.mark.parametrize("kind", ["z-up", "centimetres", "prop", "eyes"])
@pytest.mark.parametrize("name", sorted(_roles.CHARACTERS))
def test_variants_fit_within_bounds(cli, tmp_path, name, kind):
    mesh = variant(tmp_path, name, kind)
    layer = fitted(cli, tmp_path, name, mesh, "--report", tmp_path / "fit.json")
    check_bounds(layer, _roles.truth(name))
    builds_clean(layer)
    report = json.loads((tmp_path / "fit.json").read_text())
    if kind == "prop":
        assert report["meshes"]["ignored (apart from the body)"] == ["/Character/prop"]
    if kind == "eyes":
        assert report["meshes"]["used"] == ["/Character/body", "/Character/eye_L", "/Character/eye_R"]


def t_pose(name="cesiumman", lower=0.0):
    """CesiumMan with the arms raised to horizontal (then lowered by `lower` degrees): each arm
    point turned about its shoulder by the share of its skin weight on that arm (linear blend
    skinning), the artist's arm joints turned with it. Returns points, faces and a Truth of
    the posed joints."""
    points, faces = body_arrays(name)
    t = _roles.truth(name)
    out, joints = points.copy(), dict(t.joints)
    for side, sign in (("L", 1.0), ("R", -1.0)):
        chain = [j for j, r in t.roles.items() if r in (f"upperarm_{side}", f"forearm_{side}", f"hand_{side}")]
        shoulder = t.joints[next(j for j in chain if t.roles[j] == f"upperarm_{side}")]
        elbow = t.joints[next(j for j in chain if t.roles[j] == f"forearm_{side}")]
        angle = sign * (np.arctan2(shoulder[1] - elbow[1], abs(elbow[0] - shoulder[0])) - np.radians(lower))
        c, s = np.cos(angle), np.sin(angle)
        turn = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])
        index = [t.joint_order.index(j) for j in chain]
        share = np.where(np.isin(t.influence_joints, index), t.influence_weights, 0).sum(axis=1)
        share /= np.maximum(t.influence_weights.sum(axis=1), 1e-12)
        moved = (points - shoulder) @ turn.T + shoulder
        out = out + share[:, None] * (moved - points)
        for j in chain:
            joints[j] = turn @ (t.joints[j] - shoulder) + shoulder
    t.joints = joints
    return out, faces, t


def test_fingered_hands_keep_the_wrist(cli, tmp_path):
    mesh = variant(tmp_path, "cesiumman", "fingers")
    layer = fitted(cli, tmp_path, "cesiumman", mesh, "--report", tmp_path / "fit.json")
    used = json.loads((tmp_path / "fit.json").read_text())["meshes"]["used"]
    assert len(used) == 9, used  # the body and eight fingers, all touching it
    errors = {role: e for role, _, e in _roles.role_errors(layer, _roles.truth("cesiumman"))}
    assert errors["hand_L"] < 3.0 and errors["hand_R"] < 3.0, errors
    check_bounds(layer, _roles.truth("cesiumman"))
    builds_clean(layer)


@pytest.mark.parametrize("lower", [0.0, 55.0])
def test_t_pose_fits_within_bounds(cli, tmp_path, lower):
    """The arms raised level (a T-pose), and lowered to 55 degrees below level (a steep A-pose)."""
    points, faces, truth = t_pose(lower=lower)
    shoulder = truth.joints["Skeleton_arm_joint_L__4_"]
    tip = points[np.argmax(points[:, 0])]
    assert abs(np.degrees(np.arctan2(shoulder[1] - tip[1], tip[0] - shoulder[0])) - lower) < 8.0
    mesh = write_meshes(tmp_path / "tpose.usda", [("body", points, faces)])
    layer = fitted(cli, tmp_path, "cesiumman", mesh)
    check_bounds(layer, truth)
    builds_clean(layer)


@pytest.mark.parametrize("name", sorted(_roles.CHARACTERS))
def test_landmarks_are_honoured(cli, tmp_path, name):
    """Landmarks (widget names and anatomical names) land within 1 mm, both sides."""
    from usdrig import widgets

    t = _roles.truth(name)
    marks_by_plan = {"biped": {"wrist_L": "hand_L", "knee_L": "knee_L", "elbow_R": "forearm_R", "chin": "jaw_end_C",
                               "chest_C": "chest_C"},
                     "quadruped": {"hock_L": "metatarsus_L", "elbow_L": "forearm_L", "tail_base": "tail_01_C",
                                   "snout": "head_end_C", "shoulder_R": "upperarm_R"}}
    plain = widgets.read(_roles.fitted_layer(tmp_path, name))  # where the fit alone puts them
    offset = 0.03 * t.height * t.meters_per_unit / plain.conv.meters_per_unit * np.array([0.0, 0.6, 0.8])
    marks = {mark: [float(v) for v in plain.widgets[widget].position + offset]  # 3 % of the height off the fit
             for mark, widget in marks_by_plan[t.plan].items()}
    (tmp_path / "marks.json").write_text(json.dumps(marks))
    folder = tmp_path / "marked"
    folder.mkdir()
    layer = fitted(cli, folder, name, data_file(f"{name}_body.usda"), "--landmarks", tmp_path / "marks.json")
    ws = widgets.read(layer)
    resolved = widgets.resolved_positions(ws)
    mm = 0.001 / ws.conv.meters_per_unit
    for mark, widget in marks_by_plan[t.plan].items():
        assert np.linalg.norm(resolved[widget] - marks[mark]) <= mm, (mark, resolved[widget], marks[mark])
        twin = ws.widgets[widget].mirror
        if twin:
            assert np.linalg.norm(resolved[twin] - [-1, 1, 1] * np.array(marks[mark])) <= mm


# --------------------------------------------------------------------------- refusals

def refusals(folder: Path):
    points, faces = body_arrays("cesiumman")
    lying = np.stack([points[:, 0], points[:, 2], -points[:, 1]], axis=1)  # on its back, in a Y-up file
    empty = Usd.Stage.CreateNew(str(folder / "empty.usda"))
    UsdGeom.Xform.Define(empty, "/Nothing")
    empty.GetRootLayer().Save()
    return {"empty": folder / "empty.usda",
            "lying down": write_meshes(folder / "lying.usda", [("body", lying, faces)]),
            "a box": write_meshes(folder / "box.usda", [("box", *box([0, 0.9, 0], 1.8))]),
            "facing backwards": write_meshes(folder / "back.usda",
                                             [("body", points * [-1, 1, -1], faces)])}


@pytest.mark.parametrize("case", ["empty", "lying down", "a box", "facing backwards"])
def test_unfitable_mesh_is_refused_and_nothing_is_written(cli, tmp_path, case):
    mesh = refusals(tmp_path)[case]
    layer = tmp_path / "w.usda"
    assert cli("init", "--biped", "-o", layer).code == 0
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir() if p.is_file()}
    result = cli("fit", layer, "--mesh", mesh, "--report", tmp_path / "fit.json")
    assert result.code == 2
    lines = result.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("usdrig: error: ") and str(mesh) in lines[0], result.err
    after = {p.name: p.read_bytes() for p in tmp_path.iterdir() if p.is_file()}
    assert after == before


@pytest.mark.parametrize("plan, mesh, expect", [("biped", "fox_body.usda", "not a standing biped"),
                                                ("quadruped", "cesiumman_body.usda", "not a standing quadruped")])
def test_the_other_templates_body_is_refused(cli, tmp_path, plan, mesh, expect):
    layer = tmp_path / "w.usda"
    assert cli("init", f"--{plan}", "-o", layer).code == 0
    before = layer.read_bytes()
    result = cli("fit", layer, "--mesh", data_file(mesh))
    assert result.code == 2 and expect in result.err and len(result.err.strip().splitlines()) == 1
    assert layer.read_bytes() == before


def test_unknown_landmark_is_refused(cli, tmp_path):
    (tmp_path / "marks.json").write_text(json.dumps({"elbow": [0, 1, 0]}))
    layer = tmp_path / "w.usda"
    assert cli("init", "--biped", "-o", layer).code == 0
    before = layer.read_bytes()
    result = cli("fit", layer, "--mesh", data_file("cesiumman_body.usda"), "--landmarks", tmp_path / "marks.json")
    assert result.code == 2 and "'elbow' is neither a widget" in result.err
    assert layer.read_bytes() == before


def test_turned_and_shifted_character_is_fitted_in_its_own_frame(cli, tmp_path):
    """Turned 12 degrees round the up axis and 5 cm off the origin: the report finds the plane
    and the facing, and every widget (the right side mirrored in the character's own plane)
    lies on the character."""
    points, faces = body_arrays("cesiumman")
    t = _roles.truth("cesiumman")
    a = np.radians(12.0)
    turn = np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])
    shift = np.array([0.05, 0.0, 0.0])
    mesh = write_meshes(tmp_path / "turned.usda", [("body", points @ turn.T + shift, faces)])
    t.joints = {j: turn @ p + shift for j, p in t.joints.items()}
    layer = fitted(cli, tmp_path, "cesiumman", mesh, "--report", tmp_path / "fit.json")
    report = json.loads((tmp_path / "fit.json").read_text())
    assert abs(report["facing"]["yaw_degrees"] - 12.0) < 1.0
    assert np.allclose(report["mirror_plane"]["normal"], turn @ [1, 0, 0], atol=0.02)
    assert abs(report["mirror_plane"]["offset"] - 0.05 * np.cos(a)) < 0.01
    assert "--keep-asymmetry" in report["right_side"]
    check_bounds(layer, t, keep_asymmetry=True)
    builds_clean(layer, keep_asymmetry=True)


# --------------------------------------------------------------------------- eyes

def eye_positions(layer, name="cesiumman"):
    pos = _roles.widget_positions_in_truth_frame(layer, _roles.truth(name))
    return {k: v for k, v in pos.items() if k.startswith("eye")} | {"head_C": pos["head_C"]}


def test_eyes_sit_behind_the_face_front_mirrored(shared_fits):
    """Without eye meshes: each eye inside the head, a little behind the face (a ray ahead
    leaves the body within 6 % of the height), between chin and crown, off the mirror plane;
    the right eye the left's mirror image, each gaze end straight ahead of its eye."""
    import trimesh

    points, faces = body_arrays("cesiumman")
    body = trimesh.Trimesh(points, faces)  # merges the seam duplicates: one closed piece
    height = _roles.truth("cesiumman").height
    eyes = eye_positions(shared_fits["cesiumman"])
    left = eyes["eye_L"]
    assert body.contains([left])[0]
    hits, _, _ = body.ray.intersects_location([left], [[0.0, 0.0, 1.0]])
    assert len(hits) and 0.005 * height < hits[:, 2].min() - left[2] < 0.06 * height, hits
    chin = points[(np.abs(points[:, 0]) < 0.02) & (points[:, 1] < eyes["head_C"][1] + 0.05 * height)][:, 1].max()
    assert chin + 0.3 * (points[:, 1].max() - chin) < left[1] < chin + 0.7 * (points[:, 1].max() - chin)
    assert 0.02 * height < left[0] < 0.1 * height and left[2] > eyes["head_C"][2]
    assert np.allclose(eyes["eye_R"], [-1, 1, 1] * left, atol=1e-6)
    for side in "LR":
        gaze = eyes[f"eye_end_{side}"] - eyes[f"eye_{side}"]
        assert gaze[2] > 0.01 * height and np.allclose(gaze[:2], 0.0, atol=1e-6)


@pytest.mark.parametrize("pieces", ["one mesh per eye", "both eyes in one mesh"])
def test_eye_meshes_place_the_eyes(cli, tmp_path, pieces):
    """The file's eyeballs (higher and farther apart than the proportions would put them)
    are where the eye joints go, within 1 mm; a sphere behind the head is no eye."""
    points, faces = body_arrays("cesiumman")
    height = _roles.truth("cesiumman").height
    r, centre = 0.02 * height, np.array([0.085, 1.39, 0.128 - 0.02 * height])
    left, right = sphere(centre, r), sphere(centre * [-1, 1, 1], r)
    if pieces == "one mesh per eye":
        eyes = [("eye_L", *left), ("eye_R", *right)]
    else:
        eyes = [("eyes", np.concatenate([left[0], right[0]]), np.concatenate([left[1], right[1] + len(left[0])]))]
    bun = [("bun", *sphere([0.0, 1.35, -0.12], r))]  # inside the back of the head, on the plane
    mesh = write_meshes(tmp_path / "eyes.usda", [("body", points, faces)] + eyes + bun)
    found = eye_positions(fitted(cli, tmp_path, "cesiumman", mesh))
    assert np.linalg.norm(found["eye_L"] - centre) < 0.001
    assert np.linalg.norm(found["eye_R"] - centre * [-1, 1, 1]) < 0.001


def test_a_quadrupeds_added_eyes_follow_its_head(cli, tmp_path):
    """Eyes added to the fox (no eye meshes): the quadruped layout's offset from the head,
    scaled by the head (not the biped's, whose roles are the same), inside the head, mirrored."""
    import trimesh

    from usdrig.parts import REGISTRY as parts

    layer = tmp_path / "fox.usda"
    assert cli("init", "--quadruped", "--meters-per-unit", "0.01", "-o", layer).code == 0
    assert cli("widgets", "add", layer, "eyes", "--parent", "head_C").code == 0
    assert cli("fit", layer, "--mesh", data_file("fox_body.usda")).code == 0
    eyes = eye_positions(layer, "fox")
    spec = {s.name: np.array(s.position) for s in parts["eyes"].layout("quadruped")}
    head = {s.name: np.array(s.position) for s in parts["neck"].layout("quadruped")}["head"]
    ours, template = eyes["eye_L"] - eyes["head_C"], spec["eye_L"] - head
    assert np.degrees(np.arccos(ours @ template / np.linalg.norm(ours) / np.linalg.norm(template))) < 1.0
    points, faces = body_arrays("fox")
    assert trimesh.Trimesh(points, faces).contains([eyes["eye_L"]])[0]
    assert np.allclose(eyes["eye_R"], [-1, 1, 1] * eyes["eye_L"], atol=1e-4)
