"""Vectorised local transforms of Xformable prims from their xformOps (row vectors).

Supports the op types usdrig writes and the common ones a DCC adds: translate (with
suffixes such as 'pivot'), scale, rotateX/Y/Z, the six rotateABC orders, orient and
transform, each possibly inverted ('!invert!'). USD composes xformOpOrder with the first
op outermost, so in row-vector form the local matrix is op[n-1] * ... * op[0].
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from pxr import Usd, UsdGeom

from ..errors import UsdrigError
from . import mathx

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
    added: np.ndarray | None = field(default=None)  # driven-key offsets, per time

    def track(self, cache):
        defaults = {_T.TypeScale: (1.0, 1.0, 1.0), _T.TypeTransform: np.eye(4), _T.TypeOrient: (0, 0, 0, 1.0)}
        return cache.track(self.attr, defaults.get(self.kind, 0.0 if self.kind in SINGLE_AXIS else (0.0, 0.0, 0.0)))

    def value(self, times: np.ndarray, cache) -> np.ndarray:
        v = self.track(cache).at(times)
        return v if self.added is None else v + self.added


def op_matrix(kind, value: np.ndarray) -> np.ndarray:
    n = value.shape[0]
    if kind == _T.TypeTranslate:
        return mathx.to4(np.broadcast_to(np.eye(3), (n, 3, 3)), value)
    if kind == _T.TypeScale:
        m = np.zeros((n, 4, 4))
        m[:, 0, 0], m[:, 1, 1], m[:, 2, 2], m[:, 3, 3] = value[:, 0], value[:, 1], value[:, 2], 1.0
        return m
    if kind in SINGLE_AXIS:
        return mathx.to4(mathx.axis_rotation(SINGLE_AXIS[kind], value))
    if kind in ROTATE_ORDERS:
        rot = None
        for axis in ROTATE_ORDERS[kind]:
            r = mathx.axis_rotation(axis, value[:, axis])
            rot = r if rot is None else rot @ r
        return mathx.to4(rot)
    if kind == _T.TypeOrient:
        return mathx.to4(mathx.rows_from_quat(value))
    if kind == _T.TypeTransform:
        return value
    raise UsdrigError(f"unsupported xformOp type {kind}")


@dataclass
class LocalXform:
    """The ops of one prim, with which of them are channels (zero at rest)."""

    path: object
    ops: list[Op]
    resets: bool
    cached: tuple | None = None  # ((cache version, added stamp), local (1, 4, 4)) while constant
    added_stamp: int = 0  # bumped whenever driven-key additions are recomputed
    _constant: bool = False
    _constant_version: int = -1

    @staticmethod
    def read(prim: Usd.Prim, channels: set[str]) -> "LocalXform":
        xformable = UsdGeom.Xformable(prim)
        ops = []
        for op in xformable.GetOrderedXformOps():
            name = op.GetName()
            is_channel = name in channels or name.endswith(":driven")
            ops.append(Op(op.GetOpType(), op.GetAttr(), op.IsInverseOp(), is_channel))
        return LocalXform(prim.GetPath(), ops, xformable.GetResetXformStack())

    def is_constant(self, cache) -> bool:
        """No op is animated (checked once per change of the stage) and driven additions, if
        any, are the same for every time."""
        if self._constant_version != cache.version:
            self._constant = not any(op.track(cache).animated for op in self.ops)
            self._constant_version = cache.version
        return self._constant and all(op.added is None or op.added.shape[0] == 1 for op in self.ops)

    def matrices(self, times: np.ndarray, cache, rest: bool = False) -> np.ndarray:
        """Local transforms at times (rest: channels at identity): (T, 4, 4), or (1, 4, 4)
        when the same for every time."""
        constant = self.is_constant(cache)
        stamp = (cache.version, self.added_stamp)
        if constant and not rest and self.cached is not None and self.cached[0] == stamp:
            return self.cached[1]
        count = 1 if constant else len(times)
        pick = times[:1] if constant else times
        local = np.broadcast_to(np.eye(4), (count, 4, 4)).copy()
        for op in self.ops:  # op[0] is outermost: local = op[k] * ... * op[0]
            if rest and op.channel:
                continue
            value = op.value(pick, cache) if not rest else op.track(cache).at(pick)
            if op.kind != _T.TypeTransform and not np.any(value != (1.0 if op.kind == _T.TypeScale else 0.0)):
                continue  # an identity op
            m = op_matrix(op.kind, np.broadcast_to(np.asarray(value, float), (count,) + value.shape[1:]))
            if op.inverse:
                m = np.linalg.inv(m)
            local = m @ local
        if constant and not rest:
            self.cached = (stamp, local)
        return local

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
