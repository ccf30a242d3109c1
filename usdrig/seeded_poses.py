"""Seeded random poses of a whole rig, solved in one batch: what validate's behaviour rules judge.

The behaviour rules (behaviour.py) ask what a rig does when animated, not how it is built,
so they need many poses. Building an evaluator per pose, or evaluating pose by pose, would
cost the whole rig each time; instead every pose is keyed at its own time in one anonymous
layer that the session layer sublayers while the poses are solved (the strongest place, so
a shot's own animation of those channels does not show; the session layer's own content is
never touched), and the evaluator, which batches frames, solves them all in one call.
Every other animated input (an operator attribute, an offset a shot animates) is held at
its time-0 value.

Poses come in kinds (KINDS, cycling over POSES frames): 'ik' and 'fk' put every IK/FK and
spline switch fully one way and give mirror partners equal values (centre controls
mirror-symmetric values), 'blend' mixes the switches, and those three keep every input
that may change a bone's length or an IK goal (stretch, lock, FK length, spring:
RIGID_INPUTS) at 0; 'free' draws everything. After them come the twist sweeps: for each
twist distribution, the FK control of its axis joint turned about that joint's own +Y from
-179 to 179 degrees (TWIST_ANGLES), the rest of the rig at rest in FK.

The values come from numpy's generator seeded with SEED and drawn in stage order, so the
same rig gives the same poses (and validate the same findings) on every run.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from pxr import Gf, Sdf, Usd, UsdGeom

from . import schema
from .errors import UsdrigError
from .rotations import convert_rotation, rotation_channel, rotation_kind, rotation_size, rotation_value

SEED = 13
POSES = 36
KINDS = ("ik", "fk", "ik", "blend", "ik", "free")  # half the poses IK: reach needs goals in reach
SYMMETRIC = ("ik", "fk")  # mirror partners equal, centre controls mirror-symmetric
RIGID = ("ik", "fk", "blend")  # RIGID_INPUTS at 0
TWIST_ANGLES = np.linspace(-179.0, 179.0, 72)  # degrees, about 5 apart
ROTATE_RANGE = 45.0  # degrees, each rotation component
TRANSLATE_RANGE = 0.12  # of the character's height, each translation component
SCALE_RANGE = (0.8, 1.25)  # a scale channel's uniform factor
ATTRIBUTE_RANGE = 90.0  # an attribute with a range beyond 0..1 or -1..1: at most this far from rest
AMPLITUDE = {"ik": 0.3}  # IK poses stay nearer rest, so that many goals are in reach
SOFTNESS_RANGE = (0.0, 20.0)  # % of the reach (the schema's 0..100, the useful end)
RIGID_INPUTS = ("stretch", "lock", "length", "spring")  # operator inputs that change lengths or goals
SWITCH_TYPES = ("UsdrigTwoBoneIk", "UsdrigSplineIk", "UsdrigFkDriver")  # their influence is an IK/FK switch


@dataclass
class Channel:
    """One animatable value of a control: an xformOp's attribute or a custom attribute."""

    attr: Usd.Attribute
    kind: str  # 'rotate' | 'translate' | 'scale' | 'attr'
    size: int
    rest: np.ndarray  # (size,): the value at rest (identity ops; an attribute's time-0 value)
    role: str = "free"  # attributes: 'switch' | 'rigid' | 'softness' | 'free'
    low: float = -1.0
    high: float = 1.0
    flips: bool = False  # a centre attribute whose meaning flips in a mirror (customData mirrorSign -1)


@dataclass
class Control:
    prim: Usd.Prim
    side: str  # 'L' | 'R' | 'C'
    partner: str | None  # the mirror partner's name
    channels: list[Channel]


@dataclass
class Sweep:
    """A twist distribution's test: its axis joint twisted through TWIST_ANGLES by a control."""

    op: Usd.Prim
    axis: int  # the lower of source and reference: the joint that twists
    upper: int  # the other one: the twist is measured against it
    joints: list[int]  # the twist joints
    control: Usd.Prim
    frames: slice  # its frames in the batch (shared with the other sweeps of its round)
    angles: np.ndarray
    measured: set = field(default_factory=set)  # the joints whose turn the sweep measures


@dataclass
class Batch:
    """The solved poses: frame f is at times[f], of kind kinds[f] (or 'twist')."""

    rig: object  # solve.rigdata.RigData
    times: np.ndarray
    kinds: list[str]
    world: np.ndarray  # (T, joints, 4, 4) skeleton space
    xforms: dict  # control-rig Xform path -> (T, 4, 4), for the paths asked for
    rest: dict  # the same paths -> (4, 4) rest world
    values: dict[Sdf.Path, np.ndarray]  # attribute path -> (T, size): what the poses gave it
    sweeps: list[Sweep]
    height: float  # of the skeleton at bind: scales tolerances and translations
    stage: Usd.Stage = field(repr=False, default=None)

    def frames(self, kinds) -> np.ndarray:
        return np.array([k in kinds for k in self.kinds])

    def input(self, op: Usd.Prim, name: str, default: float) -> np.ndarray:
        """(T,) values of an operator's float input at every frame, as the evaluator reads
        it (solve/operators.input_slot): its driving attribute (posed, or held at its
        time-0 value), else its own value, else the default."""
        rel = op.GetRelationship(f"usdrig:{name}Attr")
        targets = rel.GetForwardedTargets() if rel else []
        if targets:
            if targets[0] in self.values:
                return self.values[targets[0]][:, 0]
            owner = self.stage.GetPrimAtPath(targets[0].GetPrimPath())
            attr = owner.GetAttribute(targets[0].name) if owner and owner.IsActive() else None
            value = attr.Get(0.0) if attr else 0.0
        else:
            attr = op.GetAttribute(f"usdrig:{name}")
            value = attr.Get(0.0) if attr and attr.HasValue() else default
        return np.full(len(self.times), float(value if value is not None else default))


def solve(stage: Usd.Stage, evaluator, controls: list[Usd.Prim], xforms: list[Sdf.Path]) -> Batch:
    """Pose the rig (the module doc), evaluate every pose in one call and restore the
    session layer. xforms: control-rig Xforms whose worlds the rules need."""
    rig = evaluator.rig
    bind = rig.bind_world[:, 3, :3]
    height = float(np.ptp(bind, axis=0).max()) or 1.0
    posable = [c for c in _controls(stage, evaluator, controls)]
    kinds = [KINDS[k % len(KINDS)] for k in range(POSES)]
    values = _random_values(posable, kinds, height)
    sweeps = _sweeps(stage, evaluator, posable)
    kinds += ["twist"] * max((s.frames.stop - POSES for s in sweeps), default=0)
    count = len(kinds)
    values = {path: _extend(v, count) for path, v in values.items()}
    _sweep_values(stage, evaluator, posable, sweeps, values, POSES)
    times = np.arange(1, count + 1, dtype=float)
    layer = _poses_layer(evaluator, posable, values, times)
    session = stage.GetSessionLayer()
    session.subLayerPaths.insert(0, layer.identifier)
    try:
        paths = tuple(p for p in xforms if p in evaluator.index)
        solved = evaluator.evaluate(times, controls=paths, finite=False)
    finally:
        del session.subLayerPaths[list(session.subLayerPaths).index(layer.identifier)]
    return Batch(rig, times, kinds, solved.world, dict(solved.controls), {p: evaluator.rest_world(p) for p in paths},
                 values, sweeps, height, stage)


# --------------------------------------------------------------------------- what to pose

def _controls(stage, evaluator, prims) -> list[Control]:
    """The controls the evaluator reads, with their channels, in stage order."""
    roles = _input_roles(stage, evaluator.rig)
    out = []
    for prim in prims:
        if prim.GetPath() not in evaluator.index:
            continue
        declared = [str(c) for c in prim.GetAttribute(schema.CONTROL_CHANNELS).Get() or []]
        try:
            rotate = rotation_channel(prim, declared, "")
        except UsdrigError:
            continue  # reported by control.rotation-order
        channels, seen = [], set()
        for op in UsdGeom.Xformable(prim).GetOrderedXformOps():
            attr = op.GetAttr()
            if op.IsInverseOp() or attr.GetName() in seen:
                continue
            if rotate is not None and op.GetName() == rotate.GetName():
                kind = "rotate"
            elif op.GetName() in declared and op.GetOpType() == UsdGeom.XformOp.TypeTranslate:
                kind = "translate"
            elif op.GetName() in declared and op.GetOpType() == UsdGeom.XformOp.TypeScale:
                kind = "scale"
            else:
                continue
            seen.add(attr.GetName())
            size = rotation_size(op.GetName()) if kind == "rotate" else 3
            rest = np.ones(3) if kind == "scale" else _identity_value(op.GetName()) if kind == "rotate" \
                else np.zeros(3)
            channels.append(Channel(attr, kind, size, rest))
        for name in declared:
            attr = prim.GetAttribute(name)
            if not name.startswith(schema.ATTR_NAMESPACE) or not attr or attr.GetTypeName() not in (
                    Sdf.ValueTypeNames.Float, Sdf.ValueTypeNames.Double):
                continue
            channels.append(_attribute(attr, roles.get(attr.GetPath(), "free")))
        side = str(prim.GetAttribute(schema.CONTROL_SIDE).Get() or "C")
        rel = prim.GetRelationship(schema.CONTROL_MIRROR)
        targets = rel.GetTargets() if rel else []
        partner = targets[0].name if targets else None
        out.append(Control(prim, side, partner, channels))
    return out


def _attribute(attr: Usd.Attribute, role: str) -> Channel:
    value = attr.Get(0.0)
    rest = np.array([float(value) if value is not None else 0.0])
    low, high = attr.GetHardLimits().GetMinimum(), attr.GetHardLimits().GetMaximum()
    if not (np.isfinite(low) and np.isfinite(high) and low < high):
        low, high = rest[0] - 1.0, rest[0] + 1.0
    if role == "softness":
        low, high = SOFTNESS_RANGE
    flips = attr.GetCustomDataByKey(schema.MIRROR_SIGN) == -1
    return Channel(attr, "attr", 1, rest, role, float(low), float(high), flips)


def _input_roles(stage, rig) -> dict[Sdf.Path, str]:
    """What each attribute that drives an operator input is, by the strongest use:
    'rigid' (RIGID_INPUTS), 'switch' (a joint operator's influence: ikFk), 'softness'."""
    rank = {"softness": 1, "switch": 2, "rigid": 3}
    roles: dict[Sdf.Path, str] = {}
    for data in rig.operators:
        for name, role in [(n, "rigid") for n in RIGID_INPUTS] + [("softness", "softness"), ("influence", "switch")]:
            if role == "switch" and data.type_name not in SWITCH_TYPES:
                continue
            rel = data.prim.GetRelationship(f"usdrig:{name}Attr")
            for target in rel.GetForwardedTargets() if rel else []:
                if rank[role] > rank.get(roles.get(target), 0):
                    roles[target] = role
    return roles


def _identity_value(name: str) -> np.ndarray:
    return np.array([0.0, 0.0, 0.0, 1.0]) if rotation_kind(name) == "orient" else np.zeros(rotation_size(name))


# --------------------------------------------------------------------------- values

def _random_values(controls: list[Control], kinds: list[str], height: float) -> dict[Sdf.Path, np.ndarray]:
    """(poses, size) per channel. Three uniform numbers are drawn for every channel of
    every pose (stage order, whatever the kind), so a value depends only on the seed and
    its place in the rig."""
    channels = [ch for c in controls for ch in c.channels]
    draws = np.random.default_rng(SEED).uniform(-1.0, 1.0, (len(kinds), len(channels), 3))
    kinds_ = np.array(kinds)
    amplitude = np.array([AMPLITUDE.get(k, 1.0) for k in kinds])[:, None]
    out = {ch.attr.GetPath(): _draw(ch, draws[:, i], kinds_, amplitude, height) for i, ch in enumerate(channels)}
    by_name = {c.prim.GetName(): c for c in controls}
    symmetric = np.isin(kinds_, SYMMETRIC)
    for control in controls:
        partner = by_name.get(control.partner) if control.side == "R" else None
        if partner is not None and partner.side == "L":
            _copy_partner(control, partner, out, symmetric)
        elif control.side not in ("L", "R"):
            for ch in control.channels:
                out[ch.attr.GetPath()][symmetric] = _symmetric(ch, out[ch.attr.GetPath()][symmetric])
    return out


def _draw(ch: Channel, u: np.ndarray, kinds: np.ndarray, amplitude: np.ndarray, height: float) -> np.ndarray:
    """(poses, size) values of a channel from (poses, 3) uniform numbers in [-1, 1]."""
    if ch.kind == "translate":
        return u * amplitude * TRANSLATE_RANGE * height
    if ch.kind == "scale":
        lo, hi = SCALE_RANGE
        return np.repeat(lo + (u[:, :1] + 1.0) / 2.0 * (hi - lo), 3, axis=1)
    if ch.kind == "rotate":
        angles = u * amplitude * ROTATE_RANGE
        if ch.size == 4:
            return np.array([convert_rotation("xformOp:rotateXYZ", a, ch.attr.GetName()) for a in angles])
        return angles[:, :ch.size]
    if ch.high - ch.low > 2.0:  # degrees (foot roll, finger curls): about rest, within ATTRIBUTE_RANGE
        low = np.maximum(ch.low, ch.rest[0] - amplitude * ATTRIBUTE_RANGE)
        high = np.minimum(ch.high, ch.rest[0] + amplitude * ATTRIBUTE_RANGE)
    else:  # blend weights: their whole range
        low, high = ch.low, ch.high
    value = low + (u[:, :1] + 1.0) / 2.0 * (high - low)
    if ch.role == "switch":
        value[kinds == "ik"], value[kinds == "fk"] = 1.0, 0.0
    if ch.role == "rigid":
        value[np.isin(kinds, RIGID)] = 0.0
    return value


def _symmetric(ch: Channel, value: np.ndarray) -> np.ndarray:
    """(poses, size) values of a centre control made mirror-symmetric: no translation
    along X, a rotation about X only, and rest for an attribute that flips in a mirror."""
    if ch.kind == "translate":
        return value * np.array([0.0, 1.0, 1.0])
    if ch.kind == "rotate":
        name = ch.attr.GetName()
        kind = rotation_kind(name)
        if kind == "orient":
            xs = [convert_rotation(name, v, "xformOp:rotateXYZ")[0] for v in value]
            return np.array([convert_rotation("xformOp:rotateX", (x,), name) for x in xs]).reshape(value.shape)
        if len(kind) == 1:
            return value if kind == "X" else np.zeros_like(value)
        return value * np.array([1.0, 0.0, 0.0])
    if ch.kind == "attr" and ch.flips:
        return np.broadcast_to(ch.rest, value.shape).copy()
    return value


def _copy_partner(control: Control, partner: Control, out, rows: np.ndarray) -> None:
    """A right control takes its left partner's values in the rows given (equal values
    mirror: the right offsets hold the reflection), channel by channel, a rotation through
    its own op."""
    theirs = {ch.attr.GetName() if ch.kind != "rotate" else "rotate": ch for ch in partner.channels}
    for ch in control.channels:
        other = theirs.get(ch.attr.GetName() if ch.kind != "rotate" else "rotate")
        if other is None or other.size != ch.size and ch.kind != "rotate":
            continue
        value = out[other.attr.GetPath()][rows]
        if ch.kind == "rotate" and other.attr.GetName() != ch.attr.GetName():
            value = np.array([convert_rotation(other.attr.GetName(), v, ch.attr.GetName()) for v in value])
        out[ch.attr.GetPath()][rows] = value.reshape(len(value), ch.size)


def _extend(values: np.ndarray, count: int) -> np.ndarray:
    """Random poses followed by rest rows for the sweep frames (filled in later)."""
    out = np.empty((count, values.shape[1]))
    out[:len(values)] = values
    return out


# --------------------------------------------------------------------------- twist sweeps

def _sweeps(stage, evaluator, controls: list[Control]) -> list[Sweep]:
    """One sweep per twist distribution whose axis joint an FK control turns."""
    rig = evaluator.rig
    posable = {c.prim.GetPath(): c for c in controls}
    drives = {}  # joint -> the control of its FK driver with rotate channels
    for data in rig.operators:
        if data.type_name != "UsdrigFkDriver" or not data.joints:
            continue
        rel = data.prim.GetRelationship("usdrig:control")
        targets = rel.GetForwardedTargets() if rel else []
        channels = str(data.prim.GetAttribute("usdrig:channels").Get() or "rotate")
        if targets and targets[0] in posable and channels == "rotate":
            drives.setdefault(data.joints[0], posable[targets[0]])
    out = []
    for data in rig.operators:
        if data.type_name != "UsdrigTwistDistribution":
            continue
        prim = data.prim
        try:
            source, reference = (rig.joint_index(str(prim.GetAttribute(n).Get()), prim)
                                 for n in ("usdrig:source", "usdrig:reference"))
        except UsdrigError:
            continue
        axis, upper = (source, reference) if _below(rig.parents, source, reference) else (reference, source)
        control = drives.get(axis)
        if control is None or not any(ch.kind == "rotate" for ch in control.channels):
            continue
        joints = [rig.joint_index(str(t), prim) for t in prim.GetAttribute("usdrig:joints").Get() or []]
        out.append(Sweep(prim, axis, upper, joints, control.prim, slice(0), TWIST_ANGLES))
    _rounds(out, rig.parents)
    return out


def _rounds(sweeps: list[Sweep], parents) -> None:
    """Give each sweep its frames. Sweeps share frames (a round) unless one turns a joint
    that another measures: a joint on the way from its upper joint down to its axis or
    twist joints (a control turned above both ends of a measure moves them together, one
    turned below neither moves them at all). The biped's six twist distributions, or a
    rig with sixty arms, take one round: the sweep frames do not grow with the rig."""
    rounds: list[list[Sweep]] = []
    for sweep in sweeps:
        measured = set()
        for j in [sweep.axis] + sweep.joints:
            while j >= 0 and j != sweep.upper:
                measured.add(j)
                j = parents[j]
        sweep.measured = measured
        for members in rounds:
            if all(s.axis not in measured and sweep.axis not in s.measured and s.control != sweep.control
                   for s in members):
                members.append(sweep)
                break
        else:
            rounds.append([sweep])
    for k, members in enumerate(rounds):
        for sweep in members:
            sweep.frames = slice(POSES + k * len(TWIST_ANGLES), POSES + (k + 1) * len(TWIST_ANGLES))


def _below(parents, joint: int, other: int) -> bool:
    k = parents[joint]
    while k >= 0 and k != other:
        k = parents[k]
    return k == other


def _sweep_values(stage, evaluator, controls, sweeps, values, first: int) -> None:
    """Sweep frames: every channel at rest, switches at FK (0), and the swept control's
    rotation a turn about its axis joint's +Y."""
    for control in controls:
        for ch in control.channels:
            rest = ch.rest if not (ch.kind == "attr" and ch.role in ("switch", "rigid")) else np.zeros(1)
            values[ch.attr.GetPath()][first:] = rest
    by_path = {c.prim.GetPath(): c for c in controls}
    for sweep in sweeps:
        ch = next(ch for ch in by_path[sweep.control.GetPath()].channels if ch.kind == "rotate")
        axis = _twist_axis(evaluator, sweep.control, ch, sweep.axis)
        name = ch.attr.GetName()
        kind = rotation_kind(name)
        if abs(axis[1]) > 1.0 - 1e-12 and kind != "orient" and "Y" in kind:  # the op's own Y: no conversion
            turn = np.zeros((len(sweep.angles), ch.size))
            turn[:, kind.index("Y") if len(kind) == 1 else 1] = sweep.angles * np.sign(axis[1])
            values[ch.attr.GetPath()][sweep.frames] = turn
            continue
        rows = [Gf.Matrix3d(Gf.Rotation(Gf.Vec3d(*map(float, axis)), float(a))) for a in sweep.angles]
        values[ch.attr.GetPath()][sweep.frames] = [rotation_value(name, np.array(r)) for r in rows]


def _twist_axis(evaluator, control: Usd.Prim, ch: Channel, joint: int) -> np.ndarray:
    """The joint's +Y in the frame the control's rotate op turns in. An FK driver gives the
    joint J0 inverse(C0) C, with C = post * R * pre * P (the ops after the rotate op, the op,
    those before it, the parent): R turns the joint about the axis y * J0 * inverse(pre P),
    and pre P = inverse(post) * C0."""
    ops = UsdGeom.Xformable(control).GetOrderedXformOps()
    k = next(i for i, op in enumerate(ops) if op.GetAttr().GetPath() == ch.attr.GetPath() and not op.IsInverseOp())
    post = np.eye(4)
    for op in ops[k + 1:]:  # row vectors: the last op applies first
        post = np.array(op.GetOpTransform(Usd.TimeCode.Default()), float) @ post
    frame = np.linalg.inv(post) @ evaluator.rest_world(control.GetPath())
    rows = evaluator.rig.bind_world[joint, :3, :3] @ np.linalg.inv(frame[:3, :3])
    return rows[1] / np.linalg.norm(rows[1])


# --------------------------------------------------------------------------- authoring

def _poses_layer(evaluator, controls: list[Control], values, times: np.ndarray) -> Sdf.Layer:
    """An anonymous layer keying every channel (a sample at both ends of each run of equal
    values, so linear interpolation holds it in between) and holding every other animated
    input the evaluator reads at its time-0 value. It is written as text and parsed once:
    thousands of samples cost one parse, not one Sdf call each (the 1,000-joint rig has
    about 90,000)."""
    tree: dict = {}
    for control in controls:
        node = tree
        for name in control.prim.GetPath().pathString.strip("/").split("/"):
            node = node.setdefault(name, {})
        node[None] = [f"{ch.attr.GetTypeName()} {ch.attr.GetName()}.timeSamples = "
                      f"{{{_samples(ch, values[ch.attr.GetPath()], times)}}}" for ch in control.channels]
    layer = Sdf.Layer.CreateAnonymous("usdrig_seeded_poses.usda")
    layer.ImportFromString("#usda 1.0\n" + "".join(_overs(name, node) for name, node in tree.items() if name))
    posed = set(values)
    for attr, _, _ in evaluator.slots.entries:
        if attr is None or attr.GetPath() in posed or not attr.ValueMightBeTimeVarying():
            continue
        value = attr.Get(0.0)
        if value is not None:
            spec = Sdf.CreatePrimInLayer(layer, attr.GetPrim().GetPath())
            attr_spec = spec.attributes.get(attr.GetName()) or Sdf.AttributeSpec(spec, attr.GetName(),
                                                                                 attr.GetTypeName())
            attr_spec.default = value
    return layer


def _overs(name: str, node: dict) -> str:
    inner = "".join(line + "\n" for line in node.get(None, []))
    inner += "".join(_overs(child, sub) for child, sub in node.items() if child is not None)
    return f'over "{name}"\n{{\n{inner}}}\n'


def _samples(ch: Channel, values: np.ndarray, times: np.ndarray) -> str:
    change = np.any(values[1:] != values[:-1], axis=1)
    keep = np.zeros(len(values), bool)
    keep[0] = keep[-1] = True
    keep[1:] |= change
    keep[:-1] |= change
    rows = values[keep]
    if ch.kind == "rotate" and ch.size == 4:  # x, y, z, w -> USD's (w, x, y, z)
        rows = rows[:, [3, 0, 1, 2]]
    if ch.size == 1:
        text = [repr(v[0]) for v in rows.tolist()]
    else:
        text = ["(" + ", ".join(map(repr, v)) + ")" for v in rows.tolist()]
    return ", ".join(f"{t!r}: {v}" for t, v in zip(times[keep].tolist(), text))
