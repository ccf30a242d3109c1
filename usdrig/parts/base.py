"""What every body part type declares: its widgets (roles, default layout, bend hints).

A part module defines one PartType instance. Widget positions are given in usdrig's
canonical frame (x = character's left, y = up, z = forward) in metres, for the default
character of each body plan, on the left side for sided parts; the right side is the
mirror image. Later stages (controls, operators) are methods on the same class, so a
part is understood in one file.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

from .. import naming

FORWARD = (0.0, 0.0, 1.0)
BACKWARD = (0.0, 0.0, -1.0)
UP = (0.0, 1.0, 0.0)
DOWN = (0.0, -1.0, 0.0)
LEFT = (1.0, 0.0, 0.0)
RIGHT = (-1.0, 0.0, 0.0)


PIECES = "pieces"  # WidgetSpec.deform: the joint binds only the rigid pieces it dominates

@dataclass(frozen=True)
class WidgetSpec:
    """One widget of a part.

    name: the role inside the part ('upperarm'); the prim is '<prefix><name>_<side>'.
    position: default canonical position in metres (left side for sided parts).
    parent: role of the parent widget in this part; None = the part's attach widget.
    kind: 'joint' makes a skeleton joint, 'pivot' only places a control-rig pivot.
    bend: canonical direction a positive bend moves the bone toward (its rest +Z).
    twist: number of twist joints generated along the bone that starts here.
    deform: False for end joints that carry no skin weight (tips, ends); PIECES for a joint
        that carries only the rigid pieces it dominates (an eye's eyeball), never skin.
    side: for one of a left/right pair inside a centre part (the eyes), its own side, 'L'
        or 'R'; its role then ends in that side ('eye_L') and is its name, and an 'R'
        widget's position and bend are written as the left one's (mirrored when authored).
    """

    name: str
    position: tuple[float, float, float]
    parent: str | None = None
    kind: str = "joint"
    bend: tuple[float, float, float] = FORWARD
    twist: int = 0
    deform: bool | str = True
    side: str | None = None

    def widget_side(self, part_side: str) -> str:
        return self.side or part_side

    def widget_name(self, part_side: str, prefix: str = "") -> str:
        """The widget's (and its joint's) name in a part instance of that side and prefix."""
        return f"{prefix}{self.name}" if self.side else naming.full_name(self.name, part_side, prefix)


@dataclass(frozen=True)
class PartType:
    """A body part type: its widgets per body plan and how its joints are framed.

    attach: for each plan, the widget role and side rule the part hangs from
            ('chest' -> chest_C; 'hand@side' -> hand_L for a left part).
    planes: (root, mid, end) role triples whose joints bend in the plane of those three
            widgets (two-bone limbs), so FK bends and IK solutions share one plane.
    continues_parent: roles of joints that continue the parent widget's bone (the neck's
            first joint continues the chest): the parent joint aims at them.
    display_radius: widget sphere radius in metres for the default character.
    rig: the part's build stage: given a PartContext, it adds controls, spaces and operators.
    """

    type_name: str
    sided: bool
    layouts: dict[str, tuple[WidgetSpec, ...]]
    attach: dict[str, str | None]
    planes: tuple[tuple[str, str, str], ...] = ()
    continues_parent: tuple[str, ...] = ()
    display_radius: float = 0.015
    description: str = ""
    rig: Callable | None = None  # rig(ctx: usdrig.rig.PartContext): controls and operators

    def layout(self, plan: str) -> tuple[WidgetSpec, ...]:
        """The widgets for a plan; a part foreign to the plan uses its first layout."""
        if plan in self.layouts:
            return self.layouts[plan]
        return next(iter(self.layouts.values()))

    def layout_matching(self, roles: set[str]) -> tuple[str, tuple[WidgetSpec, ...]]:
        """The (plan, layout) a built part instance follows, known by its first widget."""
        for plan, layout in self.layouts.items():
            if layout[0].name in roles:
                return plan, layout
        plan = next(iter(self.layouts))
        return plan, self.layouts[plan]

    def attach_role(self, plan: str) -> str | None:
        if plan in self.attach:
            return self.attach[plan]
        return next(iter(self.attach.values()))

    def roles(self, plan: str) -> list[str]:
        return [w.name for w in self.layout(plan)]

    def spec(self, plan: str, role: str) -> WidgetSpec | None:
        for w in self.layout(plan):
            if w.name == role:
                return w
        return None

    def plane_of(self, role: str) -> tuple[str, str, str] | None:
        """The limb plane a joint is framed in: its root and mid joints use it."""
        for plane in self.planes:
            if role in plane[:2]:
                return plane
        return None
