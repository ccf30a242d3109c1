"""The joint plan: widgets -> joints (names, hierarchy, frames, twist joints) -> UsdSkel.

Joint frames (rows X, Y, Z of the bind rotation):
  +Y aims at the joint's aim child (the next joint of its own part, else the first joint
     of a part that continues it, e.g. the neck continuing the chest);
  +Z is the widget's bend direction made orthogonal to +Y (for two-bone limb joints:
     the in-plane direction of the limb's bend plane, signed by the bend direction);
  +X = Y x Z, so a positive rotation about +X bends the bone toward +Z.
Joints with no aim child take their parent's rotation (tips, ends). Because the right
side's positions and bend directions are exact mirror images, its frames come out as
X_R = -M X_L, Y_R = M Y_L, Z_R = M Z_L (M: x -> -x): proper rotations, mirror images.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from pxr import Gf, Sdf, Usd, UsdSkel, Vt

from . import naming
from .bounds import extent as extent_of
from .errors import UsdrigError
from .frames import cross3
from .resolved import ResolvedWidgets

DEFORM_ATTR = "usdrig:deform"
PIECES_ATTR = "usdrig:deformPieces"  # joints that deform only the rigid pieces they dominate
COLINEAR_SINE = 1e-3  # limbs straighter than ~0.06 degrees have no bend plane
ZERO_LENGTH = 1e-6  # relative to the character's size


@dataclass
class Joint:
    name: str
    parent: int | None
    position: np.ndarray
    rotation: np.ndarray = field(default_factory=lambda: np.eye(3))
    part: str = ""
    role: str = ""
    side: str = "C"
    deform: bool | str = True  # or "pieces" (parts.base.PIECES): only rigid pieces, never skin
    widget: str | None = None  # the widget it came from (None for generated twist joints)
    token: str = ""


@dataclass
class JointPlan:
    joints: list[Joint]
    parts: dict[str, tuple[str, str]]  # instance -> (part type, side)
    pivots: dict[str, dict[str, np.ndarray]] = field(default_factory=dict)  # instance -> role -> position

    def index(self, name: str) -> int:
        for i, j in enumerate(self.joints):
            if j.name == name:
                return i
        raise KeyError(name)

    def bind_matrices(self) -> np.ndarray:
        """World bind transforms (n, 4, 4), USD row-vector convention."""
        out = np.zeros((len(self.joints), 4, 4))
        for i, j in enumerate(self.joints):
            out[i, :3, :3] = j.rotation
            out[i, 3, :3] = j.position
            out[i, 3, 3] = 1.0
        return out

    def rest_matrices(self) -> np.ndarray:
        """Local rest transforms: bind[i] * inverse(bind[parent])."""
        bind = self.bind_matrices()
        rest = bind.copy()
        for i, j in enumerate(self.joints):
            if j.parent is not None:
                rest[i] = bind[i] @ np.linalg.inv(bind[j.parent])
                rest[i, :3, :3] = j.rotation @ self.joints[j.parent].rotation.T
        return rest


def _unit(v: np.ndarray) -> np.ndarray | None:
    n = float(np.linalg.norm(v))
    return None if n < 1e-12 else v / n


def plan_joints(resolved: ResolvedWidgets) -> JointPlan:
    """The skeleton's joints from a resolved widget stage, in parent-before-child order."""
    widgets = resolved.by_name()
    positions = {name: w.position for name, w in widgets.items()}
    joint_widgets = [w for w in widgets.values() if w.kind == "joint"]
    size = _character_size(positions)

    def joint_parent(w):
        p = widgets.get(w.parent) if w.parent else None
        while p is not None and p.kind != "joint":
            p = widgets.get(p.parent) if p.parent else None
        return p

    children: dict[str | None, list] = {}
    for w in joint_widgets:
        p = joint_parent(w)
        children.setdefault(p.name if p else None, []).append(w)
    roots = children.get(None, [])
    if len(roots) != 1:
        names = ", ".join(w.name for w in roots) or "none"
        raise UsdrigError(f"{resolved.file}: the skeleton needs exactly one root joint widget (found: {names})")

    def aim_child(w):
        kids = children.get(w.name, [])
        for k in kids:
            if k.part == w.part:
                return k
        for k in kids:
            if k.continues_parent:
                return k
        return None

    order: list = []
    stack = [roots[0]]
    while stack:
        w = stack.pop()
        order.append(w)
        stack.extend(reversed(children.get(w.name, [])))

    for w in order:  # bone lengths first: a zero-length bone has no direction to frame
        p = joint_parent(w)
        if p is not None and np.linalg.norm(positions[w.name] - positions[p.name]) <= ZERO_LENGTH * size:
            raise UsdrigError(f"{resolved.file}:{w.path}: zero-length bone: '{w.name}' is at the same "
                              f"position as its parent '{p.name}'")

    joints: list[Joint] = []
    index: dict[str, int] = {}
    for w in order:
        p = joint_parent(w)
        pos = positions[w.name].copy()
        parent_index = index[p.name] if p else None
        target = aim_child(w)
        rotation = _frame(resolved, w, target, widgets, joints, parent_index)
        index[w.name] = len(joints)
        joints.append(Joint(w.name, parent_index, pos, rotation, w.part, w.role, w.side, w.deform, w.name))
        for k in range(1, w.twist + 1):
            if target is None:
                break
            t = k / (w.twist + 1)
            twist_name = naming.full_name(f"{w.role}_twist_{k:02d}", w.side,
                                          naming.prefix_of(w.name, w.role, w.side))
            joints.append(Joint(twist_name, index[w.name], pos + t * (positions[target.name] - pos),
                                rotation.copy(), w.part, f"{w.role}_twist_{k:02d}", w.side, True, None))
            index[twist_name] = len(joints) - 1
    _assign_tokens(joints, resolved.file)
    pivots: dict[str, dict[str, np.ndarray]] = {}
    for w in widgets.values():
        if w.kind == "pivot":
            pivots.setdefault(w.part, {})[w.role] = positions[w.name].copy()
    return JointPlan(joints, resolved.parts(), pivots)


def _character_size(positions: dict[str, np.ndarray]) -> float:
    pts = np.array(list(positions.values()))
    return float(np.max(np.ptp(pts, axis=0))) or 1.0


def _frame(resolved, w, aim, widgets, joints, parent_index) -> np.ndarray:
    if aim is None:
        return joints[parent_index].rotation.copy() if parent_index is not None else np.eye(3)
    y = _unit(aim.position - w.position)
    hint = w.bend
    z = None
    if w.plane is not None:
        members = {m.role: m for m in widgets.values() if m.part == w.part}
        a, b, c = (members[r].position for r in w.plane)
        u, f = b - a, c - b
        n = cross3(u, f)
        if np.linalg.norm(n) <= COLINEAR_SINE * np.linalg.norm(u) * np.linalg.norm(f):
            names = ", ".join(members[r].name for r in w.plane)
            raise UsdrigError(f"{resolved.file}:{members[w.plane[1]].path}: colinear limb ({names} lie on one "
                              f"line): bend the joint slightly so the limb has a bend plane")
        z = _unit(cross3(n, y))
        if float(np.dot(z, hint)) < 0.0:
            z = -z
    if z is None:
        for candidate in (hint, resolved.conv.forward, resolved.conv.up):
            z = _unit(candidate - np.dot(candidate, y) * y)
            if z is not None:
                break
    x = cross3(y, z)
    x /= np.linalg.norm(x)
    z = cross3(x, y)
    return np.array([x, y, z])


def _assign_tokens(joints: list[Joint], file: str) -> None:
    seen: dict[str, int] = {}
    for i, j in enumerate(joints):
        if not Sdf.Path.IsValidIdentifier(j.name):
            raise UsdrigError(f"{file}: joint name '{j.name}' is not a valid USD identifier")
        if len(j.name.encode("utf-8")) > naming.MAX_NAME_BYTES:
            raise UsdrigError(f"{file}: joint name '{j.name}' is longer than {naming.MAX_NAME_BYTES} bytes")
        if j.name in seen:
            raise UsdrigError(f"{file}: joint name '{j.name}' is not unique")
        seen[j.name] = i
        j.token = j.name if j.parent is None else f"{joints[j.parent].token}/{j.name}"


def _matrix(m: np.ndarray) -> Gf.Matrix4d:
    return Gf.Matrix4d(*(float(v) + 0.0 for v in m.reshape(-1)))


def skeleton_path(character: str) -> Sdf.Path:
    return Sdf.Path(f"/{character}/Skeleton")


def author_skeleton(stage: Usd.Stage, plan: JointPlan, character: str) -> UsdSkel.Skeleton:
    """Define the Skeleton (joints, names, bind and rest transforms) under an over of the SkelRoot."""
    stage.OverridePrim(f"/{character}")
    skel = UsdSkel.Skeleton.Define(stage, skeleton_path(character))
    skel.CreateJointsAttr(Vt.TokenArray([j.token for j in plan.joints]))
    skel.CreateJointNamesAttr(Vt.TokenArray([j.name for j in plan.joints]))
    skel.CreateBindTransformsAttr(Vt.Matrix4dArray([_matrix(m) for m in plan.bind_matrices()]))
    skel.CreateRestTransformsAttr(Vt.Matrix4dArray([_matrix(m) for m in plan.rest_matrices()]))
    # Which joints take skin weight: not the root, not tips and ends (bind reads this).
    deform = skel.GetPrim().CreateAttribute(DEFORM_ATTR, Sdf.ValueTypeNames.BoolArray, custom=True,
                                            variability=Sdf.VariabilityUniform)
    deform.Set(Vt.BoolArray([bool(j.deform and j.parent is not None) for j in plan.joints]))
    if any(j.deform == "pieces" for j in plan.joints):  # the eyes: eyeballs, never skin
        pieces = skel.GetPrim().CreateAttribute(PIECES_ATTR, Sdf.ValueTypeNames.BoolArray, custom=True,
                                                variability=Sdf.VariabilityUniform)
        pieces.Set(Vt.BoolArray([j.deform == "pieces" for j in plan.joints]))
    skel.CreateExtentAttr(extent_of(np.array([j.position for j in plan.joints])))
    return skel
