"""Where Blender's Python is: the `bpy` module in a virtual environment of its own.

Blender's bundled USD must never share a process with usd-core, so usdrig runs Blender's
side as a separate interpreter: USDRIG_BPY_PYTHON if set (a Python with `bpy` importable),
else a virtual environment in the user's cache (`~/.cache/usdrig/bpy-5.0.1`, or under
XDG_CACHE_HOME), created once with pip (`bpy==5.0.1` and `numpy<2`, for Python 3.11, the
only Python that wheel is built for). Other Blender-side features (the glTF export) can
share it: `bpy_python()` is the one way to find it.
"""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

from ..errors import UsdrigError

BPY_VERSION = "5.0.1"
PYTHON = "3.11"
REQUIREMENTS = (f"bpy=={BPY_VERSION}", "numpy<2")


def cache_dir() -> Path:
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "usdrig" / f"bpy-{BPY_VERSION}"


def _python_in(venv: Path) -> Path:
    return venv / ("Scripts/python.exe" if os.name == "nt" else "bin/python")


def _has_bpy(python: Path) -> bool:
    try:
        done = subprocess.run([str(python), "-c", "import bpy"], capture_output=True, timeout=300)
    except (OSError, subprocess.SubprocessError):
        return False
    return done.returncode == 0


def _base_python() -> str | None:
    """A Python 3.11 to make the environment with: this one, or python3.11 on the PATH."""
    if f"{sys.version_info.major}.{sys.version_info.minor}" == PYTHON:
        return getattr(sys, "_base_executable", None) or sys.executable
    return shutil.which(f"python{PYTHON}")


def bpy_python(create: bool = True) -> Path:
    """The interpreter to run Blender-side scripts with, making its environment if needed."""
    given = os.environ.get("USDRIG_BPY_PYTHON", "").strip()
    if given:
        if not _has_bpy(Path(given)):
            raise UsdrigError(f"USDRIG_BPY_PYTHON={given}: cannot import bpy there")
        return Path(given)
    return bpy_venv(cache_dir(), create)


def bpy_venv(venv: Path, create: bool = True) -> Path:
    """The Python of a bpy virtual environment at `venv`, made and filled on first use (a
    marker file says it is whole; a half-made one is made again)."""
    python = _python_in(venv)
    marker = venv / ".usdrig-ready"
    if marker.exists() and python.exists():
        return python
    if not create:
        raise UsdrigError(f"{venv}: no Blender environment (run `usdrig blender --setup`)")
    base = _base_python()
    if base is None:
        raise UsdrigError(f"bpy {BPY_VERSION} needs Python {PYTHON}, which is not on this machine "
                          f"(set USDRIG_BPY_PYTHON to a Python that has bpy)")
    venv.parent.mkdir(parents=True, exist_ok=True)
    for step in ([base, "-m", "venv", "--clear", str(venv)],
                 [str(python), "-m", "pip", "install", "--quiet", "--disable-pip-version-check", *REQUIREMENTS]):
        done = subprocess.run(step, capture_output=True, text=True)
        if done.returncode != 0:
            tail = (done.stderr or done.stdout).strip().splitlines()[-1:] or ["failed"]
            raise UsdrigError(f"{venv}: could not install {' '.join(REQUIREMENTS)} ({tail[0][:200]})")
    if not _has_bpy(python):
        raise UsdrigError(f"{venv}: bpy was installed but does not import")
    marker.write_text(" ".join(REQUIREMENTS) + "\n")
    return python
