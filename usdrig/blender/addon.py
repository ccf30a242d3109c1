"""`usdrig blender --addon`: the Blender add-on as an installable zip (Edit > Preferences >
Add-ons > Install from Disk), the package usdrig_blender made of bpy_addon.py (its
__init__) and bpy_keys.py. Written byte-identically for the same usdrig."""
from __future__ import annotations

import os
import zipfile
from pathlib import Path

from ..atomic import AtomicWriter
from ..errors import UsdrigError

HERE = Path(__file__).resolve().parent
FILES = {"usdrig_blender/__init__.py": "bpy_addon.py", "usdrig_blender/bpy_keys.py": "bpy_keys.py"}


def write_addon(out: str | os.PathLike) -> Path:
    out = Path(out)
    if out.suffix.lower() != ".zip":
        raise UsdrigError(f"{out}: the add-on is a .zip file")
    with AtomicWriter() as writer:
        tmp = writer.reserve(out)
        with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as z:
            for name, source in FILES.items():
                info = zipfile.ZipInfo(name, date_time=(2024, 1, 1, 0, 0, 0))
                info.external_attr = 0o644 << 16
                z.writestr(info, (HERE / source).read_bytes(), zipfile.ZIP_DEFLATED)
    return out
