"""`usdrig validate`: USD compliance, schema integrity and the rig criteria, for CI gates.

Every finding has a rule id, a severity (error or warning), a prim path and a one-line
message. Rules are listed in RULES (also `usdrig validate --list-rules`); the JSON form
({"file", "ok", "counts", "findings": [{"rule", "severity", "prim", "message"}]}) is stable.
"""
from __future__ import annotations

import os
from dataclasses import asdict, dataclass

import numpy as np
from pxr import Sdf, Usd, UsdGeom, UsdSkel, UsdValidation

from . import schema
from .errors import UsdrigError
from .layers import open_stage

BLEND_PREFIXES = ("ikFk", "stretch", "lock", "follow", "neckStretch")
REST_TOLERANCE = 1e-6

RULES: dict[str, tuple[str, str]] = {
    "usd.validation": ("error", "every pxr.UsdValidation validator passes (their warnings are warnings)"),
    "skel.topology": ("error", "joint tokens are valid, unique, parent before child (UsdSkel.Topology)"),
    "skel.leaf-names": ("error", "joint leaf names are unique and at most 63 bytes"),
    "skel.rest-bind": ("error", "restTransforms composed down the hierarchy equal bindTransforms"),
    "skel.skinning": ("error", "skinning primvars are well formed (indices in range, weights normalised)"),
    "schema.targets": ("error", "every operator's relationships and joint tokens resolve"),
    "schema.cycle": ("error", "the rig's dependency graph has no cycle"),
    "control.structure": ("error", "every control has an offset parent, a shape child and a display colour"),
    "control.zero": ("error", "every control's own transform is identity at rest"),
    "control.rotation-order": ("error", "every control with rotation has a typed rotate op (its rotation order)"),
    "control.unique-look": ("error", "no two controls of different purpose share shape and colour"),
    "control.redundant": ("error", "no two drivers act on one joint at the same stack position"),
    "control.ranges": ("error", "attribute limits: 0..1 for blend weights, -180..180 otherwise"),
    "control.uniform-scale": ("error", "a control's scale channel is one uniform positive factor at every sample"),
    "control.positive": ("warning", "a small positive FK rotation bends its bone toward the joint's +Z"),
    "mirror.partners": ("error", "left/right controls have mirror partners placed as mirror images"),
    "rig.rest": ("error", "the rest pose evaluates to the bind pose"),
    "rig.isolation": ("error", "each body part deactivated alone still evaluates and validates"),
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
    _usd(stage, report)
    skel = _skeleton(stage, report)
    if skel is None:
        return
    _skinning(stage, skel, report)
    controls = [p for p in stage.Traverse() if schema.has_api(p, schema.CONTROL_API)]
    _control_rules(stage, controls, report)
    _redundant(stage, report)
    _targets(stage, skel, report)
    evaluator = _evaluator(stage, report)
    if evaluator is None:
        return
    _rest(evaluator, report)
    _uniform_scale(evaluator, report)
    _positive(stage, evaluator, report)
    _mirror(controls, evaluator, report)
    if isolation and "rig.isolation" in report.rules:
        _isolation(stage, report)


# --------------------------------------------------------------------------- USD and skeleton

def _usd(stage, report) -> None:
    registry = UsdValidation.ValidationRegistry()
    validators = [registry.GetOrLoadValidatorByName(m.name) for m in registry.GetAllValidatorMetadata()]
    for error in UsdValidation.ValidationContext(validators).Validate(stage):
        sites = error.GetSites()
        prim = sites[0].GetPrim().GetPath() if sites and sites[0].IsPrim() else "/"
        severity = "error" if error.GetType() == UsdValidation.ValidationErrorType.Error else "warning"
        report.add("usd.validation", prim, f"{error.GetValidator().GetMetadata().name if error.GetValidator() else ''}: "
                   f"{error.GetMessage()}", severity)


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
    dupes = sorted({n for n in leaves if leaves.count(n) > 1})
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
        for op in UsdGeom.Xformable(prim).GetOrderedXformOps():
            if op.GetOpType() == UsdGeom.XformOp.TypeTransform:
                report.add("control.zero", path, f"{op.GetName()}: a control holds no rest matrix (offsets do)")
                continue
            value = np.array(op.Get(Usd.TimeCode.Default()) if op.Get() is not None else 0.0, float)
            expected = 1.0 if op.GetOpType() == UsdGeom.XformOp.TypeScale else 0.0
            if not np.allclose(value, expected, atol=1e-9):
                report.add("control.zero", path, f"{op.GetName()} is {value.tolist()} at rest")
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
            expected = (0.0, 1.0) if short.startswith(BLEND_PREFIXES) else (-180.0, 180.0)
            if (lo, hi) != expected:
                report.add("control.ranges", path, f"{short}: limits {lo}..{hi}, expected {expected[0]}..{expected[1]}")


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
        for name in ("usdrig:joint", "usdrig:joints", "usdrig:source", "usdrig:reference"):
            attr = prim.GetAttribute(name)
            if not attr or attr.Get() is None:
                continue
            value = attr.Get()
            for token in ([value] if isinstance(value, str) else list(value)):
                if str(token) not in tokens:
                    report.add("schema.targets", prim.GetPath(), f"{name} names joint '{token}' the skeleton lacks")


# --------------------------------------------------------------------------- evaluation

def _evaluator(stage, report):
    from .solve import Evaluator

    try:
        return Evaluator(stage, report.file, check_scales=False)  # reported by _uniform_scale instead
    except UsdrigError as exc:
        rule = "schema.cycle" if "cycle" in str(exc) else "schema.targets"
        prim = str(exc).split(": ")[0].split(":")[-1] if ":/" in str(exc) else "/"
        report.add(rule, prim, str(exc))
        return None


def _rest(evaluator, report) -> None:
    world = evaluator.evaluate([0.0]).world[0]
    error = np.abs(world - evaluator.rig.bind_world).max(axis=(1, 2))
    for i in np.nonzero(error > REST_TOLERANCE)[0]:
        report.add("rig.rest", evaluator.rig.skeleton.GetPath(),
                   f"joint {evaluator.rig.tokens[i]} is {error[i]:.3g} off its bind pose at rest")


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
    rig = evaluator.rig
    for op_prim in drivers:
        control = stage.GetPrimAtPath(op_prim.GetRelationship("usdrig:control").GetTargets()[0])
        if not control or not schema.has_api(control, schema.CONTROL_API):
            continue  # pivots and goals are not animators' FK controls
        rotate = next((o for o in UsdGeom.Xformable(control).GetOrderedXformOps()
                       if o.GetOpType().name.startswith("TypeRotate") and not o.IsInverseOp()), None)
        token = str(op_prim.GetAttribute("usdrig:joint").Get())
        j = rig.tokens.index(token)
        kids = [k for k in children.get(j, []) if "_twist_" not in rig.tokens[k]]
        if rotate is None or not kids:
            continue
        with Usd.EditContext(stage, session):
            rotate.Set(type(rotate.Get())(5.0, 0.0, 0.0))
        try:
            moved = evaluator.evaluate([0.0]).world[0, kids[0], 3, :3] - rig.bind_world[kids[0], 3, :3]
        finally:
            with Usd.EditContext(stage, session):
                rotate.GetAttr().Clear()
        if np.dot(moved, rig.bind_world[j, 2, :3]) <= 0.0:
            report.add("control.positive", control.GetPath(), f"+5 about X moves {rig.tokens[kids[0]]} away from "
                       f"the bend direction of {token}")


def _mirror(controls, evaluator, report) -> None:
    by_name = {p.GetName(): p for p in controls}
    reflect = np.diag([-1.0, 1.0, 1.0, 1.0])
    for name, prim in by_name.items():
        if not name.endswith(("_L", "_R")):
            continue
        partner = name[:-2] + ("_R" if name.endswith("_L") else "_L")
        if partner not in by_name:
            report.add("mirror.partners", prim.GetPath(), f"no mirror partner {partner}")
            continue
        if name.endswith("_R"):
            continue
        left = evaluator.rest_world(prim.GetPath())
        right = evaluator.rest_world(by_name[partner].GetPath())
        if np.abs(right - left @ reflect).max() > 1e-6:
            report.add("mirror.partners", prim.GetPath(), f"{partner} is not placed as its mirror image")


REQUIRED_TARGETS = ("usdrig:control", "usdrig:controlSpace", "usdrig:goal", "usdrig:pole", "usdrig:lockTarget",
                    "usdrig:startControl", "usdrig:midControl", "usdrig:endControl")


def _isolation(stage, report) -> None:
    parts = [p for p in stage.Traverse() if schema.has_api(p, schema.PART_API)]
    # A joint operator that needs a prim of another part stops working when that part goes
    # (space constraints may target other parts: a missing target just means world space).
    for op in stage.Traverse():
        if op.GetTypeName() not in ("UsdrigFkDriver", "UsdrigTwoBoneIk", "UsdrigSplineIk"):
            continue
        home = next((p for p in parts if op.GetPath().HasPrefix(p.GetPath())), None)
        for name in REQUIRED_TARGETS:
            rel = op.GetRelationship(name)
            for target in (rel.GetTargets() if rel else []):
                owner = next((p for p in parts if target.HasPrefix(p.GetPath())), None)
                if owner is not None and owner != home:
                    report.add("rig.isolation", op.GetPath(), f"{name} needs {target} of part {owner.GetName()}: "
                               f"removing that part would silently disable this operator")
    session = stage.GetSessionLayer()
    inner_rules = {"usd.validation", "schema.targets", "schema.cycle", "rig.rest"}
    for part in parts:
        with Usd.EditContext(stage, session):
            part.SetActive(False)
        try:
            inner = Report(report.file, inner_rules)
            _usd(stage, inner)
            evaluator = _evaluator(stage, inner)
            if evaluator is not None:
                _rest(evaluator, inner)
        finally:
            with Usd.EditContext(stage, session):
                stage.GetPrimAtPath(part.GetPath()).ClearActive()
        for f in inner.findings:
            if f.severity == "error":
                report.add("rig.isolation", part.GetPath(), f"without {part.GetName()}: [{f.rule}] {f.message}")
