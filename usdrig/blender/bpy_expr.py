"""Simple-expression text for Blender drivers, shared by the Blender-side builders
(bpy_build.py, bpy_spline.py): numbers as short exact literals, half-float rounding."""
from __future__ import annotations

LN2 = 0.6931471805599453


def to_half_expr(x: str) -> str:
    """x rounded to the nearest half-precision float, as a simple expression."""
    step = f"pow(2,10-floor(log({x})/{LN2!r}))"
    return f"round(({x})*{step})/{step}"


def lit(x: float) -> str:
    """A number as short as it can be written: its shortest exact form, else 10 significant
    digits (driver expressions hold at most 255 characters)."""
    text = repr(float(x))
    return text if len(text) <= 12 else f"{float(x):.10g}"
