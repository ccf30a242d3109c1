"""The one naming scheme: '<prefix><name>_<side>', sides L, R, C; right derives from left."""

SIDES = ("L", "R", "C")
MAX_NAME_BYTES = 63


def full_name(short: str, side: str, prefix: str = "") -> str:
    return f"{prefix}{short}_{side}"


def mirror_side(side: str) -> str:
    return {"L": "R", "R": "L"}.get(side, side)


def mirror_name(name: str) -> str:
    """The partner's name: swaps a trailing _L/_R; centre names map to themselves."""
    for a, b in (("_L", "_R"), ("_R", "_L")):
        if name.endswith(a):
            return name[: -len(a)] + b
    return name


def part_instance(part_type: str, side: str, index: int = 1) -> str:
    """Part instance names: 'arm_L', then 'arm2_L' for a second arm on the same side."""
    return f"{part_type}{'' if index == 1 else index}_{side}"


def instance_prefix(part_type: str, index: int) -> str:
    """Widget/joint name prefix of a part instance; the first instance has none."""
    return "" if index == 1 else f"{part_type}{index}_"


def side_of_instance(instance: str, fallback: str = "C") -> str:
    """The side a part instance's name ends in ('arm_L' -> 'L', 'eyes_C' -> 'C')."""
    side = instance.rsplit("_", 1)[-1]
    return side if side in SIDES else fallback


def prefix_of_instance(instance: str, part_type: str, side: str) -> str:
    """The name prefix of a part instance ('' for 'arm_L', 'arm2_' for 'arm2_L')."""
    stem = instance[: -len(f"_{side}")]
    return "" if stem == part_type else f"{stem}_"


def prefix_of(name: str, role: str, side: str) -> str:
    """The instance prefix of a full name ('arm2_' of 'arm2_hand_L')."""
    return name[: len(name) - len(role) - len(side) - 1]
