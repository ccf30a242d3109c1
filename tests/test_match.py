"""`usdrig match` without pops: limbs stretched, locked and soft, spine and tail, ranges,
and a warning with the residual where the other system cannot reach the pose."""
from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
from pxr import Gf, Usd, UsdGeom

from conftest import run_ok
from rigtools import shot_over_copy
from usdrig.shot import rotate_op
from usdrig.match import match
from usdrig.solve import Evaluator

FRAMES = np.arange(1.0, 25.0)


class Shot:
    """A shot over a copy of a default rig, keyed by the test."""

    def __init__(self, rig_folder: Path, folder: Path, name: str = "shot.usda"):
        self.path = shot_over_copy(rig_folder, folder, name)
        self.stage = Usd.Stage.Open(str(self.path))
        self.controls = {p.GetName(): p for p in self.stage.Traverse() if "UsdrigControlAPI" in p.GetAppliedSchemas()}
        self.evaluator = Evaluator(self.stage)
        self.tokens = self.evaluator.rig.tokens

    def op(self, control: str, kind: str) -> UsdGeom.XformOp:
        return next(o for o in UsdGeom.Xformable(self.controls[control]).GetOrderedXformOps()
                    if o.GetOpType().name.startswith(f"Type{kind}") and "pivot" not in o.GetName())

    def attr(self, control: str, name: str) -> Usd.Attribute:
        return self.controls[control].GetAttribute(f"usdrig:attr:{name}")

    def ik(self, part: str):
        """The part's IK operator prim and its joint indices."""
        op = next(p for p in self.stage.Traverse() if p.GetTypeName() in ("UsdrigTwoBoneIk", "UsdrigSplineIk")
                  and p.GetParent().GetName() == f"{part}_operators")
        return op, [self.tokens.index(str(t)) for t in op.GetAttribute("usdrig:joints").Get()]

    def place(self, control: str, prim: Usd.Prim, position, time: float) -> None:
        """Key the control's translate so that prim (it or a pivot under it) is at position."""
        self.stage.GetRootLayer().Save()
        worlds = self.evaluator.evaluate([time]).controls
        parent = worlds[self.controls[control].GetParent().GetPath()][0]
        now = worlds[prim.GetPath()][0][3, :3]
        shift = (np.asarray(position) - now) @ np.linalg.inv(parent[:3, :3])
        op = self.op(control, "Translate")
        op.Set(Gf.Vec3d(*(np.array(op.Get(time) or (0, 0, 0)) + shift)), time)

    def save(self) -> Path:
        self.stage.GetRootLayer().Save()
        return self.path

    def below(self, joints) -> np.ndarray:
        """The joints and everything under them."""
        parents = self.evaluator.rig.parents
        out = set(joints)
        for j in range(len(parents)):
            if parents[j] in out:
                out.add(j)
        return np.array(sorted(out))


def positions(path: Path, times=FRAMES) -> np.ndarray:
    return Evaluator(Usd.Stage.Open(str(path))).evaluate(list(times)).world[:, :, 3, :3]


def clear(path: Path, out: Path, controls) -> Path:
    """A copy of a shot without any opinion on the controls' ops and attributes."""
    stage = Usd.Stage.Open(str(path))
    for prim in stage.Traverse():
        if prim.GetName() in controls:
            for attr in prim.GetAttributes():
                if attr.GetName().startswith(("xformOp:translate", "xformOp:rotate", "usdrig:attr:")) \
                        and "pivot" not in attr.GetName():
                    attr.Clear()
    stage.GetRootLayer().Export(str(out))
    return out


LIMBS = {"arm": ("biped", "settings_arm", "ik_hand", "pole_arm"),
         "leg": ("biped", "settings_leg", "ik_foot", "pole_leg"),
         "front_leg": ("quadruped", "settings_front_leg", "ik_front_paw", "pole_front_leg"),
         "hind_leg": ("quadruped", "settings_hind_leg", "ik_hind_paw", "pole_hind_leg")}


def limb_shot(default_rigs, tmp_path, part: str, case: str, seed: int = 7):
    """An IK limb keyed at frames 1 and 24: the goal (its IK goal prim: the wrist, ankle or
    hock) at a seeded random place and turn, in reach (plain, lock) or beyond it (stretch
    1, or softness 10: the limb eases toward full extension, short of the goal); with lock 1
    the pole keyed too; autoClavicle 1 (the clavicle turns toward the IK hand) or
    poleFollow 1 (the knee pole turns with the foot, turned 60° more). The
    FK controls are keyed off the pose as well, so matching has to change them."""
    kind, side = part.rsplit("_", 1)
    plan, settings, goal, pole = (f"{n}_{side}" if i else n for i, n in enumerate(LIMBS[kind]))
    shot = Shot(default_rigs[plan], tmp_path)
    rng = np.random.default_rng(seed)
    ik, chain = shot.ik(part)
    goal_prim = shot.stage.GetPrimAtPath(ik.GetRelationship("usdrig:goal").GetTargets()[0])
    bind = shot.evaluator.rig.bind_world[:, 3, :3]
    a, m, e = bind[chain]
    reach = np.linalg.norm(m - a) + np.linalg.norm(e - m)
    shot.attr(settings, "ikFk").Set(1.0)
    shot.attr(settings, {"stretch": "stretch", "lock": "lock", "softness": "softness", "autoClavicle": "autoClavicle",
                         "poleFollow": "poleFollow"}.get(case, "volume")).Set(
        {"stretch": 1.0, "lock": 1.0, "softness": 10.0}.get(case, 1.0))
    fk = [n for n in shot.controls if n.startswith("fk_") and n.endswith(side) and
          shot.controls[n].GetAttribute("usdrig:control:part").Get() == part]
    for t in (1.0, 24.0):
        for name in fk:
            shot.op(name, "Rotate").Set(Gf.Vec3f(*rng.uniform(-20, 20, 3)), t)
        turn = rng.uniform(-20, 20, 3) + ((0.0, 60.0, 0.0) if case == "poleFollow" else 0.0)  # the pole turns along
        shot.op(goal, "Rotate").Set(Gf.Vec3f(*turn), t)
        if case == "lock":
            shot.op(pole, "Translate").Set(Gf.Vec3d(*rng.uniform(-0.08, 0.08, 3)), t)
        direction = (e - a) / np.linalg.norm(e - a) + rng.uniform(-0.3, 0.3, 3)
        share = {"stretch": (1.1, 1.25), "softness": (1.0, 1.1)}.get(case, (0.7, 0.9))
        shot.place(goal, goal_prim, a + direction / np.linalg.norm(direction) * reach * rng.uniform(*share), t)
    return shot, chain, reach, (goal, pole, settings), goal_prim


def assert_pose_kept(before, after, joints, what):
    moved = np.linalg.norm(after[:, joints] - before[:, joints], axis=-1).max()
    assert moved < 1e-5, f"{what}: the joints moved {moved:.2e} m"


@pytest.mark.parametrize("part,case", [
    *[(p, c) for p in ("arm_L", "leg_L", "front_leg_L", "hind_leg_L") for c in ("plain", "stretch", "lock", "softness")],
    *[(p, "stretch") for p in ("arm_R", "leg_R", "front_leg_R", "hind_leg_R")],
    *[(p, c) for c, side in (("autoClavicle", "arm"), ("poleFollow", "leg")) for p in (f"{side}_L", f"{side}_R")],
])
def test_match_limb_both_directions_over_a_range(default_rigs, tmp_path, cli, part, case):
    shot, chain, reach, (goal, pole, settings), goal_prim = limb_shot(default_rigs, tmp_path, part, case)
    source = shot.save()
    before = positions(source)
    evaluated = shot.evaluator.evaluate(list(FRAMES))
    offset = shot.evaluator.rig.bind_world[chain[2]] @ np.linalg.inv(shot.evaluator.rest_world(goal_prim.GetPath()))
    short = np.linalg.norm((offset @ evaluated.controls[goal_prim.GetPath()])[:, 3, :3] - before[:, chain[2]], axis=-1)
    ends = np.linalg.norm(before[:, chain[2]] - before[:, chain[0]], axis=-1) / reach
    segments = np.linalg.norm(before[:, chain[1]] - before[:, chain[0]], axis=-1)
    rest = np.linalg.norm(shot.evaluator.rig.bind_world[chain[1], 3, :3] - shot.evaluator.rig.bind_world[chain[0], 3, :3])
    if case == "stretch":  # really beyond reach: the segments are longer than at rest
        assert ends.min() > 1.05 and segments.min() > 1.04 * rest
    elif case == "softness":  # near full extension, where soft IK holds the end short of the goal
        assert ends.max() > 0.95 and short.max() > 5e-3
    elif case == "lock":  # the mid joint on the pole, its segments off their rest lengths
        assert np.abs(segments / rest - 1.0).max() > 0.02
    # the limb and what carries it: the clavicle, which the auto-clavicle turns toward the IK hand
    limb = shot.below([shot.evaluator.rig.parents[chain[0]]] if case == "autoClavicle" else chain)
    if case == "autoClavicle":  # the IK hand does turn the clavicle
        rest = shot.evaluator.rig.bind_world[limb[0]]
        assert np.abs(shot.evaluator.evaluate([1.0]).world[0, limb[0], :3, :3] - rest[:3, :3]).max() > 0.02
    result = run_ok(cli, "match", source, "--part", part, "--to", "fk", "--frames", "1:24", "-o", tmp_path / "fk.usda")
    assert not result.err
    fk = positions(tmp_path / "fk.usda")
    assert_pose_kept(before, fk, limb, f"{part} {case} to fk")
    written = Usd.Stage.Open(str(tmp_path / "fk.usda"))
    switch = written.GetPrimAtPath(shot.controls[settings].GetPath()).GetAttribute("usdrig:attr:ikFk")
    assert [switch.Get(t) for t in FRAMES] == [0.0] * len(FRAMES)
    if case in ("stretch", "lock"):  # the FK bones took the IK's lengths
        length = written.GetPrimAtPath(shot.controls[f"fk_{shot.tokens[chain[0]].rsplit('/', 1)[-1]}"].GetPath())
        assert np.abs([length.GetAttribute("usdrig:attr:length").Get(t) for t in FRAMES]).max() > 2.0
    # and back, with the IK controls cleared: the goal, the pole and the foot's attributes
    cleared = clear(tmp_path / "fk.usda", tmp_path / "cleared.usda", (goal, pole))
    result = run_ok(cli, "match", cleared, "--part", part, "--to", "ik", "--frames", "1:24", "-o", tmp_path / "ik.usda")
    assert not result.err
    assert_pose_kept(before, positions(tmp_path / "ik.usda"), limb, f"{part} {case} back to ik")


@pytest.mark.parametrize("plan,part,settings,controls", [
    ("biped", "spine_C", "settings_spine_C", ("ctl_chest_C", "ctl_spine_mid_C")),
    ("quadruped", "spine_C", "settings_spine_C", ("ctl_chest_C", "ctl_spine_mid_C")),
    ("quadruped", "tail_C", "settings_tail_C", ("ctl_tail_base_C", "ctl_tail_mid_C", "ctl_tail_tip_C")),
])
def test_match_spline_chains_both_directions_over_a_range(default_rigs, tmp_path, plan, part, settings, controls):
    shot = Shot(default_rigs[plan], tmp_path)
    rng = np.random.default_rng(5)
    shot.attr(settings, "ikFk").Set(1.0)
    for t in (1.0, 24.0):
        for name in controls:
            if any(o.GetOpType().name.startswith("TypeRotate") for o in UsdGeom.Xformable(shot.controls[name]).GetOrderedXformOps()):
                shot.op(name, "Rotate").Set(Gf.Vec3f(*rng.uniform(-25, 25, 3)), t)
            shot.op(name, "Translate").Set(Gf.Vec3d(*rng.uniform(-0.04, 0.04, 3)), t)
    source = shot.save()
    before = positions(source)
    _, chain = shot.ik(part)
    joints = shot.below(chain)
    result = match(source, part, "fk", tmp_path / "fk.usda", frames=(1.0, 24.0))
    assert max(r for _, r in result.residuals) < 1e-5
    assert_pose_kept(before, positions(tmp_path / "fk.usda"), joints, f"{part} to fk")
    cleared = clear(tmp_path / "fk.usda", tmp_path / "cleared.usda", controls)
    assert np.abs(positions(cleared)[:, joints] - before[:, joints]).max() < 1e-5  # FK holds the pose alone
    match(cleared, part, "ik", tmp_path / "ik.usda", frames=(1.0, 24.0))
    assert_pose_kept(before, positions(tmp_path / "ik.usda"), joints, f"{part} back to ik")


def residual_in(err: str) -> float:
    found = re.search(r"leaves joints up to ([0-9.e+-]+) m", err)
    assert found and err.startswith("usdrig: warning: "), err
    return float(found.group(1))


def test_a_pose_the_other_system_cannot_reach_is_warned_with_its_size(default_rigs, tmp_path, cli):
    # an FK arm 40 % longer, and an IK arm that may not stretch: the hand cannot get there
    shot = Shot(default_rigs["biped"], tmp_path)
    shot.attr("fk_upperarm_L", "length").Set(40.0)
    shot.op("fk_forearm_L", "Rotate").Set(Gf.Vec3f(30, 0, 0))
    source = shot.save()
    result = run_ok(cli, "match", source, "--part", "arm_L", "--to", "ik", "--time", "3", "-o", tmp_path / "ik.usda")
    before, after = positions(source, [3.0]), positions(tmp_path / "ik.usda", [3.0])
    _, chain = shot.ik("arm_L")
    moved = np.linalg.norm(after[0, shot.below(chain)] - before[0, shot.below(chain)], axis=-1).max()
    assert moved > 1e-2 and residual_in(result.err) == pytest.approx(moved, rel=1e-2)
    assert "match to ik" in result.err and "1 of 1 time(s)" in result.err
    # an FK spine bent freely: a spline through three controls fits it only approximately
    shot = Shot(default_rigs["biped"], tmp_path, "spine.usda")
    shot.attr("settings_spine_C", "ikFk").Set(0.0)
    rng = np.random.default_rng(2)
    for name in ("fk_spine_01_C", "fk_spine_02_C", "fk_spine_03_C", "fk_chest_C"):
        shot.op(name, "Rotate").Set(Gf.Vec3f(*rng.uniform(-15, 15, 3)))
    result = run_ok(cli, "match", shot.save(), "--part", "spine_C", "--to", "ik", "--time", "0",
                    "-o", tmp_path / "spine_ik.usda")
    assert residual_in(result.err) > 1e-4
    # and a pose that can be matched prints nothing
    shot = Shot(default_rigs["biped"], tmp_path, "quiet.usda")
    shot.op("fk_forearm_L", "Rotate").Set(Gf.Vec3f(30, 0, 0))
    result = run_ok(cli, "match", shot.save(), "--part", "arm_L", "--to", "ik", "-o", tmp_path / "quiet_ik.usda")
    assert not result.err


def test_match_at_keys_and_errors(default_rigs, tmp_path, cli):
    shot = Shot(default_rigs["biped"], tmp_path)
    shot.attr("settings_leg_L", "ikFk").Set(1.0)
    for t, v in ((4.0, (0.05, 0.1, 0.1)), (9.0, (-0.05, 0.2, 0.0))):
        shot.op("ik_foot_L", "Translate").Set(Gf.Vec3d(*v), t)
    source = shot.save()
    result = match(source, "leg_L", "fk", tmp_path / "fk.usda", keys=True)
    assert [t for t, _ in result.residuals] == [4.0, 9.0] and max(r for _, r in result.residuals) < 1e-5
    written = Usd.Stage.Open(str(tmp_path / "fk.usda"))
    thigh = written.GetPrimAtPath(shot.controls["fk_thigh_L"].GetPath())
    assert rotate_op(thigh).GetAttr().GetTimeSamples() == [4.0, 9.0]
    for args, message in ((("--part", "neck_C", "--to", "fk"), "has no IK/FK switch"),
                          (("--part", "wing_L", "--to", "fk"), "no body part 'wing_L'"),
                          (("--part", "leg_L", "--to", "fk", "--keys", "--time", "3"), "give one of --time"),
                          (("--part", "leg_L", "--to", "sideways"), "--to must be fk or ik")):
        failed = cli("match", source, *args, "-o", tmp_path / "refused.usda")
        assert failed.code == 2 and message in failed.err and len(failed.err.strip().splitlines()) == 1, failed.err
        assert not (tmp_path / "refused.usda").exists()


def test_keys_over_a_range_turn_the_short_way_between_frames(default_rigs, tmp_path, cli):
    """A body spinning 300° over 24 frames, the head counter-turning: match and switch key one
    frame at a time, and each key must take the angles nearest the key before it (an Euler
    filter), or the limb spins a whole turn between two exact frames (before: the FK upper
    arm's X went 174 -> -176 between frames 13 and 14, the arm 1.28 m off at 13.5)."""
    shot = shot_over_copy(default_rigs["biped"], tmp_path, "spin.usda")
    stage = Usd.Stage.Open(str(shot))
    controls = {p.GetName(): p for p in stage.Traverse() if "UsdrigControlAPI" in p.GetAppliedSchemas()}

    def key(name, values, op=None):
        attr = rotate_op(controls[name]).GetAttr() if op is None else controls[name].GetAttribute(op)
        for time, value in values.items():
            attr.Set(type(attr.Get() if attr.Get() is not None else Gf.Vec3f())(*value), time)
    key("ctl_cog_C", {1: (0, 0, 0), 24: (0, 300, 0)})
    key("ctl_chest_C", {1: (0, 0, 0), 24: (40, 0, 0)})
    key("ctl_head_C", {1: (0, 0, 0), 24: (0, 200, 0)})
    key("ik_hand_L", {1: (0, 0, 0), 24: (80, 0, 0)})
    key("ik_hand_L", {1: (0, 0, 0), 24: (0, 0.2, 0.2)}, "xformOp:translate")
    controls["settings_arm_L"].GetAttribute("usdrig:attr:ikFk").Set(1.0)
    controls["ctl_head_C"].GetAttribute("usdrig:attr:followNeck").Set(0.0)
    stage.GetRootLayer().Save()
    halves = FRAMES[:-1] + 0.5
    before = positions(shot, halves)
    runs = {"match": ("match", shot, "--part", "arm_L", "--to", "fk"),
            "switch hand": ("switch", shot, "--control", "ik_hand_L", "--attr", "followChest", "--to", "1"),
            "switch head": ("switch", shot, "--control", "ctl_head_C", "--attr", "followNeck", "--to", "1")}
    for name, args in runs.items():
        out = tmp_path / f"{name.replace(' ', '_')}.usda"
        run_ok(cli, *args, "--frames", "1:24", "-o", out)
        off = np.linalg.norm(positions(out, halves) - before, axis=-1).max()
        assert off < 0.02, f"{name}: {off:.3g} m off between frames"
        written = Usd.Stage.Open(str(out))
        for prim in written.Traverse():
            op = rotate_op(prim) if "UsdrigControlAPI" in prim.GetAppliedSchemas() else None
            samples = op.GetAttr().GetTimeSamples() if op is not None else []
            values = np.array([np.atleast_1d(op.GetAttr().Get(t)) for t in samples])
            if len(values) > 2 and samples[-1] - samples[0] == len(samples) - 1:  # keyed at every frame
                assert np.abs(np.diff(values, axis=0)).max() < 90, f"{name}: {prim.GetName()} jumps"
