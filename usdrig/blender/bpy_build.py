"""Build a live Blender rig from a usdrig rig description (usdrig/blender/describe.py).

Runs inside Blender's Python (the `bpy` module or `blender -b --python`), as a file, and
never imports pxr or usdrig: usdrig reads the USD rig and hands this script plain JSON.

    python bpy_build.py -- description.json out.blend
    blender -b --python bpy_build.py -- description.json out.blend

One armature holds every control-rig Xform of the USD rig as a bone (offsets, driven
layers, controls, spaces, pivots, parented as in USD) and every skeleton joint as a deform
bone, plus mechanism bones (MCH-*) that rebuild the operators with native constraints and
drivers whose expressions are all simple (no Python, no "Auto Run Python Scripts").

What must agree with usdrig's evaluator is the world-space motion of every transform,
G = inverse(rest world) * world (row vectors): it does not depend on the frame a bone's
rest has, so a bone's rest may be a proper rotation where a right-side USD offset holds a
reflection. A bone whose USD frame is M * (its Blender rest), M = diag(+-s, s, s), takes
its channels conjugated: translate t * M, rotations with the signs (x, -y, -z) when M
reflects. The joint operators follow the evaluator's run order: each write of a joint is
a version of its local transform held by one bone, and a reader that needs a joint's world
at an earlier point of the frame gets a bone chain of the versions current then (docs/blender.md).
"""
from __future__ import annotations

import json
import math
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))  # its sibling modules (blender --python too)

import bpy  # noqa: E402
from bpy_expr import lit, to_half_expr  # noqa: E402
from mathutils import Matrix, Vector  # noqa: E402
MIN_LENGTH = 1e-3
RAD = math.pi / 180.0


# ----------------------------------------------------------------------------- maths

def usd_matrix(rows) -> Matrix:
    """A USD row-vector 4x4 as a Blender (column-vector) Matrix."""
    return Matrix([list(r) for r in rows]).transposed()


def proper_frame(rows):
    """(Blender rest matrix, M diagonal): the USD frame's rows normalised, the first one
    negated where the frame reflects, so that USD frame = diag(M) * rest (row vectors)."""
    r = [Vector(rows[i][:3]) for i in range(3)]
    scales = [v.length for v in r]
    det = r[0].cross(r[1]).dot(r[2])
    sign = -1.0 if det < 0 else 1.0
    axes = [r[0] * (sign / scales[0]), r[1] / scales[1], r[2] / scales[2]]
    m = Matrix.Identity(4)
    for i in range(3):
        for k in range(3):
            m[k][i] = axes[i][k]
    m.translation = Vector(rows[3][:3])
    return m, (sign * scales[0], scales[1], scales[2])


# ----------------------------------------------------------------------------- the builder

class Builder:
    def __init__(self, desc: dict):
        self.d = desc
        self.bones: dict[str, dict] = {}  # name -> spec (parent, matrix, length, deform, groups)
        self.jobs = []  # pose-mode work: (function, args)
        self.stand: dict[str, str] = {}  # Xform -> the bone whose motion is the Xform's
        self.origin: dict[str, str] = {}  # Xform -> a bone whose head is the Xform's origin
        self.frames: dict[str, tuple] = {}  # Xform -> (Blender rest, M diagonal) of its stand-in
        self.channels: dict[tuple, tuple] = {}  # (Xform, op attr) -> (bone, rna path, M, kind)
        self.matrices: dict[tuple, list] = {}  # (Xform, translate op) -> N (rows) where l = t N, not M
        self.controls: dict[str, dict] = {}  # control name -> channel map for the shot exporter
        self.joints = desc["joints"]
        self.joint_rest = [proper_frame(j["bind"])[0] for j in self.joints]
        self.unit = self._unit()
        self.xform = {x["name"]: x for x in desc["xforms"]}
        self.counter = 0

    def _unit(self) -> float:
        """A length for display bones: 4 % of the skeleton's height."""
        ys = [Vector(j["bind"][3][:3]) for j in self.joints]
        span = max((max(v[k] for v in ys) - min(v[k] for v in ys)) for k in range(3)) if ys else 1.0
        return max(span * 0.04, 1e-3)

    # ---------------------------------------------------------------- bones

    def bone(self, name: str, matrix: Matrix, parent: str | None, length: float | None = None,
             groups=("MCH",), deform: bool = False) -> str:
        if name in self.bones:
            raise ValueError(f"bone {name} made twice")
        self.bones[name] = {"matrix": matrix.copy(), "parent": parent, "length": max(length or self.unit * 0.5,
                                                                                     MIN_LENGTH),
                            "deform": deform, "groups": list(groups)}
        return name

    def job(self, fn, *args, **kwargs) -> None:
        self.jobs.append((fn, args, kwargs))

    # ---------------------------------------------------------------- the skeleton

    def make_joints(self) -> None:
        children = [[] for _ in self.joints]
        for i, j in enumerate(self.joints):
            if j["parent"] >= 0:
                children[j["parent"]].append(i)
        self.length = []
        for i, j in enumerate(self.joints):
            rest = self.joint_rest[i]
            head, y = rest.translation, rest.col[1].to_3d()
            best = None
            for k in children[i]:
                v = self.joint_rest[k].translation - head
                if v.length > 1e-9 and v.normalized().dot(y) > 0.999 and (best is None or v.length > best):
                    best = v.length
            if best is None and j["parent"] >= 0:  # a leaf (an end, a twist joint): to its parent's real child
                p = self.joint_rest[j["parent"]]
                for k in children[j["parent"]]:
                    v = self.joint_rest[k].translation - head
                    if k != i and children[k] and v.length > 1e-9 and v.normalized().dot(y) > 0.999:
                        best = v.length if best is None else min(best, v.length)
                if best is None:
                    best = 0.5 * (head - p.translation).length
            self.length.append(best or self.unit)
        for i, j in enumerate(self.joints):
            parent = self.joints[j["parent"]]["name"] if j["parent"] >= 0 else None
            self.bone(j["name"], self.joint_rest[i], parent, self.length[i], groups=("DEF",), deform=True)

    # ---------------------------------------------------------------- control-rig Xforms

    def make_xform(self, x: dict) -> None:
        """One USD Xform: a bone (or, for ops one bone cannot hold, a bone per op behind the
        animator's bone), its channels, its shape, its constraint."""
        name, ops = x["name"], x["ops"]
        parent = self.stand.get(x["parent"]) if x["parent"] else None
        rest, m = proper_frame(x["rest"])
        groups = self._groups(x)
        fits, pivot, axes = self._single_bone(ops)
        translate_map = None
        if fits:
            if axes is not None:  # the rotation turns about fixed axes A: the bone's rest turned by them
                rest, translate_map = self._turned_rest(rest, m, axes)
            if pivot is not None:  # a fixed pivot around the rotation: the bone's head sits on it
                pivot_world = Vector(x["rest"][3][:3]) + Vector(
                    [sum(pivot[k] * x["rest"][k][c] for k in range(3)) for c in range(3)])
                rest = rest.copy()
                rest.translation = pivot_world
            self.bone(name, rest, parent, groups=groups)
            for op in ops:
                if op["channel"]:
                    self.channels[(name, op["name"])] = (name, self._rna(op), m, op)
                    if translate_map is not None and op["kind"] == "translate":
                        self.matrices[(name, op["name"])] = translate_map
                    if op["kind"].startswith("rotate"):
                        self.job(self.set_mode, name, op["kind"][6:])
            self.stand[name] = name
            self.frames[name] = (rest, m)
        else:
            self._op_chain(x, rest, m, parent, groups)
        stand = self.stand[name]
        head = self.bones[stand]["matrix"].translation
        origin = Vector(x["rest"][3][:3])
        if (head - origin).length > 1e-9:  # a reader of its position needs the USD origin
            at = self.bones[stand]["matrix"].copy()
            at.translation = origin
            self.origin[name] = self.bone(f"MCH-{name}.origin", at, stand)
        else:
            self.origin[name] = stand
        if x.get("control"):
            self._control(x, rest, m)

    @staticmethod
    def _rna(op) -> str:
        kind = op["kind"]
        return "location" if kind == "translate" else "scale" if kind == "scale" else "rotation_euler"

    @staticmethod
    def _turned_rest(rest: Matrix, m, axes) -> tuple:
        """A control whose rotation turns about fixed axes (USD: orient A, rotate R, inverse
        orient: local A^-1 R A, row vectors): with the USD frame diag(m) Q, the bone's rest
        axes are P Q, P = Dn A Dn (Dn = diag(sign m0, 1, 1), a proper rotation), so its Euler
        channels are R's (signs as for any reflected frame); a translate t before them becomes
        the location t s Dn P^T (row vector). Returns (rest, that 3x3 as rows)."""
        a = Matrix([axes[0:3], axes[3:6], axes[6:9]])  # rows
        sign = -1.0 if m[0] < 0 else 1.0
        dn = Matrix.Diagonal((sign, 1.0, 1.0))
        p = dn @ a @ dn
        turned = (rest.to_3x3() @ p.transposed()).to_4x4()
        turned.translation = rest.translation
        n = (dn @ p.transposed()) * abs(m[1])
        return turned, [list(r) for r in n]

    @staticmethod
    def _single_bone(ops):
        """(fits, pivot, axes): whether one bone's channels reproduce the ops (constants first:
        the rest; then translate, rotate, scale in that order, the rotation possibly about a
        fixed pivot (a constant translate, the rotate, its inverse) or about fixed axes (a
        constant orient, the rotate, its inverse); constants last move only the origin, not the
        motion), that fixed pivot (or None) and those axes (a 3x3 as 9 floats, or None)."""
        k, n = 0, len(ops)
        while k < n and not ops[k]["channel"]:
            k += 1
        pivot, axes, seen = None, None, []
        while k < n:
            op = ops[k]
            kind = op["kind"]
            if op["channel"] and not op["inverse"]:
                family = "t" if kind == "translate" else "s" if kind == "scale" else "r"
                if kind == "orient" or len(kind) == 7 and family == "r" \
                        or (seen and "tsr".index(family) <= "tsr".index(seen[-1])):
                    return False, None, None  # single-axis rotates and orients: not one bone's Euler
                seen.append(family)
                k += 1
                continue
            if (kind in ("translate", "orient") and _around_rotate(ops, k) and pivot is None and axes is None
                    and seen in ([], ["t"])):  # a fixed pivot or fixed axes around the rotation
                if kind == "translate":
                    pivot = op["value"]
                else:
                    axes = op["value"]
                seen.append("r")
                k += 3
                continue
            if not op["channel"] and all(not o["channel"] for o in ops[k:]):
                break  # trailing constants: they move the origin, not the motion
            return False, None, None
        return True, pivot, axes

    def _op_chain(self, x, rest, m, parent, groups) -> None:
        """Ops that one bone cannot hold (an animated pivot): the animator's bone carries the
        channels (the first translate, rotate and scale; other ops as custom properties) and
        a chain of mechanism bones, one per op, rebuilds the USD op stack exactly."""
        name = x["name"]
        self.bone(name, rest, parent, groups=groups)
        first = {}
        for op in x["ops"]:
            if op["channel"] and not op["inverse"]:
                rna = self._rna(op)
                if rna not in first:
                    first[rna] = op["name"]
                    self.channels[(name, op["name"])] = (name, rna, m, op)
                elif op["name"] not in [o for o in first.values()]:
                    self.channels[(name, op["name"])] = (name, f'["{op["name"].removeprefix("xformOp:")}"]', m, op)
        frame = rest.copy()
        previous = parent
        for i, op in enumerate(x["ops"]):
            if not op["channel"]:
                value = op["value"]
                if op["kind"] == "translate":
                    shift = Vector(value) * (-1.0 if op["inverse"] else 1.0)
                    frame = frame.copy()
                    frame.translation = frame.translation + frame.to_3x3() @ Vector(
                        [shift[c] * m[c] for c in range(3)])
                    continue
                if op["kind"] == "transform" and i == 0:
                    continue  # the rest already holds it
                raise ValueError(f"{name}: constant op {op['name']} inside animated ops is not supported")
            bone = self.bone(f"MCH-{name}.op{i}", frame, previous)
            source, rna, _, _ = self.channels[(name, op["name"])]
            sign = -1.0 if op["inverse"] else 1.0
            if op["kind"] == "translate":
                for c in range(3):
                    path = f'pose.bones["{name}"].{rna}[{c}]' if rna == "location" else \
                        f'pose.bones["{name}"]{rna}[{c}]'
                    scale = m[c] if rna != "location" else 1.0
                    self.job(self.drive, bone, "location", c, f"{lit(sign * scale)}*v", [("v", "path", path)])
            elif op["kind"].startswith("rotate") and len(op["kind"]) == 9:
                order = op["kind"][6:]
                if op["inverse"]:
                    order = order[::-1]
                self.job(self.set_mode, bone, order)
                for c in range(3):
                    self.job(self.drive, bone, "rotation_euler", c, f"{lit(sign)}*v",
                             [("v", "path", f'pose.bones["{name}"].rotation_euler[{c}]')])
            elif op["kind"] == "scale":
                for c in range(3):
                    self.job(self.drive, bone, "scale", c, "v" if sign > 0 else "1/v",
                             [("v", "path", f'pose.bones["{name}"].scale[{c}]')])
            else:
                raise ValueError(f"{name}: op {op['name']} ({op['kind']}) is not supported in an op chain")
            previous = bone
        self.stand[name] = previous
        self.frames[name] = (rest, m)
        self.job(self.shape_at, name, previous)

    def _groups(self, x) -> tuple:
        c = x.get("control")
        if not c:
            return ("MCH",) if "_offset" not in x["name"] else ("Offsets",)
        return (c["part"], c["purpose"])

    # ---------------------------------------------------------------- controls

    def _control(self, x: dict, rest: Matrix, m) -> None:
        c = x["control"]
        name = x["name"]
        chans = []
        for attr in c["channelAttrs"]:
            if attr.startswith("xformOp:"):
                bone, rna, mm, op = self.channels[(name, attr)]
                kind = op["kind"]
                entry = {"attr": attr, "rna": rna, "kind": "translate" if kind == "translate" else
                         "scale" if kind == "scale" else "rotate", "m": list(mm)}
                if (name, attr) in self.matrices:  # a translate into turned axes: l = t N
                    entry["n"] = self.matrices[(name, attr)]
                if entry["kind"] == "rotate":
                    entry["order"] = kind[6:]
                chans.append(entry)
            else:
                chans.append({"attr": attr, "rna": f'["{attr.removeprefix("usdrig:attr:")}"]', "kind": "attr"})
        self.controls[name] = {"path": x["path"], "channels": chans, "part": c["part"], "side": c["side"],
                               "purpose": c["purpose"], "rest": [list(r) for r in x["rest"]]}
        self.job(self.setup_control, name, x, chans)

    # ---------------------------------------------------------------- pose-mode jobs

    def setup_control(self, name, x, chans) -> None:
        pb = self.ob.pose.bones[name]
        c = x["control"]
        order = c.get("rotationOrder")
        pb.rotation_mode = order if order and len(order) == 3 else "XYZ"
        pb.lock_location = (True,) * 3
        pb.lock_rotation = (True,) * 3
        pb.lock_scale = (True,) * 3
        for ch in chans:
            if ch["kind"] == "translate" and ch["rna"] == "location":
                pb.lock_location = (False,) * 3
            elif ch["kind"] == "rotate":
                pb.lock_rotation = (False,) * 3
            elif ch["kind"] == "scale":
                pb.lock_scale = (False,) * 3
            elif ch["kind"] == "translate":  # an extra op channel: a vector property
                prop = ch["rna"][2:-2]
                pb[prop] = [0.0, 0.0, 0.0]
                ui = pb.id_properties_ui(prop)
                ui.update(description=f"USD {ch['attr']} (in {name}'s parent frame)")
                pb.property_overridable_library_set(f'["{prop}"]', True)
        for a in c["attributes"]:
            prop = a["name"]
            pb[prop] = float(a["default"])
            ui = pb.id_properties_ui(prop)
            kw = {k: a[k] for k in ("min", "max", "soft_min", "soft_max") if a.get(k) is not None}
            ui.update(default=float(a["default"]), description=a.get("doc") or "", **kw)
            pb.property_overridable_library_set(f'["{prop}"]', True)
        shape = c.get("curves")
        if shape:
            self.custom_shape(pb, x, shape)

    def custom_shape(self, pb, x, shape) -> None:
        """A wire mesh of the control's BasisCurves, in the bone's space, in its colour."""
        rest_usd = Matrix([list(r) for r in x["rest"]])  # row form
        bone_rest = self.bones[pb.name]["matrix"]
        to_bone = bone_rest.inverted()
        local = Matrix([list(r) for r in shape["transform"]])
        verts = []
        for p in shape["points"]:
            row = Vector((p[0], p[1], p[2], 1.0)) @ local @ rest_usd  # USD: point * local * world
            verts.append((to_bone @ Vector(row[:3])).to_tuple())
        edges, start = [], 0
        for count in shape["counts"]:
            for k in range(count - 1):
                edges.append((start + k, start + k + 1))
            if shape["periodic"] and count > 2:
                edges.append((start + count - 1, start))
            start += count
        mesh = bpy.data.meshes.new(f"WGT-{pb.name}")
        mesh.from_pydata(verts, edges, [])
        obj = bpy.data.objects.new(f"WGT-{pb.name}", mesh)
        self.widgets.objects.link(obj)
        pb.custom_shape = obj
        pb.use_custom_shape_bone_size = False
        color = shape["color"]
        bone = self.ob.data.bones[pb.name]
        bone.color.palette = "CUSTOM"
        bone.color.custom.normal = color
        bone.color.custom.select = [min(1.0, 0.35 + 0.65 * v) for v in color]
        bone.color.custom.active = [min(1.0, 0.6 + 0.4 * v) for v in color]

    def shape_at(self, name, where) -> None:
        self.ob.pose.bones[name].custom_shape_transform = self.ob.pose.bones[where]

    def set_mode(self, bone, order) -> None:
        self.ob.pose.bones[bone].rotation_mode = order

    def set_value(self, bone, rna, index, value) -> None:
        getattr(self.ob.pose.bones[bone], rna)[index] = value

    def constrain(self, bone, kind, target=None, influence=None, **props):
        pb = self.ob.pose.bones[bone]
        c = pb.constraints.new(kind)
        if target is not None:
            c.target = self.ob
            c.subtarget = target
        for key, value in props.items():
            if key in ("space_subtarget",):
                c.space_object = self.ob
            setattr(c, key, value)
        if influence is not None:
            self.influence(c, bone, influence)
        return c

    def influence(self, c, bone, value) -> None:
        if "const" in value:
            c.influence = min(max(value["const"], 0.0), 1.0)
        else:
            self.drive_path(f'pose.bones["{bone}"].constraints["{c.name}"].influence', "clamp(v,0,1)",
                            [("v",) + self.var(value)])

    def var(self, value):
        """A driver variable spec for an {"attr": [bone, prop]} value."""
        bone, prop = value["attr"]
        return ("path", f'pose.bones["{bone}"]["{prop}"]')

    def expr(self, value, name: str, variables: list) -> str:
        """A value as expression text (a literal, or a variable appended to variables)."""
        if "const" in value:
            return f"({lit(value['const'])})"
        variables.append((name,) + self.var(value))
        return name

    def drive(self, bone, rna, index, expression, variables) -> None:
        self.drive_path(f'pose.bones["{bone}"].{rna}', expression, variables, index)

    def drive_path(self, path, expression, variables, index=-1) -> None:
        fc = self.ob.driver_add(path, index) if index >= 0 else self.ob.driver_add(path)
        for mod in list(fc.modifiers):
            fc.modifiers.remove(mod)
        fc.keyframe_points.clear()  # Blender 5 gives a new driver two Bezier keys (0, 0), (1, 1): they
        # snap values within 1e-4 of 0 and 1 and bend the rest; without keys the driver's value is used
        d = fc.driver
        d.type = "SCRIPTED"
        for spec in variables:
            v = d.variables.new()
            v.name = spec[0]
            kind = spec[1]
            if kind == "path":
                v.type = "SINGLE_PROP"
                v.targets[0].id_type = "OBJECT"
                v.targets[0].id = self.ob
                v.targets[0].data_path = spec[2]
            elif kind == "distance":
                v.type = "LOC_DIFF"
                for t, b in zip(v.targets, spec[2:4]):
                    t.id = self.ob
                    t.bone_target = b
                    t.transform_space = "WORLD_SPACE"
            else:  # ("transform", bone, channel, space[, rotation mode])
                v.type = "TRANSFORMS"
                t = v.targets[0]
                t.id = self.ob
                t.bone_target = spec[2]
                t.transform_type = spec[3]
                t.transform_space = spec[4]
                if len(spec) > 5:
                    t.rotation_mode = spec[5]
        if len(expression) > 255:
            raise ValueError(f"{path}: driver expression longer than Blender keeps ({len(expression)}): {expression}")
        d.expression = expression
        if not d.is_simple_expression:
            raise ValueError(f"{path}: not a simple expression: {expression}")

    # ---------------------------------------------------------------- driven keys

    def make_driven_keys(self) -> None:
        by_channel: dict[tuple, list] = {}
        for k in self.d["drivenKeys"]:
            by_channel.setdefault((k["driven"], k["op"], k["axis"]), []).append(k)
        for (xform, op_name, axis), keys in by_channel.items():
            bone, rna, m, op = self.channels[(xform, op_name)]
            variables, terms = [], []
            for n, key in enumerate(keys):
                x = self.expr(key["driver"], f"d{n}", variables)
                curve = _piecewise(key["xs"], key["ys"], x)
                if "const" in key["influence"] and key["influence"]["const"] == 1.0:
                    terms.append(f"({curve})")
                else:
                    w = self.expr(key["influence"], f"w{n}", variables)
                    terms.append(f"clamp({w},0,1)*({curve})")
            base = op.get("value")
            total = " + ".join(terms)
            if base:
                total = f"{lit(base[axis])} + {total}"
            if rna == "rotation_euler":
                scale = RAD * (-1.0 if (m[0] < 0 and axis > 0) else 1.0)
            elif rna == "location" and (xform, op_name) not in self.matrices:
                scale = m[axis]
            else:
                raise ValueError(f"{xform}: a driven key on {op_name} is not supported")
            self.job(self.drive, bone, rna, axis, f"{lit(scale)}*({total})", variables)

    # ---------------------------------------------------------------- space constraints

    def make_constraint(self, c: dict, x: dict) -> None:
        """UsdrigConstraint as the ordered stack of Blender constraints it specifies."""
        name = x["name"]
        targets = [t for t in c["targets"]]
        simple = (len(targets) == 1 and "const" in targets[0]["weight"] and not targets[0]["inverted"]
                  and targets[0]["weight"]["const"] >= 1.0 and c["kind"] == "parent"
                  and "const" in c["influence"] and c["influence"]["const"] >= 1.0)
        rest = self.bones[name]["matrix"]
        if simple:  # one full-weight parent: Blender's own parenting is that formula
            self.bones[name]["parent"] = self.target_bone(targets[0], x["phase"])
            return
        if c["kind"] == "aim":
            self.make_aim(c, x)
            return
        base = self.bone(f"MCH-{name}.base", rest, self.stand.get(c["base"]) if c["base"] else None)
        blend = self.bone(f"MCH-{name}.blend", rest, None)
        self.job(self.constrain, blend, "COPY_TRANSFORMS", base)
        variables = []
        weights = self.weights(targets, variables)
        total = "(" + "+".join(weights) + ")"
        for n, t in enumerate(targets):
            helper = self.bone(f"MCH-{name}.target{n}", rest, self.target_bone(t, x["phase"]))
            so_far = "(" + "+".join(weights[:n + 1]) + ")"
            share = f"{weights[n]}/max(max(1,{total})-{total}+{so_far},1e-12)"
            used = [v for v in variables if v[0] in share]
            self.job(self.constrain_driven, blend, "COPY_TRANSFORMS", helper, share, used)
        kind = {"parent": "COPY_TRANSFORMS", "orient": "COPY_ROTATION", "point": "COPY_LOCATION"}[c["kind"]]
        self.job(self.constrain, name, kind, blend, c["influence"])
        if c["kind"] == "orient":  # the evaluator's orient takes the blend's 3x3: its scale too
            self.job(self.constrain, name, "COPY_SCALE", blend, c["influence"])

    def weights(self, targets, variables) -> list[str]:
        """Each target's weight as an expression: an attribute's or an inverted one clamped to
        0..1, a fixed one as authored (at least 0)."""
        out = []
        for n, t in enumerate(targets):
            w = self.expr(t["weight"], f"w{n}", variables)
            if t["inverted"]:
                out.append(f"clamp(1-{w},0,1)")
            else:
                out.append(f"clamp({w},0,1)" if t.get("bounded", True) else f"max({w},0)")
        return out

    def make_aim(self, c: dict, x: dict) -> None:
        """Kind 'aim': the smallest turn taking the rest aim (from the Xform's origin to the
        weighted mean of its targets' rest positions, carried by its hierarchy) onto the
        weighted mean of their current positions: Blender's Damped Track, with the bone's rest
        turned so that its +Y is that rest aim. Exact while the rest aim does not depend on
        the weights (a single target, or targets resting at one point, as usdrig's parts
        make them); a weighted mean of several target positions is a point bone riding a Copy
        Location stack (each target by its share so far)."""
        name = x["name"]
        targets = c["targets"]
        points = [Vector(t["restPoint"]) for t in targets]
        if any((p - points[0]).length > 1e-9 * max(self.unit, 1.0) for p in points[1:]):
            raise ValueError(f"{name}: an aim whose targets rest at different points is not rebuilt in Blender "
                             f"(its rest aim would move with the weights)")
        if any(op["channel"] for op in x["ops"]):
            raise ValueError(f"{name}: an aim on an Xform with channels is not rebuilt in Blender")
        rest = self.bones[name]["matrix"]
        origin = Vector(x["rest"][3][:3])
        aim = points[0] - origin
        if aim.length <= 1e-12:
            raise ValueError(f"{name}: its aim target rests at its origin")
        rot = rest.to_3x3() @ (rest.to_3x3().inverted() @ aim).to_track_quat("Y", "Z").to_matrix()
        turned = rot.to_4x4()
        turned.translation = origin
        self.bones[name]["matrix"] = turned  # no channels: any rest frame carries the same motion
        self.frames[name] = (turned, self.frames[name][1])
        variables = []
        weights = self.weights(targets, variables)
        if len(targets) == 1:
            point = self.target_point(targets[0], x["phase"])
        else:
            point = self.bone(f"MCH-{name}.aim", turned, None)
            for n, t in enumerate(targets):
                so_far = "(" + "+".join(weights[:n + 1]) + ")"
                share = f"{weights[n]}/max({so_far},1e-12)"
                used = [v for v in variables if v[0] in share]
                self.job(self.constrain_driven, point, "COPY_LOCATION", self.target_point(t, x["phase"]), share, used)
        gate = "+".join(weights)
        influence = c["influence"]
        ivars = list(variables)
        factor = self.expr(influence, "inf", ivars)
        expression = f"clamp({factor},0,1)*(1 if ({gate})>0 else 0)"
        used = [v for v in ivars if v[0] in expression]
        self.job(self.constrain_driven, name, "DAMPED_TRACK", point, expression, used, track_axis="TRACK_Y")

    def target_point(self, t, phase: int) -> str:
        """A bone whose head is a constraint target's origin at the given phase."""
        if t["joint"] >= 0:
            return self.world_bone(t["joint"], phase)
        return self.origin[t["xform"]]

    def constrain_driven(self, bone, kind, target, expression, variables, **props) -> None:
        con = self.constrain(bone, kind, target, **props)
        if not variables:
            con.influence = min(max(eval(expression, {"max": max, "min": min, "clamp": _clamp}), 0.0), 1.0)
            return
        self.drive_path(f'pose.bones["{bone}"].constraints["{con.name}"].influence', expression, variables)

    def target_bone(self, t, phase: int) -> str:
        if t["joint"] >= 0:
            return self.world_bone(t["joint"], phase)
        return self.stand[t["xform"]]

    # ---------------------------------------------------------------- joint versions

    def plan_versions(self) -> None:
        """Which operator writes each joint last (the final local is then known)."""
        self.last_write = [-1] * len(self.joints)
        for k, op in enumerate(self.d["operators"]):
            for j in _writes(op):
                self.last_write[j] = k
        self.version = [None] * len(self.joints)  # the operator whose write j holds now
        self.holder: dict[tuple, str] = {}  # (joint, version) -> the bone holding that local
        self.world_key: dict = {}
        self.key_bone: dict = {}
        self.girths: dict = {}  # (joint, version) -> the register whose scale is its FK length's girth

    def ancestors(self, j: int):
        while j >= 0:
            yield j
            j = self.joints[j]["parent"]

    def final_after(self, j: int, k: int) -> bool:
        """Joint j's world no longer changes once operator k has run."""
        return all(self.last_write[a] <= k for a in self.ancestors(j))

    def key(self, j: int):
        p = self.joints[j]["parent"]
        return (j, self.version[j], self.key(p) if p >= 0 else None)

    def world_bone(self, j: int, time: int) -> str:
        """A bone whose world is joint j's world once the operators before `time` have run."""
        if self.final_after(j, time - 1):
            return self.joints[j]["name"]
        key = self.key(j)
        found = self.key_bone.get(key)
        if found is not None:
            return found
        p = self.joints[j]["parent"]
        parent = self.world_bone(p, time) if p >= 0 else None
        self.counter += 1
        bone = self.bone(f"MCH-{self.joints[j]['name']}.at{time}", self.joint_rest[j], parent)
        v = self.version[j]
        if v is not None:
            self.job(self.constrain, bone, "COPY_TRANSFORMS", self.holder[(j, v)], None,
                     owner_space="LOCAL", target_space="LOCAL")
        self.key_bone[key] = bone
        return bone

    def write(self, j: int, k: int, influence, keeps: str = "") -> str:
        """A new version of joint j's local, written by operator k: the bone that holds it
        (the deform bone itself when it is j's last write and its parents are final). Its
        previous local is copied first unless the operator replaces it whatever its weight;
        keeps="rotation": the operator sets the rest itself and keeps only the rotation."""
        p = self.joints[j]["parent"]
        parent = self.world_bone(p, k + 1) if p >= 0 else None
        name = self.joints[j]["name"]
        previous = self.version[j]
        if self.last_write[j] == k and (p < 0 or self.final_after(p, k)):
            bone = name
        else:
            bone = self.bone(f"MCH-{name}.v{k}", self.joint_rest[j], parent)
        if previous is not None and keeps == "rotation":
            self.job(self.constrain, bone, "COPY_ROTATION", self.holder[(j, previous)], None,
                     owner_space="LOCAL", target_space="LOCAL")
        elif previous is not None and (keeps or not ("const" in influence and influence["const"] >= 1.0)):
            self.job(self.constrain, bone, "COPY_TRANSFORMS", self.holder[(j, previous)], None,
                     owner_space="LOCAL", target_space="LOCAL")
        self.version[j] = k
        self.holder[(j, k)] = bone
        self.key_bone[self.key(j)] = bone
        return bone

    def finish_joints(self) -> None:
        """Deform bones that no operator's last write landed on copy their final local."""
        for j, joint in enumerate(self.joints):
            v = self.version[j]
            if v is not None and self.holder[(j, v)] != joint["name"]:
                self.job(self.constrain, joint["name"], "COPY_TRANSFORMS", self.holder[(j, v)], None,
                         owner_space="LOCAL", target_space="LOCAL")

    # ---------------------------------------------------------------- joint operators

    def make_operator(self, k: int, op: dict) -> None:
        getattr(self, f"op_{op['type']}")(k, op)

    def helper_on(self, xform: str, j: int, tag: str) -> str:
        """A bone that rides on an Xform with joint j's rest: its world is J0 * G(Xform)."""
        key = (xform, j, tag)
        if key not in self.bones_by_key:
            self.bones_by_key[key] = self.bone(f"MCH-{xform}.{self.joints[j]['name']}{tag}", self.joint_rest[j],
                                               self.stand[xform])
        return self.bones_by_key[key]

    def op_fk(self, k: int, op: dict) -> None:
        j = op["joint"]
        helper = self.helper_on(op["control"], j, "")
        # rotate only keeps the joint's translation and scale (an FK stretch's, say)
        previous = self.version[j]
        bone = self.write(j, k, op["influence"], keeps="all" if op["rotateOnly"] else "")
        kind = "COPY_ROTATION" if op["rotateOnly"] else "COPY_TRANSFORMS"
        if not op["parentSpace"]:
            self.job(self.constrain, bone, kind, helper, op["influence"])
        else:
            if op["space"] is None:  # the control's motion from the world: a still bone with the joint's rest
                space = self.bone(f"MCH-{self.joints[j]['name']}.still{k}", self.joint_rest[j], None)
            else:
                space = self.helper_on(op["space"], j, ".space")
            self.job(self.constrain, bone, kind, helper, op["influence"], owner_space="LOCAL",
                     target_space="CUSTOM", space_subtarget=space)
        if op["rotateOnly"]:
            target = None  # the scale stays the previous one's
        elif op["parentSpace"]:
            target = ([("st", "transform", helper, "SCALE_AVG", "WORLD_SPACE"),
                       ("ss", "transform", space, "SCALE_AVG", "WORLD_SPACE")], "st/ss")
        else:
            target = self.over_parent(helper, bone)
        self.half_blend(bone, j, k, previous, op["influence"], target)
        if op["lengthJoint"] >= 0:
            self.fk_length(k, op, bone)

    def over_parent(self, target: str, bone: str) -> tuple:
        """(variables, expression): a world-space target's scale in the owner's parent frame."""
        parent = self.bones[bone]["parent"]
        if parent is None:
            return [("st", "transform", target, "SCALE_AVG", "WORLD_SPACE")], \
                f"st/{lit(self.object_matrix().to_scale()[0])}"
        return [("st", "transform", target, "SCALE_AVG", "WORLD_SPACE"),
                ("ss", "transform", parent, "SCALE_AVG", "WORLD_SPACE")], "st/ss"

    def half_blend(self, bone: str, j: int, k: int, previous, influence, target) -> None:
        """A partial blend's scale back on the half-float grid, as the evaluator's blend_local:
        the blended local scale sp + w (t - sp) (sp: the previous version's local scale;
        target: (variables, t) the blended-in local scale, None: sp) rounded in a register,
        which a local Copy Scale puts on the joint's bone while 0 < w < 1."""
        if "const" in influence and not 0.0 < influence["const"] < 1.0:
            return
        variables = []
        w = self.expr(influence, "w", variables)
        if previous is not None:  # on the half-float grid, as every local scale of the evaluator's is:
            # snapped, so that float32 matrix noise cannot tip a blend that sits near a midpoint
            snapped = self.bone(f"MCH-{bone}.previous{k}", self.joint_rest[j], None)
            self.job(self.drive, snapped, "location", 0, to_half_expr("sp"),
                     [("sp", "transform", self.holder[(j, previous)], "SCALE_AVG", "LOCAL_SPACE")])
            variables.append(("sp", "transform", snapped, "LOC_X", "TRANSFORM_SPACE"))
            sp = "sp"
        else:
            sp = "1"
        if target is None:
            blended = sp
        else:
            variables += target[0]
            blended = f"({sp}+clamp({w},0,1)*({target[1]}-{sp}))"
        register = self.bone(f"MCH-{bone}.half{k}", self.joint_rest[j], None)
        self.job(self.drive, register, "location", 0, to_half_expr(blended), variables)
        gate = [v for v in variables if v[0] == "w"]
        # one driver: a Transformation constraint maps the register's X location onto all
        # three scale axes (linearly, 0 -> 0 and 1 -> 1, extrapolated), replacing the scale
        self.job(self.constrain_driven, bone, "TRANSFORM", register,
                 f"(1 if clamp({w},0,1)>0 else 0)*(1 if clamp({w},0,1)<1 else 0)", gate,
                 owner_space="LOCAL", target_space="LOCAL", map_from="LOCATION", map_to="SCALE",
                 map_to_x_from="X", map_to_y_from="X", map_to_z_from="X", from_min_x=0.0, from_max_x=1.0,
                 to_min_x_scale=0.0, to_max_x_scale=1.0, to_min_y_scale=0.0, to_max_y_scale=1.0,
                 to_min_z_scale=0.0, to_max_z_scale=1.0, use_motion_extrapolate=True, mix_mode_scale="REPLACE")

    def fk_length(self, k: int, op: dict, bone: str) -> None:
        """The FK driver's length channel (FK stretch), as the evaluator's fk_length: the
        ratio k = max(1 + w length / 100, 0.01), the girth its parent passes down (its world
        scale over the carrier's), the joint's scale g = half(k^(-volume/2) / inherited), the
        length joint's scale half(1 / held) and translation rest * k / held, held = inherited g;
        nothing where the operator's weight is 0. Registers hold the numbers; the joint takes g
        by Copy Scale (local, after its FK constraint), the length joint's channels the rest."""
        j, lj = op["joint"], op["lengthJoint"]
        name = self.joints[j]["name"]
        p, c = self.joints[j]["parent"], op["carrier"]
        reg = self.bone(f"MCH-{name}.length{k}", self.joint_rest[j], None)
        variables = []
        w = self.expr(op["influence"], "w", variables)
        length = self.expr(op["length"], "n", variables)
        self.job(self.drive, reg, "location", 0, f"max(1+clamp({w},0,1)*{length}/100,0.01)", variables)
        self.job(self.drive, reg, "location", 2, f"(1 if {w}>0 else 0)", [v for v in variables if v[0] == "w"])
        exact = self.girths.get((p, self.version[p])) if p >= 0 else None
        if exact is not None and self.joints[p]["parent"] == c:
            # the parent's scale is its own FK length's girth (a half float): read it exactly, not
            # from float32 world matrices, whose rounding noise flips the half-float grid below
            self.job(self.drive, reg, "location", 1, "g", [("g", "transform", exact, "SCALE_AVG", "TRANSFORM_SPACE")])
        elif p >= 0 and p != c:  # Blender's bone scales are relative to the bind: the bind scales drop out
            inherit = [("sp", "transform", self.world_bone(p, k), "SCALE_AVG", "WORLD_SPACE")]
            ratio = f"sp/{lit(self.object_matrix().to_scale()[0])}"
            if c >= 0:
                inherit.append(("sc", "transform", self.world_bone(c, k), "SCALE_AVG", "WORLD_SPACE"))
                ratio = "sp/sc"
            self.job(self.drive, reg, "location", 1, ratio, inherit)
        else:
            self.job(self.set_value, reg, "location", 1, 1.0)
        regs = [("r", "transform", reg, "LOC_X", "TRANSFORM_SPACE"), ("i", "transform", reg, "LOC_Y", "TRANSFORM_SPACE")]
        vol_vars = list(regs)
        vol = self.expr(op["volume"], "v", vol_vars)
        girth = self.bone(f"MCH-{name}.length{k}.girth", self.joint_rest[j], None)
        for axis in range(3):
            self.job(self.drive, girth, "scale", axis,
                     to_half_expr(f"exp(-0.5*clamp({vol},0,1)*log(r))/i"), vol_vars)
        self.girths[(j, k)] = girth
        self.job(self.constrain_driven, bone, "COPY_SCALE", girth, "z",
                 [("z", "transform", reg, "LOC_Z", "TRANSFORM_SPACE")], owner_space="LOCAL", target_space="LOCAL")
        child = self.write(lj, k, {"const": 1.0}, keeps="rotation")
        held = [("r", "transform", reg, "LOC_X", "TRANSFORM_SPACE"), ("i", "transform", reg, "LOC_Y", "TRANSFORM_SPACE"),
                ("z", "transform", reg, "LOC_Z", "TRANSFORM_SPACE"),
                ("g", "transform", girth, "SCALE_AVG", "TRANSFORM_SPACE")]
        for axis in range(3):
            self.job(self.drive, child, "scale", axis, f"1+z*({to_half_expr('1/(i*g)')}-1)", held[1:])
        offset = self.joint_rest[j].inverted() @ self.joint_rest[lj]
        along = offset.to_3x3().inverted() @ offset.translation  # the rest translation, in the bone's rest
        for axis in range(3):
            if abs(along[axis]) > 1e-12:
                self.job(self.drive, child, "location", axis, f"z*(r/(i*g)-1)*{lit(along[axis])}", held)

    def op_twist(self, k: int, op: dict) -> None:
        """UsdrigTwistDistribution: the source's rotation relative to the reference since
        rest, delta = R0 S0^-1 S R^-1 (row vectors, in the reference's rest frame), is the
        local rotation of a bone on the reference copying a bone carried by the source with
        the reference's rest. With the axis on the source (the hand below the forearm) the
        evaluator measures S R^-1 R0 S0^-1, that delta seen in the source's rest frame: its
        inverse is the local of a bone on the source copying one carried by the reference
        with the source's rest, and its twist the negative of that bone's."""
        src, ref = op["source"], op["reference"]
        on, by, sign = (src, ref, -1.0) if op.get("axisOnSource") else (ref, src, 1.0)
        name = self.joints[on]["name"]
        carried = self.bone(f"MCH-{name}.twist{k}.src", self.joint_rest[on], self.world_bone(by, k))
        measured = self.bone(f"MCH-{name}.twist{k}", self.joint_rest[on], self.world_bone(on, k))
        self.job(self.constrain, measured, "COPY_ROTATION", carried)
        for tj, fraction in zip(op["joints"], op["fractions"]):
            if self.version[tj] is not None:
                raise ValueError(f"{self.joints[tj]['name']}: a twist over an earlier write is not supported")
            bone = self.write(tj, k, {"const": 1.0})
            variables = [("a", "transform", measured, "ROT_Y", "LOCAL_SPACE", "SWING_TWIST_Y")]
            w = self.expr(op["influence"], "w", variables)
            self.job(self.set_mode, bone, "YXZ")
            self.job(self.drive, bone, "rotation_euler", 1, f"{lit(sign * fraction)}*clamp({w},0,1)*a", variables)

    def world_scale(self, carrier, variables: list) -> str:
        """The expression of the character's world scale, which turns world distances into
        character units: the carrier's (a variable "cs" appended), else the object's."""
        if carrier is None:
            return lit(self.object_matrix().to_scale()[0])
        variables.append(("cs", "transform", carrier, "SCALE_AVG", "WORLD_SPACE"))
        return "cs"

    def tracked_frame(self, names, frame: Matrix, a_bone: str, carrier, aim: str, pole: str, twist) -> tuple:
        """(frame bone, twisted child): a bone at the chain's root with the rest `frame` (+Y
        toward the aim, +Z toward the pole at rest) that copies the root's location and the
        carrier's scale (the character's), Damped-Tracks +Y to the aim and Locked-Tracks +Z
        to the pole; its child turned about +Y by the twist (degrees), as the evaluator turns
        its bend direction about the aim."""
        f = self.bone(names[0], frame, None)
        self.job(self.constrain, f, "COPY_LOCATION", a_bone)
        if carrier is not None:
            self.job(self.constrain, f, "COPY_SCALE", carrier)
        self.job(self.constrain, f, "DAMPED_TRACK", aim, None, track_axis="TRACK_Y")
        self.job(self.constrain, f, "LOCKED_TRACK", pole, None, track_axis="TRACK_Z", lock_axis="LOCK_Y")
        ft = self.bone(names[1], frame, f)
        variables = []
        turn = self.expr(twist, "t", variables)
        if variables:
            self.job(self.drive, ft, "rotation_euler", 1, f"radians({turn})", variables)
        elif twist["const"] != 0.0:
            self.job(self.set_value, ft, "rotation_euler", 1, twist["const"] * RAD)
        self.job(self.set_mode, ft, "XYZ")
        return f, ft

    def spring_goal(self, tag: str, op: dict, a_bone: str, carrier, goal: str, pole: str) -> str:
        """UsdrigTwoBoneIk's spring (the evaluator's spring_goal): a bone carrying the goal
        turned about the spring end toward the three-bone solution by the spring's share.

        The evaluator's frame (x toward the spring end e, y toward the pole, twisted) is a
        tracked frame at the root; the rest vectors V (root to mid joint plus the third
        segment) and w (the third segment) are fixed in it, so the hock e - w', w' = w turned
        about the in-frame constant x × q by alpha - atan2(across, v0) (alpha: the virtual
        chain root, root + V, e by the law of cosines, a driver), is the head of a bone on a
        bone at e turned by that angle. The end joint held by the spring end is a bone at e
        whose +Y points to it; its Damped Track to the hock, with influence spring, is the
        evaluator's share of the smallest turn (Blender slerps a partial influence), and its
        child takes the goal in the custom space of an untracked twin: the goal, turned."""
        r, m, e = op["joints"]
        end = op["springEnd"]
        a0, m0, h0 = (self.joint_rest[j].translation for j in (r, m, e))
        e0 = self._rest_head(self.origin[end])
        rest_bend = (m0 - a0) - (m0 - a0).dot((h0 - a0).normalized()) * (h0 - a0).normalized()
        frame = _aim_frame(a0, e0, self._rest_head(pole), rest_bend)
        _, ft = self.tracked_frame((f"MCH-{tag}.spring", f"MCH-{tag}.spring.twist"), frame, a_bone, carrier,
                                   self.origin[end], pole, op["twist"])
        v0, v1, v2 = op["springV"]
        across = math.hypot(v1, v2)
        big, small = math.sqrt(v0 * v0 + across * across), op["lengths"][1]
        x, y, z = (frame.col[c].to_3d() for c in (1, 2, 0))
        q = y if across < 1e-12 * big else (y * v1 + z * v2).normalized()
        turn = _aim_frame(e0, e0 + x.cross(q), e0 + x, None)  # +Y the turning axis
        turned = self.bone(f"MCH-{tag}.spring.turn", turn, ft)
        self.job(self.constrain, turned, "COPY_LOCATION", self.origin[end])
        variables = [("d", "distance", a_bone, self.origin[end])]
        cs = self.world_scale(carrier, variables)
        dc = f"clamp(d/{cs},{lit(abs(big - small))},{lit(big + small)})"  # in character units
        alpha = f"acos(clamp(({dc}+{lit(big * big - small * small)}/{dc})*{lit(0.5 / big)},-1,1))"
        self.job(self.set_mode, turned, "XYZ")
        self.job(self.drive, turned, "rotation_euler", 1, f"{alpha}-{lit(math.atan2(across, v0))}", variables)
        hock = self.bone(f"MCH-{tag}.spring.hock", Matrix.Translation(h0 - e0) @ turn, turned)
        held = _aim_frame(e0, h0, None, None)
        still = self.bone(f"MCH-{tag}.spring.held0", held, self.stand[end])
        tracking = self.bone(f"MCH-{tag}.spring.held", held, self.stand[end])
        self.job(self.constrain, tracking, "DAMPED_TRACK", hock, op["spring"], track_axis="TRACK_Y")
        carried = self.bone(f"MCH-{tag}.spring.goal", held, tracking)
        self.job(self.constrain, carried, "COPY_TRANSFORMS", goal, None, owner_space="LOCAL",
                 target_space="CUSTOM", space_subtarget=still)
        return carried

    def op_ik(self, k: int, op: dict) -> None:
        """UsdrigTwoBoneIk: the bend frame from tracking constraints, the law of cosines,
        soft IK, stretch, lock and girth in drivers, the solved chain in MCH bones whose
        locals the joints take by the operator's influence; the spring turns the goal first."""
        r, m, e = op["joints"]
        rn = self.joints[r]["name"]
        tag = f"{rn}.ik{k}"
        a_bone = self.world_bone(r, k)
        carrier = self.world_bone(op["carrier"], k) if op["carrier"] >= 0 else None
        goal = self.helper_on(op["goal"], e, ".goal")
        pole = self.origin[op["pole"]]
        if op.get("springEnd") is not None and not ("const" in op["spring"] and op["spring"]["const"] <= 0.0):
            goal = self.spring_goal(tag, op, a_bone, carrier, goal, pole)
        lock = self.origin[op["lockTarget"]]
        l1, l2 = op["lengths"]
        reach = l1 + l2
        a0 = self.joint_rest[r].translation
        frame = _aim_frame(a0, self.joint_rest[e].translation, self._rest_head(pole),
                           self.joint_rest[r].col[2].to_3d())
        xa = frame.col[0].to_3d()
        f, ft = self.tracked_frame((f"MCH-{tag}.frame", f"MCH-{tag}.twist"), frame, a_bone, carrier, goal, pole,
                                   op["twist"])
        # the solved distance (soft IK) and the stretch factor, in character units (world /
        # scale), in register bones (a driver expression holds 255 characters)
        start = self.bone(f"MCH-{tag}.reach", frame, None)
        calc = self.bone(f"MCH-{tag}.solve", frame, None)
        variables = [("d", "distance", a_bone, goal)]
        cs = self.world_scale(carrier, variables)
        soft_vars = []
        soft = self.expr(op["softness"], "sf", soft_vars)
        self.job(self.drive, start, "location", 0,
                 f"max({lit(reach)}*(1-clamp({soft},0,100)/100),{lit(op['restReach'])})", soft_vars)
        self.job(self.drive, start, "location", 1, f"d/{cs}", variables)
        regs0 = [("c", "transform", start, "LOC_X", "TRANSFORM_SPACE"),
                 ("D", "transform", start, "LOC_Y", "TRANSFORM_SPACE")]
        w = f"({lit(reach)}-c)"
        solved = f"((D if D<=c else c+{w}*(1-exp((c-D)/{w}))) if {w}>0 else min(D,{lit(reach)}))"
        self.job(self.drive, calc, "location", 0, solved, regs0)
        # reach - solved where the ease (or the reach) gives it without cancellation, else -1
        gap = f"({w}*exp((c-D)/{w}) if {w}>0 and D>c else (0 if {w}<=0 and D>={lit(reach)} else -1))"
        self.job(self.drive, calc, "location", 1, gap, regs0)
        stretch_vars = regs0[1:] + [("q", "transform", calc, "LOC_X", "TRANSFORM_SPACE")]
        s = self.expr(op["stretch"], "st", stretch_vars)
        factor = self.bone(f"MCH-{tag}.factor", frame, None)
        self.job(self.drive, factor, "location", 0, f"(1+clamp({s},0,1)*(D/q-1) if q>0 else 1)", stretch_vars)
        regs = [("q", "transform", calc, "LOC_X", "TRANSFORM_SPACE"),
                ("f", "transform", factor, "LOC_X", "TRANSFORM_SPACE"),
                ("g", "transform", calc, "LOC_Y", "TRANSFORM_SPACE")]
        # law of cosines on t = dc / f (the cosine does not depend on the stretch factor),
        # factored as the evaluator does it, so a chain at full reach is exactly straight;
        # near full extension reach - t is the gap the ease gives (a difference of two float32
        # numbers there would bend the mid joint by 1e-5 m, and flip a half-float girth)
        t = f"clamp(q,{lit(abs(l1 - l2) + 1e-12 * reach)},{lit(reach)})"
        cosine = self.bone(f"MCH-{tag}.cosine", frame, None)
        self.job(self.drive, cosine, "location", 0,
                 f"max(({t}+{lit(l2 - l1)})*(g if g>=0 else {lit(reach)}-{t}),0)/({lit(2 * l1)}*{t})",
                 [regs[0], regs[2]])
        self.job(self.drive, cosine, "location", 1,
                 f"max(({lit(l1 - l2)}+{t})*({lit(reach)}+{t}),0)/({lit(2 * l1)}*{t})", regs[:1])
        cregs = [("m", "transform", cosine, "LOC_X", "TRANSFORM_SPACE"),
                 ("p", "transform", cosine, "LOC_Y", "TRANSFORM_SPACE"),
                 ("f", "transform", factor, "LOC_X", "TRANSFORM_SPACE")]
        mid = self.bone(f"MCH-{tag}.mid", frame, ft)
        end = self.bone(f"MCH-{tag}.end", frame, ft)
        self.job(self.drive, mid, "location", 1, f"{lit(l1)}*f*clamp(0.5*(p-m),-1,1)", cregs)
        self.job(self.drive, mid, "location", 2, f"{lit(l1)}*f*sqrt(m*p)", cregs)
        self.job(self.drive, end, "location", 1, f"f*{t}", regs[:2])
        # lock: the mid joint toward the lock target, the end toward the goal, faded near them
        lvars = [("pa", "distance", lock, a_bone), ("pg", "distance", goal, lock)]
        lw = self.expr(op["lock"], "lk", lvars)
        self.world_scale(carrier, lvars)
        near = f"clamp(min(pa,pg)/({lit(0.01 * reach)}*{cs}),0,1)"
        lock_w = f"clamp({lw},0,1)*{near}*{near}*(3-2*{near})"
        if not ("const" in op["lock"] and op["lock"]["const"] <= 0.0):
            for bone, target in ((mid, lock), (end, goal)):
                self.job(self.constrain_driven, bone, "COPY_LOCATION", target, lock_w, lvars)
        # normals: points one step along the bend normal from the root and the mid joint
        step = Matrix.Translation(-xa * self.unit) @ frame
        n1 = self.bone(f"MCH-{tag}.n1", step, ft)
        n2 = self.bone(f"MCH-{tag}.n2", step, mid)
        # the solved chain, on the joints' rests; girth on the half-float grid
        volume_vars = [("u", "distance", a_bone, mid), ("l", "distance", mid, end)]
        v = self.expr(op["volume"], "vo", volume_vars)
        self.world_scale(carrier, volume_vars)
        girth = self.bone(f"MCH-{tag}.girth", frame, None)
        raw1 = f"exp(-0.5*clamp({v},0,1)*log(max(u/({lit(l1)}*{cs}),1e-6)))"
        raw2 = f"exp(-0.5*clamp({v},0,1)*log(max(l/({lit(l2)}*{cs}),1e-6)))"
        self.job(self.drive, girth, "location", 0, raw1, volume_vars)
        self.job(self.drive, girth, "location", 1, raw2, volume_vars)
        rounded = self.bone(f"MCH-{tag}.girth.half", frame, None)
        gregs = [("a", "transform", girth, "LOC_X", "TRANSFORM_SPACE"),
                 ("b", "transform", girth, "LOC_Y", "TRANSFORM_SPACE")]
        self.job(self.drive, rounded, "location", 0, to_half_expr("a"), gregs)
        hregs = [("g", "transform", rounded, "LOC_X", "TRANSFORM_SPACE"),
                 ("b", "transform", girth, "LOC_Y", "TRANSFORM_SPACE")]
        product = self.bone(f"MCH-{tag}.girth.end", frame, None)
        self.job(self.drive, product, "location", 0, f"g*{to_half_expr('b/g')}", hregs)
        root = self.bone(f"MCH-{tag}.root", self.joint_rest[r], f)
        midj = self.bone(f"MCH-{tag}.midjoint", self.joint_rest[m], root)
        endj = self.bone(f"MCH-{tag}.endjoint", self.joint_rest[e], midj)
        g2 = [("h", "transform", product, "LOC_X", "TRANSFORM_SPACE")]
        for c in range(3):
            self.job(self.drive, root, "scale", c, "g", hregs[:1])
            self.job(self.drive, midj, "scale", c, to_half_expr("b/g"), hregs)
            self.job(self.drive, endj, "scale", c, to_half_expr("1/h"), g2)
        signs = op["signs"]
        self.job(self.constrain, root, "DAMPED_TRACK", mid, None, track_axis="TRACK_Y")
        self.job(self.constrain, root, "LOCKED_TRACK", n1, None, lock_axis="LOCK_Y",
                 track_axis="TRACK_X" if signs[0] > 0 else "TRACK_NEGATIVE_X")
        self.job(self.constrain, midj, "COPY_LOCATION", mid)
        self.job(self.constrain, midj, "DAMPED_TRACK", end, None, track_axis="TRACK_Y")
        self.job(self.constrain, midj, "LOCKED_TRACK", n2, None, lock_axis="LOCK_Y",
                 track_axis="TRACK_X" if signs[1] > 0 else "TRACK_NEGATIVE_X")
        self.job(self.constrain, endj, "COPY_ROTATION", goal)
        self.job(self.constrain, endj, "COPY_LOCATION", end)
        previous = [self.version[r], self.version[m], self.version[e]]
        rb = self.write(r, k, op["influence"])
        self.job(self.constrain, rb, "COPY_TRANSFORMS", root, op["influence"])
        self.half_blend(rb, r, k, previous[0], op["influence"], self.over_parent(root, rb))
        for joint, bone, before in ((m, midj, previous[1]), (e, endj, previous[2])):
            written = self.write(joint, k, op["influence"])
            self.job(self.constrain, written, "COPY_TRANSFORMS", bone, op["influence"], owner_space="LOCAL",
                     target_space="LOCAL")
            self.half_blend(written, joint, k, before, op["influence"],
                            ([("st", "transform", bone, "SCALE_AVG", "LOCAL_SPACE")], "st"))

    def _rest_head(self, bone: str) -> Vector:
        return self.bones[bone]["matrix"].translation.copy()

    def op_spline(self, k: int, op: dict) -> None:
        from_spline(self, k, op)

    # ---------------------------------------------------------------- assembly

    def plan(self) -> None:
        self.bones_by_key = {}
        self.make_joints()
        self.plan_versions()
        by_phase: dict[int, list] = {}
        for x in self.d["xforms"]:
            by_phase.setdefault(x["phase"], []).append(x)
        constraints = {c["constrained"]: c for c in self.d["constraints"]}
        ops = self.d["operators"]
        for k in range(len(ops) + 1):
            for x in by_phase.get(k, []):
                self.make_xform(x)
                if x["name"] in constraints:
                    self.make_constraint(constraints[x["name"]], x)
            if k < len(ops):
                self.make_operator(k, ops[k])
        self.make_driven_keys()
        self.finish_joints()

    def build(self) -> bpy.types.Object:
        self.plan()
        bpy.ops.wm.read_factory_settings(use_empty=True)
        scene = bpy.context.scene
        name = self.d["character"]
        arm = bpy.data.armatures.new(name)
        ob = bpy.data.objects.new(name, arm)
        scene.collection.objects.link(ob)
        self.ob = ob
        self.widgets = bpy.data.collections.new("usdrig_widgets")
        scene.collection.children.link(self.widgets)
        ob.matrix_world = self.object_matrix()
        bpy.context.view_layer.objects.active = ob
        ob.select_set(True)
        bpy.ops.object.mode_set(mode="EDIT")
        for bname, spec in self.bones.items():
            eb = arm.edit_bones.new(bname)
            eb.head = (0.0, 0.0, 0.0)
            eb.tail = (0.0, spec["length"], 0.0)
            eb.matrix = spec["matrix"]
            eb.use_deform = spec["deform"]
            eb.use_connect = False
        for bname, spec in self.bones.items():
            if spec["parent"]:
                arm.edit_bones[bname].parent = arm.edit_bones[spec["parent"]]
        bpy.ops.object.mode_set(mode="OBJECT")
        collections = {}
        for bname, spec in self.bones.items():
            for g in spec["groups"]:
                if g not in collections:
                    collections[g] = arm.collections.new(g)
                collections[g].assign(arm.bones[bname])
        for g in ("MCH", "Offsets", "DEF"):
            if g in collections:
                collections[g].is_visible = False
        ob.animation_data_create()
        for fn, args, kwargs in self.jobs:
            fn(*args, **kwargs)
        self.widgets.hide_viewport = True
        self.widgets.hide_render = True
        arm.display_type = "WIRE"
        ob.show_in_front = True
        scene.render.fps = max(1, round(self.d["fps"]))
        if "range" in self.d:
            scene.frame_start, scene.frame_end = (int(round(v)) for v in self.d["range"])
        text = bpy.data.texts.new("usdrig.json")
        text.write(json.dumps({"format": 1, "file": self.d["file"], "source": self.d.get("source", ""),
                               "character": name, "controls": self.controls, "parts": self.parts(),
                               "joints": [j["name"] for j in self.joints],
                               "objectMatrix": [list(r) for r in self.object_matrix()]}, indent=1, sort_keys=True))
        arm["usdrig"] = "usdrig.json"
        return ob

    def parts(self) -> dict:
        """Per part, what the picker's match buttons move: its settings control (the one
        whose ikFk weighs its IK), its FK controls with the joints they drive and its IK
        goal control with the end joint, both in chain order."""
        out: dict[str, dict] = {}

        def part_of(xform):
            x = self.xform.get(xform)
            while x is not None and not x.get("control"):
                x = self.xform.get(x["parent"]) if x["parent"] else None
            return x

        for op in self.d["operators"]:
            if op["type"] == "fk":
                x = part_of(op["control"])
                if x is not None and x["name"] == op["control"]:
                    entry = out.setdefault(x["control"]["part"], {"settings": None, "fk": [], "ik": [], "joints": []})
                    entry["fk"].append([op["control"], self.joints[op["joint"]]["name"]])
                    entry["joints"].append(self.joints[op["joint"]]["name"])
            elif op["type"] == "ik":
                x = part_of(op["goal"])
                if x is None:
                    continue
                entry = out.setdefault(x["control"]["part"], {"settings": None, "fk": [], "ik": [], "joints": []})
                end = self.joints[op["joints"][2]]["name"]
                entry["ik"].append([x["name"], end])
                entry["joints"] += [self.joints[j]["name"] for j in op["joints"] if
                                    self.joints[j]["name"] not in entry["joints"]]
                if "attr" in op["influence"]:
                    entry["settings"] = op["influence"]["attr"][0]
        return out

    def object_matrix(self) -> Matrix:
        """The USD stage's world to Blender's: Y-up turned Z-up, metres, the skeleton's placement."""
        m = usd_matrix(self.d["skeletonToWorld"])
        m = Matrix.Scale(self.d["metersPerUnit"], 4) @ m
        if self.d["upAxis"] == "Y":
            m = Matrix.Rotation(math.pi / 2, 4, "X") @ m
        return m


def _aim_frame(origin: Vector, aim: Vector, up: Vector | None, fallback: Vector | None) -> Matrix:
    """A rest frame at origin: +Y toward aim, +Z toward up (its part across +Y; fallback,
    else any perpendicular, where up is on the line), +X = Y x Z."""
    y = (aim - origin).normalized()
    z = Vector((0.0, 0.0, 0.0)) if up is None else (up - origin) - (up - origin).dot(y) * y
    if z.length <= 1e-9 and fallback is not None:
        z = fallback - fallback.dot(y) * y
    z = z.normalized() if z.length > 1e-9 else y.orthogonal().normalized()
    frame = Matrix.Identity(4)
    for i, axis in enumerate((y.cross(z), y, z)):
        for c in range(3):
            frame[c][i] = axis[c]
    frame.translation = origin
    return frame


def _around_rotate(ops, k: int) -> bool:
    """ops[k] is a constant op, ops[k + 1] an Euler rotate channel and ops[k + 2] ops[k]'s
    inverse: the rotation turns about a fixed pivot (translate) or fixed axes (orient)."""
    op = ops[k]
    if op["channel"] or op["inverse"] or k + 2 >= len(ops):
        return False
    turn, back = ops[k + 1], ops[k + 2]
    return (turn["channel"] and turn["kind"].startswith("rotate") and len(turn["kind"]) == 9
            and not turn["inverse"] and back["name"] == op["name"] and back["inverse"])


def _clamp(x, lo, hi):
    return max(lo, min(hi, x))


def _writes(op: dict) -> list[int]:
    if op["type"] == "fk":
        return [op["joint"]]
    return list(op["joints"])


def _piecewise(xs, ys, x: str) -> str:
    """Piecewise linear through (xs, ys), extrapolated with the end slopes: ramps summed."""
    n = len(xs)
    if n == 1:
        return lit(ys[0])
    slopes = [(ys[i + 1] - ys[i]) / (xs[i + 1] - xs[i]) for i in range(n - 1)]
    out = f"{lit(ys[0])}+{lit(slopes[0])}*({x}-{lit(xs[0])})"
    for i in range(1, n - 1):
        change = slopes[i] - slopes[i - 1]
        if change != 0.0:
            out += f"+{lit(change)}*max({x}-{lit(xs[i])},0)"
    return out


def from_spline(builder: Builder, k: int, op: dict) -> None:
    """Spline IK: the evaluator's curve and chord steps rebuilt in bpy_spline.py."""
    from bpy_spline import build_spline

    build_spline(builder, k, op)


def main(argv: list[str]) -> None:
    args = argv[argv.index("--") + 1:] if "--" in argv else argv[1:]
    description, out = args[0], args[1]
    with open(description, encoding="utf-8") as f:
        desc = json.load(f)
    Builder(desc).build()
    bpy.ops.wm.save_as_mainfile(filepath=out, compress=False)


if __name__ == "__main__":
    main(sys.argv)
