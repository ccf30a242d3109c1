"""`usdrig controls`: every control of a rig, with what an animator (or a script) needs to key it.

Read from the composed stage, not from the build's Python objects, so a hand-edited rig,
a shot over one or a rig with a part deleted lists what is really there. Each attribute's
doc and display group are its USD `documentation` and `displayGroup` metadata (what
usdview and DCCs show), its range its `limits`, its default the rig's (weakest) default.
"""
from __future__ import annotations

import os

from pxr import Usd

from . import schema
from .errors import UsdrigError
from .layers import open_stage
from .shot import channels, controls, rotate_op


def _limits(attr: Usd.Attribute) -> tuple[float | None, float | None]:
    hard = (attr.GetMetadata("limits") or {}).get("hard", {})
    lo, hi = hard.get("minimum"), hard.get("maximum")
    return (None if lo is None else float(lo)), (None if hi is None else float(hi))


def _attribute(prim: Usd.Prim, name: str, rest: tuple) -> dict:
    attr = prim.GetAttribute(name)
    lo, hi = _limits(attr)
    entry = {"name": name.removeprefix(schema.ATTR_NAMESPACE), "attr": name, "default": rest[0],
             "min": lo, "max": hi, "doc": attr.GetDocumentation(), "group": attr.GetDisplayGroup()}
    sign = attr.GetCustomDataByKey(schema.MIRROR_SIGN)
    if sign is not None:
        entry["mirrorSign"] = float(sign)
    return entry


def _token(prim: Usd.Prim, name: str) -> str:
    attr = prim.GetAttribute(name)
    value = attr.Get() if attr else None
    return "" if value is None else str(value)


def describe(prim: Usd.Prim) -> dict:
    """One control: names, part, side, purpose, transform channels, rotation order, attributes."""
    rotate = rotate_op(prim)
    ops, attributes = [], []
    for ch in channels(prim):
        if ch.attr.startswith("xformOp:"):
            ops.append(ch.attr)
        else:
            attributes.append(_attribute(prim, ch.attr, ch.rest))
    mirror = prim.GetRelationship(schema.CONTROL_MIRROR)
    partner = [t.name for t in mirror.GetTargets()] if mirror else []
    return {"name": prim.GetName(), "path": str(prim.GetPath()), "part": _token(prim, schema.CONTROL_PART),
            "side": _token(prim, schema.CONTROL_SIDE), "purpose": _token(prim, schema.CONTROL_ROLE),
            "shape": _token(prim, schema.CONTROL_SHAPE), "channels": ops,
            "rotationOrder": rotate.GetOpType().name.removeprefix("TypeRotate") if rotate else None,
            "mirror": partner[0] if partner else None, "attributes": attributes}


def listing(file: str | os.PathLike, part: str | None = None) -> list[dict]:
    """Every control of a rig (or shot) in namespace order, optionally of one part instance."""
    stage = open_stage(file)
    found = [describe(prim) for prim in controls(stage).values()]
    if not found:
        raise UsdrigError(f"{file}: no usdrig controls (a rig written by `usdrig build`, or a shot over one)")
    if part is not None:
        parts = sorted({c["part"] for c in found})
        found = [c for c in found if c["part"] == part]
        if not found:
            raise UsdrigError(f"{file}: no part '{part}' (parts: {', '.join(parts)})")
    return found


def text_lines(rows: list[dict]) -> list[str]:
    """The text format: a line per control, an indented line per attribute."""
    lines = []
    for c in rows:
        ops = " ".join(op.removeprefix("xformOp:") for op in c["channels"]) or "-"
        lines.append(f"{c['name']:<24} {c['part']:<14} {c['side']} {c['purpose']:<10} {ops}")
        for a in c["attributes"]:
            lines.append(f"    {a['name']:<14} {_number(a['min'])}..{_number(a['max'])} default {_number(a['default'])}"
                         f"  {a['doc']}")
    return lines


def _number(v: float | None) -> str:
    return "?" if v is None else f"{v:g}"
