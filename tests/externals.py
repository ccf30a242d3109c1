"""The export tests' outside tools, installed once into a cache folder and reused.

- The Khronos glTF Validator: npm's gltf-validator, `npm install --prefix CACHE/gltf-validator`
  (or the folder $USDRIG_GLTF_VALIDATOR names).
- Blender (its glTF importer, and the Blender rig: `usdrig blender`): bpy 5.0.1 (with numpy < 2) in its own virtual environment,
  CACHE/bpy, made with a Python 3.11 (bpy's only one), or the interpreter
  $USDRIG_BPY_PYTHON names. bpy and pxr never share a process: the tests run
  blender_probe.py and usdrig blender with that interpreter.

CACHE is $USDRIG_TEST_CACHE, else ~/.cache/usdrig-tests. An install that fails half way
leaves no marker, and the next call starts it again. `python tests/externals.py` installs
both (CI runs it before the suite); Unavailable says why one cannot be had here (no npm,
no Python 3.11, pip cannot get bpy).
"""
from __future__ import annotations

import os
import shutil
import subprocess
import tempfile
from pathlib import Path

VALIDATOR_ENV, BPY_ENV = "USDRIG_GLTF_VALIDATOR", "USDRIG_BPY_PYTHON"


class Unavailable(Exception):
    """The tool cannot be installed on this machine (the reason, one line)."""


def cache() -> Path:
    return Path(os.environ.get("USDRIG_TEST_CACHE") or Path.home() / ".cache" / "usdrig-tests")


def gltf_validator() -> Path:
    """A folder whose node_modules holds gltf-validator (installed on first use)."""
    if os.environ.get(VALIDATOR_ENV):
        return Path(os.environ[VALIDATOR_ENV])
    prefix = cache() / "gltf-validator"
    if (prefix / "node_modules" / "gltf-validator" / "package.json").is_file():
        return prefix
    npm = shutil.which("npm")
    if npm is None:
        raise Unavailable("npm is not installed (the Khronos glTF Validator comes from npm)")
    prefix.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=".gltf-validator-", dir=prefix.parent))
    try:
        run = subprocess.run([npm, "install", "--prefix", str(staging), "--no-audit", "--no-fund", "gltf-validator"],
                             capture_output=True, text=True, check=False)
        if run.returncode != 0:
            raise RuntimeError(f"npm install gltf-validator failed: {run.stderr.strip()[-500:]}")
        try:
            staging.rename(prefix)  # whole or not at all
        except OSError:  # another run installed it meanwhile
            pass
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    return prefix


def bpy_python() -> Path:
    """A Python interpreter that imports bpy (its venv made and filled on first use, by the
    same installer `usdrig blender` uses)."""
    if os.environ.get(BPY_ENV):
        return Path(os.environ[BPY_ENV])
    from usdrig.blender.environment import bpy_venv
    from usdrig.errors import UsdrigError

    try:
        return bpy_venv(cache() / "bpy")
    except UsdrigError as exc:
        raise Unavailable(str(exc)) from None


if __name__ == "__main__":
    print(f"gltf-validator: {gltf_validator()}")
    print(f"bpy: {bpy_python()}")
