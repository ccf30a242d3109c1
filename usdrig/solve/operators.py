"""Each operator prim resolved once, when the rig loads, into its row of the Program.

Resolution follows relationships, turns every input into a slot (its driving attribute,
its authored value, or its default) and derives what depends only on the rest pose. The
maths that runs per frame is in frame_joints.py and frame_controls.py; the schema's doc
strings specify both. A target that is gone (a deleted or deactivated part) makes its
operator inactive, or its constraint target or weight driver drop out, which is what
isolation requires.
"""
from __future__ import annotations

import numpy as np
from pxr import Usd

from ..errors import UsdrigError
from . import mathx
from .frame_joints import curve_frames
from .program import AIM, ORIENT_ONLY, PARENT, POINT, SPLINE_SAMPLES
from .rigdata import resolve_attr, target_attr, target_prim

CONSTRAINT_KINDS = {"parent": PARENT, "orient": ORIENT_ONLY, "point": POINT, "aim": AIM}


def carrier_of(bind: np.ndarray, parents: np.ndarray, joint: int) -> tuple[int, float]:
    """A chain's root's parent joint and its bind scale: its world scale over that is the
    character's scale, which a solver's rest lengths follow (-1, 1.0 at the skeleton root)."""
    parent = int(parents[joint])
    return (parent, float(np.linalg.norm(bind[parent, 0, :3]))) if parent >= 0 else (-1, 1.0)


def input_slot(ev, prim: Usd.Prim, name: str, default: float = 0.0) -> int:
    """A float input: its driving attribute when one is targeted, else its value or default."""
    rel = prim.GetRelationship(f"usdrig:{name}Attr")
    if rel and rel.GetTargets():
        attr = target_attr(ev.stage, prim, f"usdrig:{name}Attr")
        return ev.slots.attribute(attr, 0.0, 1) if attr is not None else ev.slots.constant(0.0)  # driver gone
    attr = prim.GetAttribute(f"usdrig:{name}")
    if attr and attr.HasValue():
        return ev.slots.attribute(attr, default, 1)
    return ev.slots.constant(default)


class Constraint:
    """UsdrigConstraint: weighted, rest-relative target motions onto one Xform."""

    def __init__(self, ev, prim: Usd.Prim, constrained):
        kind = str(prim.GetAttribute("usdrig:kind").Get() or "parent")
        if kind not in CONSTRAINT_KINDS:
            raise UsdrigError(f"{ev.rig.file}:{prim.GetPath()}: unknown constraint kind '{kind}'")
        self.kind = CONSTRAINT_KINDS[kind]
        self.influence = input_slot(ev, prim, "influence", 1.0)
        targets = list(prim.GetRelationship("usdrig:targets").GetForwardedTargets())
        fixed = list(prim.GetAttribute("usdrig:weights").Get() or [])
        rel = prim.GetRelationship("usdrig:weightAttrs")
        weight_paths = list(rel.GetTargets()) if rel else []
        invert = list(prim.GetAttribute("usdrig:invertWeights").Get() or []) \
            if prim.GetAttribute("usdrig:invertWeights") else []
        entries = prim.GetAttribute("usdrig:weightAttrIndices")
        entry_of = list(entries.Get() or []) if entries else list(range(len(targets)))
        joint_tokens = list(prim.GetAttribute("usdrig:targetJoints").Get() or []) \
            if prim.GetAttribute("usdrig:targetJoints") else []
        skeleton = ev.rig.skeleton.GetPath()
        self.targets = []  # (Xform path or None, weight slot, inverted, clamped to 0..1, joint index or -1)
        for i, target in enumerate(targets):
            token = str(joint_tokens[i]) if i < len(joint_tokens) else ""
            joint = -1
            if token:  # the target is a joint of the skeleton
                if target != skeleton:
                    raise UsdrigError(f"{ev.rig.file}:{prim.GetPath()}: target joint '{token}' must be named "
                                      f"on the skeleton {skeleton}, not on {target}")
                joint, target = ev.rig.joint_index(token, prim), None
            elif target not in ev.rig.xforms:
                continue  # a deleted or deactivated part: that target is gone
            entry = entry_of[i] if i < len(entry_of) else -1
            driven = bool(weight_paths) and entry >= 0
            if driven:
                attr = resolve_attr(ev.stage, weight_paths[entry]) if entry < len(weight_paths) else None
                slot = ev.slots.attribute(attr, 0.0, 1) if attr is not None else ev.slots.constant(0.0)
            else:
                slot = ev.slots.constant(float(fixed[i]) if i < len(fixed) else 1.0)
            inverted = bool(invert[i]) if i < len(invert) else False
            self.targets.append((target, slot, inverted, driven or inverted, joint))
        self.constrained = constrained
        base = target_prim(ev.stage, prim, "usdrig:base")
        self.base = base.GetPath() if base is not None and base.GetPath() in ev.rig.xforms else None


class JointOperator:
    """Shared set-up: the prim, its joints, its influence, and xform targets.

    writes: the joints it sets; touches: those and the joints it reads; reads: the
    control-rig Xforms it reads (schedule.py orders operators by these)."""

    def __init__(self, ev, data):
        self.ev, self.prim, self.joints = ev, data.prim, data.joints
        self.influence = input_slot(ev, data.prim, "influence", 1.0)
        self.active = True
        self.writes, self.touches = list(data.joints), list(data.joints)

    @property
    def reads(self) -> list:
        return []

    def xform(self, name: str):
        target = target_prim(self.ev.stage, self.prim, name)
        if target is None or target.GetPath() not in self.ev.rig.xforms:
            self.active = False
            return None
        return target.GetPath()

    def optional_xform(self, name: str):
        target = target_prim(self.ev.stage, self.prim, name)
        return target.GetPath() if target is not None and target.GetPath() in self.ev.rig.xforms else None


class FkDriver(JointOperator):
    def __init__(self, ev, data):
        super().__init__(ev, data)
        self.control = self.xform("usdrig:control")
        self.rotate_only = str(self.prim.GetAttribute("usdrig:channels").Get() or "rotate") == "rotate"
        space = self.prim.GetAttribute("usdrig:space")
        self.parent_space = bool(space) and str(space.Get() or "world") == "parent"
        self.control_space = self.optional_xform("usdrig:controlSpace") if self.parent_space else None
        token = self.prim.GetAttribute("usdrig:lengthJoint")
        token = str(token.Get() or "") if token else ""
        self.length_joint = ev.rig.joint_index(token, self.prim) if token else -1
        if self.length_joint >= 0:
            if ev.rig.parents[self.length_joint] != self.joints[0]:
                raise UsdrigError(f"{ev.rig.file}:{self.prim.GetPath()}: usdrig:lengthJoint {token} is not a child "
                                  f"of the driven joint")
            self.length = input_slot(ev, self.prim, "length")
            self.volume = input_slot(ev, self.prim, "volume", 1.0)
            self.writes = self.touches = [self.joints[0], self.length_joint]

    @property
    def reads(self) -> list:
        return [p for p in (self.control, self.control_space) if p is not None]

    def row(self, index) -> dict:
        """This driver's fields of program.FkDrivers (index: Xform path -> row)."""
        ev, j = self.ev, self.joints[0]
        bind = ev.rig.bind_world
        offset = bind[j] @ np.linalg.inv(ev.rest_world(self.control))
        after = np.eye(4)
        if self.parent_space:
            parent = ev.rig.parents[j]
            parent_rest = bind[parent] if parent >= 0 else np.eye(4)
            space_rest = ev.rest_world(self.control_space) if self.control_space is not None else np.eye(4)
            after = space_rest @ np.linalg.inv(parent_rest)
        space = index[self.control_space] if self.control_space is not None else -1
        return dict(joint=j, control=index[self.control], space=space, rotate_only=self.rotate_only,
                    parent_space=self.parent_space, offset=offset, after=after, **self._length_row())

    def _length_row(self) -> dict:
        """The length channel's fields: the character's scale is carried by the nearest
        ancestor whose own bone has no length channel (a limb's: the joint it hangs from)."""
        if self.length_joint < 0:
            return dict(length_joint=-1, length=-1, volume=-1, carrier=-1, carrier_scale=1.0, parent_scale=1.0)
        ev, j = self.ev, self.joints[0]
        bind, parents = ev.rig.bind_world, ev.rig.parents
        stretchy = {int(parents[t]) for t in ev.length_joints}
        carrier = int(parents[j])
        while carrier >= 0 and carrier in stretchy:
            carrier = int(parents[carrier])
        parent = int(parents[j])
        return dict(length_joint=self.length_joint, length=self.length, volume=self.volume, carrier=carrier,
                    carrier_scale=float(np.linalg.norm(bind[carrier, 0, :3])) if carrier >= 0 else 1.0,
                    parent_scale=float(np.linalg.norm(bind[parent, 0, :3])) if parent >= 0 else 1.0)


class TwoBoneIk(JointOperator):
    def __init__(self, ev, data):
        super().__init__(ev, data)
        if len(self.joints) != 3:
            raise UsdrigError(f"{ev.rig.file}:{self.prim.GetPath()}: two-bone IK needs three joints")
        self.goal = self.xform("usdrig:goal")
        self.pole = self.xform("usdrig:pole")
        self.lock_target = self.optional_xform("usdrig:lockTarget") or self.pole
        self.stretch = input_slot(ev, self.prim, "stretch")
        self.lock = input_slot(ev, self.prim, "lock")
        self.twist = input_slot(ev, self.prim, "twist")
        self.softness = input_slot(ev, self.prim, "softness")
        self.volume = input_slot(ev, self.prim, "volume", 1.0)
        self.spring_end = self.optional_xform("usdrig:springEnd")
        self.spring = input_slot(ev, self.prim, "spring")

    @property
    def reads(self) -> list:
        return [p for p in (self.goal, self.pole, self.lock_target, self.spring_end) if p is not None]

    def row(self, index) -> dict:
        """This chain's fields of program.TwoBoneIks."""
        bind = self.ev.rig.bind_world
        r, m, e = self.joints
        a0, m0, e0 = bind[r, 3, :3], bind[m, 3, :3], bind[e, 3, :3]
        lengths = (np.linalg.norm(m0 - a0), np.linalg.norm(e0 - m0))
        rest_dir = mathx.unit(e0 - a0)
        rest_bend = (m0 - a0) - np.dot(m0 - a0, rest_dir) * rest_dir
        rest_bend_world = rest_bend
        n0 = mathx.unit(np.cross(mathx.unit(rest_bend), rest_dir))
        signs = (np.sign(np.dot(bind[r, 0, :3], n0)) or 1.0, np.sign(np.dot(bind[m, 0, :3], n0)) or 1.0)
        goal_offset = bind[e] @ np.linalg.inv(self.ev.rest_world(self.goal))
        carrier, carrier_scale = carrier_of(bind, self.ev.rig.parents, r)  # carries bend plane and scale
        if carrier >= 0:
            rows = bind[carrier, :3, :3] / carrier_scale
            rest_dir, rest_bend = rest_dir @ rows.T, rest_bend @ rows.T  # into its bind frame
        return dict(joints=self.joints, goal=index[self.goal], pole=index[self.pole],
                    lock_target=index[self.lock_target], goal_offset=goal_offset, stretch=self.stretch,
                    lock=self.lock, twist=self.twist, softness=self.softness, volume=self.volume,
                    rest_reach=float(np.linalg.norm(e0 - a0)), lengths=lengths, carrier=carrier,
                    carrier_scale=carrier_scale, rest_dir=rest_dir, rest_bend=rest_bend, signs=signs,
                    spring=self.spring, spring_end=index[self.spring_end] if self.spring_end is not None else -1,
                    **self._spring_rest(a0, m0, e0, rest_bend_world))

    def _spring_rest(self, a0, m0, end0, rest_bend) -> dict:
        """The spring's rest vectors (schema: UsdrigTwoBoneIk, Spring) in the rest frame of the
        root, the spring end and the pole, and the end joint's bind position in the spring
        end's rest frame (zeros without a spring end)."""
        if self.spring_end is None:
            return dict(spring_v=np.zeros(3), spring_w=np.zeros(3), spring_hold=np.zeros(3))
        spring_rest = self.ev.rest_world(self.spring_end)
        e0 = spring_rest[3, :3]
        x = mathx.unit(e0 - a0)
        y = self.ev.rest_world(self.pole)[3, :3] - a0
        y = y - np.dot(y, x) * x
        if np.linalg.norm(y) < 1e-9 * np.linalg.norm(e0 - a0):
            y = rest_bend - np.dot(rest_bend, x) * x
        y = mathx.unit(y)
        frame = np.array([x, y, np.cross(x, y)])
        third = e0 - end0
        return dict(spring_v=frame @ ((m0 - a0) + third), spring_w=frame @ third,
                    spring_hold=(np.append(end0, 1.0) @ np.linalg.inv(spring_rest))[:3])


class SplineIk(JointOperator):
    def __init__(self, ev, data):
        super().__init__(ev, data)
        if len(self.joints) < 2:
            raise UsdrigError(f"{ev.rig.file}:{self.prim.GetPath()}: spline IK needs two joints or more")
        self.start = self.xform("usdrig:startControl")
        self.end = self.xform("usdrig:endControl")
        self.mid = self.optional_xform("usdrig:midControl")
        self.stretch = input_slot(ev, self.prim, "stretch")
        self.volume = input_slot(ev, self.prim, "volume", 1.0)

    @property
    def reads(self) -> list:
        mid_parent = self.ev.rig.xform_parent.get(self.mid) if self.mid is not None else None
        return [p for p in (self.start, self.end, self.mid, mid_parent) if p is not None]

    def row(self, index) -> dict:
        """This spline's fields of program.SplineIks (per-joint fields as lists)."""
        ev = self.ev
        bind = ev.rig.bind_world
        r = bind[self.joints, 3, :3]
        seg = np.linalg.norm(np.diff(r, axis=0), axis=-1)
        fractions = np.concatenate([[0.0], np.cumsum(seg)]) / seg.sum()
        chord = np.linalg.norm(r[-1] - r[0])
        t0, t1 = mathx.unit(r[1] - r[0]), mathx.unit(r[-1] - r[-2])
        rest_pts = np.array([r[0], r[0] + t0 * chord / 3, r[-1] - t1 * chord / 3, r[-1]])
        x_start, x_end = bind[self.joints[0], 0, :3], bind[self.joints[-1], 0, :3]
        at, frames = np.zeros((len(r), 3)), np.zeros((len(r), 3, 3))
        length = curve_frames(rest_pts, tuple(x_start), tuple(x_end), fractions, at, frames,
                              np.zeros(SPLINE_SAMPLES), np.zeros((SPLINE_SAMPLES, 3)))
        mid = index[self.mid] if self.mid is not None else -1
        carrier, carrier_scale = carrier_of(bind, ev.rig.parents, self.joints[0])
        mid_parent, mid_rest = -1, np.zeros(3)
        if self.mid is not None:  # the mid control's rest position in its parent's rest frame
            parent = ev.rig.xform_parent.get(self.mid)
            mid_rest = ev.rest_world(self.mid)[3, :3]
            if parent is not None:
                mid_parent = index[parent]
                mid_rest = (np.append(mid_rest, 1.0) @ np.linalg.inv(ev.rest_world(parent)))[:3]
        return dict(joints=self.joints, fractions=fractions, offsets=r - at, lengths=list(seg) + [0.0],
                    rest_frame_t=np.swapaxes(frames, -1, -2),
                    rest_rot=bind[self.joints, :3, :3], start=index[self.start], end=index[self.end], mid=mid,
                    inverse_start=np.linalg.inv(ev.rest_world(self.start)),
                    inverse_end=np.linalg.inv(ev.rest_world(self.end)), mid_parent=mid_parent, mid_rest=mid_rest,
                    stretch=self.stretch, volume=self.volume,
                    rest_points=rest_pts, x_start=x_start, x_end=x_end, rest_length=length, carrier=carrier,
                    carrier_scale=carrier_scale)


class TwistDistribution(JointOperator):
    def __init__(self, ev, data):
        super().__init__(ev, data)
        prim = self.prim
        self.source = ev.rig.joint_index(str(prim.GetAttribute("usdrig:source").Get()), prim)
        self.reference = ev.rig.joint_index(str(prim.GetAttribute("usdrig:reference").Get()), prim)
        self.twist_joints = [ev.rig.joint_index(str(t), prim) for t in prim.GetAttribute("usdrig:joints").Get()]
        fractions = list(prim.GetAttribute("usdrig:fractions").Get() or [])
        if len(fractions) != len(self.twist_joints):
            raise UsdrigError(f"{ev.rig.file}:{prim.GetPath()}: needs one fraction per twist joint")
        self.fractions = fractions
        self.writes = list(self.twist_joints)

    def row(self, index) -> dict:
        """This distribution's fields of program.Twists."""
        bind = self.ev.rig.bind_world
        rest_relative_t = (bind[self.source, :3, :3] @ bind[self.reference, :3, :3].T).T
        return dict(source=self.source, reference=self.reference, joints=self.twist_joints,
                    fractions=self.fractions, rest_relative_t=rest_relative_t,
                    axis_on_source=self._below(self.source, self.reference))

    def _below(self, joint: int, other: int) -> bool:
        """Whether `other` is an ancestor of `joint`: then the twist axis is `joint`'s own
        (the hand below the forearm), so bending it about its other axes twists nothing."""
        parents = self.ev.rig.parents
        k = parents[joint]
        while k >= 0 and k != other:
            k = parents[k]
        return k == other


JOINT_OPERATORS = {
    "UsdrigFkDriver": FkDriver,
    "UsdrigTwoBoneIk": TwoBoneIk,
    "UsdrigSplineIk": SplineIk,
    "UsdrigTwistDistribution": TwistDistribution,
}
