"""Game-engine joint names (--naming unreal|unity|mixamo): one table per template.

usdrig joint names are '<role>_<side>' (naming.py). Each template's table maps a role to
its name in each engine's convention, with {s} for the side: Unreal's mannequin (UE5
Manny: pelvis, spine_01.., clavicle_l, lowerarm_l, calf_l, foot_l, ball_l, index_01_l),
Unity's humanoid Avatar bones (HumanBodyBones: Hips, LeftUpperArm, LeftIndexProximal) and
Mixamo's rig (mixamorig:Hips, mixamorig:LeftForeArm). None leaves a role unmapped: the
joint keeps its usdrig name (an extra spine joint a convention has no slot for, twist
joints Unity's Avatar does not know, a second arm's prefixed joints). Unity's Avatar and
Mixamo are for bipeds, so the quadruped maps only to Unreal's style. docs/export.md
prints these tables (a test keeps it in step).
"""
from __future__ import annotations

from ..errors import UsdrigError

PROFILES = ("unreal", "unity", "mixamo")
SIDE_WORDS = {"unreal": {"L": "l", "R": "r"}, "unity": {"L": "Left", "R": "Right"},
              "mixamo": {"L": "Left", "R": "Right"}}


def _fingers() -> dict[str, tuple]:
    out: dict[str, tuple] = {}
    for finger, unity, mixamo in (("thumb", "Thumb", "Thumb"), ("index", "Index", "Index"),
                                  ("middle", "Middle", "Middle"), ("ring", "Ring", "Ring"),
                                  ("pinky", "Little", "Pinky")):
        if finger != "thumb":
            out[f"{finger}_meta"] = (f"{finger}_metacarpal_{{s}}", None, None)
        for k, unity_part in ((1, "Proximal"), (2, "Intermediate"), (3, "Distal")):
            out[f"{finger}_0{k}"] = (f"{finger}_0{k}_{{s}}", f"{{s}}{unity}{unity_part}", f"mixamorig:{{s}}Hand{mixamo}{k}")
    return out


# role: (unreal, unity, mixamo)
BIPED: dict[str, tuple] = {
    "root": ("root", None, None),
    "hips": ("pelvis", "Hips", "mixamorig:Hips"),
    "spine_01": ("spine_01", "Spine", "mixamorig:Spine"),
    "spine_02": ("spine_02", "Chest", "mixamorig:Spine1"),
    "spine_03": ("spine_03", None, None),
    "chest": ("spine_04", "UpperChest", "mixamorig:Spine2"),
    "neck_01": ("neck_01", "Neck", "mixamorig:Neck"),
    "neck_02": ("neck_02", None, None),
    "head": ("head", "Head", "mixamorig:Head"),
    "jaw": ("jaw", "Jaw", None),
    "eye": ("eye_{s}", "{s}Eye", "mixamorig:{s}Eye"),
    "clavicle": ("clavicle_{s}", "{s}Shoulder", "mixamorig:{s}Shoulder"),
    "upperarm": ("upperarm_{s}", "{s}UpperArm", "mixamorig:{s}Arm"),
    "upperarm_twist_01": ("upperarm_twist_01_{s}", None, None),
    "upperarm_twist_02": ("upperarm_twist_02_{s}", None, None),
    "forearm": ("lowerarm_{s}", "{s}LowerArm", "mixamorig:{s}ForeArm"),
    "forearm_twist_01": ("lowerarm_twist_01_{s}", None, None),
    "forearm_twist_02": ("lowerarm_twist_02_{s}", None, None),
    "hand": ("hand_{s}", "{s}Hand", "mixamorig:{s}Hand"),
    **_fingers(),
    "thigh": ("thigh_{s}", "{s}UpperLeg", "mixamorig:{s}UpLeg"),
    "thigh_twist_01": ("thigh_twist_01_{s}", None, None),
    "thigh_twist_02": ("thigh_twist_02_{s}", None, None),
    "knee": ("calf_{s}", "{s}LowerLeg", "mixamorig:{s}Leg"),
    "ankle": ("foot_{s}", "{s}Foot", "mixamorig:{s}Foot"),
    "ball": ("ball_{s}", "{s}Toes", "mixamorig:{s}ToeBase"),
}

QUADRUPED: dict[str, tuple] = {
    "root": ("root", None, None),
    "pelvis": ("pelvis", None, None),
    **{f"spine_0{k}": (f"spine_0{k}", None, None) for k in (1, 2, 3)},
    "chest": ("spine_04", None, None),
    **{f"neck_0{k}": (f"neck_0{k}", None, None) for k in (1, 2)},
    "head": ("head", None, None),
    "jaw": ("jaw", None, None),
    **{f"ear_0{k}": (f"ear_0{k}_{{s}}", None, None) for k in (1, 2)},
    "scapula": ("clavicle_{s}", None, None),
    "upperarm": ("upperarm_{s}", None, None),
    "forearm": ("lowerarm_{s}", None, None),
    "carpus": ("hand_{s}", None, None),
    "metacarpus": ("metacarpal_{s}", None, None),
    "front_toe": ("finger_01_{s}", None, None),
    "thigh": ("thigh_{s}", None, None),
    "shin": ("calf_{s}", None, None),
    "metatarsus": ("foot_{s}", None, None),
    "hind_toe": ("ball_{s}", None, None),
    **{f"tail_0{k}": (f"tail_0{k}", None, None) for k in range(1, 6)},
}

TABLES = {"biped": BIPED, "quadruped": QUADRUPED}


def engine_name(name: str, table: dict[str, tuple], profile: str) -> str:
    """A joint's name in the profile's convention; unmapped joints keep theirs."""
    role, _, side = name.rpartition("_")
    entry = table.get(role) if side in ("L", "R", "C") else None
    pattern = entry[PROFILES.index(profile)] if entry else None
    if pattern is None or (side == "C") == ("{s}" in pattern):
        return name
    return pattern.replace("{s}", SIDE_WORDS[profile].get(side, ""))


def rename(names: list[str], template: str | None, profile: str, where: str) -> list[str]:
    if profile not in PROFILES:
        raise UsdrigError(f"--naming must be one of {', '.join(PROFILES)}, not '{profile}'")
    if template not in TABLES:
        raise UsdrigError(f"{where}: --naming needs the template the rig was built from (customLayerData usdrig "
                          f"template: {', '.join(TABLES)}), not {template!r}")
    out = [engine_name(n, TABLES[template], profile) for n in names]
    seen: dict[str, str] = {}
    for old, new in zip(names, out):
        if new in seen:
            raise UsdrigError(f"{where}: --naming {profile} gives joints {seen[new]} and {old} one name, {new}")
        seen[new] = old
    return out
