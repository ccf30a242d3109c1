"""Reading attribute values over many times at once.

An attribute's time samples are read once and interpolated with numpy (USD's linear
interpolation, held before the first and after the last sample), so evaluating a
thousand frames costs one read per sample, not one per frame.
"""
from __future__ import annotations

import numpy as np
from pxr import Gf, Usd

from ..errors import UsdrigError


def _as_array(value) -> np.ndarray:
    if isinstance(value, (Gf.Matrix4d, Gf.Matrix4f)):
        return np.array(value, float)
    if isinstance(value, (Gf.Quatf, Gf.Quatd, Gf.Quath)):
        im = value.GetImaginary()
        return np.array([im[0], im[1], im[2], value.GetReal()], float)
    if isinstance(value, bool):
        return np.array(float(value))
    return np.array(value, float)


def sample(attr: Usd.Attribute, times: np.ndarray, default=None) -> np.ndarray:
    """Values of an attribute at times: array (len(times), ...)."""
    samples = attr.GetTimeSamples() if attr else []
    if not samples:
        value = attr.Get() if attr else None
        if value is None:
            if default is None:
                raise UsdrigError(f"{attr.GetPath() if attr else '<attribute>'}: has no value")
            value = default
        try:
            arr = _as_array(value)
        except (TypeError, ValueError):
            raise UsdrigError(f"{attr.GetPath()}: value of type {type(value).__name__} is not numeric") from None
        return np.broadcast_to(arr, (len(times),) + arr.shape).copy()
    try:
        values = np.array([_as_array(attr.Get(t)) for t in samples])
    except (TypeError, ValueError):
        raise UsdrigError(f"{attr.GetPath()}: time samples are not numeric") from None
    if not np.all(np.isfinite(values)):
        raise UsdrigError(f"{attr.GetPath()}: time samples are not finite")
    st = np.array(samples, float)
    flat = values.reshape(len(st), -1)
    out = np.empty((len(times), flat.shape[1]))
    for k in range(flat.shape[1]):
        out[:, k] = np.interp(times, st, flat[:, k])
    return out.reshape((len(times),) + values.shape[1:])
