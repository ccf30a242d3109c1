"""`usdrig blender`: build a .blend from a USD rig, turn Blender's keys into a USD shot.

usdrig reads USD here (pxr); Blender's side runs in another process, either the `bpy`
module's Python (environment.py) or a Blender executable (`--blender PATH`, run as
`blender -b --factory-startup --python SCRIPT -- ARGS`), and the two exchange JSON files.
The .blend is written to a temporary name beside the output and renamed into place.
"""
from __future__ import annotations

import json
import os
import subprocess
import tempfile
from pathlib import Path

from ..errors import UsdrigError
from .describe import describe
from .environment import bpy_python
from .keys import keys_from_shot, read_keys, write_shot

HERE = Path(__file__).resolve().parent


def blender_command(script: str, args, blender: str | os.PathLike | None = None) -> list[str]:
    path = str(HERE / script)
    if blender is not None:
        return [str(blender), "-b", "--factory-startup", "--python", path, "--", *map(str, args)]
    return [str(bpy_python()), path, "--", *map(str, args)]


def run_blender(script: str, args, blender=None, what: str = "Blender") -> str:
    try:
        done = subprocess.run(blender_command(script, args, blender), capture_output=True, text=True)
    except OSError as exc:
        raise UsdrigError(f"{blender or 'bpy'}: cannot run Blender ({exc.strerror})") from None
    if done.returncode != 0:
        lines = [l for l in (done.stderr + done.stdout).splitlines() if l.strip()]
        reason = next((l for l in reversed(lines) if "usdrig: error:" in l or "Error" in l), lines[-1] if lines
                      else "no output")
        raise UsdrigError(f"{what}: Blender failed: {reason.strip()[:300]}")
    return done.stdout


def _output(out: Path, suffix: str) -> None:
    if out.suffix.lower() != suffix:
        raise UsdrigError(f"{out}: the output must be a {suffix} file")
    if not out.parent.exists():
        raise UsdrigError(f"{out.parent}: folder not found")


def build_blend(rig: str | os.PathLike, out: str | os.PathLike, blender=None, shot=None) -> dict:
    """The live Blender rig of a USD rig (keyed with a shot's animation when given)."""
    out = Path(out)
    _output(out, ".blend")
    desc = describe(rig)
    with tempfile.TemporaryDirectory(prefix="usdrig-blender-") as tmp:
        description = Path(tmp) / "rig.json"
        description.write_text(json.dumps(desc))
        partial = out.with_name(f".{out.name}.partial.blend")
        try:
            run_blender("bpy_build.py", [description, partial], blender, str(rig))
            if shot is not None:
                scene_range = _shot_frames(shot)
                keys = Path(tmp) / "keys.json"
                keys.write_text(json.dumps(keys_from_shot(shot, scene_range)))
                run_blender("bpy_keys.py", ["apply", partial, keys, partial], blender, str(shot))
            os.replace(partial, out)
        finally:
            for stale in (partial, partial.with_name(partial.name + "1")):
                if stale.exists():
                    stale.unlink()
    return desc


def _shot_frames(shot) -> list[float]:
    from ..layers import open_stage

    stage = open_stage(shot)
    if not stage.HasAuthoredTimeCodeRange():
        raise UsdrigError(f"{shot}: the shot has no startTimeCode/endTimeCode")
    start, end = int(round(stage.GetStartTimeCode())), int(round(stage.GetEndTimeCode()))
    return [float(f) for f in range(start, end + 1)]


def export_shot(blend: str | os.PathLike, rig: str | os.PathLike, out: str | os.PathLike, blender=None,
                per_key: bool = False) -> int:
    """A .blend's animation of the rig's controls as a USD shot layer over `rig`."""
    if not Path(blend).exists():
        raise UsdrigError(f"{blend}: file not found")
    with tempfile.TemporaryDirectory(prefix="usdrig-blender-") as tmp:
        keys = Path(tmp) / "keys.json"
        run_blender("bpy_keys.py", ["export", blend, keys] + (["--per-key"] if per_key else []), blender,
                    str(blend))
        return write_shot(read_keys(keys), rig, out)


def import_keys(keys: str | os.PathLike, rig: str | os.PathLike, out: str | os.PathLike) -> int:
    """Keys JSON (exported from Blender by the add-on) as a USD shot layer over `rig`."""
    return write_shot(read_keys(keys), rig, out)
