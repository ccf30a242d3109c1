"""The pose library is faithful: what `pose save` holds, `pose apply` reproduces, on any frame."""
from __future__ import annotations

import numpy as np
import pytest
from pxr import Gf, Sdf, Usd

from conftest import run_ok
from usdrig.pose import read
from usdrig.shot import channels, controls
from usdrig.solve import Evaluator


def blank_shot(folder, rig, name="shot.usda"):
    layer = Sdf.Layer.CreateNew(str(folder / name))
    layer.subLayerPaths.append(str(rig))
    layer.startTimeCode, layer.endTimeCode = 1, 48
    layer.Save()
    return folder / name


def key_random_pose(stage: Usd.Stage, time: float, rng, share: float = 1.0) -> None:
    """Key every channel of every control at `time`: a random value for about `share` of
    them (within the attribute's limits), the rest value for the others."""
    for prim in controls(stage).values():
        for ch in channels(prim):
            attr = prim.GetAttribute(ch.attr)
            if rng.random() >= share:
                value = ch.rest
            elif ch.attr.startswith("xformOp:scale"):
                value = (rng.uniform(0.85, 1.15),) * 3  # uniform, as the world control requires
            elif ch.attr.startswith("xformOp:translate"):
                value = tuple(rng.uniform(-0.08, 0.08, 3))
            elif ch.attr.startswith("xformOp:rotate"):
                value = tuple(rng.uniform(-35.0, 35.0, 3))
            else:
                hard = attr.GetMetadata("limits")["hard"]
                lo, hi = float(hard["minimum"]), float(hard["maximum"])
                lo, hi = (lo, hi) if hi - lo <= 1.0 else (0.0, 20.0) if ch.attr.endswith("softness") else (-60, 60)
                value = (rng.uniform(lo, hi),)
            typed = type(attr.Get())(*map(float, value)) if len(value) == 3 else float(value[0])
            attr.Set(typed, time)


@pytest.fixture(params=["biped", "quadruped"])
def posed_shot(request, default_rigs, tmp_path):
    """A shot with pose A at frame 10 (half the channels at rest: a head turned, an arm at
    rest) and pose B at frame 20 (every channel off rest)."""
    shot = blank_shot(tmp_path, default_rigs[request.param] / "rig.usda")
    stage = Usd.Stage.Open(str(shot))
    rng = np.random.default_rng(13)
    key_random_pose(stage, 10.0, rng, share=0.5)
    key_random_pose(stage, 20.0, rng)
    stage.GetRootLayer().Save()
    return shot


def joint_worlds(shot, *times):
    return Evaluator(Usd.Stage.Open(str(shot))).evaluate([float(t) for t in times])


def test_pose_apply_reproduces_the_saved_pose_on_a_posed_frame(posed_shot, cli, tmp_path):
    run_ok(cli, "pose", "save", posed_shot, "--time", "10", "-o", tmp_path / "pose.usda")
    run_ok(cli, "pose", "apply", tmp_path / "pose.usda", "--to", posed_shot, "--time", "20",
           "-o", tmp_path / "posed.usda")
    saved, other = joint_worlds(posed_shot, 10, 20).world[:, :, 3, :3]
    applied = joint_worlds(tmp_path / "posed.usda", 20).world[0, :, 3, :3]
    assert np.abs(other - saved).max() > 0.3  # the two poses are far apart
    assert np.abs(applied - saved).max() < 1e-6
    # the rest of the shot's animation stays: frame 10 is untouched
    assert np.abs(joint_worlds(tmp_path / "posed.usda", 10).world[0, :, 3, :3] - saved).max() < 1e-12


def test_only_changed_keeps_the_targets_values_where_the_pose_is_at_rest(posed_shot, cli, tmp_path):
    run_ok(cli, "pose", "save", posed_shot, "--time", "10", "-o", tmp_path / "sparse.usda", "--only-changed")
    run_ok(cli, "pose", "save", posed_shot, "--time", "10", "-o", tmp_path / "full.usda")
    sparse, full = read(tmp_path / "sparse.usda"), read(tmp_path / "full.usda")
    assert 0.3 < len(sparse.values) / len(full.values) < 0.7  # about half the channels were off rest
    stage = Usd.Stage.Open(str(posed_shot))
    found = controls(stage)
    kept = {(v.control, v.attr) for v in sparse.values}
    for v in full.values:  # the sparse pose holds exactly the full pose's non-rest values
        rest = next(ch.rest for ch in channels(found[v.control]) if ch.attr == v.attr)
        assert ((v.control, v.attr) in kept) == (not np.allclose(v.value, rest, atol=1e-9, rtol=0)), v
    # applying either sparsely lays the pose over frame 20 instead of reproducing it
    for pose, flags in (("sparse.usda", ()), ("full.usda", ("--only-changed",))):
        out = tmp_path / f"over_{pose}"
        run_ok(cli, "pose", "apply", tmp_path / pose, "--to", posed_shot, "--time", "20", "-o", out, *flags)
        result = Usd.Stage.Open(str(out))
        for name, prim in controls(result).items():
            for ch in channels(prim):
                expected = (10.0 if (name, ch.attr) in kept else 20.0)
                assert prim.GetAttribute(ch.attr).Get(20.0) == found[name].GetAttribute(ch.attr).Get(expected)


def test_a_hand_pose_moves_the_fingers_alone(default_rigs, cli, tmp_path):
    shot = blank_shot(tmp_path, default_rigs["biped"] / "rig.usda")
    stage = Usd.Stage.Open(str(shot))
    rng = np.random.default_rng(7)
    key_random_pose(stage, 10.0, rng)
    key_random_pose(stage, 20.0, rng)
    stage.GetRootLayer().Save()
    run_ok(cli, "pose", "save", shot, "--time", "10", "-o", tmp_path / "hand.usda", "--parts", "hand_L")
    pose = read(tmp_path / "hand.usda")
    assert {v.part for v in pose.values} == {"hand_L"}
    assert {v.control for v in pose.values} == {n for n, p in controls(stage).items()
                                                if p.GetPath().pathString.startswith("/Biped/Rig/hand_L/")}
    run_ok(cli, "pose", "apply", tmp_path / "hand.usda", "--to", shot, "--time", "20", "-o", tmp_path / "posed.usda")
    evaluator = Evaluator(Usd.Stage.Open(str(shot)))
    source = evaluator.evaluate([10.0, 20.0])
    posed = joint_worlds(tmp_path / "posed.usda", 20)
    hand = next(t for t in evaluator.rig.tokens if t.endswith("/hand_L"))
    fingers = [i for i, t in enumerate(evaluator.rig.tokens) if t.startswith(hand + "/")]
    others = [i for i in range(len(evaluator.rig.tokens)) if i not in fingers]
    assert len(fingers) == 24  # thumb and four fingers, tips included
    # the fingers take the saved shape (relative to the hand), the rest of the body keeps frame 20
    assert np.abs(posed.local[0, fingers] - source.local[0, fingers]).max() < 1e-6
    assert np.abs(source.local[1, fingers] - source.local[0, fingers]).max() > 0.1
    assert np.abs(posed.world[0, others] - source.world[1, others]).max() < 1e-12
    # --controls picks single controls, with --parts too
    run_ok(cli, "pose", "save", shot, "--time", "10", "-o", tmp_path / "head.usda", "--controls", "ctl_head_C",
           "--parts", "jaw_C")
    assert {v.control for v in read(tmp_path / "head.usda").values} == {"ctl_head_C", "ctl_jaw_C"}
    # and apply picks from a pose: the left hand of a full pose
    run_ok(cli, "pose", "save", shot, "--time", "10", "-o", tmp_path / "full.usda")
    run_ok(cli, "pose", "apply", tmp_path / "full.usda", "--to", shot, "--time", "20", "-o", tmp_path / "p2.usda",
           "--parts", "hand_L")
    assert (tmp_path / "p2.usda").read_bytes() == (tmp_path / "posed.usda").read_bytes()


@pytest.mark.parametrize("args,message", [
    (("--parts", "tail_C"), "no part 'tail_C' (parts: arm_L, arm_R,"),
    (("--controls", "ik_hand_X"), "no control 'ik_hand_X'"),
    (("--parts", ","), "--parts and --controls name no control"),
])
def test_pose_selection_errors(default_rigs, cli, tmp_path, args, message):
    shot = blank_shot(tmp_path, default_rigs["biped"] / "rig.usda")
    for command in (("save", shot), ("apply", tmp_path / "p.usda", "--to", shot)):
        if command[0] == "apply":
            run_ok(cli, "pose", "save", shot, "-o", tmp_path / "p.usda")
        result = cli("pose", *command, "-o", tmp_path / "out.usda", *args)
        assert result.code == 2 and message in result.err and result.err.count("\n") == 1, result.err
        assert not (tmp_path / "out.usda").exists()


def test_pose_transfer_to_a_1_2_m_biped_scales_the_whole_pose(cli, tmp_path, default_rigs):
    shot = blank_shot(tmp_path, default_rigs["biped"] / "rig.usda")
    stage = Usd.Stage.Open(str(shot))
    key_random_pose(stage, 20.0, np.random.default_rng(12))
    stage.GetRootLayer().Save()
    folder = tmp_path / "small"
    run_ok(cli, "init", "--biped", "--height", "1.2", "-o", folder / "w.usda")
    run_ok(cli, "build", folder / "w.usda", "-o", folder / "rig.usda")
    run_ok(cli, "pose", "save", shot, "--time", "20", "-o", tmp_path / "pose.usda")
    target = blank_shot(folder, folder / "rig.usda")
    run_ok(cli, "pose", "apply", tmp_path / "pose.usda", "--to", target, "--time", "1", "-o", folder / "posed.usda")
    source = joint_worlds(shot, 20).world[0, :, 3, :3]
    small = joint_worlds(folder / "posed.usda", 1).world[0, :, 3, :3]
    # a character 2/3 the size, every translation scaled by 2/3: the whole pose, 2/3 the size
    assert np.abs(small - source * (1.2 / 1.8)).max() < 1e-6
    assert np.abs(small - source).max() > 0.1


@pytest.mark.parametrize("plan", ["biped", "quadruped"])
def test_pose_mirror_twice_is_byte_identical(default_rigs, cli, tmp_path, plan):
    shot = blank_shot(tmp_path, default_rigs[plan] / "rig.usda")
    stage = Usd.Stage.Open(str(shot))
    key_random_pose(stage, 1.0, np.random.default_rng(3))
    if plan == "quadruped":
        next(p for n, p in controls(stage).items() if n == "settings_tail_C").GetAttribute(
            "usdrig:attr:wave").Set(0.961 * 50, 1.0)
    stage.GetRootLayer().Save()
    pose, once, twice = (tmp_path / f"{n}.usda" for n in ("pose", "once", "twice"))
    run_ok(cli, "pose", "save", shot, "--time", "1", "-o", pose)
    run_ok(cli, "pose", "mirror", pose, "-o", once)
    run_ok(cli, "pose", "mirror", once, "-o", twice)
    assert once.read_bytes() != pose.read_bytes()
    assert twice.read_bytes() == pose.read_bytes()
    run_ok(cli, "pose", "mirror", once, "--flip")  # in place, the same
    assert once.read_bytes() == pose.read_bytes()
    if plan == "quadruped":  # the tail's wave flips once, and back (its mirror sign stays with the pose)
        run_ok(cli, "pose", "mirror", pose, "-o", once)
        wave = [next(v for v in read(p).values if v.attr == "usdrig:attr:wave") for p in (pose, once, twice)]
        assert [w.value[0] for w in wave] == pytest.approx([0.961 * 50, -0.961 * 50, 0.961 * 50], abs=1e-4)
        assert [w.sign for w in wave] == [-1.0, -1.0, -1.0]


def test_pose_mirror_swaps_the_part_sizes(default_rigs, cli, tmp_path):
    """A character built with --keep-asymmetry has sides of different sizes: they swap too."""
    shot = blank_shot(tmp_path, default_rigs["biped"] / "rig.usda")
    run_ok(cli, "pose", "save", shot, "-o", tmp_path / "p.usda", "--parts", "arm_L,arm_R")
    layer = Sdf.Layer.FindOrOpen(str(tmp_path / "p.usda"))
    data = dict(layer.customLayerData["usdrig"])
    data["sizes"] = {**data["sizes"], "arm_L": 0.5, "arm_R": 0.7}
    layer.customLayerData = {"usdrig": data}
    layer.Save()
    run_ok(cli, "pose", "mirror", tmp_path / "p.usda", "-o", tmp_path / "m.usda")
    sizes = read(tmp_path / "m.usda").sizes
    assert (sizes["arm_L"], sizes["arm_R"]) == (0.7, 0.5)
    assert sizes["leg_L"] == read(tmp_path / "p.usda").sizes["leg_R"]


def test_saved_poses_write_no_negative_zeros(default_rigs, cli, tmp_path):
    shot = blank_shot(tmp_path, default_rigs["biped"] / "rig.usda")
    stage = Usd.Stage.Open(str(shot))
    found = controls(stage)
    found["fk_forearm_L"].GetAttribute("xformOp:rotateYZX").Set(Gf.Vec3f(-0.0, 20.0, -0.0), 1.0)
    stage.GetRootLayer().Save()
    run_ok(cli, "pose", "save", shot, "--time", "1", "-o", tmp_path / "p.usda")
    assert "(0, 20, 0)" in (tmp_path / "p.usda").read_text() and "-0," not in (tmp_path / "p.usda").read_text()
