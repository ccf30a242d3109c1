"""Authoring straight into an Sdf layer what the Usd API would write, without a stage.

The rig builder writes thousands of properties into two layers nobody reads while they
are being made. Through a Usd.Stage every call is a change notice and a recomposition,
and the build spent most of its time there; specs written here cost a fifth of that.
Each helper makes the specs the Usd call would have made (specifiers, types,
variability, custom flags, xformOpOrder), so the output is the same, byte for byte.
"""
from __future__ import annotations

from pxr import Sdf, Vt

UNIFORM = Sdf.VariabilityUniform
OP_ORDER = "xformOpOrder"
# xformOp type -> value type of its attribute at the precision usdrig authors
OP_TYPES = {"transform": Sdf.ValueTypeNames.Matrix4d, "translate": Sdf.ValueTypeNames.Double3,
            "scale": Sdf.ValueTypeNames.Float3, "rotateXYZ": Sdf.ValueTypeNames.Float3,
            **{f"rotate{order}": Sdf.ValueTypeNames.Float3 for order in ("XZY", "YXZ", "YZX", "ZXY", "ZYX")}}


def define(layer: Sdf.Layer, path: Sdf.Path, type_name: str = "") -> Sdf.PrimSpec:
    """A def of a type, as Usd.Stage.DefinePrim: ancestors that are not defs become typeless defs."""
    spec = layer.GetPrimAtPath(path) or Sdf.CreatePrimInLayer(layer, path)
    spec.specifier = Sdf.SpecifierDef
    if type_name:
        spec.typeName = type_name
    parent = spec.nameParent
    while parent and parent.path != Sdf.Path.absoluteRootPath and parent.specifier != Sdf.SpecifierDef:
        parent.specifier = Sdf.SpecifierDef
        parent = parent.nameParent
    return spec


def attribute(prim: Sdf.PrimSpec, name: str, value_type, value=None, uniform: bool = False,
              custom: bool = False) -> Sdf.AttributeSpec:
    """A new attribute (custom: not declared by the prim's schemas), with its default value."""
    attr = Sdf.AttributeSpec(prim, name, value_type, UNIFORM if uniform else Sdf.VariabilityVarying,
                             declaresCustom=custom)
    if value is not None:
        attr.default = value
    return attr


def relationship(prim: Sdf.PrimSpec, name: str, targets) -> Sdf.RelationshipSpec:
    """A schema relationship with explicit targets (Usd's SetTargets)."""
    rel = prim.layer.GetRelationshipAtPath(prim.path.AppendProperty(name)) or \
        Sdf.RelationshipSpec(prim, name, custom=False)
    rel.targetPathList.explicitItems = list(targets)
    return rel


def add_op(prim: Sdf.PrimSpec, op_type: str, value=None, suffix: str = "", inverse: bool = False,
           value_type=None) -> str:
    """Append an xformOp (UsdGeom.Xformable.AddXformOp); an inverse op names an existing one."""
    name = f"xformOp:{op_type}" + (f":{suffix}" if suffix else "")
    if not inverse:
        attribute(prim, name, value_type or OP_TYPES[op_type], value)
    entry = f"!invert!{name}" if inverse else name
    order = property_of(prim, OP_ORDER)
    if order is None:
        attribute(prim, OP_ORDER, Sdf.ValueTypeNames.TokenArray, Vt.TokenArray([entry]), uniform=True)
    else:
        order.default = Vt.TokenArray(list(order.default) + [entry])
    return name


def apply_schema(prim: Sdf.PrimSpec, api_name: str) -> None:
    """Prepend an applied API schema (Usd.Prim.AddAppliedSchema)."""
    ops = prim.GetInfo("apiSchemas") if prim.HasInfo("apiSchemas") else Sdf.TokenListOp()
    items = list(ops.prependedItems)
    if api_name not in items:
        prim.SetInfo("apiSchemas", Sdf.TokenListOp.Create(prependedItems=items + [api_name]))


def property_of(prim: Sdf.PrimSpec, name: str) -> Sdf.PropertySpec | None:
    """An attribute or relationship of a prim spec by name, or None."""
    return prim.layer.GetPropertyAtPath(prim.path.AppendProperty(name))


def set_custom_data(spec: Sdf.Spec, key_path: str, value) -> None:
    """One customData entry by its ':'-separated key path (Usd's SetCustomDataByKey)."""
    data = dict(spec.customData)
    *outer, leaf = key_path.split(":")
    node = data
    for key in outer:
        node[key] = dict(node.get(key, {}))
        node = node[key]
    node[leaf] = value
    spec.customData = data
