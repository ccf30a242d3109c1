"""Opening inputs safely, writing outputs atomically, and the stage's conventions."""
from __future__ import annotations

import contextlib
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pxr import Sdf, Tf, Usd, UsdGeom

from . import atomic
from .errors import UsdrigError

USD_EXTENSIONS = (".usda", ".usdc", ".usd")


@contextlib.contextmanager
def captured_stderr(sink: list[str]):
    """Capture C++ diagnostics (TF_WARN, TF_RUNTIME_ERROR) so errors stay one line."""
    import sys

    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile(mode="w+b") as tmp:
        os.dup2(tmp.fileno(), 2)
        try:
            yield
        finally:
            sys.stderr.flush()
            os.dup2(saved, 2)
            os.close(saved)
            tmp.seek(0)
            text = tmp.read().decode("utf-8", "replace")
            sink.extend(line.strip() for line in text.splitlines() if line.strip())


def _first_reason(lines: list[str], exc: Exception | None = None) -> str:
    """The first USD diagnostic's own message, without the C++ location around it."""
    text = "\n".join(([str(exc)] if exc is not None else []) + list(lines))
    for chunk in text.split("Error in ")[1:] + text.split("Warning in ")[1:]:
        if " : '" in chunk:
            message = " ".join(chunk.split(" : '", 1)[1].split()).rstrip("'").strip()
            if message:
                return message[:200]
    plain = " ".join(text.split())
    return plain[:200] or "unknown USD error"


def check_input_file(path: str | os.PathLike) -> Path:
    """A readable USD file, or a one-line error naming it."""
    p = Path(path)
    if not p.exists():
        raise UsdrigError(f"{p}: file not found")
    if not p.is_file():
        raise UsdrigError(f"{p}: not a file")
    if p.suffix.lower() not in USD_EXTENSIONS:
        raise UsdrigError(f"{p}: not a USD file (expected {', '.join(USD_EXTENSIONS)})")
    if not os.access(p, os.R_OK):
        raise UsdrigError(f"{p}: not readable")
    return p


def open_layer(path: str | os.PathLike) -> Sdf.Layer:
    """Open one USD layer (no composition); unreadable or malformed files raise UsdrigError."""
    p = check_input_file(path)
    lines: list[str] = []
    error: Exception | None = None
    layer = None
    with captured_stderr(lines):
        try:
            layer = Sdf.Layer.FindOrOpen(str(p))
            if layer is not None:
                layer.Reload()
        except Tf.ErrorException as exc:
            error = exc
    if layer is None:
        raise UsdrigError(f"{p}: not a readable USD layer ({_first_reason(lines, error)})")
    return layer


def open_stage(path: str | os.PathLike) -> Usd.Stage:
    """Open a USD stage; unreadable, malformed or badly composed files raise UsdrigError."""
    p = check_input_file(path)
    lines: list[str] = []
    stage = None
    error: Exception | None = None
    with captured_stderr(lines):
        try:
            layer = Sdf.Layer.FindOrOpen(str(p))
            if layer is not None:
                stage = Usd.Stage.Open(layer, Usd.Stage.LoadAll)
                # Layers stay cached in this process while anything holds them: read the
                # files as they are on disk now, not as an earlier call saw them.
                stage.Reload()
        except Tf.ErrorException as exc:
            error = exc
    if stage is None:
        raise UsdrigError(f"{p}: not a readable USD layer ({_first_reason(lines, error)})")
    for layer in stage.GetLayerStack(includeSessionLayers=False):
        for sub in layer.subLayerPaths:
            if not Path(layer.ComputeAbsolutePath(sub)).is_file():
                raise UsdrigError(f"{layer.realPath or layer.identifier}: sublayer '{sub}' not found")
    errors = stage.GetCompositionErrors() if hasattr(stage, "GetCompositionErrors") else []
    if errors:
        first = errors[0]
        site = getattr(first, "rootSite", None)
        prim = getattr(site, "path", None) if site is not None else None
        kind = str(first.errorType).rsplit(".", 1)[-1].replace("ErrorType_", "")
        if kind == "ArcCycle":
            raise UsdrigError(f"{p}:{prim or '/'}: cyclic hierarchy: a composition arc leads back to this prim")
        detail = " ".join(str(first).split())[:160]
        raise UsdrigError(f"{p}:{prim or '/'}: composition error ({kind}: {detail})")
    if lines:
        raise UsdrigError(f"{p}: USD reported a problem while opening ({_first_reason(lines)})")
    return stage


@dataclass(frozen=True)
class Conventions:
    """Up axis and units of a stage; usdrig's canonical frame is x left, y up, z forward, metres."""

    up_axis: str = "Y"
    meters_per_unit: float = 1.0

    @property
    def canonical_to_stage(self) -> np.ndarray:
        """Rotation taking canonical Y-up directions to the stage's (column vectors)."""
        if self.up_axis == "Y":
            return np.eye(3)
        # Z-up: up y -> z, forward z -> -y, left x stays x (a proper rotation about X).
        return np.array([[1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0]])

    def to_stage(self, position_m) -> np.ndarray:
        """A canonical position in metres -> stage coordinates and units."""
        return self.canonical_to_stage @ np.asarray(position_m, float) / self.meters_per_unit

    def direction(self, canonical_dir) -> np.ndarray:
        return self.canonical_to_stage @ np.asarray(canonical_dir, float)

    @property
    def up(self) -> np.ndarray:
        return self.direction((0, 1, 0))

    @property
    def forward(self) -> np.ndarray:
        return self.direction((0, 0, 1))

    @staticmethod
    def of_stage(stage: Usd.Stage) -> "Conventions":
        return Conventions(str(UsdGeom.GetStageUpAxis(stage)), float(UsdGeom.GetStageMetersPerUnit(stage)))

    @staticmethod
    def of_layer(layer: Sdf.Layer) -> "Conventions | None":
        """The conventions a layer itself authors, or None where it authors none."""
        data = layer.pseudoRoot.GetInfo
        fields = layer.pseudoRoot.ListInfoKeys()
        if "upAxis" not in fields and "metersPerUnit" not in fields:
            return None
        up = data("upAxis") if "upAxis" in fields else "Y"
        mpu = data("metersPerUnit") if "metersPerUnit" in fields else 0.01
        return Conventions(str(up), float(mpu))


def apply_conventions(target: Usd.Stage | Sdf.Layer, conv: Conventions) -> None:
    """Author upAxis and metersPerUnit on a stage's root layer or on a layer."""
    layer = target.GetRootLayer() if isinstance(target, Usd.Stage) else target
    layer.pseudoRoot.SetInfo(UsdGeom.Tokens.upAxis, conv.up_axis)
    layer.pseudoRoot.SetInfo(UsdGeom.Tokens.metersPerUnit, float(conv.meters_per_unit))


class AtomicWriter(atomic.AtomicWriter):
    """atomic.AtomicWriter that also writes USD layers (see there for what a commit promises)."""

    def add_layer(self, path: str | os.PathLike, layer: Sdf.Layer) -> None:
        """The layer in the format its file name asks for (the temporary keeps the suffix)."""
        tmp = self.reserve(path)
        lines: list[str] = []
        error: Exception | None = None
        with captured_stderr(lines):
            try:
                written = layer.Export(str(tmp))
            except Tf.ErrorException as exc:  # a full disk: one error per buffer flushed
                written, error = False, exc
        if not written:
            raise UsdrigError(f"{atomic.shown(path)}: cannot write USD layer ({_write_reason(lines, error)})")
        try:
            atomic.fsync_path(tmp)
        except OSError as exc:
            raise UsdrigError(f"{atomic.shown(path)}: cannot write ({exc.strerror})") from None


def _write_reason(lines: list[str], error: Exception | None) -> str:
    reason = _first_reason(lines, error)
    return reason.split("Error occurred writing file: ", 1)[-1]
