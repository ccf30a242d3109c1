"""Reading attribute values over many times at once, with a cache that USD keeps honest.

An attribute's time samples are read once and interpolated with numpy (USD's linear
interpolation, held before the first and after the last sample), so evaluating a
thousand frames costs one read per sample, not one per frame. Tracks stay cached until
USD reports a change to that attribute (Usd.Notice.ObjectsChanged), so evaluating again
after editing a control re-reads only what changed.
"""
from __future__ import annotations

import numpy as np
from pxr import Gf, Sdf, Tf, Usd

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


class Track:
    """One attribute's value over time: a constant, or samples to interpolate."""

    def __init__(self, attr: Usd.Attribute | None, default=None):
        self.times = None
        samples = attr.GetTimeSamples() if attr else []
        path = attr.GetPath() if attr else "<attribute>"
        try:
            if samples:
                values = np.array([_as_array(attr.Get(t)) for t in samples])
                self.times = np.array(samples, float)
                self.values = values.reshape(len(samples), -1)
                self.shape = values.shape[1:]
                if not np.all(np.isfinite(values)):
                    raise UsdrigError(f"{path}: time samples are not finite")
                return
            value = attr.Get() if attr else None
        except (TypeError, ValueError):
            raise UsdrigError(f"{path}: value is not numeric") from None
        if value is None:
            if default is None:
                raise UsdrigError(f"{path}: has no value")
            value = default
        try:
            self.constant = _as_array(value)
        except (TypeError, ValueError):
            raise UsdrigError(f"{path}: value of type {type(value).__name__} is not numeric") from None
        if not np.all(np.isfinite(self.constant)):
            raise UsdrigError(f"{path}: value is not finite")

    @property
    def animated(self) -> bool:
        return self.times is not None

    def at(self, times: np.ndarray) -> np.ndarray:
        if self.times is None:
            return np.broadcast_to(self.constant, (len(times),) + self.constant.shape)
        out = np.empty((len(times), self.values.shape[1]))
        for k in range(self.values.shape[1]):
            out[:, k] = np.interp(times, self.times, self.values[:, k])
        return out.reshape((len(times),) + self.shape)


class TrackCache:
    """Tracks by attribute path, dropped when USD says the attribute (or its prim) changed."""

    def __init__(self, stage: Usd.Stage):
        self.tracks: dict[Sdf.Path, Track] = {}
        self.version = 0
        self._listener = Tf.Notice.Register(Usd.Notice.ObjectsChanged, self._changed, stage)

    def _changed(self, notice, stage) -> None:
        for path in list(notice.GetChangedInfoOnlyPaths()) + list(notice.GetResyncedPaths()):
            if path.IsPropertyPath():
                self.tracks.pop(path, None)
            else:
                for key in [k for k in self.tracks if k.HasPrefix(path)]:
                    del self.tracks[key]
        self.version += 1

    def track(self, attr: Usd.Attribute, default=None) -> Track:
        path = attr.GetPath()
        found = self.tracks.get(path)
        if found is None:
            found = self.tracks[path] = Track(attr, default)
        return found
