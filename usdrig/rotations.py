"""What a control rotates through, and one rotation as the value of any rotate op.

A control's rotation channel is whichever single rotate op it carries (a shot may change
its rotation order through xformOpOrder); the evaluator, `pose` and `match` find it by
one rule (rotation_channel) and convert values between rotate ops through Gf.Rotation,
composed as USD composes the ops.
"""
from __future__ import annotations

import math

import numpy as np
from pxr import Gf, Usd, UsdGeom

from .errors import UsdrigError

_T = UsdGeom.XformOp
# the op types a control may rotate through
ROTATIONS = {_T.TypeRotateX, _T.TypeRotateY, _T.TypeRotateZ, _T.TypeRotateXYZ, _T.TypeRotateXZY, _T.TypeRotateYXZ,
             _T.TypeRotateYZX, _T.TypeRotateZXY, _T.TypeRotateZYX, _T.TypeOrient}


def _unsuffixed(name: str) -> bool:
    """'xformOp:rotateXZY', not 'xformOp:rotateXYZ:rotateAxis' (a fixed op a DCC adds)."""
    return name.count(":") == 1


def rotation_channel(prim: Usd.Prim, channels, file: str) -> UsdGeom.XformOp | None:
    """The op a control rotates through, whatever its type: its one rotate op without a
    suffix in xformOpOrder (rotateXYZ..rotateZYX, rotateX/Y/Z or orient), so a shot may
    change a control's rotation order. None for a control whose channels (the names the rig
    declared) have no rotation and that carries none. A control that carries two, an
    inverted one, none although it rotates, or one although it does not rotate, is refused:
    its rotation would otherwise be silently ignored, or counted twice."""
    declared = [str(c) for c in channels if str(c).startswith(("xformOp:rotate", "xformOp:orient"))
                and _unsuffixed(str(c))]
    ops = [op for op in UsdGeom.Xformable(prim).GetOrderedXformOps()
           if op.GetOpType() in ROTATIONS and _unsuffixed(op.GetName())]
    where = f"{file}:{prim.GetPath()}"
    if len(ops) > 1:
        names = ", ".join(op.GetName() for op in ops)
        raise UsdrigError(f"{where}: the control carries {len(ops)} rotate ops ({names}) in its xformOpOrder; "
                          f"a control rotates through one")
    if not ops:
        if declared:
            raise UsdrigError(f"{where}: the control rotates ({declared[0]}) but its xformOpOrder has no rotate op")
        return None
    if not declared:
        declared_all = ", ".join(map(str, channels)) or "none"
        raise UsdrigError(f"{where}: the control carries the rotate op {ops[0].GetName()} but does not rotate "
                          f"(its channels: {declared_all})")
    if ops[0].IsInverseOp():
        raise UsdrigError(f"{where}: the control's rotate op {ops[0].GetName()} is inverted ('!invert!')")
    return ops[0]


_AXES = {"X": Gf.Vec3d(1, 0, 0), "Y": Gf.Vec3d(0, 1, 0), "Z": Gf.Vec3d(0, 0, 1)}
_ORDERS = ("XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX")


def rotation_kind(name: str) -> str | None:
    """What an unsuffixed rotate op's name says: its order ('YZX'), its axis ('X') or
    'orient'; None for any other attribute name."""
    if name.count(":") != 1 or not name.startswith("xformOp:"):
        return None
    op = name.split(":")[1]
    if op == "orient":
        return op
    kind = op[len("rotate"):] if op.startswith("rotate") else ""
    return kind if kind in _ORDERS or kind in _AXES else None


def rotation_size(name: str) -> int | None:
    """How many numbers a value of that rotate op holds; None: not a rotate op."""
    kind = rotation_kind(name)
    return None if kind is None else 4 if kind == "orient" else len(kind)


def _rotation(kind: str, value) -> Gf.Rotation:
    """The rotation of a rotate op's value, as USD composes it (row vectors: the order's
    first axis applies first; Gf.Rotation products apply left to right)."""
    if kind == "orient":
        x, y, z, w = map(float, value)
        return Gf.Rotation(Gf.Quatd(w, x, y, z))
    out = Gf.Rotation(Gf.Vec3d(1, 0, 0), 0.0)
    angles = dict(zip("XYZ", map(float, value))) if len(kind) == 3 else {kind: float(value[0])}
    for axis in kind:
        out = out * Gf.Rotation(_AXES[axis], angles[axis])
    return out


def _value(kind: str, rotation: Gf.Rotation) -> tuple:
    """The value of a rotate op of that kind for a rotation. A single-axis op takes the
    rotation's twist about its axis (all of it when the rotation is about that axis)."""
    q = rotation.GetQuat()
    x, y, z = q.GetImaginary()
    if kind == "orient":
        return (x, y, z, q.GetReal())
    if len(kind) == 1:
        twist = math.degrees(2.0 * math.atan2((x, y, z)["XYZ".index(kind)], q.GetReal()))
        return (twist - 360.0 * round(twist / 360.0),)
    # Decompose(a0, a1, a2) gives the angles of R(a2) R(a1) R(a0) (Gf products apply left to right)
    by_axis = dict(zip(kind[::-1], rotation.Decompose(*(_AXES[a] for a in kind[::-1]))))
    return tuple(float(by_axis[a]) for a in "XYZ")


def convert_rotation(from_name: str, value, to_name: str) -> tuple:
    """A rotate op's value as the value of another rotate op, for the same rotation."""
    return _value(rotation_kind(to_name), _rotation(rotation_kind(from_name), value))


def rotation_value(name: str, rows) -> tuple:
    """The value of the rotate op `name` for a rotation given as row-vector matrix rows."""
    m = Gf.Matrix4d(1.0)
    m.SetRotateOnly(Gf.Matrix3d(*(float(v) for v in np.asarray(rows, float).reshape(-1))))
    return _value(rotation_kind(name), m.ExtractRotation())


