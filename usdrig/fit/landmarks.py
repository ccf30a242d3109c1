"""Landmarks: positions the rigger knows (marks.json), which the fit takes as given.

A landmark names a widget (`knee_L`, `head_C`, any widget of the layer) or one of the
anatomical names below, and gives its world position in the widget layer's coordinates
(stage units, as `usdrig widgets set` takes them). A left or right name without its twin
marks both sides (mirrored), unless the fit keeps an asymmetric mesh's sides apart.
"""
from __future__ import annotations

from pathlib import Path

from ..errors import UsdrigError
from ..widgets import read_positions

# anatomical name -> widget role, per template; '_L'/'_R' carry over
ALIASES = {
    "biped": {"chin": "jaw_end_C", "head_top": "head_end_C", "neck_base": "neck_01_C", "pelvis": "hips_C",
              "shoulder": "upperarm", "elbow": "forearm", "wrist": "hand", "hip": "thigh", "knee": "knee",
              "ankle": "ankle", "ball": "ball", "toe_tip": "toe", "heel": "heel"},
    "quadruped": {"chin": "jaw_end_C", "snout": "head_end_C", "neck_base": "neck_01_C", "pelvis": "pelvis_C",
                  "tail_base": "tail_01_C", "tail_tip": "tail_end_C", "shoulder": "upperarm", "elbow": "forearm",
                  "wrist": "carpus", "hip": "thigh", "knee": "shin", "stifle": "shin", "hock": "metatarsus",
                  "ear_base": "ear_01", "ear_tip": "ear_end"},
}


def widget_name(name: str, plan: str) -> str:
    """The widget a landmark name stands for (the name itself when it is no alias)."""
    aliases = ALIASES.get(plan, {})
    if name in aliases:
        return aliases[name]
    if name[-2:] in ("_L", "_R") and name[:-2] in aliases:
        return f"{aliases[name[:-2]]}{name[-2:]}"
    return name


def read(path: str | Path, ws) -> dict[str, tuple[float, float, float]]:
    """{widget name: position} from a landmarks file; every name must reach a widget."""
    marks = read_positions(path)
    out = {}
    for name, position in marks.items():
        widget = widget_name(name, ws.plan)
        if widget not in ws.widgets:
            known = sorted(ALIASES.get(ws.plan, {}))
            raise UsdrigError(f"{path}: '{name}' is neither a widget of {ws.file} nor a landmark name "
                              f"({', '.join(known)}, with _L or _R where sided)")
        if widget in out:
            raise UsdrigError(f"{path}: '{name}' marks {widget}, which another landmark marks too")
        out[widget] = position
    return out
