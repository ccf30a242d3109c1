"""`usdrig validate`: USD compliance, schema integrity and the rig criteria, for CI gates.

Every finding has a rule id, a severity (error or warning), a prim path and a one-line
message. Rules are listed in RULES (also `usdrig validate --list-rules`); the JSON form
({"file", "ok", "counts", "findings": [{"rule", "severity", "prim", "message"}]}) is stable.
"""
from __future__ import annotations

import os
from collections import Counter
from dataclasses import asdict, dataclass
from functools import lru_cache

import numpy as np
from pxr import Sdf, Usd, UsdGeom, UsdSkel, UsdValidation

from . import behaviour, layerstack, schema, shot_ranges, shot_typos
from .downstream import JOINT_ATTRS, ReadGraph, disjoint_groups, joints_in, part_of
from .errors import UsdrigError
from .layers import open_stage
from .naming import mirror_name
from .rest_stage import rest_stage
from .rig_stack import rig_layer, split_stack, sublayer_tree

BLEND_PREFIXES = ("ikFk", "stretch", "lock", "follow", "neckStretch", "volume", "neckVolume", "autoClavicle",
                  "poleFollow", "springBlend")
REST_TOLERANCE = 1e-6
POSITIVE_FRAMES = 128  # FK controls tested per evaluation batch (bounds the batch's memory)

RULES: dict[str, tuple[str, str]] = {
    "usd.validation": ("error", "every pxr.UsdValidation validator passes (their warnings are warnings)"),
    "layers.metadata": ("error", "shot and animation layers carry their rig's upAxis, metersPerUnit, timeCodesPerSecond"),
    "rig.present": ("error", "a usdrig skeleton has its controls and operators (a plain skeleton: a warning)"),
    "skel.topology": ("error", "joint tokens are valid, unique, parent before child (UsdSkel.Topology)"),
    "skel.leaf-names": ("error", "joint leaf names are unique and at most 63 bytes"),
    "skel.rest-bind": ("error", "restTransforms composed down the hierarchy equal bindTransforms"),
    "skel.skinning": ("error", "skinning primvars are well formed (indices in range, weights normalised)"),
    "schema.targets": ("error", "every operator's relationships and joint tokens resolve"),
    "schema.cycle": ("error", "the rig's dependency graph has no cycle"),
    "control.structure": ("error", "every control has an offset parent, a shape child and a display colour"),
    "control.zero": ("error", "every control's own transform is identity at rest"),
    "control.rotation-order": ("error", "every control with rotation has one typed rotate op (its rotation order)"),
    "control.unique-look": ("error", "no two controls of different purpose share shape and colour"),
    "control.redundant": ("error", "no two drivers act on one joint at the same stack position"),
    "control.ranges": ("error", "attribute limits: 0..1 for blend weights, -180..180 otherwise"),
    "control.uniform-scale": ("error", "a control's scale channel is one uniform positive factor at every sample"),
    "control.positive": ("warning", "a small positive FK rotation bends its bone toward the joint's +Z"),
    "mirror.partners": ("error", "left/right controls have mirror partners placed as mirror images (unless built "
                                 "with --keep-asymmetry)"),
    "rig.rest": ("error", "the rest pose evaluates to the bind pose"),
    "rig.isolation": ("error", "each body part deactivated alone still evaluates and validates"),
    "rig.layers": ("error", "every sublayer a build wrote carries the build hash of the layer naming it"),
    **behaviour.RULES,
    **shot_ranges.RULES,
    **shot_typos.RULES,
}


@dataclass
class Finding:
    rule: str
    severity: str
    prim: str
    message: str


class Report:
    def __init__(self, file: str, rules: set[str]):
        self.file, self.rules, self.findings = file, rules, []

    def add(self, rule: str, prim, message: str, severity: str | None = None) -> None:
        if rule in self.rules:
            self.findings.append(Finding(rule, severity or RULES[rule][0], str(prim), " ".join(message.split())))

    def counts(self) -> dict[str, int]:
        return {s: sum(f.severity == s for f in self.findings) for s in ("error", "warning")}

    def as_dict(self) -> dict:
        counts = self.counts()
        return {"file": self.file, "ok": counts["error"] == 0, "counts": counts,
                "rules": sorted(self.rules), "findings": [asdict(f) for f in self.findings]}


def validate(file: str | os.PathLike, rules: list[str] | None = None) -> Report:
    unknown = sorted(set(rules or []) - set(RULES))
    if unknown:
        raise UsdrigError(f"unknown rule(s): {', '.join(unknown)} (see --list-rules)")
    report = Report(str(file), set(rules) if rules else set(RULES))
    stage = open_stage(file)
    check_stage(stage, report, isolation=True)
    report.findings.sort(key=lambda f: (f.rule, f.prim, f.message))
    return report


def check_stage(stage: Usd.Stage, report: Report, isolation: bool) -> None:
    usd_errors = _usd(stage, report)
    _layer_metadata(stage, report)
    _build_layers(stage, report)
    _unknown_names(stage, report)
    skel = _skeleton(stage, report)
    if skel is None:
        return
    _skinning(stage, skel, report)
    controls = [p for p in stage.Traverse() if schema.has_api(p, schema.CONTROL_API)]
    _rig_present(stage, skel, controls, report)
    _control_rules(stage, controls, report)
    shot_ranges.check(controls, [p for p in stage.Traverse() if p.GetTypeName().startswith("Usdrig")], report)
    _redundant(stage, report)
    _targets(stage, skel, report)
    evaluator = _evaluator(stage, report)
    if evaluator is None:
        return
    _uniform_scale(evaluator, report)  # what eval and bake of this very stage refuse
    shot = stage
    stage = rest_stage(stage, rig_layer(stage), {p.GetPath() for p in controls})  # a shot's pose is not the rest
    if stage is not shot:
        _release(evaluator)
        evaluator = _evaluator(stage, report)
        if evaluator is None:
            return
        skel = UsdSkel.Skeleton(stage.GetPrimAtPath(skel.GetPath()))
        controls = [stage.GetPrimAtPath(p.GetPath()) for p in controls]
    rest_world = _rest(evaluator, report)
    _positive(stage, evaluator, report)
    asymmetric = _kept_asymmetry(stage)  # built to keep the right side as placed: no mirror rules
    _mirror(controls, evaluator, report, asymmetric)
    who = behaviour.Who(stage, evaluator.rig)
    behaviour.on_joint(stage, evaluator, who, report)
    behaviour.soft_ik(stage, evaluator, who, report)
    poses = behaviour.poses(stage, evaluator, controls, report)  # seeded random poses, one batch
    behaviour.finite(poses, who, report)
    behaviour.shear(poses, who, report)
    behaviour.lengths(poses, who, report)
    if not asymmetric:
        behaviour.mirror(poses, who, report)
    behaviour.reach(poses, who, report)
    behaviour.twist(poses, who, report)
    _release(evaluator)
    if isolation and "rig.isolation" in report.rules:
        _isolation(stage, skel, evaluator.rig, rest_world, usd_errors, report)


# --------------------------------------------------------------------------- layer stack

METADATA_FALLBACKS = {"upAxis": str(UsdGeom.GetFallbackUpAxis()), "metersPerUnit": 0.01, "timeCodesPerSecond": 24.0}


def _unknown_names(stage, report) -> None:
    """shot.unknown: each opinion of a shot on a control, op or attribute the rig lacks
    (shot_typos.py; the commands that evaluate a shot refuse the first one)."""
    if shot_typos.RULE not in report.rules:
        return
    for found in shot_typos.find(stage, report.file):
        where = "" if found.file == report.file else f"{found.file}: "
        report.add(shot_typos.RULE, found.prim, where + found.message)


def _metadata(layer: Sdf.Layer, key: str, fallback: bool):
    """A layer's own value of a stage metadatum; USD's fallback when it authors none and
    fallback is asked for (what a stage opened on that layer reports), else None."""
    if layer.pseudoRoot.HasInfo(key):
        return layer.pseudoRoot.GetInfo(key)
    return METADATA_FALLBACKS[key] if fallback else None


def _layer_metadata(stage, report) -> None:
    """Every layer of the stack that is not part of the rig (a shot, an animation layer)
    must agree with the rig's root layer on up axis, units and (where the rig records one)
    frame rate. A layer that sublayers the rig opens as a stage of its own, so what it does
    not author is USD's fallback (metersPerUnit 0.01, upAxis Y): a shot written without
    them shows a metre rig at a hundredth of its size. Layers beside the rig are judged by
    what they author."""
    rig = rig_layer(stage)
    if rig is None:
        return
    own = sublayer_tree(rig)
    for layer in stage.GetLayerStack(includeSessionLayers=False):
        if layer.identifier in own:
            continue
        over_rig = rig.identifier in sublayer_tree(layer)
        for key in METADATA_FALLBACKS:
            expected = _metadata(rig, key, fallback=key != "timeCodesPerSecond")
            value = _metadata(layer, key, fallback=over_rig)
            if expected is None or value is None or value == expected or (
                    isinstance(value, float) and np.isclose(value, expected, rtol=1e-9, atol=0)):
                continue
            authored = "" if layer.pseudoRoot.HasInfo(key) else " (not authored: USD's fallback)"
            # A rig holds no time samples, so a shot at another frame rate moves nothing (USD
            # rescales the rig's times by the ratio): worth a warning, not a failure.
            severity = "warning" if key == "timeCodesPerSecond" else None
            report.add("layers.metadata", "/", f"{layer.GetDisplayName()}: {key} {_shown(value)}{authored} differs "
                       f"from the rig's {_shown(expected)} ({rig.GetDisplayName()})", severity)


def _shown(value) -> str:
    return f"{value:g}" if isinstance(value, float) else str(value)


def _rig_present(stage, skel, controls, report) -> None:
    """A skeleton usdrig built (body parts, or build provenance in the stack) without its
    controls or operators has lost layers of its stack: an error. A skeleton with neither
    (a DCC's export of the deformation skeleton) is not a rig at all: a warning, so a plain
    skeleton still passes, but not under --strict."""
    operators = any(p.GetTypeName() in schema.OPERATOR_TYPES for p in stage.Traverse())
    if controls and operators:
        return
    parts = any(schema.has_api(p, schema.PART_API) for p in stage.Traverse())
    if not (parts or controls or operators or rig_layer(stage) is not None):
        report.add("rig.present", skel.GetPath(), "a plain skeleton: no usdrig body parts, controls or operators "
                   "(not a rig; validate the rig's root layer)", "warning")
        return
    missing = " and ".join(what for what, found in (("controls", controls), ("operators", operators)) if not found)
    report.add("rig.present", skel.GetPath(), f"the rig has no {missing}: a layer of its stack is missing or "
               f"empty (rebuild it, or restore the layer)")


# --------------------------------------------------------------------------- USD and skeleton

@lru_cache(maxsize=1)
def _usd_context() -> UsdValidation.ValidationContext:
    registry = UsdValidation.ValidationRegistry()
    validators = [registry.GetOrLoadValidatorByName(m.name) for m in registry.GetAllValidatorMetadata()]
    return UsdValidation.ValidationContext(validators)


@dataclass(frozen=True)
class UsdError:
    """One pxr.UsdValidation error: where it is reported, the prim it is about (a prim or
    property site's prim; None for a layer or stage site), its severity and message."""

    prim: str
    site: Sdf.Path | None
    severity: str
    message: str


def _usd_errors(target) -> list[UsdError]:
    """Every validator on a stage, or (a list of prims) the prim validators on those prims."""
    out = []
    for error in _usd_context().Validate(target):
        sites = error.GetSites()
        site = None
        if sites and sites[0].IsPrim():
            site = sites[0].GetPrim().GetPath()
        elif sites and sites[0].IsProperty():
            site = sites[0].GetProperty().GetPrimPath()
        severity = "error" if error.GetType() == UsdValidation.ValidationErrorType.Error else "warning"
        name = error.GetValidator().GetMetadata().name if error.GetValidator() else ""
        prim = sites[0].GetPrim().GetPath() if sites and sites[0].IsPrim() else "/"
        out.append(UsdError(str(prim), site, severity, f"{name}: {error.GetMessage()}"))
    return out


def _usd(stage, report) -> list[UsdError]:
    errors = _usd_errors(stage)
    for e in errors:
        report.add("usd.validation", e.prim, e.message, e.severity)
    return errors


def _build_layers(stage, report) -> None:
    """A rig (or character) whose layers come from two builds: mixed by hand or by a writer
    that did not commit them as a unit (see layerstack.py)."""
    layers = {layer.identifier: layer for layer in stage.GetLayerStack(includeSessionLayers=False)}
    for layer in layers.values():
        build, _ = layerstack.stamp(layer)
        for sub in layer.subLayerPaths if build else []:
            child = layers.get(layer.ComputeAbsolutePath(sub))
            child_build, role = layerstack.stamp(child) if child is not None else (None, None)
            if role is not None and child_build != build:
                report.add("rig.layers", "/", f"{sub}: {role} layer of build {child_build}, but "
                           f"{os.path.basename(layer.identifier)} is build {build}")


def _skeleton(stage, report):
    skel = next((UsdSkel.Skeleton(p) for p in stage.Traverse() if p.IsA(UsdSkel.Skeleton)), None)
    if skel is None:
        report.add("skel.topology", "/", "no UsdSkel Skeleton on the stage")
        return None
    tokens = [str(t) for t in (skel.GetJointsAttr().Get() or [])]
    where = skel.GetPath()
    bad = [t for t in tokens if not Sdf.Path.IsValidPathString(t)]
    if bad:
        report.add("skel.topology", where, f"invalid joint tokens: {', '.join(bad[:3])}")
    if len(set(tokens)) != len(tokens):
        report.add("skel.topology", where, "joint tokens are not unique")
    ok, why = UsdSkel.Topology(tokens).Validate()
    if not ok:
        report.add("skel.topology", where, f"invalid topology: {why}")
        return None
    leaves = [t.rsplit("/", 1)[-1] for t in tokens]
    dupes = sorted(n for n, count in Counter(leaves).items() if count > 1)
    if dupes:
        report.add("skel.leaf-names", where, f"repeated leaf names: {', '.join(dupes[:5])}")
    long = [n for n in leaves if len(n.encode("utf-8")) > 63]
    if long:
        report.add("skel.leaf-names", where, f"leaf names over 63 bytes: {', '.join(long[:3])}")
    bind = np.array([np.array(m) for m in (skel.GetBindTransformsAttr().Get() or [])], float)
    rest = np.array([np.array(m) for m in (skel.GetRestTransformsAttr().Get() or [])], float)
    if bind.shape != (len(tokens), 4, 4) or rest.shape != (len(tokens), 4, 4):
        report.add("skel.rest-bind", where, "bindTransforms/restTransforms do not match the joints")
        return None
    topo = UsdSkel.Topology(tokens)
    for i, token in enumerate(tokens):
        p = topo.GetParent(i)
        composed = rest[i] @ bind[p] if p >= 0 else rest[i]
        if np.abs(composed - bind[i]).max() > REST_TOLERANCE:
            report.add("skel.rest-bind", where, f"joint {token}: rest composed differs from bind "
                       f"by {np.abs(composed - bind[i]).max():.3g}")
    return skel


def _skinning(stage, skel, report) -> None:
    count = len(skel.GetJointsAttr().Get())
    for prim in stage.Traverse():
        binding = UsdSkel.BindingAPI(prim)
        indices = binding.GetJointIndicesPrimvar()
        weights = binding.GetJointWeightsPrimvar()
        if not indices or not indices.HasValue():
            continue
        idx = np.array(indices.Get(), int)
        w = np.array(weights.Get(), float) if weights and weights.HasValue() else None
        size = indices.GetElementSize()
        if w is None or len(w) != len(idx) or size < 1 or len(idx) % size:
            report.add("skel.skinning", prim.GetPath(), "jointIndices and jointWeights differ in size or elementSize")
            continue
        if idx.min() < 0 or idx.max() >= count:
            report.add("skel.skinning", prim.GetPath(), f"joint index out of range 0..{count - 1}")
        sums = w.reshape(-1, size).sum(axis=1)
        if not np.all(np.isfinite(w)) or np.abs(sums - 1.0).max() > 1e-5:
            report.add("skel.skinning", prim.GetPath(), f"weights do not sum to 1 (worst {np.abs(sums - 1).max():.3g})")


# --------------------------------------------------------------------------- controls

def _control_rules(stage, controls, report) -> None:
    looks: dict[tuple, tuple[str, str]] = {}
    outer = {layer.identifier for layer in split_stack(stage)[1]}  # layers over or beside the rig
    for prim in controls:
        name, path = prim.GetName(), prim.GetPath()
        parent = prim.GetParent()
        if parent.GetName() == f"{name}_driven":
            parent = parent.GetParent()
        shape = prim.GetChild(f"{name}_shape")
        colour = shape.GetAttribute("primvars:displayColor").Get() if shape else None
        if parent.GetName() != f"{name}_offset" or not parent.IsA(UsdGeom.Xform):
            report.add("control.structure", path, "has no offset Xform parent")
        if not shape or not shape.IsActive() or not shape.IsA(UsdGeom.BasisCurves) or not colour:
            report.add("control.structure", path, "has no BasisCurves shape with a displayColor")
        purpose = prim.GetAttribute(schema.CONTROL_ROLE).Get()
        if colour and purpose:
            key = (str(prim.GetAttribute(schema.CONTROL_SHAPE).Get()), tuple(np.round(np.array(colour[0]), 3)))
            other = looks.setdefault(key, (str(purpose), str(path)))
            if other[0] != purpose:
                report.add("control.unique-look", path, f"purpose {purpose} looks like {other[0]} ({other[1]})")
        has_rotation = False
        xformable = UsdGeom.Xformable(prim)
        if not np.allclose(np.array(xformable.GetLocalTransformation(Usd.TimeCode.Default())), np.eye(4), atol=1e-9):
            report.add("control.zero", path, "its own transform is not the identity at rest")
        pivots = {op.GetName() for op in xformable.GetOrderedXformOps() if op.IsInverseOp()}
        for op in xformable.GetOrderedXformOps():
            if op.GetOpType() == UsdGeom.XformOp.TypeTransform:
                report.add("control.zero", path, f"{op.GetName()}: a control holds no rest matrix (offsets do)")
                continue
            if op.GetName() in pivots:  # a fixed pivot or rotate-axes pair cancels
                continue
            value = np.array(op.Get(Usd.TimeCode.Default()) if op.Get() is not None else 0.0, float)
            expected = 1.0 if op.GetOpType() == UsdGeom.XformOp.TypeScale else 0.0
            if not np.allclose(value, expected, atol=1e-9):
                report.add("control.zero", path, f"{op.GetName()} is {value.tolist()} at rest{_authored_in(op.GetAttr(), outer)}")
            if op.GetOpType().name.startswith("TypeRotate"):
                has_rotation = True
                if op.GetOpType().name in ("TypeRotateX", "TypeRotateY", "TypeRotateZ"):
                    report.add("control.rotation-order", path, f"{op.GetName()}: single-axis rotate, no order")
        channels = [str(c) for c in prim.GetAttribute(schema.CONTROL_CHANNELS).Get() or []]
        if any("rotate" in c.lower() for c in channels) and not has_rotation:
            report.add("control.rotation-order", path, "rotation channel without a typed rotate op")
        for attr in prim.GetAttributes():
            if not attr.GetName().startswith(schema.ATTR_NAMESPACE):
                continue
            short = attr.GetName()[len(schema.ATTR_NAMESPACE):]
            limits = attr.GetHardLimits()
            lo, hi = limits.GetMinimum(), limits.GetMaximum()
            if lo is None and hi is None and attr.GetName() not in channels:
                continue  # not the rig's: a shot's misspelt attribute (shot.unknown)
            expected = (0.0, 1.0) if short.startswith(BLEND_PREFIXES) else (-180.0, 180.0)
            if (lo, hi) != expected:
                report.add("control.ranges", path, f"{short}: limits {lo}..{hi}, expected {expected[0]}..{expected[1]}")


def _authored_in(attr: Usd.Attribute, outer: set[str]) -> str:
    """Where a value off rest comes from, when that is a layer outside the rig (outer: their
    identifiers; a shot's unkeyed pose): the rest rules judge the rig without it, this
    finding names it once."""
    stack = attr.GetPropertyStack(Usd.TimeCode.Default())
    if not stack or stack[0].layer.identifier not in outer:
        return ""
    return f" (a default value in {stack[0].layer.GetDisplayName()}: key it, or the pose is the rig's rest)"


def _redundant(stage, report) -> None:
    slots: dict[tuple, str] = {}
    for prim in stage.Traverse():
        if prim.GetTypeName() != "UsdrigFkDriver":
            continue
        key = (str(prim.GetAttribute("usdrig:joint").Get()), int(prim.GetAttribute("usdrig:order").Get() or 0))
        if key in slots:
            report.add("control.redundant", prim.GetPath(), f"joint {key[0]} at stack position {key[1]} is "
                       f"already driven by {slots[key]}")
        slots.setdefault(key, str(prim.GetPath()))


def _targets(stage, skel, report) -> None:
    tokens = set(str(t) for t in skel.GetJointsAttr().Get())
    for prim in stage.Traverse():
        if not prim.GetTypeName().startswith("Usdrig"):
            continue
        for rel in prim.GetRelationships():
            for target in rel.GetTargets():
                owner = stage.GetPrimAtPath(target.GetPrimPath())
                if not owner:
                    report.add("schema.targets", prim.GetPath(), f"{rel.GetName()} targets missing {target}")
                elif target.IsPropertyPath() and not owner.GetProperty(target.name):
                    report.add("schema.targets", prim.GetPath(), f"{rel.GetName()} targets missing attribute {target}")
        for name in JOINT_ATTRS:
            attr = prim.GetAttribute(name)
            if not attr or attr.Get() is None:
                continue
            value = attr.Get()
            for token in ([value] if isinstance(value, str) else list(value)):
                if str(token) and str(token) not in tokens:  # '' marks an Xform target (targetJoints)
                    report.add("schema.targets", prim.GetPath(), f"{name} names joint '{token}' the skeleton lacks")


# --------------------------------------------------------------------------- evaluation

def _evaluator(stage, report):
    from .solve import Evaluator

    try:
        return Evaluator(stage, report.file, check_scales=False, check_names=False)  # reported as findings instead
    except UsdrigError as exc:
        rule = "schema.cycle" if "cycle" in str(exc) else \
            "control.rotation-order" if "rotate op" in str(exc) else "schema.targets"  # rotations.rotation_channel
        report.add(rule, _prim_named(str(exc), report.file), str(exc))
        return None


def _prim_named(message: str, file: str) -> str:
    """The prim a 'FILE:PATH: what' message names ('/' where it names none); PATH may be
    an attribute's ('/A/b.usdrig:attr:x')."""
    head = message.split(": ")[0].removeprefix(f"{file}:")
    head = head[head.index(":/") + 1:] if ":/" in head else head  # another file's name
    if head.startswith("/") and Sdf.Path.IsValidPathString(head):
        return str(Sdf.Path(head).GetPrimPath())
    return "/"


def _rest(evaluator, report) -> np.ndarray:
    """The joints' worlds at rest (time 0), each checked against its bind pose."""
    world = evaluator.evaluate([0.0]).world[0]
    _rest_findings(evaluator.rig, world, report)
    return world


def _rest_findings(rig, world, report) -> None:
    error = np.abs(world - rig.bind_world).max(axis=(1, 2))
    for i in np.nonzero(error > REST_TOLERANCE)[0]:
        report.add("rig.rest", rig.skeleton.GetPath(), f"joint {rig.tokens[i]} is {error[i]:.3g} off its bind pose at rest")


def _uniform_scale(evaluator, report) -> None:
    """What eval and bake refuse: a control scaled non-uniformly or not positively (solve/scales.py)."""
    for path, message in evaluator.scale_problems():
        report.add("control.uniform-scale", path, message)


def _positive(stage, evaluator, report) -> None:
    """Rotate each FK control +5 degrees about X on the session layer; its bone must bend toward +Z."""
    if "control.positive" not in report.rules:
        return
    rig = evaluator.rig
    drivers = [p for p in stage.Traverse() if p.GetTypeName() == "UsdrigFkDriver"
               and str(p.GetAttribute("usdrig:channels").Get()) == "rotate"]
    children = {}
    for i, p in enumerate(rig.parents):
        if p >= 0:
            children.setdefault(int(p), []).append(i)
    session = stage.GetSessionLayer()
    switches = [a for p in stage.Traverse() if schema.has_api(p, schema.CONTROL_API)
                for a in p.GetAttributes() if a.GetName() == f"{schema.ATTR_NAMESPACE}ikFk"]
    with Usd.EditContext(stage, session):
        for attr in switches:  # FK everywhere, so every FK control acts
            attr.Set(0.0)
    try:
        _positive_each(stage, evaluator, report, drivers, children, session)
    finally:
        with Usd.EditContext(stage, session):
            for attr in switches:
                attr.Clear()


def _positive_each(stage, evaluator, report, drivers, children, session) -> None:
    """All FK controls in one batch, on the session layer: the k-th rotated +5 about X at
    time 2k + 2 and keyed back to its time-0 value one frame either side, every other
    animated input held at its time-0 value. Each of those frames is then the test of one
    control (it rotated, the rest of the rig as at time 0), and the rig is evaluated once
    over all of them rather than once per control."""
    rig = evaluator.rig
    joint_index = {t: i for i, t in enumerate(rig.tokens)}
    cases = []  # (control, rotate op, joint token, joint, child joint)
    for op_prim in drivers:
        control = stage.GetPrimAtPath(op_prim.GetRelationship("usdrig:control").GetTargets()[0])
        if not control or not schema.has_api(control, schema.CONTROL_API):
            continue  # pivots and goals are not animators' FK controls
        rotate = next((o for o in UsdGeom.Xformable(control).GetOrderedXformOps()
                       if o.GetOpType().name.startswith("TypeRotate") and not o.IsInverseOp()), None)
        token = str(op_prim.GetAttribute("usdrig:joint").Get())
        j = joint_index.get(token)
        kids = [k for k in children.get(j, []) if "_twist_" not in rig.tokens[k]]
        if rotate is not None and kids:
            cases.append((control, rotate, token, j, kids[0]))
    if not cases:
        return
    times = 2.0 * np.arange(1, len(cases) + 1)
    held = [(attr, attr.Get(0.0)) for attr, _, _ in evaluator.slots.entries
            if attr is not None and attr.ValueMightBeTimeVarying()]
    keys = [(c[1].GetAttr(), c[1].Get(0.0), t) for c, t in zip(cases, times)]
    with Usd.EditContext(stage, session), Sdf.ChangeBlock():
        for attr, value in held:
            attr.Set(value)
        for attr, value, t in keys:
            for dt in (-1.0, 1.0):
                attr.Set(value, t + dt)
            attr.Set(type(value)(5.0, 0.0, 0.0), t)
    try:
        kids = np.array([c[4] for c in cases])
        moved = np.empty((len(cases), 3))
        for s in range(0, len(cases), POSITIVE_FRAMES):
            world = evaluator.evaluate(times[s:s + POSITIVE_FRAMES], controls=False).world
            part = kids[s:s + POSITIVE_FRAMES]
            moved[s:s + len(part)] = world[np.arange(len(part)), part, 3, :3] - rig.bind_world[part, 3, :3]
    finally:
        with Usd.EditContext(stage, session), Sdf.ChangeBlock():
            for attr, _ in held:
                attr.Clear()
            for attr, _, _ in keys:
                attr.Clear()
    for (control, _, token, j, kid), m in zip(cases, moved):
        if np.dot(m, rig.bind_world[j, 2, :3]) <= 0.0:
            report.add("control.positive", control.GetPath(), f"+5 about X moves {rig.tokens[kid]} away from "
                       f"the bend direction of {token}")


def _kept_asymmetry(stage: Usd.Stage) -> bool:
    """Whether build was asked to keep the right side as placed (--keep-asymmetry)."""
    layer = rig_layer(stage)
    return bool(layer is not None and layer.customLayerData["usdrig"].get("keepAsymmetry"))


def _mirror(controls, evaluator, report, asymmetric: bool) -> None:
    """Every left/right control has its partner and, unless the build kept the right side as
    placed (an asymmetric character, or one standing off the layer's x = 0), sits at its
    mirror image."""
    by_name = {p.GetName(): p for p in controls}
    reflect = np.diag([-1.0, 1.0, 1.0, 1.0])
    for name, prim in by_name.items():
        if not name.endswith(("_L", "_R")):
            continue
        partner = mirror_name(name)
        if partner not in by_name:
            report.add("mirror.partners", prim.GetPath(), f"no mirror partner {partner}")
            continue
        if name.endswith("_R") or asymmetric:
            continue
        left = evaluator.rest_world(prim.GetPath())
        right = evaluator.rest_world(by_name[partner].GetPath())
        if np.abs(right - left @ reflect).max() > 1e-6:
            report.add("mirror.partners", prim.GetPath(), f"{partner} is not placed as its mirror image")


REQUIRED_TARGETS = ("usdrig:control", "usdrig:controlSpace", "usdrig:goal", "usdrig:pole", "usdrig:lockTarget",
                    "usdrig:startControl", "usdrig:midControl", "usdrig:endControl")


def _isolation(stage, skel, rig, rest_world, usd_errors, report) -> None:
    """Each body part deactivated alone (on the session layer) must leave a rig that passes
    the USD, schema and rest checks. The evaluator is rebuilt once per group of parts that
    cannot influence each other (downstream.py), not once per part, and USD's validators
    re-run only where a part's absence can change their verdict; a group that does not
    evaluate is re-checked part by part, so every finding names the part that causes it."""
    parts = {p.GetPath(): p for p in stage.Traverse() if schema.has_api(p, schema.PART_API)}
    _cross_part_needs(stage, parts, report)
    graph = ReadGraph(stage, skel)
    inner: dict[Sdf.Path, list[tuple[str, str, str]]] = {path: [] for path in parts}  # (rule, severity, message)
    for path, errors in _isolated_usd(stage, parts, graph, usd_errors).items():
        inner[path] += [("usd.validation", e.severity, e.message) for e in errors]
    reach = {path: graph.downstream(path) for path in parts}
    for group in disjoint_groups(reach):
        found = _without(stage, group, report.file)
        if found.world is None and len(group) > 1:  # does not evaluate: find which part breaks it
            for path in group:
                inner[path] += _without(stage, [path], report.file).findings
            continue
        for path in group:
            if found.world is None:
                inner[path] += found.findings
                continue
            world = rest_world.copy()  # what the rig without this part alone evaluates to
            joints = joints_in(reach[path])
            world[joints] = found.world[joints]
            rest = Report(report.file, {"rig.rest"})
            _rest_findings(rig, world, rest)
            inner[path] += [(f.rule, f.severity, f.message) for f in rest.findings]
    for path, findings in inner.items():
        for rule, severity, message in findings:
            if severity == "error":
                report.add("rig.isolation", path, f"without {path.name}: [{rule}] {message}")


def _cross_part_needs(stage, parts, report) -> None:
    """A joint operator that needs a prim of another part stops working when that part goes
    (space constraints may target other parts: a missing target just means world space)."""
    for op in stage.Traverse():
        if op.GetTypeName() not in ("UsdrigFkDriver", "UsdrigTwoBoneIk", "UsdrigSplineIk"):
            continue
        home = part_of(op.GetPath(), parts)
        for name in REQUIRED_TARGETS:
            rel = op.GetRelationship(name)
            for target in (rel.GetTargets() if rel else []):
                owner = part_of(target, parts)
                if owner is not None and owner != home:
                    report.add("rig.isolation", op.GetPath(), f"{name} needs {target} of part {owner.GetName()}: "
                               f"removing that part would silently disable this operator")


@dataclass
class Without:
    world: np.ndarray | None  # joint worlds at rest, None when the rig does not evaluate
    findings: list[tuple[str, str, str]]  # (rule, severity, message) of schema and rest checks


def _without(stage, paths, file) -> Without:
    """Evaluate the rig at rest with these parts deactivated on the session layer."""
    session = stage.GetSessionLayer()
    inner = Report(file, {"schema.targets", "schema.cycle", "rig.rest"})
    world = None
    with Usd.EditContext(stage, session), Sdf.ChangeBlock():
        for path in paths:
            stage.GetPrimAtPath(path).SetActive(False)
    try:
        evaluator = _evaluator(stage, inner)
        if evaluator is not None:
            try:
                world = _rest(evaluator, inner)
            except UsdrigError:
                if len(paths) == 1:
                    raise  # as before: a rig that is not finite without a part stops validation
            finally:
                _release(evaluator)
    finally:
        with Usd.EditContext(stage, session), Sdf.ChangeBlock():
            for path in paths:
                stage.GetPrimAtPath(path).ClearActive()
    return Without(world, [(f.rule, f.severity, f.message) for f in inner.findings])


def _release(evaluator) -> None:
    """Stop an evaluator listening to the stage: otherwise every later edit (each part
    switched off) re-scans the caches of every evaluator built so far."""
    evaluator.values.close()


def _isolated_usd(stage, parts, graph, full: list[UsdError]) -> dict[Sdf.Path, list[UsdError]]:
    """USD's verdict on the stage without each part, from one run on the whole stage.

    Deactivating a part removes its prims and changes no other prim's composition. pxr's
    validators judge the stage by its layers and metadata, and a prim by itself, its
    ancestors, its descendants and what its relationships and connections point at. So
    without a part, the errors are the whole stage's minus those about the part's prims,
    except on the part's ancestors and on prims pointing into it, which are validated
    again with the part off (the whole stage again, when the part holds the default prim).
    """
    pointing: dict[Sdf.Path, set[Sdf.Path]] = {path: set() for path in parts}
    for target, owners in graph.referrers.items():
        part = part_of(target, parts)
        if part is not None:
            pointing[part.GetPath()].update(o for o in owners if not o.HasPrefix(part.GetPath()))
    default = stage.GetDefaultPrim().GetPath() if stage.GetDefaultPrim() else None
    session = stage.GetSessionLayer()
    out = {}
    for path in parts:
        again = {p for p in path.GetPrefixes()[:-1]} | pointing[path]
        whole = default is not None and default.HasPrefix(path)
        kept = [] if whole else [e for e in full if e.site is None or not (e.site.HasPrefix(path) or e.site in again)]
        with Usd.EditContext(stage, session):
            stage.GetPrimAtPath(path).SetActive(False)
        try:
            prims = [p for p in map(stage.GetPrimAtPath, sorted(again)) if p and p.IsActive()]
            out[path] = kept + _usd_errors(stage if whole else prims)
        finally:
            with Usd.EditContext(stage, session):
                stage.GetPrimAtPath(path).ClearActive()
    return out
