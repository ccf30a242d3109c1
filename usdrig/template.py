"""Widget templates: authoring a part's widgets, and the plan templates built from them.

`templates/biped.usda` and `templates/quadruped.usda` are generated here from the part
modules (`python -m usdrig.template` rewrites them; a test checks they are current), and
`init` writes the same layer, scaled and converted, beside the user's widget layer.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pxr import Gf, Sdf, Usd, UsdGeom

from . import display, naming, schema
from .checks import number
from .errors import UsdrigError
from .layers import Conventions, apply_conventions
from .parts import DEFAULT_HEIGHT, PLANS, REGISTRY, PartType, part_type

WIDGETS_ROOT = "/Widgets"
TEMPLATE_FORMAT = 1
MIRROR = np.diag([-1.0, 1.0, 1.0])
MAX_COORDINATE = 1e7  # stage units: beyond this a widget is a typo, not a character
MIN_HEIGHT = 1e-3  # stage units: below this the finger bones vanish in the 9 decimals widgets are written with


def checked_height(value, conv: Conventions, what: str) -> float:
    """A character height in metres that makes a character of MIN_HEIGHT to MAX_COORDINATE
    stage units (widgets beyond that are typos, or vanish in their 9 written decimals)."""
    height = number(value, what, positive=True)
    size = height / conv.meters_per_unit
    if not MIN_HEIGHT <= size <= MAX_COORDINATE:
        raise UsdrigError(f"{what} is too {'small' if size < MIN_HEIGHT else 'large'} ({height:g} m is {size:g} "
                          f"stage units; {MIN_HEIGHT:g} to {MAX_COORDINATE:g} allowed)")
    return height


@dataclass(frozen=True)
class Placement:
    """Where a part instance goes: its parent widget, and how default positions map to the stage.

    stage position = conv.to_stage(canonical * scale) + offset
    """

    parent_path: Sdf.Path
    scale: float
    offset: np.ndarray
    conv: Conventions


def canonical_position(spec_position, side: str) -> np.ndarray:
    p = np.asarray(spec_position, float)
    return MIRROR @ p if side == "R" else p


def author_part_widgets(stage: Usd.Stage, part: PartType, plan: str, side: str, index: int,
                        where: Placement) -> list[Sdf.Path]:
    """Define one part instance's widgets (nested by anatomy) on the stage's edit target."""
    prefix = naming.instance_prefix(part.type_name, index)
    instance = naming.part_instance(part.type_name, side, index)
    paths: dict[str, Sdf.Path] = {}
    created = []
    for spec in part.layout(plan):
        parent_path = paths[spec.parent] if spec.parent else where.parent_path
        name, widget_side = spec.widget_name(side, prefix), spec.widget_side(side)
        path = parent_path.AppendChild(name)
        world = where.conv.to_stage(canonical_position(spec.position, widget_side) * where.scale) + where.offset
        parent_world = UsdGeom.Xformable(stage.GetPrimAtPath(parent_path)).ComputeLocalToWorldTransform(
            Usd.TimeCode.Default()) if parent_path != Sdf.Path(WIDGETS_ROOT) else Gf.Matrix4d(1)
        local = parent_world.GetInverse().Transform(Gf.Vec3d(*world))
        xform = UsdGeom.Xform.Define(stage, path)
        xform.AddTranslateOp().Set(Gf.Vec3d(*(round(float(v), 9) + 0.0 for v in local)))
        prim = xform.GetPrim()
        prim.AddAppliedSchema(schema.WIDGET_API)
        prim.CreateAttribute(schema.WIDGET_NAME, Sdf.ValueTypeNames.Token, variability=Sdf.VariabilityUniform).Set(spec.name)
        prim.CreateAttribute(schema.WIDGET_PART, Sdf.ValueTypeNames.String, variability=Sdf.VariabilityUniform).Set(instance)
        prim.CreateAttribute(schema.WIDGET_PART_TYPE, Sdf.ValueTypeNames.Token, variability=Sdf.VariabilityUniform).Set(part.type_name)
        prim.CreateAttribute(schema.WIDGET_SIDE, Sdf.ValueTypeNames.Token, variability=Sdf.VariabilityUniform).Set(
            widget_side)
        prim.CreateAttribute(schema.WIDGET_KIND, Sdf.ValueTypeNames.Token, variability=Sdf.VariabilityUniform).Set(spec.kind)
        bend = where.conv.direction(canonical_position(spec.bend, widget_side))
        prim.CreateAttribute(schema.WIDGET_BEND, Sdf.ValueTypeNames.Vector3d, variability=Sdf.VariabilityUniform).Set(
            Gf.Vec3d(*(round(float(v), 9) + 0.0 for v in bend)))
        if widget_side in ("L", "R"):
            prim.CreateRelationship(schema.WIDGET_MIRROR, custom=False).SetTargets([_mirror_path(path)])
        link = None if parent_path == Sdf.Path(WIDGETS_ROOT) else Gf.Vec3d(*(0.0 - round(float(v), 9) for v in local))
        display.author_display(stage, path, widget_side, spec.kind,
                               part.display_radius * where.scale / where.conv.meters_per_unit, link)
        paths[spec.name] = path
        created.append(path)
    return created


def _mirror_path(path: Sdf.Path) -> Sdf.Path:
    """The partner's path: every element's side suffix swapped (the right arm under the right clavicle)."""
    elements = [naming.mirror_name(e) for e in path.pathString.strip("/").split("/")]
    return Sdf.Path("/" + "/".join(elements))


def attach_name(part: PartType, plan: str, side: str) -> str | None:
    role = part.attach_role(plan)
    if role is None:
        return None
    if role.endswith("@side"):
        return naming.full_name(role[: -len("@side")], side)
    return naming.full_name(role, "C")


def default_attach_position(part: PartType, plan: str, side: str) -> np.ndarray:
    """Canonical default position of the widget a part hangs from (origin for the root)."""
    name = attach_name(part, plan, side)
    if name is None:
        return np.zeros(3)
    role, attach_side = name.rsplit("_", 1)
    for other in REGISTRY.values():
        spec = other.spec(plan, role) if plan in other.layouts else None
        if spec is not None:
            return canonical_position(spec.position, attach_side)
    return np.zeros(3)


def plan_instances(plan: str, parts: list[str] | None = None) -> list[tuple[PartType, str]]:
    """The (part type, side) instances of a plan, left before right, restricted to `parts`."""
    if plan not in PLANS:
        raise UsdrigError(f"unknown template '{plan}' (known: {', '.join(sorted(PLANS))})")
    wanted = None if parts is None else set(parts)
    if wanted is not None:
        known = {t for t, _ in PLANS[plan]}
        for name in sorted(wanted - known):
            part_type(name)  # unknown type: its own error
            raise UsdrigError(f"part '{name}' is not in the {plan} template "
                              f"(add it later with `usdrig widgets add`)")
    out = []
    for type_name, side in PLANS[plan]:
        if wanted is not None and type_name not in wanted:
            continue
        part = REGISTRY[type_name]
        out.append((part, side))
        if part.sided:
            out.append((part, naming.mirror_side(side)))
    return out


def template_layer(plan: str, parts: list[str] | None = None, height: float | None = None,
                   conv: Conventions = Conventions()) -> Sdf.Layer:
    """The template widget layer of a plan, at a height (metres) and in a stage convention."""
    instances = plan_instances(plan, parts)
    default = DEFAULT_HEIGHT[plan]
    if conv.up_axis not in ("Y", "Z"):
        raise UsdrigError(f"--up-axis must be Y or Z, not {conv.up_axis}")
    number(conv.meters_per_unit, "--meters-per-unit", positive=True)
    height = checked_height(default if height is None else height, conv, "--height")
    layer = Sdf.Layer.CreateAnonymous(f"{plan}.usda")
    stage = Usd.Stage.Open(layer)
    apply_conventions(stage, conv)
    root = UsdGeom.Xform.Define(stage, WIDGETS_ROOT)
    stage.SetDefaultPrim(root.GetPrim())
    layer.customLayerData = {"usdrig": {"role": "template", "plan": plan, "height": height,
                                        "format": TEMPLATE_FORMAT}}
    names: dict[str, Sdf.Path] = {}
    scale = height / default
    for part, side in instances:
        attach = attach_name(part, plan, side)
        if attach is None:
            parent_path = Sdf.Path(WIDGETS_ROOT)
        elif attach in names:
            parent_path = names[attach]
        else:
            raise UsdrigError(f"part '{part.type_name}' needs widget '{attach}': include the part that makes it")
        where = Placement(parent_path, scale, np.zeros(3), conv)
        for path in author_part_widgets(stage, part, plan, side, 1, where):
            names[path.name] = path
    return layer


def regenerate(folder=None) -> list[str]:
    """Rewrite templates/<plan>.usda for every plan (the committed defaults)."""
    from pathlib import Path

    from .atomic import AtomicWriter
    from .resources import templates_dir

    folder = Path(folder) if folder else templates_dir()
    written = []
    with AtomicWriter() as writer:
        for plan in PLANS:
            target = folder / f"{plan}.usda"
            writer.add_text(target, template_layer(plan).ExportToString())
            written.append(str(target))
    return written


if __name__ == "__main__":
    for path in regenerate():
        print(path)
