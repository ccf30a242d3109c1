"""validate's shot.ranges rule: a control attribute's values (a shot's keys) within the range it documents.

USD accepts any float on a control's attribute, and the evaluator does not refuse one out
of range: it clamps the operator inputs an attribute drives (blend weights, stretch, lock,
volume and constraint weights to 0..1, softness to 0..100, an FK length to -99, the bone's
1 % floor: frame_joints.py, frame_controls.py, the schema's doc strings), so a key of ikFk
1.3 or softness 150 silently does what 1 or 100 does. Other attributes (the degrees that
drive driven keys) are not clamped but extrapolated past the keyed poses, where no rig
promises a pose. A shot that keys beyond the range its attribute documents (its USD
limits, `usdrig controls`) is therefore warned about: which control, which attribute, at
which time, with which value, and what the evaluator makes of it. A rig's own defaults
are in range, so a rig alone gives no finding.
"""
from __future__ import annotations

import math

from pxr import Sdf, Usd

from . import schema

RULE = "shot.ranges"
RULES = {RULE: ("warning", "a control attribute's values (a shot's keys) stay within its documented range "
                           "(beyond it the evaluator clamps them silently, or extrapolates)")}
UNIT = (0.0, 1.0)
CLAMPS = {"softness": (0.0, 100.0), "length": (-99.0, math.inf)}  # other inputs: UNIT; length at influence 1
OPEN = (-math.inf, math.inf, "")


def clamps(operators) -> tuple[dict[Sdf.Path, tuple[float, float, str]], set[Sdf.Path]]:
    """Attribute path -> (lo, hi, which input) the evaluator clamps it to, from the operator
    inputs it drives (`usdrig:<input>Attr`, a constraint's `usdrig:weightAttrs`): the
    narrowest of them; and the attributes that drive driven keys (`usdrig:driver`), which
    are extrapolated, not clamped."""
    ranges: dict[Sdf.Path, tuple[float, float, str]] = {}
    drivers: set[Sdf.Path] = set()
    for prim in operators:
        for rel in prim.GetRelationships():
            name = rel.GetName()
            if name == "usdrig:driver":
                drivers.update(rel.GetForwardedTargets())
                continue
            if not name.startswith("usdrig:") or not name.endswith(("Attr", "Attrs")):
                continue
            key = name[len("usdrig:"):].removesuffix("s").removesuffix("Attr")
            lo, hi = CLAMPS.get(key, UNIT)
            for target in rel.GetForwardedTargets():
                old = ranges.get(target, OPEN)
                if lo > old[0] or hi < old[1]:
                    ranges[target] = (max(old[0], lo), min(old[1], hi), f"{prim.GetName()}'s {key}")
    return ranges, drivers


def check(controls: list[Usd.Prim], operators, report) -> None:
    """One warning per control attribute with a value outside its range, at its worst value."""
    if RULE not in report.rules:
        return
    ranges, drivers = clamps(operators)
    for prim in controls:
        part = prim.GetAttribute(schema.CONTROL_PART).Get()
        for attr in prim.GetAttributes():
            if not attr.GetName().startswith(schema.ATTR_NAMESPACE) or attr.GetTypeName() not in (
                    Sdf.ValueTypeNames.Float, Sdf.ValueTypeNames.Double):
                continue
            limits = attr.GetHardLimits()
            documented = (limits.GetMinimum(), limits.GetMaximum())  # None without limits
            if not all(v is not None and math.isfinite(v) for v in documented):
                documented = (-math.inf, math.inf)
            clamp = ranges.get(attr.GetPath(), OPEN)
            if documented[0] == -math.inf and clamp is OPEN:
                continue  # no documented range (an attribute the rig lacks: shot.unknown's)
            lo, hi = max(documented[0], clamp[0]), min(documented[1], clamp[1])
            query = Usd.AttributeQuery(attr)  # resolved once, not per key
            times = query.GetTimeSamples()
            values = [(t, query.Get(t)) for t in times] if times else [(None, query.Get())]
            out = [(t, float(v)) for t, v in values if v is not None and not lo <= float(v) <= hi]
            if not out:
                continue
            t, value = max(out, key=lambda tv: (max(lo - tv[1], tv[1] - hi), -(tv[0] or 0.0)))
            when = f"at time {t:g}" if t is not None else "at every time (its default)"
            if not clamp[0] <= value <= clamp[1]:
                effect = f"the evaluator clamps it to {min(max(value, clamp[0]), clamp[1]):g} ({clamp[2]})"
            elif attr.GetPath() in drivers:
                effect = "the evaluator extrapolates its driven keys beyond their keys"
            else:
                effect = "the evaluator passes it on unclamped"
            count = f" ({len(out)} of {len(values)} keys out of range)" if len(values) > 1 else ""
            report.add(RULE, prim.GetPath(),
                       f"control {prim.GetName()} (part {part}), attribute "
                       f"{attr.GetName()[len(schema.ATTR_NAMESPACE):]}: {value:g} {when} is outside its range "
                       f"{_range(lo, hi)}: {effect}{count}")


def _range(lo: float, hi: float) -> str:
    return f"{lo:g}..{hi:g}" if math.isfinite(hi) else f"at least {lo:g}"
