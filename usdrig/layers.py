"""Opening inputs safely, writing outputs atomically, and the stage's conventions."""
from __future__ import annotations

import contextlib
import itertools
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pxr import Sdf, Tf, Usd, UsdGeom

from .checks import number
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


def check_output_layer(path: str | os.PathLike) -> Path:
    """An output path whose extension names a USD format, or a one-line error naming it."""
    p = Path(path)
    if p.suffix.lower() not in USD_EXTENSIONS:
        raise UsdrigError(f"{p}: output must be a .usda, .usdc or .usd file")
    return p


def usdrig_data(layer: Sdf.Layer) -> dict:
    """A layer's customLayerData 'usdrig' ({} where it has none); any other type is an error."""
    data = layer.customLayerData.get("usdrig", {})
    if not isinstance(data, dict):
        raise UsdrigError(f"{layer.realPath or layer.identifier}: customLayerData 'usdrig' must be a dictionary, "
                          f"not {type(data).__name__}")
    return data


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
    def of_stage(stage: Usd.Stage, file: str | os.PathLike | None = None) -> "Conventions":
        """The conventions the stage's layers author (see stage_metadata); values no
        character can be placed in are errors naming `file` (default: the root layer)."""
        where = file or stage.GetRootLayer().realPath or stage.GetRootLayer().identifier
        meta = stage_metadata(stage)
        up = str(meta["upAxis"])
        if up not in ("Y", "Z"):
            raise UsdrigError(f"{where}: upAxis must be Y or Z, not '{up}'")
        return Conventions(up, number(meta["metersPerUnit"], f"{where}: metersPerUnit", positive=True))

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


_LAYER_IDS = itertools.count()


def new_layer(out: str | os.PathLike) -> Sdf.Layer:
    """An empty in-memory layer for the output `out`, anchored at the output's folder.

    Relative asset paths in it (sublayers, references) resolve as they will in the written
    file; an anonymous layer would resolve them against the working directory and make USD
    warn about assets it cannot open. It is never saved under its own name: AtomicWriter
    exports it.
    """
    out = Path(out).absolute()
    suffix = out.suffix if out.suffix.lower() in USD_EXTENSIONS else ".usda"
    fmt = Sdf.FileFormat.FindByExtension(suffix.lstrip("."))
    return Sdf.Layer.New(fmt, str(out.with_name(f".{out.stem}.usdrig-{os.getpid()}-{next(_LAYER_IDS)}{suffix}")))


STAGE_METADATA = ("upAxis", "metersPerUnit", "timeCodesPerSecond", "framesPerSecond")


def stage_metadata(stage: Usd.Stage) -> dict:
    """upAxis, metersPerUnit, timeCodesPerSecond (and framesPerSecond where any layer has it)
    as the stage's layers author them: the root layer's, else the strongest sublayer's.

    USD reads stage metadata from the root layer alone, so a shot written without any (like
    the README's) would fall back to centimetres and Y-up although its rig says otherwise;
    every layer usdrig writes carries these values explicitly instead.
    """
    out = {}
    stack = stage.GetLayerStack(includeSessionLayers=False)
    for key in STAGE_METADATA:
        layer = next((lay for lay in stack if lay.pseudoRoot.HasInfo(key)), None)
        if layer is not None:
            out[key] = layer.pseudoRoot.GetInfo(key)
        elif key != "framesPerSecond":
            out[key] = stage.GetMetadata(key)  # USD's fallback
    return out


def apply_metadata(layer: Sdf.Layer, metadata: dict) -> None:
    """Author stage metadata (a stage_metadata() dict) on a layer."""
    for key, value in metadata.items():
        layer.pseudoRoot.SetInfo(key, value)


def apply_conventions(target: Usd.Stage | Sdf.Layer, conv: Conventions) -> None:
    """Author upAxis and metersPerUnit on a stage's root layer or on a layer."""
    layer = target.GetRootLayer() if isinstance(target, Usd.Stage) else target
    layer.pseudoRoot.SetInfo(UsdGeom.Tokens.upAxis, conv.up_axis)
    layer.pseudoRoot.SetInfo(UsdGeom.Tokens.metersPerUnit, float(conv.meters_per_unit))


def refuse_overwrite(target: str | os.PathLike, inputs) -> None:
    """An output must not replace any input of its command (the same file by any path)."""
    if os.path.realpath(target) in {os.path.realpath(p) for p in inputs}:
        raise UsdrigError(f"{target}: output would overwrite an input file")


class AtomicWriter(atomic.AtomicWriter):
    """atomic.AtomicWriter that also writes USD layers (see there for what a commit promises)."""

    def add_layer(self, path: str | os.PathLike, layer: Sdf.Layer) -> None:
        """The layer in the format its file name asks for (the temporary keeps the suffix)."""
        tmp = self.reserve(check_output_layer(path))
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
