"""The registry of body part types and the body plans built from them.

Adding a part type: write one module defining PART (see docs/adding-a-part.md) and add
it to _MODULES below.
"""
from . import arm, ear, eyes, front_leg, hand, hind_leg, jaw, leg, neck, root, spine, tail
from .base import PartType, WidgetSpec

_MODULES = (root, spine, neck, jaw, eyes, arm, hand, leg, front_leg, hind_leg, tail, ear)

REGISTRY: dict[str, PartType] = {m.PART.type_name: m.PART for m in _MODULES}

# Each plan lists (part type, side); sided parts get their right-side twin automatically.
PLANS: dict[str, tuple[tuple[str, str], ...]] = {
    "biped": (("root", "C"), ("spine", "C"), ("neck", "C"), ("jaw", "C"), ("eyes", "C"),
              ("arm", "L"), ("hand", "L"), ("leg", "L")),
    "quadruped": (("root", "C"), ("spine", "C"), ("neck", "C"), ("jaw", "C"), ("ear", "L"),
                  ("tail", "C"), ("front_leg", "L"), ("hind_leg", "L")),
}

# The default character size of each plan (metres), as `init --height` means it:
# biped: standing height to the top of the head; quadruped: height at the withers.
DEFAULT_HEIGHT = {"biped": 1.8, "quadruped": 0.62}


def part_type(name: str) -> PartType:
    from ..errors import UsdrigError

    if name not in REGISTRY:
        raise UsdrigError(f"unknown body part type '{name}' (known: {', '.join(sorted(REGISTRY))})")
    return REGISTRY[name]


__all__ = ["REGISTRY", "PLANS", "DEFAULT_HEIGHT", "PartType", "WidgetSpec", "part_type"]
