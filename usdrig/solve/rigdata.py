"""Read a rig from a composed USD stage: skeleton, control transforms, operators.

Everything the evaluator needs comes from USD prims (no build-time state), so a
generated, hand-edited or partly deleted rig evaluates the same way. Dangling targets
(a deleted or deactivated part) are dropped; the operators that need them then do
nothing, which is what isolation requires. A target missing inside a part that is still
there, or a skeleton transform that is singular, is a broken rig: a one-line error.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from pxr import Sdf, Usd, UsdGeom, UsdSkel

from .. import schema
from ..errors import UsdrigError
from .mathx import degenerate
from .xforms import LocalXform

JOINT_OPERATORS = ("UsdrigFkDriver", "UsdrigTwoBoneIk", "UsdrigSplineIk", "UsdrigTwistDistribution")


@dataclass
class OperatorData:
    prim: Usd.Prim
    type_name: str
    order: int
    first_joint: int
    joints: list[int] = field(default_factory=list)


@dataclass
class RigData:
    file: str
    stage: Usd.Stage
    skeleton: UsdSkel.Skeleton
    tokens: list[str]
    parents: np.ndarray
    rest_local: np.ndarray  # (n, 4, 4)
    bind_world: np.ndarray  # (n, 4, 4)
    skel_to_world: np.ndarray  # the skeleton prim's world transform
    xforms: dict[Sdf.Path, LocalXform]
    xform_order: list[Sdf.Path]
    xform_parent: dict[Sdf.Path, Sdf.Path | None]
    constraints: dict[Sdf.Path, Usd.Prim]  # constrained prim -> constraint
    driven_keys: list[Usd.Prim]
    operators: list[OperatorData]

    def joint_index(self, token: str, where: Usd.Prim) -> int:
        try:
            return self._index[token]
        except KeyError:
            raise UsdrigError(f"{self.file}:{where.GetPath()}: names joint '{token}' that the skeleton lacks") from None

    def __post_init__(self):
        self._index = {t: i for i, t in enumerate(self.tokens)}
        self.children = [[] for _ in self.tokens]
        for i, p in enumerate(self.parents):
            if p >= 0:
                self.children[p].append(i)


def _targets(prim: Usd.Prim, name: str) -> list[Sdf.Path]:
    rel = prim.GetRelationship(name)
    return list(rel.GetForwardedTargets()) if rel else []


def target_prim(stage: Usd.Stage, prim: Usd.Prim, name: str) -> Usd.Prim | None:
    targets = _targets(prim, name)
    if not targets:
        return None
    found = stage.GetPrimAtPath(targets[0].GetPrimPath())
    return found if found and found.IsActive() else None


def resolve_attr(stage: Usd.Stage, path: Sdf.Path) -> Usd.Attribute | None:
    """The attribute at a property path, or None when it (or its prim) is gone or inactive."""
    owner = stage.GetPrimAtPath(path.GetPrimPath())
    if not owner or not owner.IsActive():
        return None
    attr = owner.GetAttribute(path.name)
    return attr if attr else None


def target_attr(stage: Usd.Stage, prim: Usd.Prim, name: str) -> Usd.Attribute | None:
    targets = _targets(prim, name)
    return resolve_attr(stage, targets[0]) if targets else None


def find_skeleton(stage: Usd.Stage, file: str) -> UsdSkel.Skeleton:
    default = stage.GetDefaultPrim()
    roots = [default] if default else list(stage.GetPseudoRoot().GetChildren())
    for root in roots:
        for prim in Usd.PrimRange(root):
            if prim.IsA(UsdSkel.Skeleton):
                return UsdSkel.Skeleton(prim)
    raise UsdrigError(f"{file}: no UsdSkel Skeleton found")


def read(stage: Usd.Stage, file: str = "<stage>") -> RigData:
    skel = find_skeleton(stage, file)
    tokens = [str(t) for t in (skel.GetJointsAttr().Get() or [])]
    if not tokens:
        raise UsdrigError(f"{file}:{skel.GetPath()}: skeleton has no joints")
    topology = UsdSkel.Topology(tokens)
    ok, why = topology.Validate()
    if not ok:
        raise UsdrigError(f"{file}:{skel.GetPath()}: invalid joint topology ({why})")
    rest = np.array([np.array(m) for m in (skel.GetRestTransformsAttr().Get() or [])], float)
    bind = np.array([np.array(m) for m in (skel.GetBindTransformsAttr().Get() or [])], float)
    if rest.shape != (len(tokens), 4, 4) or bind.shape != (len(tokens), 4, 4):
        raise UsdrigError(f"{file}:{skel.GetPath()}: restTransforms/bindTransforms do not match the joints")
    for name, matrices in (("restTransforms", rest), ("bindTransforms", bind)):
        bad = np.flatnonzero(degenerate(matrices))
        if len(bad):
            raise UsdrigError(f"{file}:{skel.GetPath()}: {name} of joint {tokens[int(bad[0])]} is singular "
                              f"(scaled to zero) or not finite")
    parents = np.array([topology.GetParent(i) for i in range(len(tokens))])
    skel_world = np.array(UsdGeom.Xformable(skel).ComputeLocalToWorldTransform(Usd.TimeCode.Default()), float)

    root = stage.GetDefaultPrim() or skel.GetPrim().GetParent()
    xforms: dict[Sdf.Path, LocalXform] = {}
    xform_parent: dict[Sdf.Path, Sdf.Path | None] = {}
    constraints: dict[Sdf.Path, Usd.Prim] = {}
    driven_keys: list[Usd.Prim] = []
    operators: list[OperatorData] = []
    index = {t: i for i, t in enumerate(tokens)}
    for prim in Usd.PrimRange(root):
        type_name = prim.GetTypeName()
        if type_name in schema.OPERATOR_TYPES:
            _check_targets(stage, file, prim)
        if prim.IsA(UsdGeom.Xformable) and not prim.IsA(UsdGeom.Gprim) and not prim.IsA(UsdSkel.Skeleton) \
                and prim != root and not prim.IsA(UsdSkel.Root):
            channels = None
            if schema.has_api(prim, schema.CONTROL_API):
                channels = [str(c) for c in prim.GetAttribute(schema.CONTROL_CHANNELS).Get() or []]
            xforms[prim.GetPath()] = LocalXform.read(prim, channels, file)
            parent = prim.GetParent()
            resets = xforms[prim.GetPath()].resets  # '!resetXformStack!': ignores the parents
            xform_parent[prim.GetPath()] = parent.GetPath() if parent.GetPath() in xforms and not resets else None
        elif type_name == "UsdrigConstraint":
            constrained = target_prim(stage, prim, "usdrig:constrained")
            if constrained is not None:
                constraints[constrained.GetPath()] = prim
        elif type_name == "UsdrigDrivenKey":
            driven_keys.append(prim)
        elif type_name in JOINT_OPERATORS:
            joints = _operator_joints(prim, type_name)
            idx = []
            for token in joints:
                if token not in index:
                    raise UsdrigError(f"{file}:{prim.GetPath()}: names joint '{token}' that the skeleton lacks")
                idx.append(index[token])
            order = prim.GetAttribute("usdrig:order").Get()
            operators.append(OperatorData(prim, type_name, int(order or 0), min(idx) if idx else 0, idx))
    operators.sort(key=lambda o: (o.order, o.first_joint, str(o.prim.GetPath())))
    order = _xform_order(xforms, xform_parent, constraints, stage, file)
    return RigData(file, stage, skel, tokens, parents, rest, bind, skel_world, xforms, order, xform_parent,
                   constraints, driven_keys, operators)


def _check_targets(stage: Usd.Stage, file: str, prim: Usd.Prim) -> None:
    """Every target of an operator is on the stage, or gone with its part: under a
    deactivated prim, or where a deleted part was (isolation drops those). A target missing
    inside a part that is there is a broken rig, not a removed part."""
    for rel in prim.GetRelationships():
        for target in rel.GetForwardedTargets():
            owner = stage.GetPrimAtPath(target.GetPrimPath())
            if owner:
                if target.IsPropertyPath() and not owner.GetProperty(target.name):
                    raise UsdrigError(f"{file}:{prim.GetPath()}: {rel.GetName()} targets {target}, an attribute "
                                      f"its prim lacks")
            elif not _gone_with_part(stage, target.GetPrimPath()):
                raise UsdrigError(f"{file}:{prim.GetPath()}: {rel.GetName()} targets {target.GetPrimPath()}, "
                                  f"which does not exist")


def _gone_with_part(stage: Usd.Stage, path: Sdf.Path) -> bool:
    """A missing prim path lies under a deactivated prim, or starts where a part would be
    (its deepest prim on the stage holds the body parts)."""
    deepest = stage.GetPseudoRoot()
    for prefix in path.GetPrefixes():
        found = stage.GetPrimAtPath(prefix)
        if not found:
            break
        if not found.IsActive():
            return True
        deepest = found
    return any(schema.has_api(child, schema.PART_API) for child in deepest.GetAllChildren())


def _operator_joints(prim: Usd.Prim, type_name: str) -> list[str]:
    if type_name == "UsdrigFkDriver":
        token = prim.GetAttribute("usdrig:joint").Get()
        return [str(token)] if token else []
    joints = [str(t) for t in (prim.GetAttribute("usdrig:joints").Get() or [])]
    if type_name == "UsdrigTwistDistribution":
        for name in ("usdrig:source", "usdrig:reference"):
            value = prim.GetAttribute(name).Get()
            if value:
                joints.append(str(value))
    return joints


def _xform_order(xforms, parent, constraints, stage, file) -> list[Sdf.Path]:
    """Parents and constraint targets before what depends on them; cycles are errors."""
    deps: dict[Sdf.Path, list[Sdf.Path]] = {}
    for path in xforms:
        d = [parent[path]] if parent[path] is not None else []
        if path in constraints:  # its targets, and the base its weights' remainder follows
            for t in _targets(constraints[path], "usdrig:targets") + _targets(constraints[path], "usdrig:base"):
                if t in xforms:
                    d.append(t)
        deps[path] = d
    order: list[Sdf.Path] = []
    state: dict[Sdf.Path, int] = {}
    for start in sorted(xforms, key=str):
        if state.get(start) == 2:
            continue
        stack = [(start, iter(deps[start]))]
        state[start] = 1
        while stack:
            node, it = stack[-1]
            nxt = next(it, None)
            if nxt is None:
                stack.pop()
                state[node] = 2
                order.append(node)
            elif state.get(nxt) == 1:
                cause = constraints.get(node)
                where = cause.GetPath() if cause is not None else node
                raise UsdrigError(f"{file}:{where}: dependency cycle through {nxt} (a constraint targets "
                                  f"something that depends on what it constrains)")
            elif state.get(nxt) is None:
                state[nxt] = 1
                stack.append((nxt, iter(deps[nxt])))
    return order
