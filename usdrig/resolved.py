"""The widget stage resolved into a plain value: what the joint planner reads, and nothing more.

`widgets.resolve` reads the composed widget stage once (mirroring applied, every part's
declarations looked up) and hands this value down to `skeleton.plan_joints`, so data flows
one way, widgets -> joint plan -> USD layers, and the planner never calls back into the
widget stage or the part registry. The arrays are read-only: the value cannot change
under the stages that read it.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import naming
from .layers import Conventions


def frozen_vector(v) -> np.ndarray:
    """A read-only float copy."""
    out = np.array(v, float)
    out.flags.writeable = False
    return out


@dataclass(frozen=True)
class ResolvedWidget:
    """One widget after mirroring, with what its part type declares about its joint.

    name, path: the prim's name (unique) and path (for error messages).
    parent: the nearest ancestor widget's name (None for the root).
    part, part_type, side, role, kind: the widget API's values ('arm_L', 'arm', 'L',
        'upperarm', 'joint' or 'pivot').
    position, bend: world position and bend direction; a right widget with a left partner
        takes the partner's mirror image (x -> -x) unless its own opinion is kept.
    deform, twist: the part's WidgetSpec: takes skin weight; twist joints generated along it.
    continues_parent: its joint continues the parent widget's bone (the parent aims at it).
    plane: the (root, mid, end) roles of the limb plane its joint is framed in, or None.
    """

    name: str
    path: str
    parent: str | None
    part: str
    part_type: str
    side: str
    role: str
    kind: str
    position: np.ndarray
    bend: np.ndarray
    deform: bool = True
    twist: int = 0
    continues_parent: bool = False
    plane: tuple[str, str, str] | None = None


@dataclass(frozen=True)
class ResolvedWidgets:
    """Every widget of a stage in namespace order (parents before children), with the
    stage's file (for messages), body plan, conventions and scale (stage units per metre
    of the plan's default character)."""

    file: str
    plan: str
    conv: Conventions
    scale: float
    widgets: tuple[ResolvedWidget, ...]

    def by_name(self) -> dict[str, ResolvedWidget]:
        return {w.name: w for w in self.widgets}

    def parts(self) -> dict[str, tuple[str, str]]:
        """{part instance: (part type, side)}, in the order their first widgets appear; the
        side is the instance's (a centre part may hold a left/right pair of widgets)."""
        out: dict[str, tuple[str, str]] = {}
        for w in self.widgets:
            out.setdefault(w.part, (w.part_type, naming.side_of_instance(w.part, w.side)))
        return out
