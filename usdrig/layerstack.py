"""Layer stacks written as one unit: sublayers named by their build's content hash.

A rig is a root layer and three sublayers (operators, controls, skeleton); a bound
character is a root and its binding layer. Four renames cannot be one atomic step, so the
sublayers go under names unique to this build's content (`rig.skeleton.<hash>.usda`), the
root that names them is renamed last (the one atomic switch) and the previous build's
sublayers are removed after it, under the writer's lock. A reader that opens the root sees
one whole build; a failed or interrupted command leaves the previous one; concurrent
writers follow one another.

Every layer carries the hash in customLayerData (`usdrig.build`; the sublayers also their
`usdrig.role`), so `validate` notices a stack put together from two builds (by hand, or by
an older usdrig). The hash covers the layers' content only, never time or place: the same
input gives the same file names and bytes.
"""
from __future__ import annotations

import contextlib
import hashlib
import os
import re
from pathlib import Path

from pxr import Sdf

from .atomic import check_output
from .layers import AtomicWriter, captured_stderr

HASH_LEN = 12
_PLACEHOLDER = "~usdrig~build~"  # stands for the hash while the hash is computed


def member_path(root_path: str | os.PathLike, role: str, build: str) -> Path:
    """Where the sublayer of `role` of a build of `root_path` lives."""
    root = Path(root_path)
    return root.with_name(f"{root.stem}.{role}.{build}{root.suffix}")


def _usdrig(layer: Sdf.Layer) -> dict:
    data = layer.customLayerData.get("usdrig", {})
    return dict(data) if isinstance(data, dict) else {}


def _stamp(layer: Sdf.Layer, build: str, role: str | None = None) -> None:
    data = dict(layer.customLayerData)
    data["usdrig"] = {**_usdrig(layer), "build": build, **({"role": role} if role else {})}
    layer.customLayerData = data


def stamp(layer: Sdf.Layer) -> tuple[str | None, str | None]:
    """(build hash, role) a layer carries; (None, None) for a layer written otherwise."""
    data = _usdrig(layer)
    build, role = data.get("build"), data.get("role")
    return (build if isinstance(build, str) else None), (role if isinstance(role, str) else None)


def write_stack(writer: AtomicWriter, root_path: str | os.PathLike, root: Sdf.Layer,
                members: list[tuple[str, Sdf.Layer]], after: list[str] = ()) -> tuple[str, list[Path]]:
    """Add a root layer and its sublayers (strongest first; `after`: further sublayer paths)
    to `writer` as one build; returns the build hash and the files, root first."""
    root_path = check_output(root_path)  # before anything looks at files of that name
    text_format = root_path.suffix.lower() == ".usda"
    digest = hashlib.sha256(root.ExportToString().encode("utf-8"))
    texts = []
    for role, layer in members:
        _stamp(layer, _PLACEHOLDER, role)
        texts.append(layer.ExportToString())
        digest.update(f"\0{role}\0".encode() + texts[-1].encode("utf-8"))
    digest.update("\0".join(after).encode("utf-8"))
    build = digest.hexdigest()[:HASH_LEN]
    files = [member_path(root_path, role, build) for role, _ in members]
    legacy = _legacy_members(root_path, [role for role, _ in members])
    for (role, layer), text, path in zip(members, texts, files):
        if text_format and text.count(_PLACEHOLDER) == 1:  # one serialisation: the hash goes into the text
            writer.add_text(path, text.replace(_PLACEHOLDER, build))
        else:
            _stamp(layer, build, role)
            writer.add_layer(path, layer)
    _stamp(root, build)
    root.subLayerPaths = [f"./{path.name}" for path in files] + list(after)
    if text_format:
        writer.add_text(root_path, root.ExportToString())
    else:
        writer.add_layer(root_path, root)
    writer.after_commit(lambda: _retire(root_path, [role for role, _ in members], files, legacy))
    return build, [root_path, *files]


def _legacy_members(root_path: Path, roles: list[str]) -> list[Path]:
    """Sublayers of the old fixed names (`rig.skeleton.usda`) that the current root names."""
    old = [root_path.with_name(f"{root_path.stem}.{role}{root_path.suffix}") for role in roles]
    if not any(os.path.isfile(p) for p in old) or not os.path.isfile(root_path):
        return []
    with captured_stderr([]):
        try:
            layer = Sdf.Layer.OpenAsAnonymous(str(root_path))
        except Exception:  # an unreadable old root: leave its files alone
            return []
    named = {os.path.normpath(root_path.parent / p) for p in (layer.subLayerPaths if layer else [])}
    return [p for p in old if os.path.normpath(p) in named]


def _retire(root_path: Path, roles: list[str], keep: list[Path], legacy: list[Path]) -> None:
    """After the switch: remove sublayers of other builds of this root (the previous one, or
    one a killed writer renamed in but never switched to)."""
    pattern = re.compile(rf"{re.escape(root_path.stem)}\.(?:{'|'.join(map(re.escape, roles))})"
                         rf"\.[0-9a-f]{{{HASH_LEN}}}{re.escape(root_path.suffix)}")
    keep_names = {p.name for p in keep}
    folder = root_path.parent if str(root_path.parent) else Path(".")
    for entry in os.scandir(folder):
        if pattern.fullmatch(entry.name) and entry.name not in keep_names:
            with contextlib.suppress(OSError):
                os.unlink(entry.path)
    for path in legacy:
        with contextlib.suppress(OSError):
            path.unlink()


def layers_of_build(root_path: str | os.PathLike) -> dict[str, Path]:
    """{role: file} of the sublayers a root layer names that belong to its build."""
    root_path = Path(root_path)
    layer = Sdf.Layer.OpenAsAnonymous(str(root_path))
    build, _ = stamp(layer)
    out = {}
    for sub in layer.subLayerPaths:
        path = Path(os.path.normpath(root_path.parent / sub))
        if build and path.name.startswith(f"{root_path.stem}.") and path.name.endswith(f".{build}{root_path.suffix}"):
            out[path.name[len(root_path.stem) + 1:-len(f".{build}{root_path.suffix}")]] = path
    return out
