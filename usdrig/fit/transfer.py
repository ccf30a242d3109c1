"""Widgets the mesh shows nothing of (fingers in a mitten, the jaw's hinge, a clavicle, parts
the measures do not know) placed by carrying the template's layout onto measured widgets.

Each such widget keeps its template offset from its parent widget, scaled to the character:
fingers in the hand's own frame (the template hand turned and stretched onto the measured
wrist and hand tip), the jaw and the eyes by the head's size, everything else by the legs' length.
"""
from __future__ import annotations

import numpy as np

from ..parts import REGISTRY
from ..template import MIRROR
from .estimate import TEMPLATE, Estimate


def template_positions(ws) -> dict[str, np.ndarray]:
    """Every widget's template position (canonical metres of the plan's default character):
    from the layer's own plan's layout (a neck's roles are the same in both), else the layout
    the part's roles match (a part foreign to the plan)."""
    out = {}
    groups: dict[str, list] = {}
    for w in ws.widgets.values():
        groups.setdefault(w.part, []).append(w)
    for members in groups.values():
        part, roles = REGISTRY[members[0].part_type], {m.role for m in members}
        layout = part.layout(ws.plan)
        if not roles <= {spec.name for spec in layout}:
            _, layout = part.layout_matching(roles)
        by_role = {spec.name: np.array(spec.position, float) for spec in layout}
        for m in members:
            p = by_role[m.role]
            out[m.name] = MIRROR @ p if m.side == "R" else p
    return out


def rotation_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The smallest rotation taking direction a onto direction b (column vectors)."""
    a, b = a / np.linalg.norm(a), b / np.linalg.norm(b)
    v, c = np.cross(a, b), float(np.dot(a, b))
    if c < -0.999999:  # opposite: half a turn about any axis across a
        axis = np.cross(a, [1.0, 0, 0]) if abs(a[0]) < 0.9 else np.cross(a, [0, 1.0, 0])
        axis /= np.linalg.norm(axis)
        return 2.0 * np.outer(axis, axis) - np.eye(3)
    k = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
    return np.eye(3) + k + k @ k / (1.0 + c)


class Transfer:
    """Template offsets carried onto measured widgets (see the module's docstring)."""

    def __init__(self, ws, known: dict[str, Estimate], hands: dict[str, tuple[np.ndarray, np.ndarray]]):
        self.ws = ws
        self.template = template_positions(ws)
        self.known = known
        self.hands = hands  # side -> (wrist, tip) in the character frame
        self.body = self._ratio(("thigh_L", "thigh_R"), ground=True)
        self.head = self._ratio(("head_end_C",), base="head_C")

    def _ratio(self, names, ground: bool = False, base: str | None = None) -> float:
        for name in names:
            if name in self.known and name in self.template:
                if ground:
                    t = self.template[name][1]
                    f = self.known[name].position[1] - self.known.get("root_C", self.known[name]).position[1]
                elif base in self.known and base in self.template:
                    t = float(np.linalg.norm(self.template[name] - self.template[base]))
                    f = float(np.linalg.norm(self.known[name].position - self.known[base].position))
                else:
                    continue
                if t > 0 and f > 0:
                    return f / t
        return 1.0

    def place(self, name: str, parent_position: np.ndarray, parent: str) -> Estimate:
        w = self.ws.widgets[name]
        offset = self.template[name] - self.template[parent]
        if w.part_type == "hand" and w.side in self.hands and f"hand_{w.side}" in self.template:
            wrist, tip = self.hands[w.side]
            t_wrist = self.template[f"hand_{w.side}"]
            t_tip = self.template.get(f"middle_end_{w.side}", t_wrist + offset)
            turn = rotation_between(t_tip - t_wrist, tip - wrist)
            scale = float(np.linalg.norm(tip - wrist) / np.linalg.norm(t_tip - t_wrist))
            return Estimate(parent_position + scale * (turn @ offset), "the template's hand fitted to wrist and "
                            "hand tip", TEMPLATE)
        scale = self.head if w.part_type in ("jaw", "eyes") else self.body
        return Estimate(parent_position + scale * offset, "the template's offset from its parent, scaled", TEMPLATE)
