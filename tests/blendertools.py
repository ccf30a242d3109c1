"""Test helpers for the Blender rig: a seeded random shot over a rig, and the Blender side run
in its own bpy interpreter (never in the test's process, which has pxr)."""
from __future__ import annotations

import json
import subprocess
from pathlib import Path

import numpy as np
from pxr import Gf, Sdf, Usd, UsdGeom

from usdrig.layers import apply_metadata, stage_metadata
from usdrig.shot import channels, controls, relative_asset

BLENDER_DIR = Path(__file__).resolve().parents[1] / "usdrig" / "blender"


def random_shot(rig: Path, out: Path, seed: int, frames=(1, 48), every: int = 8, skip=(), fixed=None,
                rotate: float = 30.0, move: float = 0.08, scale: bool = True) -> Path:
    """A shot keying every control channel and custom attribute (within its limits) every
    `every` frames; `skip` names controls left alone, `fixed` {attribute name: value} pins
    attributes (ikFk 0 for an FK-only shot; None: random, the spine and tail in FK); moves
    up to `move` metres; scale=False keeps the world control's scale at one."""
    rng = np.random.default_rng(seed)
    stage = Usd.Stage.Open(str(rig))
    move /= UsdGeom.GetStageMetersPerUnit(stage)  # metres, in the stage's units
    layer = Sdf.Layer.CreateNew(str(out))
    layer.subLayerPaths.append(relative_asset(str(rig), out))
    layer.startTimeCode, layer.endTimeCode = frames
    apply_metadata(layer, stage_metadata(stage))  # the rig's units and up axis, as usdrig's shots carry them
    shot = Usd.Stage.Open(layer)
    times = list(range(frames[0], frames[1] + 1, every))
    if times[-1] != frames[1]:
        times.append(frames[1])
    for name, prim in sorted(controls(stage).items()):
        if name in skip:
            continue
        over = shot.OverridePrim(prim.GetPath())
        for ch in channels(prim):
            src = prim.GetAttribute(ch.attr)
            attr = over.CreateAttribute(ch.attr, src.GetTypeName(), custom=src.IsCustom())
            short = ch.attr.removeprefix("usdrig:attr:")
            for t in times:
                if ch.attr.startswith("xformOp:scale"):
                    s = float(rng.uniform(0.9, 1.1)) if scale else 1.0
                    value = Gf.Vec3f(s, s, s)
                elif ch.attr.startswith("xformOp:translate"):
                    value = type(src.Get())(*rng.uniform(-move, move, 3))
                elif ch.attr.startswith("xformOp:rotate"):
                    value = Gf.Vec3f(*rng.uniform(-rotate, rotate, 3))
                else:
                    if fixed and short in fixed and fixed[short] is not None:
                        value = float(fixed[short])
                    else:
                        hard = (src.GetMetadata("limits") or {}).get("hard", {})
                        lo, hi = hard.get("minimum", -1.0), hard.get("maximum", 1.0)
                        value = float(rng.uniform(lo, hi))
                        if fixed and short in fixed and fixed[short] is None and ("spine" in name or "tail" in name):
                            value = 0.0  # the spine in FK
                attr.Set(value, Usd.TimeCode(t))
    layer.Save()
    return out


def run_bpy(python: str, script: str, *args, timeout: float = 600) -> str:
    """Run a usdrig Blender-side script (by file path) in the bpy interpreter."""
    done = subprocess.run([python, str(BLENDER_DIR / script), "--", *map(str, args)], capture_output=True,
                          text=True, timeout=timeout)
    if done.returncode != 0:
        raise AssertionError(f"{script} failed ({done.returncode}):\n{done.stdout[-3000:]}\n{done.stderr[-3000:]}")
    return done.stdout


def load(path: Path) -> dict:
    return json.loads(Path(path).read_text())
