"""Build the control rig: controls layer and operators layer, one part at a time.

Each part type's `rig(ctx)` hook asks a PartContext for controls, spaces and operators;
the context authors them into the two layers under the part's group, keeping the rest
world placement of everything it makes so offsets can be authored relative to parents.
The layers are written as Sdf specs (usdrig/specs.py): no stage is open on them while
they are built, so no edit waits for a recomposition.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pxr import Gf, Sdf, Vt

from . import controls, naming, schema, specs
from .controls import ControlSpec
from .frames import aim_frame, mirrored_rest
from .parts import REGISTRY
from .skeleton import Joint, JointPlan, skeleton_path
from .stack import FK_ORDER, IK_ORDER, TWIST_ORDER


def _tokens(joints) -> Vt.TokenArray:
    return Vt.TokenArray([j.token for j in joints])


def _axes(rest: np.ndarray, axes: np.ndarray) -> tuple[float, float, float, float] | None:
    """The rotation from a control's rest frame to the frame its rotate channel turns in, as a
    quaternion (x, y, z, w); None where they agree (to 1e-12)."""
    relative = axes[:3, :3] @ np.linalg.inv(rest[:3, :3])
    if np.allclose(relative, np.eye(3), atol=1e-12):
        return None
    q = Gf.Matrix3d(*relative.reshape(-1).tolist()).ExtractRotation().GetQuat()
    return tuple(round(float(c), 15) + 0.0 for c in (*q.GetImaginary(), q.GetReal()))


class RigBuilder:
    """Holds the two output stages and what every part has authored so far."""

    def __init__(self, plan: JointPlan, character: str, scale: float, up: np.ndarray, forward: np.ndarray):
        self.plan = plan
        self.up, self.forward = up, forward
        self.character = character
        self.scale = scale  # stage units per metre of the default character
        self.controls_layer = Sdf.Layer.CreateAnonymous("controls.usda")
        self.ops_layer = Sdf.Layer.CreateAnonymous("operators.usda")
        self.rest: dict[Sdf.Path, np.ndarray] = {}
        self.names: dict[str, Sdf.Path] = {}
        self.counts = {"controls": 0, "operators": 0}
        self.world_control: Sdf.Path | None = None  # what 'world' space follows (the root's control)
        self.rig_root = Sdf.Path(f"/{character}/Rig")
        self.rest[self.rig_root] = np.eye(4)
        for layer in (self.controls_layer, self.ops_layer):
            Sdf.CreatePrimInLayer(layer, self.rig_root)  # an over, as Usd.Stage.OverridePrim

    def build(self) -> None:
        first_joint = {}
        for i, j in enumerate(self.plan.joints):
            first_joint.setdefault(j.part, i)
        with Sdf.ChangeBlock():  # one change notice for the whole rig
            for instance in sorted(self.plan.parts, key=lambda inst: first_joint.get(inst, 0)):
                part_type, side = self.plan.parts[instance]
                hook = REGISTRY[part_type].rig
                if hook is not None:
                    hook(PartContext(self, instance, part_type, side))
            self._link_mirrors()

    def _link_mirrors(self) -> None:
        for name, path in sorted(self.names.items()):
            partner = self.names.get(naming.mirror_name(name))
            if partner is not None and partner != path:
                specs.relationship(self.controls_layer.GetPrimAtPath(path), schema.CONTROL_MIRROR, [partner])


@dataclass
class PartContext:
    builder: RigBuilder
    instance: str
    part_type: str
    side: str

    def __post_init__(self):
        self._space_targets: dict[Sdf.Path, list[Sdf.Path | None]] = {}
        self._joints = {j.role: j for j in self.builder.plan.joints if j.part == self.instance}

    # ------------------------------------------------------------------ lookups
    @property
    def group(self) -> Sdf.Path:
        return self.builder.rig_root.AppendChild(self.instance)

    @property
    def controls_group(self) -> Sdf.Path:
        path = self.group.AppendChild(f"{self.instance}_controls")
        if path not in self.builder.rest:
            controls.author_group(self.builder.controls_layer, path)
            self.builder.rest[path] = np.eye(4)
        return path

    @property
    def operators_group(self) -> Sdf.Path:
        path = self.group.AppendChild(f"{self.instance}_operators")
        if not self.builder.ops_layer.GetPrimAtPath(path):
            specs.define(self.builder.ops_layer, path, "Scope")
        return path

    @property
    def scale(self) -> float:
        return self.builder.scale

    def joints(self) -> dict[str, Joint]:
        return dict(self._joints)

    def joint(self, role: str) -> Joint:
        return self._joints[role]

    def bind(self, role: str) -> np.ndarray:
        j = self.joint(role)
        m = np.eye(4)
        m[:3, :3] = j.rotation
        m[3, :3] = j.position
        return m

    def name(self, short: str, side: str | None = None) -> str:
        """A full name; side: a pair member's own side in a centre part (the eyes)."""
        return naming.full_name(short, side or self.side,
                                naming.prefix_of_instance(self.instance, self.part_type, self.side))

    def parent_part_name(self, short: str) -> str:
        """The full name a control of the part this part hangs from would have
        ('fk_hand' -> 'fk_hand_L' for the hand of arm_L, 'arm2_fk_hand_L' for arm2_L)."""
        first = min((self.builder.plan.index(j.name) for j in self.joints().values()))
        parent = self.builder.plan.joints[self.builder.plan.joints[first].parent]
        part_type, side = self.builder.plan.parts[parent.part]
        return naming.full_name(short, side, naming.prefix_of_instance(parent.part, part_type, side))

    def parent_joint(self) -> Joint:
        """The joint of another part that this part hangs from (the hand's: the arm's hand)."""
        first = min((self.builder.plan.index(j.name) for j in self.joints().values()))
        return self.builder.plan.joints[self.builder.plan.joints[first].parent]

    def find(self, name: str) -> Sdf.Path | None:
        """A control of any part by its full name, or None where that part is absent."""
        return self.builder.names.get(name)

    def rest_of(self, path: Sdf.Path) -> np.ndarray:
        return self.builder.rest[path]

    # ------------------------------------------------------------------ controls
    def control(self, short: str, purpose: str, rest: np.ndarray, size: float,
                channels=("rotate",), parent: Sdf.Path | None = None, driven: bool = False,
                pivot: np.ndarray | None = None, axes: np.ndarray | None = None,
                side: str | None = None) -> Sdf.Path:
        """A control under an offset; driven=True puts a '<name>_driven' Xform between them
        whose rotate op takes driven keys (an attribute layer under the animator's control);
        pivot: a world position it rotates about (fixed; default its own origin); axes: a
        world frame its rotate channel turns in (a joint's), while it translates along its
        rest frame's axes (world-aligned goals); side: a pair member's side (the eyes)."""
        parent = parent or self.controls_group
        side = side or self.side
        rest = mirrored_rest(rest, side)
        local_pivot = None
        if pivot is not None:  # into the control's rest frame (row vectors)
            local_pivot = tuple((np.append(np.asarray(pivot, float), 1.0) @ np.linalg.inv(rest))[:3])
        spec = ControlSpec(self.name(short, side), purpose, rest, size * self.scale, tuple(channels), driven,
                           local_pivot, _axes(rest, mirrored_rest(axes, side)) if axes is not None else None)
        path = controls.author_control(self.builder.controls_layer, parent, self.builder.rest[parent], spec,
                                       self.instance, side)
        for ancestor in (path.GetParentPath(), path.GetParentPath().GetParentPath()):
            if ancestor != parent:
                self.builder.rest[ancestor] = rest
        self.builder.rest[path] = rest
        self.builder.names[spec.name] = path
        self.builder.counts["controls"] += 1
        if purpose == "world" and self.builder.world_control is None:
            self.builder.world_control = path
        return path

    def attr(self, control: Sdf.Path, name: str, default: float, lo: float = -180.0, hi: float = 180.0,
             mirror_sign: float = 1.0, *, doc: str, group: str | None = None) -> Sdf.Path:
        """A custom attribute; mirror_sign -1 marks centre attributes whose meaning flips
        in a mirrored pose (a sideways wave).

        `doc` (required, one line) is what the attribute does: it becomes the attribute's
        `documentation` metadata, which usdview and DCCs show and `usdrig controls` lists,
        so it lives here, with the part that knows the meaning. `group` is its
        `displayGroup`: by default 'Space' for the follow* switches, else the part type."""
        prim = self.builder.controls_layer.GetPrimAtPath(control)
        attr = controls.add_attribute(prim, name, default, lo, hi, doc,
                                      group or controls.display_group(name, self.part_type))
        if mirror_sign != 1.0:
            specs.set_custom_data(attr, schema.MIRROR_SIGN, float(mirror_sign))
        channels = specs.property_of(prim, schema.CONTROL_CHANNELS)
        channels.default = Vt.TokenArray(list(channels.default) + [attr.name])
        return attr.path

    def pivot(self, short: str, rest: np.ndarray, parent: Sdf.Path) -> Sdf.Path:
        rest = mirrored_rest(rest, self.side)
        path = controls.author_pivot(self.builder.controls_layer, parent, self.builder.rest[parent], self.name(short),
                                     rest)
        self.builder.rest[path] = rest
        return path

    def space(self, short: str, targets: list, weights: list[float] | None = None, kind: str = "parent",
              parent: Sdf.Path | None = None, rest: np.ndarray | None = None,
              influence_attr: Sdf.Path | None = None, side: str | None = None) -> Sdf.Path:
        """A group whose transform follows targets (control names, or paths of this part's
        Xforms) through a constraint; rest: its rest placement (default its parent's), what
        the constraint blends about and an 'aim' turns about: put it on the control it
        carries (ctx.upright(position)), so a weight between 0 and 1 (and an orient space at
        any weight) turns that control about itself instead of swinging it about the world's
        origin; influence_attr: an attribute that fades the constraint; side: as for
        control()."""
        path = self._space_group(short, parent, rest, side)
        paths = [t if isinstance(t, Sdf.Path) else self.find(t) if t is not None else None for t in targets]
        found = [(t, i) for i, t in enumerate(paths) if t is not None]
        self._space_targets[path] = paths
        w = weights or [1.0] * len(targets)
        self._constraint(self.name(short, side), path, kind, [p for p, _ in found], [""] * len(found),
                         [w[i] for _, i in found], influence_attr)
        return path

    def joint_space(self, short: str, joint: Joint, kind: str = "parent", parent: Sdf.Path | None = None,
                    side: str | None = None, rest: np.ndarray | None = None) -> Sdf.Path:
        """A group that rides on a skeleton joint: its posed world as the joint operators leave
        it, so what hangs below follows the blended skeleton (FK, IK or between). rest: as
        for space() (default: world-aligned on the joint)."""
        path = self._space_group(short, parent, self.upright(joint.position) if rest is None else rest, side)
        self._space_targets[path] = [skeleton_path(self.builder.character)]
        self._constraint(self.name(short, side), path, kind, [skeleton_path(self.builder.character)], [joint.token],
                         [1.0])
        return path

    def _space_group(self, short: str, parent: Sdf.Path | None, rest: np.ndarray | None = None,
                     side: str | None = None) -> Sdf.Path:
        parent = parent or self.controls_group
        name = self.name(short, side)
        parent_rest = self.builder.rest[parent]
        local = None
        if rest is not None:
            rest = mirrored_rest(rest, side or self.side)
            local = rest @ np.linalg.inv(parent_rest)
        path = controls.author_group(self.builder.controls_layer, parent.AppendChild(name), local)
        self.builder.rest[path] = parent_rest if rest is None else rest
        self.builder.names[name] = path  # other parts may follow a space too
        return path

    def _constraint(self, name: str, path: Sdf.Path, kind: str, targets: list[Sdf.Path], joints: list[str],
                    weights: list[float], influence_attr: Sdf.Path | None = None) -> None:
        op = self._operator("UsdrigConstraint", f"{name}_constraint", influence_attr=influence_attr)
        specs.attribute(op, "usdrig:kind", Sdf.ValueTypeNames.Token, kind, uniform=True)
        specs.relationship(op, "usdrig:constrained", [path])
        specs.relationship(op, "usdrig:targets", targets)
        if any(joints):
            specs.attribute(op, "usdrig:targetJoints", Sdf.ValueTypeNames.TokenArray, Vt.TokenArray(joints),
                            uniform=True)
        specs.attribute(op, "usdrig:weights", Sdf.ValueTypeNames.FloatArray, Vt.FloatArray(weights))
        if self.builder.world_control is not None:  # 'world' space follows the world control
            specs.relationship(op, "usdrig:base", [self.builder.world_control])

    # ------------------------------------------------------------------ operators
    def _operator(self, type_name: str, name: str, order: int | None = None,
                  influence_attr: Sdf.Path | None = None) -> Sdf.PrimSpec:
        prim = specs.define(self.builder.ops_layer, self.operators_group.AppendChild(name), type_name)
        specs.relationship(prim, "usdrig:skeleton", [skeleton_path(self.builder.character)])
        specs.attribute(prim, "usdrig:order", Sdf.ValueTypeNames.Int, int(order if order is not None else 0),
                        uniform=True)
        specs.attribute(prim, "usdrig:influence", Sdf.ValueTypeNames.Float, 1.0)
        if influence_attr is not None:
            specs.relationship(prim, "usdrig:influenceAttr", [influence_attr])
        self.builder.counts["operators"] += 1
        return prim

    def fk(self, role: str, control: Sdf.Path, channels: str = "rotate", order: int = FK_ORDER,
           influence_attr: Sdf.Path | None = None, name: str | None = None,
           control_space: Sdf.Path | None = None) -> None:
        """An FK driver; with control_space the control's motion relative to that space is
        applied relative to the joint's parent ('parent' space), so the joint stays attached."""
        j = self.joint(role)
        op = self._operator("UsdrigFkDriver", name or f"drive_{j.name}", order, influence_attr)
        specs.attribute(op, "usdrig:joint", Sdf.ValueTypeNames.Token, j.token, uniform=True)
        specs.relationship(op, "usdrig:control", [control])
        specs.attribute(op, "usdrig:channels", Sdf.ValueTypeNames.Token, channels, uniform=True)
        specs.attribute(op, "usdrig:space", Sdf.ValueTypeNames.Token,
                        "parent" if control_space is not None else "world", uniform=True)
        if control_space is not None:
            specs.relationship(op, "usdrig:controlSpace", [control_space])

    def fk_length(self, role: str, length_attr: Sdf.Path, volume_attr: Sdf.Path | None) -> None:
        """Give the FK driver of role a length channel (FK stretch): the attribute stretches
        the bone to its child joint, whose translation carries the length."""
        op = self.builder.ops_layer.GetPrimAtPath(self.operators_group.AppendChild(f"drive_{self.joint(role).name}"))
        specs.attribute(op, "usdrig:lengthJoint", Sdf.ValueTypeNames.Token, self.child_of(role).token, uniform=True)
        self._float_input(op, "length", length_attr)
        self._float_input(op, "volume", volume_attr, 1.0)

    def offset_driven_translate(self, control: Sdf.Path) -> Sdf.Path:
        """A driven translate on a control's offset, after its rest placement (so in the
        offset's own frame): where driven keys move the control along with a stretched
        bone. Returns the offset's path."""
        offset = self.builder.controls_layer.GetPrimAtPath(control.GetParentPath())
        specs.add_op(offset, "translate", Gf.Vec3d(0, 0, 0), "driven")
        return offset.path

    def _float_input(self, op: Sdf.PrimSpec, name: str, attr: Sdf.Path | None, default: float = 0.0) -> None:
        specs.attribute(op, f"usdrig:{name}", Sdf.ValueTypeNames.Float, float(default))
        if attr is not None:
            specs.relationship(op, f"usdrig:{name}Attr", [attr])

    def two_bone_ik(self, roles: tuple[str, str, str], goal: Sdf.Path, pole: Sdf.Path,
                    influence_attr: Sdf.Path | None, stretch_attr: Sdf.Path | None = None,
                    lock_attr: Sdf.Path | None = None, lock_target: Sdf.Path | None = None,
                    softness_attr: Sdf.Path | None = None, volume_attr: Sdf.Path | None = None,
                    spring_end: Sdf.Path | None = None, spring_attr: Sdf.Path | None = None) -> None:
        """spring_end: the Xform at the far end of a third segment (a hind paw), whose spring
        input (spring_attr) turns the goal toward the three-bone spring solution."""
        op = self._operator("UsdrigTwoBoneIk", f"ik_{self.instance}", IK_ORDER, influence_attr)
        specs.attribute(op, "usdrig:joints", Sdf.ValueTypeNames.TokenArray, _tokens(self.joint(r) for r in roles),
                        uniform=True)
        specs.relationship(op, "usdrig:goal", [goal])
        specs.relationship(op, "usdrig:pole", [pole])
        self._float_input(op, "twist", None)
        self._float_input(op, "stretch", stretch_attr)
        self._float_input(op, "lock", lock_attr)
        self._float_input(op, "softness", softness_attr)
        self._float_input(op, "volume", volume_attr, 1.0)
        specs.relationship(op, "usdrig:lockTarget", [lock_target or pole])
        if spring_end is not None:
            specs.relationship(op, "usdrig:springEnd", [spring_end])
            self._float_input(op, "spring", spring_attr)

    def spline(self, roles: list[str], start: Sdf.Path, end: Sdf.Path, mid: Sdf.Path | None = None,
               influence_attr: Sdf.Path | None = None, stretch_attr: Sdf.Path | None = None,
               stretch: float = 0.0, volume_attr: Sdf.Path | None = None) -> None:
        op = self._operator("UsdrigSplineIk", f"spline_{self.instance}", IK_ORDER, influence_attr)
        specs.attribute(op, "usdrig:joints", Sdf.ValueTypeNames.TokenArray, _tokens(self.joint(r) for r in roles),
                        uniform=True)
        specs.relationship(op, "usdrig:startControl", [start])
        specs.relationship(op, "usdrig:endControl", [end])
        if mid is not None:
            specs.relationship(op, "usdrig:midControl", [mid])
        self._float_input(op, "stretch", stretch_attr, stretch)
        self._float_input(op, "volume", volume_attr, 1.0)

    def driven_key(self, name: str, driver: Sdf.Path, driven: Sdf.Path, channel: str,
                   keys: list[tuple[float, float]]) -> None:
        op = self._operator("UsdrigDrivenKey", f"dk_{self.name(name)}")
        specs.relationship(op, "usdrig:driver", [driver])
        specs.relationship(op, "usdrig:driven", [driven])
        specs.attribute(op, "usdrig:drivenChannel", Sdf.ValueTypeNames.Token, channel, uniform=True)
        specs.attribute(op, "usdrig:driverValues", Sdf.ValueTypeNames.FloatArray, Vt.FloatArray([k[0] for k in keys]))
        specs.attribute(op, "usdrig:drivenValues", Sdf.ValueTypeNames.FloatArray, Vt.FloatArray([k[1] for k in keys]))

    def twist(self, bone_role: str, source_token: str, counter: bool) -> None:
        """Distribute a source joint's twist over the bone's generated twist joints.

        counter=False: the source is the bone's child (forearm <- hand): fractions grow
        toward the child. counter=True: the source is the bone's parent (upper arm <-
        clavicle): the joints nearest the parent take most, undoing the bone's own twist.
        """
        joints = [j for j in self.builder.plan.joints
                  if j.part == self.instance and j.role.startswith(f"{bone_role}_twist_")]
        if not joints:
            return
        n = len(joints)
        fractions = [(n - k) / (n + 1) if counter else (k + 1) / (n + 1) for k in range(n)]
        op = self._operator("UsdrigTwistDistribution", f"twist_{self.joint(bone_role).name}", TWIST_ORDER)
        specs.attribute(op, "usdrig:joints", Sdf.ValueTypeNames.TokenArray, _tokens(joints), uniform=True)
        specs.attribute(op, "usdrig:fractions", Sdf.ValueTypeNames.FloatArray, Vt.FloatArray(fractions))
        specs.attribute(op, "usdrig:source", Sdf.ValueTypeNames.Token, source_token, uniform=True)
        specs.attribute(op, "usdrig:reference", Sdf.ValueTypeNames.Token, self.joint(bone_role).token, uniform=True)

    # ------------------------------------------------------------------ geometry helpers
    @property
    def up(self) -> np.ndarray:
        return self.builder.up

    @property
    def forward(self) -> np.ndarray:
        return self.builder.forward

    def upright(self, position) -> np.ndarray:
        """A world-aligned placement (+Y up, +Z forward, +X the character's left)."""
        return aim_frame(position, self.up, self.forward)

    def position(self, role: str) -> np.ndarray:
        """World position of a joint or pivot widget of this part."""
        if role in self.builder.plan.pivots.get(self.instance, {}):
            return self.builder.plan.pivots[self.instance][role]
        return self.joint(role).position

    def parent_token(self, role: str) -> str | None:
        j = self.joint(role)
        return self.builder.plan.joints[j.parent].token if j.parent is not None else None

    def child_of(self, role: str) -> Joint | None:
        """The joint the given joint aims at (its first child in the skeleton), if any."""
        index = self.builder.plan.index(self.joint(role).name)
        for j in self.builder.plan.joints:
            if j.parent == index and j.widget is not None:
                return j
        return None

    def bind_weights(self, space: Sdf.Path, attrs: list[Sdf.Path | None], invert: list[bool] | None = None) -> None:
        """Drive a space's constraint weights by control attributes, one per target
        (inverted ones use 1 - value; None keeps that target's fixed weight)."""
        op = self.builder.ops_layer.GetPrimAtPath(self.operators_group.AppendChild(f"{space.name}_constraint"))
        targets = list(specs.property_of(op, "usdrig:targets").targetPathList.explicitItems)
        wanted = self._space_targets[space]
        by_target = dict(zip(wanted, attrs))  # None: the target keeps its fixed weight
        unique = [a for a in dict.fromkeys(by_target[t] for t in targets) if a is not None]  # each once
        specs.relationship(op, "usdrig:weightAttrs", unique)
        specs.attribute(op, "usdrig:weightAttrIndices", Sdf.ValueTypeNames.IntArray,
                        Vt.IntArray([unique.index(by_target[t]) if by_target[t] is not None else -1 for t in targets]))
        if invert is not None:
            flags = dict(zip(wanted, invert))
            specs.attribute(op, "usdrig:invertWeights", Sdf.ValueTypeNames.BoolArray,
                            Vt.BoolArray([bool(flags[t]) for t in targets]))
