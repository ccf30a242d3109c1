"""The xformOps of control-rig Xforms, as read from USD (their maths is in frame_controls.op_matrix).

Supports the op types usdrig writes and the common ones a DCC adds: translate (with
suffixes such as 'pivot'), scale, rotateX/Y/Z, the six rotateABC orders, orient and
transform, each possibly inverted ('!invert!'). USD composes xformOpOrder with the first
op outermost, so in row-vector form the local matrix is op[n-1] * ... * op[0].
"""
from __future__ import annotations

from dataclasses import dataclass

from pxr import Usd, UsdGeom

_T = UsdGeom.XformOp
ROTATE_ORDERS = {
    _T.TypeRotateXYZ: (0, 1, 2), _T.TypeRotateXZY: (0, 2, 1), _T.TypeRotateYXZ: (1, 0, 2),
    _T.TypeRotateYZX: (1, 2, 0), _T.TypeRotateZXY: (2, 0, 1), _T.TypeRotateZYX: (2, 1, 0),
}
SINGLE_AXIS = {_T.TypeRotateX: 0, _T.TypeRotateY: 1, _T.TypeRotateZ: 2}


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
    def read(prim: Usd.Prim, channels: set[str]) -> LocalXform:
        xformable = UsdGeom.Xformable(prim)
        ops = []
        for op in xformable.GetOrderedXformOps():
            name = op.GetName()
            is_channel = name in channels or name.endswith(":driven")
            ops.append(Op(op.GetOpType(), op.GetAttr(), op.IsInverseOp(), is_channel))
        return LocalXform(prim.GetPath(), ops, xformable.GetResetXformStack())

    def channel_op(self, kind_prefix: str) -> Op | None:
        """The first translate op ('translate') or rotate op ('rotate') that is a channel."""
        for op in self.ops:
            if op.inverse:
                continue
            if kind_prefix == "translate" and op.kind == _T.TypeTranslate:
                return op
            if kind_prefix == "rotate" and (op.kind in ROTATE_ORDERS or op.kind in SINGLE_AXIS):
                return op
        return None
