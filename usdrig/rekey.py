"""Control values that keep joints where they were, keyed into a copy of a shot: what
`usdrig switch` and `usdrig match` share.

Both commands change something that moves joints (a space weight, a limb's ikFk) and must
find new values for some control channels so that the joints keep their world pose at
each time asked for. The evaluator is the ground truth: a Probe (solve/probe.py) evaluates
trial values of those channels at one time in one compiled pass. A closed form gives the
first answer (the control's local transform from the world it should have); a least-squares
refinement over the same channels (scipy's trust-region reflective method, the Jacobian by
finite differences taken in one batch) corrects what a closed form cannot know (spline
curves, girth on the half-float grid, what the rig does that the closed form does not
model). A plain damped Gauss-Newton crawled along the tail's narrow valleys (300
iterations where the trust region took 40). The answers are keyed into a copy of the shot's
root layer (shot.ShotCopy), and what is left over is measured on the written values.
"""
from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from pxr import Gf, Usd, UsdGeom

from . import schema
from .errors import UsdrigError
from .rotations import rotation_kind
from .shot import ShotCopy, rotate_axes, rotate_op, typed_value
from .solve import mathx
from .solve.probe import Probe

TOLERANCE = 1e-4  # metres: what is left above this is reported, never left silently
ORDERS = {"XYZ": (0, 1, 2), "XZY": (0, 2, 1), "YXZ": (1, 0, 2), "YZX": (1, 2, 0), "ZXY": (2, 0, 1), "ZYX": (2, 1, 0)}
SINGLE_AXES = {"X": 0, "Y": 1, "Z": 2}
ROTATE_STEP = 1e-4  # degrees: finite-difference steps of the solver's channels
ATTRIBUTE_STEP = 1e-4  # % or degrees (a length, a toe lift)
TRANSLATE_STEP = 1e-6  # times the character's size


def euler(rot: np.ndarray, order: str) -> np.ndarray:
    """Euler angles (degrees, indexed x, y, z) of a row-vector rotation for a USD rotate order."""
    i, j, k = ORDERS[order]
    # rot = R_i(ai) R_j(aj) R_k(ak): in column form rot^T = R_k^T R_j^T R_i^T, a standard
    # decomposition of the column matrix M = rot^T = Rk(ak) Rj(aj) Ri(ai) in extrinsic order i, j, k.
    m = rot.T
    parity = 1.0 if (i, j, k) in ((0, 1, 2), (1, 2, 0), (2, 0, 1)) else -1.0
    sj = -parity * m[k, i]
    aj = np.arcsin(np.clip(sj, -1.0, 1.0))
    if abs(sj) < 1.0 - 1e-12:
        ai = np.arctan2(parity * m[k, j], m[k, k])
        ak = np.arctan2(parity * m[j, i], m[i, i])
    else:  # gimbal: put everything in the first angle
        ai = np.arctan2(-parity * m[j, k], m[j, j])
        ak = 0.0
    out = np.zeros(3)
    out[i], out[j], out[k] = np.degrees(ai), np.degrees(aj), np.degrees(ak)
    return out


def euler_near(rot: np.ndarray, order: str, reference) -> np.ndarray:
    """The Euler angles of rot nearest to `reference` (degrees): of the two solutions of a
    three-axis order, each angle wrapped by whole turns toward the reference, the closer
    one, so keys over a range stay continuous instead of jumping by 360 or flipping."""
    i, j, k = ORDERS[order]
    ref = np.asarray(reference, float)
    first = euler(rot, order)
    second = first.copy()
    second[i], second[j], second[k] = first[i] + 180.0, 180.0 - first[j], first[k] + 180.0
    best = None
    for angles in (first, second):
        wrapped = angles + 360.0 * np.round((ref - angles) / 360.0)
        if best is None or np.abs(wrapped - ref).sum() < np.abs(best - ref).sum() - 1e-9:
            best = wrapped
    return best


def _order(op: UsdGeom.XformOp) -> str:
    return op.GetOpType().name.replace("TypeRotate", "")


def translate_op(prim: Usd.Prim) -> UsdGeom.XformOp | None:
    """The control's translate channel: its first translate op, not a pivot."""
    for op in UsdGeom.Xformable(prim).GetOrderedXformOps():
        if op.GetOpType() == UsdGeom.XformOp.TypeTranslate and not op.IsInverseOp() and "pivot" not in op.GetName():
            return op
    return None


def _op_matrix(op: UsdGeom.XformOp, value) -> np.ndarray:
    """The row-vector matrix of an op with a value (pxr's Python API gives only the
    authored value's): translate, scale, rotate (one or three axes), orient, transform."""
    kind = op.GetOpType().name.replace("Type", "")
    out = np.eye(4)
    if kind == "Transform":
        out = np.array(value, float)
    elif kind == "Translate":
        out[3, :3] = value
    elif kind == "Scale":
        out[:3, :3] = np.diag(np.array(value, float))
    elif kind.startswith("Rotate"):
        axes = kind[len("Rotate"):]
        angles = [float(value)] if len(axes) == 1 else [float(value["XYZ".index(a)]) for a in axes]
        rot = np.eye(3)
        for a, angle in zip(axes, angles):  # the first axis applies first (row vectors)
            rot = rot @ mathx.axis_rotation("XYZ".index(a), angle)
        out[:3, :3] = rot
    elif kind == "Orient":  # a fixed orient:axes pair around a world-aligned goal's rotate op
        q = Gf.Quatd(float(value.GetReal()), Gf.Vec3d(value.GetImaginary()))
        out = np.array(Gf.Matrix4d(1.0).SetRotate(q), float)
    else:
        raise UsdrigError(f"{op.GetAttr().GetPath()}: cannot solve for a {kind} op")
    return np.linalg.inv(out) if op.IsInverseOp() else out


def _local(prim: Usd.Prim, time: float, values: dict) -> np.ndarray:
    """The prim's local transform from its ops, with some op attributes' values replaced."""
    local = np.eye(4)
    for op in UsdGeom.Xformable(prim).GetOrderedXformOps():
        value = values.get(op.GetName())
        value = op.Get(time) if value is None else typed_value(op.GetAttr(), value)
        local = _op_matrix(op, value) @ local  # op[0] is outermost: local = op[n-1] ... op[0]
    return local


def channels_for_local(prim: Usd.Prim, local: np.ndarray, time: float, reference: dict) -> dict[str, tuple]:
    """Values of the control's rotate and translate channels that give it `local` (its
    transform in its parent): the rotation from the rotate op (nearest the reference
    angles; a world-aligned goal's rotate op turns inside its fixed orient:axes pair,
    shot.rotate_axes), the translation from the translate op (the outermost op, so added
    last); a control without one of them keeps what it has."""
    out: dict[str, tuple] = {}
    rot = rotate_op(prim)
    axes = rotate_axes(prim)
    rows = axes @ (local[:3, :3] / np.linalg.norm(local[0, :3])) @ axes.T
    if rot is not None:
        order = _order(rot)
        near = reference.get(rot.GetName())
        if near is None:  # a channel the solver does not own: nearest what the shot has there
            near = np.atleast_1d(np.asarray(rot.Get(time) if rot.Get(time) is not None else 0.0, float))
        if order in ORDERS:
            out[rot.GetName()] = tuple(euler_near(rows, order, near))
        elif order in SINGLE_AXES:  # one axis: its share of the rotation (the solver refines)
            axis = SINGLE_AXES[order]
            angles = euler_near(rows, "XYZ" if axis == 0 else "YXZ" if axis == 1 else "ZXY",
                                np.zeros(3) + near[0])
            out[rot.GetName()] = (float(angles[axis]),)
    move = translate_op(prim)
    ops = UsdGeom.Xformable(prim).GetOrderedXformOps()
    if move is not None and ops and ops[0].GetName() == move.GetName():
        inner = _local(prim, time, {**out, move.GetName(): (0.0, 0.0, 0.0)})
        out[move.GetName()] = tuple(local[3, :3] - inner[3, :3])
    return out


def spaces_weighted_by(stage: Usd.Stage, attr: Usd.Attribute) -> list[Usd.Prim]:
    """The Xforms constrained by a UsdrigConstraint whose weights or influence read the
    attribute (a follow switch; the auto-clavicle's autoClavicle, and its ikFk weight)."""
    found = []
    for prim in stage.Traverse():
        if prim.GetTypeName() != "UsdrigConstraint":
            continue
        reads = [t for name in ("usdrig:weightAttrs", "usdrig:influenceAttr")
                 if (rel := prim.GetRelationship(name)) for t in rel.GetTargets()]
        if attr.GetPath() in reads:
            for path in prim.GetRelationship("usdrig:constrained").GetTargets():
                space = stage.GetPrimAtPath(path)
                if space and space not in found:
                    found.append(space)
    return found


def controls_in(space: Usd.Prim) -> list[Usd.Prim]:
    """The controls nearest below an Xform: what moves with it directly (the controls
    below those follow them)."""
    out, stack = [], list(reversed(space.GetChildren()))
    while stack:
        prim = stack.pop()
        if schema.has_api(prim, schema.CONTROL_API):
            out.append(prim)
        else:
            stack.extend(reversed(prim.GetChildren()))
    return out


# --------------------------------------------------------------------------- the solver's channels

@dataclass(frozen=True)
class Channel:
    """One channel the solver sets: a control's op or attribute, and its slots in the rig."""

    prim: Usd.Prim
    attr: Usd.Attribute
    slot: int  # first slot
    size: int
    step: float  # finite-difference step of each component

    @property
    def name(self) -> str:
        return self.attr.GetName()


def channel(probe: Probe, prim: Usd.Prim, name: str, size_scale: float) -> Channel | None:
    """The channel `name` of a control, or None where the rig never reads it."""
    attr = prim.GetAttribute(name)
    found = probe.slots_of(attr) if attr else None
    if found is None:
        return None
    if name.startswith("xformOp:translate"):
        step = TRANSLATE_STEP * size_scale
    else:
        step = ROTATE_STEP if name.startswith("xformOp:rotate") else ATTRIBUTE_STEP
    return Channel(prim, attr, found[0], found[1], step)


def transform_channels(probe: Probe, prim: Usd.Prim, size_scale: float) -> list[Channel]:
    """A control's translate and rotate channels that the rig reads."""
    names = [op.GetName() for op in (translate_op(prim), rotate_op(prim)) if op is not None]
    listed = set(str(c) for c in prim.GetAttribute("usdrig:control:channels").Get() or [])
    rotates = any(rotation_kind(c) is not None for c in listed)  # through whichever op the shot uses
    return [c for n in names if (n in listed or (rotates and rotation_kind(n) is not None))
            and (c := channel(probe, prim, n, size_scale)) is not None]


class Variables:
    """The channels one solve sets, flattened into one vector x (and their slots)."""

    def __init__(self, channels: Sequence[Channel]):
        self.channels = list(channels)
        self.slots = [c.slot + k for c in self.channels for k in range(c.size)]
        self.steps = np.array([c.step for c in self.channels for _ in range(c.size)])

    def values(self, probe: Probe) -> np.ndarray:
        return np.array([probe.value(s) for s in self.slots])

    def of(self, channel: Channel, x: np.ndarray) -> tuple:
        at = sum(c.size for c in self.channels[:self.channels.index(channel)])
        return tuple(float(v) for v in x[at:at + channel.size])

    def vector(self, values: dict[str, tuple], x: np.ndarray) -> np.ndarray:
        """x with the channels named in `values` (by attribute path string) replaced."""
        x = x.copy()
        at = 0
        for c in self.channels:
            new = values.get(str(c.attr.GetPath()))
            if new is not None:
                x[at:at + c.size] = new[:c.size]
            at += c.size
        return x


# --------------------------------------------------------------------------- pose errors

@dataclass
class PoseError:
    """How far joints are from a target pose: each joint's position difference, and for the
    joints in `rotated` the rotation difference (the rows of the unit rotations) times a
    length, so a turned joint weighs like the distance its bone's end moves. Positions of
    the joints below a joint already say how it turned (but for a turn about a bone with
    nothing off its axis, or a joint with nothing below), so a caller names the joints
    whose rotations count: match, those both systems turn, so a joint one side cannot turn
    (a spline's end joint in FK) does not pull the others off their places."""

    joints: np.ndarray  # joint indices
    target: np.ndarray  # (joints of the skeleton, 4, 4) target worlds
    length: float
    rotated: np.ndarray | None = None  # the joints whose rotation counts; None: all of `joints`

    def __call__(self, world: np.ndarray) -> np.ndarray:
        """(K, residuals) for K evaluated poses (K, joints, 4, 4)."""
        turned = self.joints if self.rotated is None else self.rotated
        w, t = world[:, self.joints], self.target[self.joints]
        pos = w[:, :, 3, :3] - t[None, :, 3, :3]
        rot = _rows(world[:, turned]) - _rows(self.target[turned])[None]
        return np.concatenate([pos.reshape(len(w), -1), self.length * rot.reshape(len(w), -1)], axis=1)

    def distances(self, world: np.ndarray) -> np.ndarray:
        """(joints,) how far each joint is from its target (one pose)."""
        return np.linalg.norm(world[self.joints, 3, :3] - self.target[self.joints, 3, :3], axis=-1)

    def angles(self, world: np.ndarray) -> np.ndarray:
        """(joints,) the angle (degrees) between each joint's rotation and its target's."""
        # |R - T| = 2 sqrt(2) sin(angle / 2) (Frobenius): well conditioned at small angles
        diff = np.linalg.norm(_rows(world[self.joints]) - _rows(self.target[self.joints]), axis=(-2, -1))
        return np.degrees(2.0 * np.arcsin(np.clip(diff / math.sqrt(8.0), 0.0, 1.0)))


def _rows(m: np.ndarray) -> np.ndarray:
    rows = m[..., :3, :3]
    return rows / np.linalg.norm(rows[..., 0:1, :], axis=-1, keepdims=True)


def refine(probe: Probe, variables: Variables, x0: np.ndarray, error: PoseError, fixed: dict[int, float] | None = None,
           tolerance: float = 0.0, evaluations: int = 100) -> tuple[np.ndarray, np.ndarray]:
    """x from x0 refined by least squares (scipy's trust-region reflective method) until
    the largest residual is below `tolerance` or no step helps; `fixed` slots keep the
    values given. Returns (x, the residuals there). The Jacobian is taken by forward
    differences, every variable's in one pass; channels that move nothing here (a rooted
    spline's start translation) are left out."""
    fixed = fixed or {}
    slots = variables.slots + list(fixed)
    held = np.array(list(fixed.values()), float)
    m = len(variables.slots)

    def residuals(rows: np.ndarray) -> np.ndarray:
        world, _ = probe.evaluate(slots, np.hstack([rows, np.tile(held, (len(rows), 1))]), controls=False)
        return error(world)

    def jacobian(x: np.ndarray, r: np.ndarray, columns: np.ndarray) -> np.ndarray:
        trial = np.tile(x, (len(columns), 1))
        trial[np.arange(len(columns)), columns] += variables.steps[columns]
        return ((residuals(trial) - r) / variables.steps[columns, None]).T

    x = np.asarray(x0, float)
    r = residuals(x[None])[0]
    if m == 0 or np.abs(r).max() <= tolerance:
        return x, r
    jac = jacobian(x, r, np.arange(m))
    reach = np.linalg.norm(jac, axis=0)
    active = np.flatnonzero(reach > 1e-9 * reach.max()) if reach.max() > 0.0 else np.zeros(0, np.int64)
    if len(active) == 0:
        return x, r
    seen: dict[bytes, np.ndarray] = {x[active].tobytes(): r}

    def full(sub: np.ndarray) -> np.ndarray:
        out = x.copy()
        out[active] = sub
        return out

    def fun(sub: np.ndarray) -> np.ndarray:
        key = sub.tobytes()
        if key not in seen:
            seen.clear()
            seen[key] = residuals(full(sub)[None])[0]
        return seen[key]

    from scipy.optimize import least_squares  # loaded only by the commands that solve

    found = least_squares(fun, x[active], jac=lambda sub: jacobian(full(sub), fun(sub), active), method="trf",
                          x_scale="jac", xtol=1e-15, ftol=1e-15, gtol=1e-15, max_nfev=evaluations)
    best = full(found.x)
    r_best = residuals(best[None])[0]
    return (best, r_best) if r_best @ r_best <= r @ r else (x, r)


# --------------------------------------------------------------------------- times and keys

def times_to_key(time: float | None, frames: tuple[float, float] | None, keys: bool,
                 keyed: Sequence[Usd.Attribute], where: str) -> tuple[list[float], float | None]:
    """(the times to solve at, the time before them to hold the old values at, or None):
    one time, every frame of S:E, or every time any of the `keyed` attributes has a key."""
    chosen = sum(x is not None and x is not False for x in (time, frames, keys or None))
    if chosen > 1:
        raise UsdrigError("give one of --time, --frames and --keys")
    if keys:
        found = sorted({float(t) for attr in keyed for t in attr.GetTimeSamples()})
        if not found:
            raise UsdrigError(f"{where}: no keys to work at (none of its controls is keyed); give --time or --frames")
        return found, None
    if frames is not None:
        start, end = frames
        if not (math.isfinite(start) and math.isfinite(end)) or end < start:
            raise UsdrigError(f"--frames {start:g}:{end:g}: the end comes before the start")
        count = int(math.floor(end - start + 1e-9)) + 1
        if count > 100000:
            raise UsdrigError(f"--frames {start:g}:{end:g}: more than 100000 frames")
        return [start + k for k in range(count)], start - 1.0
    time = 0.0 if time is None else float(time)
    if not math.isfinite(time):
        raise UsdrigError(f"--time {time}: not a finite number")
    return [time], time - 1.0


def parse_frames(text: str) -> tuple[float, float]:
    """'S:E' -> (S, E)."""
    try:
        start, end = (float(v) for v in str(text).split(":"))
    except ValueError:
        raise UsdrigError(f"--frames '{text}': expected START:END, e.g. 1:24") from None
    return start, end


@dataclass
class Keys:
    """New values for control channels at times, keyed into a shot copy."""

    copy: ShotCopy
    values: dict[str, tuple[Usd.Attribute, dict[float, tuple]]] = field(default_factory=dict)

    def add(self, attr: Usd.Attribute, time: float, value) -> None:
        self.values.setdefault(str(attr.GetPath()), (attr, {}))[1][float(time)] = tuple(np.atleast_1d(value))

    def write(self, hold: float | None) -> None:
        """Key every value; at `hold` (the time before the first), the value each channel had
        there, so the shot up to it stays as it was. A channel keyed only in a weaker layer
        gets those keys copied into the root layer first: the root's own samples would
        otherwise hide them all."""
        layer = self.copy.layer
        plans = []
        for attr, samples in self.values.values():
            own = layer.GetAttributeAtPath(attr.GetPath())
            inherited = [] if own is not None and layer.GetNumTimeSamplesForPath(attr.GetPath()) else \
                [(t, attr.Get(t)) for t in attr.GetTimeSamples()]
            held = attr.Get(hold) if hold is not None and hold not in samples else None
            plans.append((attr, samples, inherited, held))
        for attr, samples, inherited, held in plans:
            for t, v in inherited:
                attr.Set(v, Usd.TimeCode(t))
            if held is not None:
                attr.Set(held, Usd.TimeCode(hold))
            for t, v in euler_filtered(attr, sorted(samples.items()), hold):
                attr.Set(typed_value(attr, v), Usd.TimeCode(t))


def euler_filtered(attr: Usd.Attribute, samples: list[tuple[float, tuple]], hold: float | None):
    """A rotate op's keys, each turned into the equivalent angles nearest the key before it
    (the first: nearest the value the shot had just before, or at, its time), so a range of
    keys interpolates along the short way: solved one time at a time, the angles of two
    neighbouring frames may differ by whole turns or be the other of a three-axis order's two
    solutions, and the limb would spin between the keys. Other channels pass unchanged."""
    op = UsdGeom.XformOp(attr) if attr.GetName().startswith("xformOp:") else None
    order = _order(op) if op is not None else ""
    if not samples or (order not in ORDERS and order not in SINGLE_AXES):
        return samples
    start = hold if hold is not None else samples[0][0]
    now = attr.Get(Usd.TimeCode(start))
    reference = np.atleast_1d(np.asarray(now if now is not None else samples[0][1], float))
    out = []
    for t, value in samples:
        if order in ORDERS:
            near = euler_near(_op_matrix(op, value)[:3, :3], order, reference)
        else:
            near = np.asarray(value, float) + 360.0 * np.round((reference - np.asarray(value, float)) / 360.0)
        out.append((t, tuple(float(a) for a in near)))
        reference = near
    return out


def meters_per_unit(stage: Usd.Stage) -> float:
    return float(UsdGeom.GetStageMetersPerUnit(stage))


def size_of(bind_world: np.ndarray) -> float:
    """A character's size in stage units: the diagonal of its bind joints' box."""
    points = bind_world[:, 3, :3]
    return float(np.linalg.norm(points.max(axis=0) - points.min(axis=0))) or 1.0


def residual_warning(where: str, what: str, residuals: Sequence[tuple[float, float]]) -> str | None:
    """One warning line for the (time, metres) residuals above TOLERANCE, or None."""
    above = [(t, r) for t, r in residuals if r > TOLERANCE]
    if not above:
        return None
    worst = max(above, key=lambda tr: tr[1])
    return (f"{where}: {what} leaves joints up to {worst[1]:.3g} m from their pose (above {TOLERANCE:g} m) at "
            f"{len(above)} of {len(residuals)} time(s), worst at time {worst[0]:g}")

