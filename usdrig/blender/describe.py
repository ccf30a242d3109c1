"""The USD rig as plain data (JSON-able) for the Blender side, which must not load pxr.

Read with pxr through the evaluator's own loading (usdrig.solve), so Blender rebuilds what
the evaluator solves: the same Xforms with their rest worlds and ops, the same constraints
with their resolved targets and weights, the driven keys, and the joint operators in the
evaluator's run order (schedule.py) with each control-rig Xform's phase (how many joint
operators run before it is computed: a control riding on a joint sees the joint there).
Every scalar an operator reads is a value: {"const": x} or {"attr": [bone, property]}, a
custom attribute of a control (which becomes a custom property of its bone).
"""
from __future__ import annotations

import os

import numpy as np
from pxr import Gf, Sdf, Usd, UsdGeom

from .. import schema
from ..errors import UsdrigError
from ..layers import open_stage, stage_metadata
from ..shot import channels
from ..solve import program as P
from ..solve.evaluator import Evaluator
from ..solve.operators import FkDriver, SplineIk, TwistDistribution, TwoBoneIk

FORMAT = 1
_OP_NAMES = {P.TRANSLATE: "translate", P.SCALE: "scale", P.ROTATE_X: "rotateX", P.ROTATE_Y: "rotateY",
             P.ROTATE_Z: "rotateZ", P.ROTATE_XYZ: "rotateXYZ", P.ROTATE_XZY: "rotateXZY", P.ROTATE_YXZ: "rotateYXZ",
             P.ROTATE_YZX: "rotateYZX", P.ROTATE_ZXY: "rotateZXY", P.ROTATE_ZYX: "rotateZYX", P.ORIENT: "orient",
             P.TRANSFORM: "transform"}
_KINDS = {P.PARENT: "parent", P.ORIENT_ONLY: "orient", P.POINT: "point", P.AIM: "aim"}


def _matrix(m) -> list:
    return [[float(x) for x in row] for row in np.asarray(m, float).reshape(4, 4)]


def _floats(values) -> list:
    return [float(x) for x in np.asarray(values, float).reshape(-1)]


class _Values:
    """Slot number -> a value of the description: the attribute it reads, or its constant."""

    def __init__(self, ev: Evaluator, bone_of: dict):
        self.ev, self.bone_of = ev, bone_of
        self.entries: dict[int, tuple] = {}
        slot = 0
        for attr, default, size in ev.slots.entries:
            for k in range(size):
                self.entries[slot + k] = (attr, default, k)
            slot += size

    def __call__(self, slot: int) -> dict:
        attr, default, k = self.entries[int(slot)]
        if attr is None:
            return {"const": float(default)}
        name = attr.GetName()
        owner = attr.GetPrim().GetPath()
        if name.startswith(schema.ATTR_NAMESPACE) and owner in self.bone_of:
            return {"attr": [self.bone_of[owner], name.removeprefix(schema.ATTR_NAMESPACE)]}
        if attr.GetNumTimeSamples():
            raise UsdrigError(f"{self.ev.rig.file}:{owner}: {name} is animated on the rig itself: Blender reads "
                              f"animated values only from control attributes (usdrig:attr:*)")
        value = attr.Get()
        value = default if value is None else value
        return {"const": float(np.asarray(value, float).reshape(-1)[k])}

    def channel(self, slot: int) -> tuple[Sdf.Path, str, int]:
        """(prim, attribute name, component) of an xformOp slot."""
        attr, _, k = self.entries[int(slot)]
        return attr.GetPrim().GetPath(), attr.GetName(), k


def _limits(attr: Usd.Attribute) -> dict:
    limits = attr.GetMetadata("limits") or {}
    out = {}
    for group, prefix in (("hard", ""), ("soft", "soft_")):
        for key, name in (("minimum", "min"), ("maximum", "max")):
            value = limits.get(group, {}).get(key)
            if value is not None:
                out[prefix + name] = float(value)
    return out


def _control(prim: Usd.Prim, file: str) -> dict:
    from ..control_list import describe as listed

    info = listed(prim)
    for entry in info["attributes"]:
        entry.update(_limits(prim.GetAttribute(entry["attr"])))
    shape = next((c for c in prim.GetChildren() if c.IsA(UsdGeom.BasisCurves)), None)
    if shape is not None:
        curves = UsdGeom.BasisCurves(shape)
        color = curves.GetDisplayColorAttr().Get()
        info["curves"] = {"points": [_floats(p) for p in (curves.GetPointsAttr().Get() or [])],
                         "counts": [int(c) for c in (curves.GetCurveVertexCountsAttr().Get() or [])],
                         "periodic": curves.GetWrapAttr().Get() == UsdGeom.Tokens.periodic,
                         "color": _floats(color[0]) if color else [1.0, 1.0, 1.0],
                         "transform": _matrix(UsdGeom.Xformable(shape).GetLocalTransformation())}
    else:
        info["curves"] = None
    info["channelAttrs"] = [c.attr for c in channels(prim)]
    return info


def _names(ev: Evaluator) -> tuple[dict, list[str]]:
    """Bone names: joints by their leaf names (what Blender's USD importer calls them),
    control-rig Xforms by their prim names; every name once: an Xform that is not a control
    and shares a joint's name (a part's group, 'arm_L') becomes '<name>.xform'."""
    joints = [t.rsplit("/", 1)[-1] for t in ev.rig.tokens]
    taken = set(joints)
    if len(taken) != len(joints):
        raise UsdrigError(f"{ev.rig.file}:{ev.rig.skeleton.GetPath()}: joint leaf names repeat; Blender bones need "
                          f"unique names")
    bone_of = {}
    for path in ev.rig.xform_order:
        name = path.name
        if name in taken and not schema.has_api(ev.stage.GetPrimAtPath(path), schema.CONTROL_API):
            name = f"{name}.xform"
        if name in taken:
            raise UsdrigError(f"{ev.rig.file}:{path}: its name is also a joint's or another Xform's; Blender "
                              f"bones need unique names")
        taken.add(name)
        bone_of[path] = name
    return bone_of, joints


def describe(file: str | os.PathLike) -> dict:
    """The rig of a USD file as a JSON-able dict (format in docs/blender.md)."""
    stage = open_stage(file)
    ev = Evaluator(stage, str(file), keep_schedule=True)
    try:
        return _describe(stage, ev, file)
    finally:  # break the evaluator <-> operators cycle, so the stage goes when the caller lets go
        del ev.constraint_ops, ev.run_order, ev.phases


def _describe(stage: Usd.Stage, ev: Evaluator, file) -> dict:
    if not ev.rig.xforms or not ev.run_order:
        raise UsdrigError(f"{file}:{ev.rig.skeleton.GetPath()}: the skeleton has no rig (no controls or no joint "
                          f"operators): nothing to rebuild in Blender")
    rig = ev.rig
    bone_of, joint_names = _names(ev)
    value = _Values(ev, bone_of)
    meta = stage_metadata(stage)
    out = {"format": FORMAT, "file": os.path.basename(str(file)), "source": os.path.abspath(str(file)),
           "character": stage.GetDefaultPrim().GetName() if stage.GetDefaultPrim() else rig.skeleton.GetPrim().GetParent().GetName(),
           "upAxis": str(meta.get("upAxis", UsdGeom.GetStageUpAxis(stage))),
           "metersPerUnit": float(meta.get("metersPerUnit", UsdGeom.GetStageMetersPerUnit(stage))),
           "fps": float(stage.GetTimeCodesPerSecond()),
           "skeletonToWorld": _matrix(rig.skel_to_world)}
    if stage.HasAuthoredTimeCodeRange():
        out["range"] = [float(stage.GetStartTimeCode()), float(stage.GetEndTimeCode())]
    out["joints"] = [{"name": joint_names[j], "token": rig.tokens[j], "parent": int(rig.parents[j]),
                      "bind": _matrix(rig.bind_world[j])} for j in range(len(rig.tokens))]
    xforms = []
    for path in rig.xform_order:
        prim = stage.GetPrimAtPath(path)
        local = rig.xforms[path]
        ops = []
        for op in local.ops:
            entry = {"name": op.attr.GetName(), "kind": _OP_NAMES[_op_kind(op)], "inverse": bool(op.inverse),
                     "channel": bool(op.channel)}
            if not op.channel:
                entry["value"] = _constant(op)
            ops.append(entry)
        parent = rig.xform_parent[path]
        item = {"name": bone_of[path], "path": str(path), "parent": bone_of[parent] if parent is not None else None,
                "rest": _matrix(ev.rest_world(path)), "ops": ops, "phase": int(ev.phases[path])}
        if schema.has_api(prim, schema.CONTROL_API):
            item["control"] = _control(prim, str(file))
        xforms.append(item)
    out["xforms"] = xforms
    out["constraints"] = [_constraint(c, bone_of, value, ev) for c in ev.constraint_ops.values()]
    out["drivenKeys"] = _driven_keys(ev, bone_of, value)
    out["operators"] = [_operator(op, bone_of, value) for op in ev.run_order]
    return out


def _constant(op) -> list:
    """A constant op's value as floats; an orient's as its rotation's rows (3x3, flattened)."""
    v = op.attr.Get()
    if v is None:
        return _floats(_default(_op_kind(op)))
    if _op_kind(op) == P.ORIENT:
        return _floats(np.array(Gf.Matrix3d(Gf.Rotation(Gf.Quatd(v))), float))
    return _floats(np.array(v))


def _op_kind(op) -> int:
    from ..solve.xforms import OP_KINDS

    return OP_KINDS[op.kind]


def _default(kind: int):
    if kind == P.TRANSFORM:
        return np.eye(4)
    if kind == P.SCALE:
        return np.ones(3)
    return np.zeros(P.OP_SIZE[kind])


def _constraint(c, bone_of: dict, value: _Values, ev: Evaluator) -> dict:
    """A UsdrigConstraint: its targets with their weights (clamped to 0..1 where the weight is
    an attribute or inverted, else used as authored, above 0) and rest positions (an aim's)."""
    targets = []
    for target in c.targets:
        path, slot, inverted, joint = target[0], target[1], target[2], target[-1]
        bounded = bool(target[3]) if len(target) == 5 else True
        rest = ev.rest_world(path) if path is not None else ev.rig.bind_world[joint]
        targets.append({"xform": bone_of[path] if path is not None else None, "joint": int(joint),
                        "weight": value(slot), "inverted": bool(inverted), "bounded": bounded,
                        "restPoint": _floats(np.asarray(rest)[3, :3])})
    kind = _KINDS.get(c.kind)
    if kind is None:
        raise UsdrigError(f"{ev.rig.file}:{c.constrained}: no Blender translation for constraint kind {c.kind}")
    return {"constrained": bone_of[c.constrained], "kind": kind, "targets": targets,
            "base": bone_of[c.base] if c.base is not None else None, "influence": value(c.influence)}


def _driven_keys(ev: Evaluator, bone_of: dict, value: _Values) -> list:
    keys = ev.program.driven_keys
    out = []
    for k in range(len(keys.driver)):
        prim, attr, axis = value.channel(keys.driven[k])
        a, b = keys.first[k], keys.first[k + 1]
        out.append({"driver": value(keys.driver[k]), "driven": bone_of[prim], "op": attr, "axis": int(axis),
                    "xs": _floats(keys.xs[a:b]), "ys": _floats(keys.ys[a:b]), "influence": value(keys.influence[k])})
    return out


def _operator(op, bone_of: dict, value: _Values) -> dict:
    """One joint operator with its rest data (the evaluator's own row) and its inputs."""
    row = op.row(bone_of)
    common = {"prim": str(op.prim.GetPath()), "influence": value(op.influence)}
    if isinstance(op, FkDriver):
        return {"type": "fk", **common, "joint": int(row["joint"]), "control": row["control"],
                "space": row["space"] if row["space"] != -1 else None, "rotateOnly": bool(row["rotate_only"]),
                "parentSpace": bool(row["parent_space"]), "lengthJoint": int(row["length_joint"]),
                **({"length": value(row["length"]), "volume": value(row["volume"]), "carrier": int(row["carrier"]),
                    "carrierScale": float(row["carrier_scale"]), "parentScale": float(row["parent_scale"])}
                   if row["length_joint"] >= 0 else {})}
    if isinstance(op, TwoBoneIk):
        return {"type": "ik", **common, "joints": [int(j) for j in row["joints"]], "goal": row["goal"],
                "pole": row["pole"], "lockTarget": row["lock_target"],
                **{name: value(row[name]) for name in ("stretch", "lock", "twist", "softness", "volume")},
                "lengths": _floats(row["lengths"]), "restReach": float(row["rest_reach"]),
                "signs": _floats(row["signs"]), "carrier": int(row["carrier"]),
                "springEnd": row["spring_end"] if row["spring_end"] != -1 else None, "spring": value(row["spring"]),
                "springV": _floats(row["spring_v"])}
    if isinstance(op, SplineIk):
        return {"type": "spline", **common, "joints": [int(j) for j in row["joints"]], "start": row["start"],
                "end": row["end"], "mid": row["mid"] if row["mid"] != -1 else None,
                "midParent": op.ev.rig.xform_parent.get(op.mid) and bone_of[op.ev.rig.xform_parent[op.mid]],
                "midRest": _floats(row["mid_rest"]), "stretch": value(row["stretch"]), "volume": value(row["volume"]),
                "fractions": _floats(row["fractions"]), "offsets": [_floats(o) for o in row["offsets"]],
                "lengths": _floats(row["lengths"]), "restPoints": [_floats(p) for p in row["rest_points"]],
                "restFrames": [[_floats(r) for r in np.swapaxes(f, 0, 1)] for f in row["rest_frame_t"]],
                "xStart": _floats(row["x_start"]), "xEnd": _floats(row["x_end"]),
                "restLength": float(row["rest_length"]), "carrier": int(row["carrier"]),
                "samples": P.SPLINE_SAMPLES, "frames": P.SPLINE_FRAMES}
    if isinstance(op, TwistDistribution):
        return {"type": "twist", **common, "source": int(row["source"]), "reference": int(row["reference"]),
                "joints": [int(j) for j in row["joints"]], "fractions": _floats(row["fractions"]),
                "axisOnSource": bool(row["axis_on_source"])}
    raise UsdrigError(f"{op.prim.GetPath()}: no Blender translation for {type(op).__name__}")
