"""Space groups blend about their controls: a follow or space weight between 0 and 1 never
flings a control away (through usdrig.Evaluator, as a pipeline sees the rig).

A space group's constraint blends the motions of its targets about the group's own rest
origin; a group resting at the world origin turned a chest pitch into a metre-long swing
of the controls in it (and an orient space moved its control by the same lever). Every
group rests on the control it carries, so: a parent space at weight w puts its control
between where the world and a rigid follow would (the blend of two rigid placements); an
orient space only turns its control, never moves it; at 0 and 1 the control is exactly
where the world or a rigid follow puts it.
"""
from __future__ import annotations

import numpy as np
import pytest
from pxr import Gf, Usd, UsdGeom

import usdrig
from usdrig.rekey import controls_in

TURN = 40.0  # degrees, about the driving control's X
# a space target that is no control, and the control that moves it: the chest joint's
# follow group (the spline's chest control bends the spine), the head joint (the head control)
DRIVERS = {"chest_follow_C": "ctl_chest_C", "head_C": "ctl_head_C"}


def _rows(m: np.ndarray) -> np.ndarray:
    r = m[:3, :3]
    return r / np.linalg.norm(r, axis=1, keepdims=True)


def _angle(a: np.ndarray, b: np.ndarray) -> float:
    """Degrees between two rotations (rows)."""
    c = (np.trace(_rows(a) @ _rows(b).T) - 1.0) / 2.0
    return float(np.degrees(np.arccos(np.clip(c, -1.0, 1.0))))


def _slerp_rows(a: np.ndarray, b: np.ndarray, w: float) -> np.ndarray:
    ra, rb = _rows(a), _rows(b)
    delta = ra.T @ rb
    angle = np.arccos(np.clip((np.trace(delta) - 1.0) / 2.0, -1.0, 1.0))
    if angle < 1e-12:
        return ra
    axis = np.array([delta[1, 2] - delta[2, 1], delta[2, 0] - delta[0, 2], delta[0, 1] - delta[1, 0]])
    axis /= 2.0 * np.sin(angle)
    rot = np.array(Gf.Matrix4d().SetRotate(Gf.Rotation(Gf.Vec3d(*axis), float(np.degrees(angle * w)))))[:3, :3]
    return ra @ rot


def _array(prim: Usd.Prim, name: str, default: list) -> list:
    """An operator's per-target array, or its default where it is not authored."""
    attr = prim.GetAttribute(name)
    value = attr.Get() if attr else None
    return list(value) if value else default


def space_switches(stage: Usd.Stage):
    """(constraint prim, weight attribute path, the target it weights, kind) for every
    space or follow attribute (ikFk, which weights the auto-clavicle's IK hand, is match's
    switch, not a space's)."""
    out = []
    for prim in stage.Traverse():
        if prim.GetTypeName() != "UsdrigConstraint" or not prim.GetRelationship("usdrig:weightAttrs"):
            continue
        attrs = prim.GetRelationship("usdrig:weightAttrs").GetTargets()
        targets = prim.GetRelationship("usdrig:targets").GetTargets()
        indices = _array(prim, "usdrig:weightAttrIndices", list(range(len(targets))))
        joints = _array(prim, "usdrig:targetJoints", [""] * len(targets))
        inverted = _array(prim, "usdrig:invertWeights", [False] * len(targets))
        for a, attr in enumerate(attrs):
            followed = [k for k, i in enumerate(indices) if i == a and not inverted[k]]
            if attr.name.endswith("ikFk") or not followed:
                continue
            k = followed[0]
            target = str(joints[k]).rsplit("/", 1)[-1] if joints[k] else targets[k].name
            out.append((prim, attr, target, str(prim.GetAttribute("usdrig:kind").Get())))
    return out


def _weight_attrs(constraint: Usd.Prim):
    return constraint.GetRelationship("usdrig:weightAttrs").GetTargets()


def _set(stage: Usd.Stage, path, value, time=None) -> None:
    stage.GetAttributeAtPath(path).Set(float(value), Usd.TimeCode.Default() if time is None else time)


def _rotate(prim: Usd.Prim, degrees: float) -> None:
    op = next(o for o in UsdGeom.Xformable(prim).GetOrderedXformOps()
              if o.GetOpType().name.startswith("TypeRotate") and o.GetName().count(":") == 1)
    value = degrees if op.GetOpType().name in ("TypeRotateX",) else Gf.Vec3f(float(degrees), 0.0, 0.0)
    op.Set(value)


@pytest.mark.parametrize("plan", ["biped", "quadruped"])
def test_every_space_blends_about_its_control(default_rigs, plan):
    """Each follow/space attribute at 0, 0.5 and 1 with the followed control turned 40°.
    The space rests on the first control it carries (a knee pole's space on the foot it
    follows), which a parent space at 0.5 puts on the middle of its two rigid placements
    (at 0 and 1), turned half way; its other controls swing about it on an arc (within a tenth of their travel of the middle, never
    farther from where they were than that travel); an orient space's controls only turn."""
    stage = Usd.Stage.Open(str(default_rigs[plan] / "rig.usda"))
    stage.SetEditTarget(stage.GetSessionLayer())
    prims = {p.GetName(): p for p in stage.Traverse()}
    switches = space_switches(stage)
    rest_cache = UsdGeom.XformCache(Usd.TimeCode.Default())  # the layers' own rest placements
    assert len(switches) == (16 if plan == "biped" else 7), [a.name for _, a, _, _ in switches]
    checked = 0
    for constraint, attr, target, kind in switches:
        session = stage.GetSessionLayer()
        session.Clear()
        stage.SetEditTarget(session)
        driver = prims[DRIVERS.get(target, target)]
        _rotate(driver, TURN)
        for other in _weight_attrs(constraint):
            _set(stage, other, 0.0)
        for t, w in enumerate((0.0, 0.5, 1.0)):
            _set(stage, attr, w, float(t))
        evaluator = usdrig.Evaluator(stage)
        poses = evaluator.evaluate([0.0, 1.0, 2.0])
        worlds = poses.control_worlds()
        index = {p: i for i, p in enumerate(evaluator.controls)}
        spaces = [stage.GetPrimAtPath(p) for p in constraint.GetRelationship("usdrig:constrained").GetTargets()]
        moved = [c for s in spaces for c in controls_in(s)]
        assert moved, constraint.GetPath()
        # the space rests on the first control it carries (a knee pole's: on the foot it follows)
        pivot = np.array(rest_cache.GetLocalToWorldTransform(spaces[0]))[3, :3]
        on_control = np.abs(np.array(rest_cache.GetLocalToWorldTransform(moved[0]))[3, :3] - pivot).max() < 1e-9
        followed = prims.get(target)
        on_target = followed is not None and np.abs(
            np.array(rest_cache.GetLocalToWorldTransform(followed))[3, :3] - pivot).max() < 1e-9
        assert on_control or on_target, (plan, spaces[0].GetName())
        for n, c in enumerate(moved):
            x0, xh, x1 = (worlds[k, index[str(c.GetPath())]] for k in range(3))
            where = (plan, attr.name, c.GetName())
            swing = np.linalg.norm(x1[3, :3] - x0[3, :3])
            if kind == "orient":
                assert np.linalg.norm(xh[3, :3] - x0[3, :3]) < 1e-9, where
                assert swing < 1e-9, where
                assert _angle(x0, x1) > 0.5 * TURN, where  # it does follow the turn ...
            else:
                off = np.linalg.norm(xh[3, :3] - 0.5 * (x0[3, :3] + x1[3, :3]))
                # the pivot on the chord's middle; the others on the arc about it (40°: 0.09 of the chord)
                assert off < (1e-9 if n == 0 and on_control else 0.1 * swing + 1e-3), (where, off, swing)
                assert np.linalg.norm(xh[3, :3] - x0[3, :3]) <= swing + 1e-3, where
            assert _angle(xh, _slerp_rows(x0, x1, 0.5)) < 0.5, where  # ... half way at 0.5
            checked += 1
    assert checked >= len(switches)


@pytest.mark.parametrize("plan", ["biped", "quadruped"])
def test_follow_one_is_rigid_and_zero_is_the_world(default_rigs, plan):
    """With the chest control pitched 40°, a parent space that follows the chest (1) moves
    its controls rigidly with the chest joint, and one that follows nothing (0) leaves them
    at rest; an orient space keeps its parent's position either way."""
    stage = Usd.Stage.Open(str(default_rigs[plan] / "rig.usda"))
    stage.SetEditTarget(stage.GetSessionLayer())
    prims = {p.GetName(): p for p in stage.Traverse()}
    _rotate(prims["ctl_chest_C"], TURN)
    evaluator = usdrig.Evaluator(stage)
    rest = usdrig.Evaluator(Usd.Stage.Open(str(default_rigs[plan] / "rig.usda"))).evaluate([0.0])
    poses = evaluator.evaluate([0.0])
    chest = poses.names.index("chest_C")
    motion = np.linalg.inv(rest.joint_worlds()[0, chest]) @ poses.joint_worlds()[0, chest]
    index = {p: i for i, p in enumerate(evaluator.controls)}
    checked = 0
    for constraint, attr, target, kind in space_switches(stage):
        if target != "chest_follow_C" or kind != "parent":
            continue
        for c in controls_in(stage.GetPrimAtPath(constraint.GetRelationship("usdrig:constrained").GetTargets()[0])):
            i = index[str(c.GetPath())]
            stage.GetAttributeAtPath(attr).Set(1.0)
            followed = usdrig.Evaluator(stage).evaluate([0.0]).control_worlds()[0, i]
            stage.GetAttributeAtPath(attr).Set(0.0)
            still = usdrig.Evaluator(stage).evaluate([0.0]).control_worlds()[0, i]
            assert np.abs(followed - rest.control_worlds()[0, i] @ motion).max() < 1e-9, c.GetName()
            assert np.abs(still - rest.control_worlds()[0, i]).max() < 1e-9, c.GetName()
            checked += 1
        stage.GetAttributeAtPath(attr).Clear()
    assert checked >= (2 if plan == "biped" else 0)


@pytest.mark.parametrize("plan", ["biped", "quadruped"])
def test_at_rest_every_control_sits_on_its_rest_and_every_joint_on_its_bind(default_rigs, plan):
    """Evaluated with nothing keyed, every control is where the rig's layers place it
    (UsdGeom's own composition of its ops, constraints aside) and every joint on its bind
    pose: the space groups' rest placements change no rest."""
    stage = Usd.Stage.Open(str(default_rigs[plan] / "rig.usda"))
    evaluator = usdrig.Evaluator(stage)
    poses = evaluator.evaluate([0.0])
    cache = UsdGeom.XformCache(Usd.TimeCode.Default())
    worlds = poses.control_worlds()[0]
    for i, path in enumerate(evaluator.controls):
        authored = np.array(cache.GetLocalToWorldTransform(stage.GetPrimAtPath(path)))
        assert np.abs(worlds[i] - authored).max() < 1e-9, path
    skeleton = next(p for p in stage.Traverse() if p.GetTypeName() == "Skeleton")
    binds = np.array([np.array(m) for m in skeleton.GetAttribute("bindTransforms").Get()])
    assert np.abs(poses.joint_worlds("skeleton")[0] - binds).max() < 1e-6


@pytest.mark.parametrize("plan", ["biped", "quadruped"])
def test_the_spine_middle_follows_hips_and_chest_half_and_half(default_rigs, plan):
    """ctl_spine_mid hangs in a 0.5/0.5 space of the hips and chest controls (as Rigify's
    torso middle): turning the chest 40° (about its pivot mid-spine) or the hips moves it
    half as far as a rigid follow of that control would, and so does a chest moved 10 cm."""
    stage = Usd.Stage.Open(str(default_rigs[plan] / "rig.usda"))
    stage.SetEditTarget(stage.GetSessionLayer())
    prims = {p.GetName(): p for p in stage.Traverse()}
    evaluator = usdrig.Evaluator(stage)
    index = {p.rsplit("/", 1)[-1]: i for i, p in enumerate(evaluator.controls)}
    rest = evaluator.evaluate([0.0]).control_worlds()[0]
    mid = rest[index["ctl_spine_mid_C"], 3, :3]
    for name, move in (("ctl_chest_C", "rotate"), ("ctl_hips_C", "rotate"), ("ctl_chest_C", "translate")):
        stage.GetSessionLayer().Clear()
        if move == "rotate":
            _rotate(prims[name], TURN)
        else:
            op = next(o for o in UsdGeom.Xformable(prims[name]).GetOrderedXformOps() if o.GetName() == "xformOp:translate")
            op.Set(Gf.Vec3d(0.0, 0.0, 0.1))
        worlds = usdrig.Evaluator(stage).evaluate([0.0]).control_worlds()[0]
        motion = np.linalg.inv(rest[index[name]]) @ worlds[index[name]]
        rigid = (np.append(mid, 1.0) @ motion)[:3]  # where following that control alone would put it
        moved = worlds[index["ctl_spine_mid_C"], 3, :3]
        assert np.linalg.norm(rigid - mid) > 0.005, (name, move)  # the motion moves the middle at all
        assert np.linalg.norm(moved - (mid + 0.5 * (rigid - mid))) < 1e-9, (plan, name, move)
