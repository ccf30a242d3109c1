"""Reading attribute values for many times at once, with a cache that USD keeps honest.

An attribute's time samples are read once (a Track) and flattened into the slots the
compiled evaluator interpolates (USD's linear interpolation, held before the first and
after the last sample), so evaluating a thousand frames costs one read per sample, not one
per frame. Tracks stay cached until USD reports a change to that attribute
(Usd.Notice.ObjectsChanged), so evaluating again after editing a control re-reads only
what changed.
"""
from __future__ import annotations

import numpy as np
from pxr import Gf, Sdf, Tf, Usd

from ..errors import UsdrigError, where
from .program import Slots, floats, ints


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

    def __init__(self, attr: Usd.Attribute | None, default=None, file: str | None = None):
        """`file`: the input the errors name before the attribute's path."""
        self.times = None
        samples = attr.GetTimeSamples() if attr else []
        path = where(file, str(attr.GetPath()) if attr else "<attribute>")
        try:
            if samples:
                values = np.array([_as_array(attr.Get(t)) for t in samples])
                self.times = np.array(samples, float)
                self.values = values.reshape(len(samples), -1)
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


class TrackCache:
    """Tracks by attribute path, dropped when USD says the attribute (or its prim) changed."""

    def __init__(self, stage: Usd.Stage, structure: tuple[str, ...] = (), file: str | None = None):
        """structure: property names the evaluator was compiled from (xformOpOrder): a
        change to one is kept in `restructured` (its first path), not re-read. file: the
        input a track's errors name."""
        self.file = file
        self.tracks: dict[Sdf.Path, Track] = {}
        self.version = 0
        self.structure, self.restructured = structure, None
        self._listener = Tf.Notice.Register(Usd.Notice.ObjectsChanged, self._changed, stage)

    def _changed(self, notice, stage) -> None:
        for path in list(notice.GetChangedInfoOnlyPaths()) + list(notice.GetResyncedPaths()):
            if path.IsPropertyPath() and path.name in self.structure and self.restructured is None:
                self.restructured = path
            if path.IsPropertyPath():
                self.tracks.pop(path, None)
            else:
                for key in [k for k in self.tracks if k.HasPrefix(path)]:
                    del self.tracks[key]
        self.version += 1

    def close(self) -> None:
        """Stop listening to the stage. The listener keeps this cache (and the evaluator
        holding it) alive and notified of every later edit until it is revoked, which the
        garbage collector cannot do: a process that builds many evaluators on one stage
        closes the ones it is done with."""
        self._listener.Revoke()

    def track(self, attr: Usd.Attribute, default=None) -> Track:
        path = attr.GetPath()
        found = self.tracks.get(path)
        if found is None:
            found = self.tracks[path] = Track(attr, default, self.file)
        return found


class SlotTable:
    """Every scalar the rig reads, numbered: attribute components and constants.

    An attribute registered twice gets the same slots. arrays() flattens the current
    tracks into the Slots arrays the compiled evaluator samples; it is rebuilt only when
    USD reported a change since the last call.
    """

    def __init__(self, cache: TrackCache):
        self.cache = cache
        self.entries: list[tuple[Usd.Attribute | None, object, int]] = []  # (attr, default or value, size)
        self._first: dict[Sdf.Path, tuple[int, int]] = {}  # path -> (first slot, size)
        self._quaternions: set[int] = set()  # first slots of orient values (slerped, as USD does)
        self.size = 0
        self._built: tuple[int, int, object] | None = None

    def attribute(self, attr: Usd.Attribute, default, size: int, quaternion: bool = False) -> int:
        found = self._first.get(attr.GetPath())
        if found is not None:
            if found[1] != size:
                raise UsdrigError(f"{attr.GetPath()}: read as {size} values here and {found[1]} elsewhere "
                                  f"(a vector attribute used as a scalar input?)")
            return found[0]
        first = self._add(attr, default, size)
        self._first[attr.GetPath()] = (first, size)
        if quaternion:
            self._quaternions.add(first)
        return first

    def slot_of(self, attr: Usd.Attribute) -> tuple[int, int] | None:
        """(first slot, size) of an attribute registered here; None for one the rig never reads."""
        return self._first.get(attr.GetPath())

    def constant(self, value: float) -> int:
        return self._add(None, float(value), 1)

    def _add(self, attr, default, size: int) -> int:
        first = self.size
        self.entries.append((attr, default, size))
        self.size += size
        self._built = None
        return first

    def arrays(self):
        key = (self.cache.version, self.size)
        if self._built is not None and self._built[:2] == key:
            return self._built[2]
        constant = np.zeros(self.size)
        counts = np.zeros(self.size, np.int64)
        times, values = [], []
        slot = 0
        for attr, default, size in self.entries:
            if attr is None:
                constant[slot] = default
                slot += 1
                continue
            track = self.cache.track(attr, default)
            width = track.values.shape[1] if track.animated else track.constant.size
            if width != size:
                raise UsdrigError(f"{attr.GetPath()}: has {width} components where {size} are expected")
            if track.animated:
                for k in range(size):
                    times.append(track.times)
                    values.append(track.values[:, k])
                counts[slot:slot + size] = len(track.times)
            else:
                constant[slot:slot + size] = track.constant.reshape(-1)
            slot += size
        first = ints(np.concatenate([[0], np.cumsum(counts)]))
        animated_quaternions = sorted(q for q in self._quaternions if counts[q])
        slots = Slots(floats(constant), first, floats(np.concatenate(times) if times else []),
                      floats(np.concatenate(values) if values else []), ints(np.flatnonzero(counts)),
                      ints(animated_quaternions))
        self._built = (*key, slots)
        return slots
