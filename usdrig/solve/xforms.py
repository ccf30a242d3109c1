"""The xformOps of control-rig Xforms, as read from USD (their maths is in frame_controls.op_matrix).

Supports the op types usdrig writes and the common ones a DCC adds: translate (with
suffixes such as 'pivot'), scale, rotateX/Y/Z, the six rotateABC orders, orient and
transform, each possibly inverted ('!invert!'). USD composes xformOpOrder with the first
op outermost, so in row-vector form the local matrix is op[n-1] * ... * op[0].
"""
from __future__ import annotations

from dataclasses import dataclass

from pxr import Usd, UsdGeom

from ..rotations import ROTATIONS, rotation_channel
from . import program as P

_T = UsdGeom.XformOp
SINGLE_AXIS = {_T.TypeRotateX: 0, _T.TypeRotateY: 1, _T.TypeRotateZ: 2}
THREE_AXIS = {_T.TypeRotateXYZ: P.ROTATE_XYZ, _T.TypeRotateXZY: P.ROTATE_XZY, _T.TypeRotateYXZ: P.ROTATE_YXZ,
              _T.TypeRotateYZX: P.ROTATE_YZX, _T.TypeRotateZXY: P.ROTATE_ZXY, _T.TypeRotateZYX: P.ROTATE_ZYX}
# every op type the evaluator composes, as the Program's op kind codes
OP_KINDS = {_T.TypeTranslate: P.TRANSLATE, _T.TypeScale: P.SCALE, _T.TypeOrient: P.ORIENT,
            _T.TypeTransform: P.TRANSFORM, **{kind: P.ROTATE_X + axis for kind, axis in SINGLE_AXIS.items()},
            **THREE_AXIS}


@dataclass
class Op:
    kind: object
    attr: Usd.Attribute
    inverse: bool
    channel: bool  # an animatable channel: identity at rest


@dataclass
class LocalXform:
    """The ops of one prim, with which of them are channels (zero at rest)."""

    path: object
    ops: list[Op]
    resets: bool

    @staticmethod
    def read(prim: Usd.Prim, channels: list[str] | None, file: str) -> LocalXform:
        """channels: the names a control declares (usdrig:control:channels), None for a
        prim that is not a control. A control's rotation channel is whichever rotate op it
        carries (rotation_channel); its other channels go by name; ':driven' ops are the
        channels of driven-key layers and pivots."""
        xformable = UsdGeom.Xformable(prim)
        rotation = rotation_channel(prim, channels, file) if channels is not None else None
        ops = []
        for op in xformable.GetOrderedXformOps():
            name = op.GetName()
            if op.GetOpType() in ROTATIONS and channels is not None:
                is_channel = rotation is not None and name == rotation.GetName() and not op.IsInverseOp()
            else:
                is_channel = name.endswith(":driven") or (channels is not None and name in channels)
            ops.append(Op(op.GetOpType(), op.GetAttr(), op.IsInverseOp(), is_channel))
        return LocalXform(prim.GetPath(), ops, xformable.GetResetXformStack())

    def channel_op(self, kind_prefix: str) -> Op | None:
        """The first translate op ('translate') or rotate op ('rotate') that is a channel."""
        for op in self.ops:
            if op.inverse:
                continue
            if kind_prefix == "translate" and op.kind == _T.TypeTranslate:
                return op
            if kind_prefix == "rotate" and op.kind in ROTATIONS:
                return op
        return None
