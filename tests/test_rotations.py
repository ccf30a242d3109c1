"""Twist distribution, rotation orders and rotate ops (issue 13, item 4).

Twist joints follow a hand twist linearly over (-180, 180) and ignore the wrist's flex and
side bend; the FK shoulder keeps three independent rotation axes with the arm overhead;
the evaluator (and pose, match) honour whichever single rotate op a shot gives a control.
"""
from __future__ import annotations

import numpy as np
import pytest
from pxr import Gf, Sdf, Usd, UsdGeom

from conftest import run_ok
from usdrig.rotations import convert_rotation, rotation_value
from usdrig.shot import rotate_axes, rotate_op, typed_value
from usdrig.solve import Evaluator
from usdrig.solve.mathx import decompose, quat_from_rows

ORDERS = ("XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX")
SWEEP = np.arange(-179.0, 179.5, 1.0)  # hand twist, degrees: one frame per degree


class Shot:
    """A rig stage with a session layer for the test's values, evaluated by frame."""

    def __init__(self, rig):
        self.stage = Usd.Stage.Open(str(rig))
        self.stage.SetEditTarget(self.stage.GetSessionLayer())
        self.prims = {p.GetName(): p for p in self.stage.Traverse()}
        self._evaluator = None

    def op(self, control: str) -> UsdGeom.XformOp:
        return rotate_op(self.prims[control])

    def key(self, control: str, values) -> None:
        """values[k] (x, y, z) at frame k, on the control's rotate op."""
        op = self.op(control)
        for k, v in enumerate(values):
            op.Set(Gf.Vec3f(*map(float, v)), float(k))

    def key_joint_turns(self, control: str, joint: str, turns) -> None:
        """Key the control so that its joint turns by turns[k] (rotation rows, in the
        joint's own bind frame) at frame k, whatever the control's rest orientation: with
        C the control's rest rotation over the joint's bind rotation, the control's own
        rotation is C turn C^-1 (keyed as A C turn C^-1 A^-1 inside a world-aligned goal's
        orient:axes pair A)."""
        ev = self.evaluator()
        rest = ev.rest_world(self.prims[control].GetPath())[:3, :3]
        bind = ev.rig.bind_world[[t.rsplit("/", 1)[-1] for t in ev.rig.tokens].index(joint)][:3, :3]
        c = decompose(np.r_[np.c_[rest @ np.linalg.inv(bind), np.zeros(3)], [[0, 0, 0, 1]]][None])[1][0]
        op, a = self.op(control), rotate_axes(self.prims[control])
        for k, turn in enumerate(turns):
            op.Set(Gf.Vec3f(*rotation_value(op.GetName(), a @ c @ turn @ c.T @ a.T)), float(k))

    def set(self, control: str, attr: str, value: float) -> None:
        self.prims[control].GetAttribute(f"usdrig:attr:{attr}").Set(float(value))

    def evaluator(self) -> Evaluator:
        if self._evaluator is None:
            self._evaluator = Evaluator(self.stage, "<test>")
        return self._evaluator

    def joints(self, frames) -> tuple[dict[str, int], np.ndarray, np.ndarray]:
        """(leaf name -> index, locals (T, n, 4, 4), worlds (T, n, 4, 4))."""
        ev = self.evaluator()
        out = ev.evaluate(np.asarray(frames, float), controls=False)
        names = {t.rsplit("/", 1)[-1]: i for i, t in enumerate(ev.rig.tokens)}
        return names, out.local, out.world


def twist_and_swing(local: np.ndarray, rest_local: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A joint's rotation since rest in its own frame (row vectors: local = D rest), split
    into its twist about +Y (degrees, 2 atan2(y, w)) and the angle of what is left (swing)."""
    _, rows, _ = decompose(local)
    _, rest, _ = decompose(rest_local)
    delta = rows @ np.swapaxes(rest, -1, -2)
    q = quat_from_rows(delta)
    twist = np.degrees(2.0 * np.arctan2(q[..., 1], q[..., 3]))
    twist = (twist + 180.0) % 360.0 - 180.0
    swing_w = np.hypot(q[..., 1], q[..., 3])  # |swing| = 2 acos(|q.w of q * twist^-1|)
    return twist, np.degrees(2.0 * np.arccos(np.clip(swing_w, -1.0, 1.0)))


def twist_joints(names, side: str) -> list[tuple[str, float]]:
    """The forearm twist joints and the fraction of the hand twist each should take."""
    found = sorted(n for n in names if n.startswith("forearm_twist_") and n.endswith(f"_{side}"))
    return [(n, (k + 1) / (len(found) + 1)) for k, n in enumerate(found)]


# --------------------------------------------------------------------------- twist

@pytest.mark.parametrize("side", ["L", "R"])
@pytest.mark.parametrize("ik", [0.0, 1.0], ids=["fk", "ik"])
@pytest.mark.parametrize("direction", [1, -1], ids=["up", "down"])
def test_twist_joints_follow_a_hand_twist_continuously(default_rigs, side, ik, direction):
    """Hand twist swept -179..179 (and back): each forearm twist joint turns about its own
    bone by its fraction of the twist, continuously and monotonically, with no swing."""
    shot = Shot(default_rigs["biped"] / "rig.usda")
    shot.set(f"settings_arm_{side}", "ikFk", ik)
    sweep = SWEEP[::direction]
    shot.key_joint_turns(f"{'ik' if ik else 'fk'}_hand_{side}", f"hand_{side}", [about(1, a) for a in sweep])
    names, local, _ = shot.joints(range(len(sweep)))
    rest = shot.evaluator().rig.rest_local
    joints = twist_joints(names, side)
    assert len(joints) == 2
    for name, fraction in joints:
        j = names[name]
        twist, swing = twist_and_swing(local[:, j], rest[j])
        steps = np.diff(twist) * direction
        assert np.all(steps > 0.0), name  # monotonic, the way the hand turns
        assert steps.max() < 1.01 * fraction, name  # continuous: no jump anywhere in the sweep
        assert np.abs(twist - fraction * sweep).max() < 1e-4, name  # float keys
        assert swing.max() < 1e-4, name


def about(axis: int, degrees: float) -> np.ndarray:
    """Rotation rows (row vectors) of a turn about X (0), Y (1) or Z (2)."""
    c, s = np.cos(np.radians(degrees)), np.sin(np.radians(degrees))
    i, j = (axis + 1) % 3, (axis + 2) % 3
    m = np.eye(3)
    m[i, i], m[i, j], m[j, i], m[j, j] = c, s, -s, c
    return m


@pytest.mark.parametrize("side", ["L", "R"])
@pytest.mark.parametrize("ik", [0.0, 1.0], ids=["fk", "ik"])
@pytest.mark.parametrize("axis,degrees", [(0, 80), (0, -80), (2, 80), (2, -80)],
                         ids=["flex", "extend", "side", "other-side"])
def test_wrist_flex_and_side_bend_twist_nothing(default_rigs, side, ik, axis, degrees):
    """An 80 degree flex or side bend of the wrist (about the hand's own X or Z) leaves the
    forearm twist joints at rest (forearm_twist_02 turned 17 degrees for a flex when the
    twist was measured about the forearm's axis instead of the hand's)."""
    shot = Shot(default_rigs["biped"] / "rig.usda")
    shot.set(f"settings_arm_{side}", "ikFk", ik)
    shot.key_joint_turns(f"{'ik' if ik else 'fk'}_hand_{side}", f"hand_{side}", [about(axis, degrees)])
    names, local, world = shot.joints([0.0])
    rest = shot.evaluator().rig.rest_local
    for name, _ in twist_joints(names, side):
        twist, swing = twist_and_swing(local[0, names[name]], rest[names[name]])
        assert abs(twist) < 0.5 and swing < 0.5, (name, twist, swing)
    bind = shot.evaluator().rig.bind_world
    hand = names[f"hand_{side}"]
    turned = np.degrees(np.arccos(np.clip((np.trace(world[0, hand, :3, :3] @ bind[hand, :3, :3].T) - 1) / 2, -1, 1)))
    assert turned == pytest.approx(80.0, abs=1e-6)  # the hand did bend


@pytest.mark.parametrize("axis,degrees", [(0, 60.0), (2, -25.0)], ids=["flexed", "side-bent"])
def test_twist_of_a_bent_wrist_is_still_its_own(default_rigs, axis, degrees):
    """A twist applied first (as the hand's YZX order applies it), then a flex or a side
    bend of the wrist: the twist joints still take exactly their fractions of it. (A flex
    and a side bend together are a swing that holds a twist of its own, about -12 degrees
    for 60 and -25: swing-twist measures the hand's frame, not an Euler channel.)"""
    shot = Shot(default_rigs["biped"] / "rig.usda")
    shot.key_joint_turns("fk_hand_L", "hand_L", [about(1, a) @ about(axis, degrees) for a in SWEEP])
    names, local, _ = shot.joints(range(len(SWEEP)))
    rest = shot.evaluator().rig.rest_local
    for name, fraction in twist_joints(names, "L"):
        twist, _ = twist_and_swing(local[:, names[name]], rest[names[name]])
        assert np.abs(twist - fraction * SWEEP).max() < 1e-4, name


# --------------------------------------------------------------------------- gimbal

RAISE = [(0.0, 0.0, r) for r in range(0, 151, 10)]  # shoulder up (Z) to 150 degrees
SWING = [(s, 0.0, 150.0) for s in range(-90, 91, 10)]  # then forward and back (X)


def arm_jacobians(shot: Shot, side: str, poses, step: float = 1e-3) -> np.ndarray:
    """Smallest singular value, per pose, of d(elbow and hand world positions and
    rotations)/d(the FK shoulder's three rotation channels, radians), by central
    differences through the evaluator (one batch: each pose and its six neighbours)."""
    frames = []
    for pose in poses:
        frames.append(pose)
        for axis in range(3):
            for sign in (1.0, -1.0):
                moved = list(pose)
                moved[axis] += sign * np.degrees(step)
                frames.append(moved)
    shot.key(f"fk_upperarm_{side}", frames)
    names, _, world = shot.joints(range(len(frames)))
    elbow, hand = names[f"forearm_{side}"], names[f"hand_{side}"]
    world = world.reshape(len(poses), 7, *world.shape[1:])
    smallest = []
    for w in world:
        columns = []
        for axis in range(3):
            plus, minus = w[1 + 2 * axis], w[2 + 2 * axis]
            column = []
            for j in (elbow, hand):
                column.extend((plus[j, 3, :3] - minus[j, 3, :3]) / (2 * step))
                q = quat_from_rows(minus[j, :3, :3].T @ plus[j, :3, :3])  # the turn between them, in world axes
                column.extend(2.0 * q[:3] / (2 * step))
            columns.append(column)
        smallest.append(np.linalg.svd(np.array(columns).T, compute_uv=False)[-1])
    return np.array(smallest)


@pytest.mark.parametrize("side", ["L", "R"])
def test_raised_arm_keeps_its_degrees_of_freedom(default_rigs, side):
    """Shoulder raised to 150 degrees, then swung forward and back: the FK arm's three
    rotation channels stay independent (smallest singular value of their Jacobian above
    0.1). The shoulder's order XYZ puts its twist in the middle; with the old YZX (the raise
    in the middle) the same raise locks at 90 degrees, 50 above horizontal."""
    rig = default_rigs["biped"] / "rig.usda"
    shot = Shot(rig)
    assert shot.op(f"fk_upperarm_{side}").GetName() == "xformOp:rotateXYZ"
    raised = arm_jacobians(shot, side, RAISE)
    swung = arm_jacobians(Shot(rig), side, SWING)
    assert raised.min() > 0.1 and swung.min() > 0.1, (raised.min(), swung.min())
    # the poses are what they say: overhead, then the elbow forward and back of the shoulder
    check = Shot(rig)
    check.key(f"fk_upperarm_{side}", [RAISE[-1], SWING[0], SWING[-1]])
    names, _, world = check.joints([0.0, 1.0, 2.0])
    bone = world[:, names[f"forearm_{side}"], 3, :3] - world[:, names[f"upperarm_{side}"], 3, :3]
    bone /= np.linalg.norm(bone, axis=1)[:, None]
    assert np.degrees(np.arcsin(bone[0, 1])) > 60.0  # overhead
    assert bone[1, 2] * bone[2, 2] < 0.0 and min(abs(bone[1, 2]), abs(bone[2, 2])) > 0.9  # forward, back
    # the same test fails for the order it replaced
    old = Shot(rig)
    xformable = UsdGeom.Xformable(old.prims[f"fk_upperarm_{side}"])
    xformable.SetXformOpOrder([xformable.AddRotateYZXOp()])
    assert arm_jacobians(old, side, [(0.0, 0.0, 90.0)])[0] < 1e-2


# --------------------------------------------------------------------------- rotate ops

def _local_rotation(rig_stage_prim) -> np.ndarray:
    return np.array(UsdGeom.Xformable(rig_stage_prim).GetLocalTransformation())[:3, :3]


ALL_OPS = [f"rotate{o}" for o in ORDERS] + ["rotateX", "rotateY", "rotateZ", "orient"]


@pytest.mark.parametrize("op_name", ALL_OPS)
def test_every_rotate_op_is_honoured(default_rigs, op_name):
    """A shot that gives FK controls another rotate op (through xformOpOrder) poses the
    joints exactly as the same rotations through the rig's own ops; the values convert
    through Gf, which the control's own composed transform confirms (USD's maths)."""
    rig = default_rigs["biped"] / "rig.usda"
    rotations = {"fk_upperarm_L": (30.0, -20.0, 60.0), "fk_forearm_L": (50.0, 15.0, 0.0),
                 "fk_hand_R": (-20.0, 40.0, 10.0)}
    if len(op_name) == len("rotateX"):  # one axis: rotations about it only
        axis = "XYZ".index(op_name[-1])
        rotations = {k: tuple(v[axis] if i == axis else 0.0 for i in range(3)) for k, v in rotations.items()}
    reference = Shot(rig)
    for control, value in rotations.items():
        reference.key(control, [value])
    _, _, expected = reference.joints([0.0])
    shot = Shot(rig)
    for control, value in rotations.items():
        own = shot.op(control)
        xformable = UsdGeom.Xformable(shot.prims[control])
        op = own if own.GetName() == f"xformOp:{op_name}" else \
            xformable.AddXformOp(getattr(UsdGeom.XformOp, f"Type{op_name[0].upper()}{op_name[1:]}"))
        converted = convert_rotation(own.GetName(), value, f"xformOp:{op_name}")
        op.Set(typed_value(op.GetAttr(), converted), 0.0)
        xformable.SetXformOpOrder([op])
        reference_rot = _local_rotation(reference.prims[control])
        assert np.abs(_local_rotation(shot.prims[control]) - reference_rot).max() < 1e-6, control
    _, _, world = shot.joints([0.0])
    assert np.abs(world - expected).max() < 1e-6


def test_changing_a_rotate_op_after_loading_is_refused(default_rigs):
    """An evaluator compiled the control's ops; a later xformOpOrder edit is not silently
    ignored."""
    from usdrig.errors import UsdrigError

    shot = Shot(default_rigs["biped"] / "rig.usda")
    shot.joints([0.0])
    xformable = UsdGeom.Xformable(shot.prims["fk_forearm_L"])
    xformable.SetXformOpOrder([xformable.AddRotateXZYOp()])
    with pytest.raises(UsdrigError, match="fk_forearm_L: its xformOpOrder changed after the rig was loaded"):
        shot.joints([0.0])


def _shot_with_ops(folder, rig, ops: dict[str, str], values: dict[str, tuple], time: float):
    """A shot file whose controls rotate through other ops, keyed with the rotations that
    `values` give in the rig's own ops."""
    layer = Sdf.Layer.CreateNew(str(folder))
    layer.subLayerPaths.append(str(rig))
    layer.Save()
    stage = Usd.Stage.Open(str(folder))
    prims = {p.GetName(): p for p in stage.Traverse()}
    for control, op_name in ops.items():
        xformable = UsdGeom.Xformable(prims[control])
        own = next(o for o in xformable.GetOrderedXformOps() if o.GetOpType().name.startswith("TypeRotate"))
        kept = [o for o in xformable.GetOrderedXformOps() if o.GetOpType() == UsdGeom.XformOp.TypeTranslate]
        op = xformable.AddXformOp(getattr(UsdGeom.XformOp, f"Type{op_name}"))
        xformable.SetXformOpOrder(kept + [op])
        if control in values:
            op.Set(Gf.Vec3f(*convert_rotation(own.GetName(), values[control], op.GetName())), time)
    stage.GetRootLayer().Save()
    return folder


def test_pose_save_and_apply_follow_the_shots_rotate_ops(default_rigs, tmp_path, cli):
    """pose save reads a rotation through the op the shot uses (stored in the rig's own
    order); pose apply writes it through the op the target shot uses."""
    rig = default_rigs["biped"] / "rig.usda"
    values = {"fk_upperarm_L": (30.0, -20.0, 60.0), "fk_forearm_L": (50.0, 15.0, 0.0)}
    source = _shot_with_ops(tmp_path / "a.usda", rig, {"fk_upperarm_L": "RotateZXY", "fk_forearm_L": "RotateXZY"},
                            values, 1.0)
    target = _shot_with_ops(tmp_path / "b.usda", rig, {"fk_upperarm_L": "RotateYXZ", "fk_forearm_L": "RotateZYX"},
                            {}, 1.0)
    run_ok(cli, "pose", "save", source, "--time", "1", "-o", tmp_path / "p.usda", "--only-changed")
    from usdrig.pose import read

    saved = {(v.control, v.attr) for v in read(tmp_path / "p.usda").values}
    assert saved == {("fk_upperarm_L", "xformOp:rotateXYZ"), ("fk_forearm_L", "xformOp:rotateYZX")}
    run_ok(cli, "pose", "apply", tmp_path / "p.usda", "--to", target, "--time", "1", "-o", tmp_path / "o.usda")
    posed = Usd.Stage.Open(str(tmp_path / "o.usda"))
    forearm = next(p for p in posed.Traverse() if p.GetName() == "fk_forearm_L")
    assert forearm.GetAttribute("xformOp:rotateZYX").Get(1) is not None  # written where the shot reads it
    a = Evaluator(Usd.Stage.Open(str(source))).evaluate([1.0]).world[0]
    b = Evaluator(posed).evaluate([1.0]).world[0]
    assert np.abs(a - b).max() < 1e-6


def test_match_writes_through_the_shots_rotate_ops(default_rigs, tmp_path, cli):
    """FK -> IK onto an IK hand that rotates through another op, then IK -> FK (the FK
    controls cleared) onto FK controls that do: the joints stay, and the values land on
    the ops the shot uses."""
    rig = default_rigs["biped"] / "rig.usda"
    fk = {"fk_upperarm_L": (20.0, 10.0, 30.0), "fk_forearm_L": (50.0, 0.0, 0.0), "fk_hand_L": (10.0, 20.0, 0.0)}
    ops = {"fk_upperarm_L": "RotateZXY", "fk_forearm_L": "RotateXZY", "fk_hand_L": "RotateYXZ",
           "ik_hand_L": "RotateXYZ"}
    shot = _shot_with_ops(tmp_path / "s.usda", rig, ops, fk, 1.0)
    before = Evaluator(Usd.Stage.Open(str(shot))).evaluate([1.0]).world[0, :, 3, :3]
    run_ok(cli, "match", shot, "--part", "arm_L", "--to", "ik", "--time", "1", "-o", tmp_path / "ik.usda")
    ik = Usd.Stage.Open(str(tmp_path / "ik.usda"))
    prims = {p.GetName(): p for p in ik.Traverse()}
    assert prims["ik_hand_L"].GetAttribute("xformOp:rotateXYZ").Get(1) is not None
    assert np.abs(Evaluator(ik).evaluate([1.0]).world[0, :, 3, :3] - before).max() < 1e-5
    for control, op_name in ops.items():
        if control.startswith("fk_"):
            prims[control].GetAttribute(f"xformOp:{op_name[0].lower()}{op_name[1:]}").Set(Gf.Vec3f(0, 0, 0), 1.0)
    ik.GetRootLayer().Save()
    run_ok(cli, "match", tmp_path / "ik.usda", "--part", "arm_L", "--to", "fk", "--time", "1", "-o",
           tmp_path / "fk.usda")
    back = Usd.Stage.Open(str(tmp_path / "fk.usda"))
    forearm = next(p for p in back.Traverse() if p.GetName() == "fk_forearm_L")
    assert Gf.Vec3f(forearm.GetAttribute("xformOp:rotateXZY").Get(1)) != Gf.Vec3f(0, 0, 0)
    assert np.abs(Evaluator(back).evaluate([1.0]).world[0, :, 3, :3] - before).max() < 1e-5


def test_a_pose_in_another_rotation_order_applies(default_rigs, tmp_path, cli):
    """A pose that stores a shoulder rotation in an order the rig no longer uses (a pose
    saved before the shoulder's order became XYZ) applies through the control's own op."""
    rig = default_rigs["biped"] / "rig.usda"
    value = (30.0, -20.0, 60.0)
    source = _shot_with_ops(tmp_path / "a.usda", rig, {}, {}, 1.0)
    stage = Usd.Stage.Open(str(source))
    shoulder = next(p for p in stage.Traverse() if p.GetName() == "fk_upperarm_L")
    shoulder.GetAttribute("xformOp:rotateXYZ").Set(Gf.Vec3f(*value), 1.0)
    stage.GetRootLayer().Save()
    run_ok(cli, "pose", "save", source, "--time", "1", "-o", tmp_path / "p.usda")
    layer = Sdf.Layer.FindOrOpen(str(tmp_path / "p.usda"))
    spec = layer.GetPrimAtPath(shoulder.GetPath())
    old = Sdf.AttributeSpec(spec, "xformOp:rotateYZX", Sdf.ValueTypeNames.Float3)
    old.default = Gf.Vec3f(*convert_rotation("xformOp:rotateXYZ", value, "xformOp:rotateYZX"))
    spec.RemoveProperty(spec.properties["xformOp:rotateXYZ"])
    layer.Save()
    target = _shot_with_ops(tmp_path / "b.usda", rig, {}, {}, 1.0)
    result = run_ok(cli, "pose", "apply", tmp_path / "p.usda", "--to", target, "--time", "1", "-o",
                    tmp_path / "o.usda")
    assert "fk_upperarm_L" not in result.err  # not reported missing
    a = Evaluator(Usd.Stage.Open(str(source))).evaluate([1.0]).world[0]
    b = Evaluator(Usd.Stage.Open(str(tmp_path / "o.usda"))).evaluate([1.0]).world[0]
    assert np.abs(a - b).max() < 1e-6
