"""Spline IK in Blender: usdrig's UsdrigSplineIk (`spline_ik` in solve/frame_joints.py)
rebuilt with bones, constraints and simple-expression drivers, step by step as the
evaluator computes it. Runs inside Blender's Python with bpy_build.py (never imports pxr).

Blender's own Spline IK constraint fits bones onto a curve without the joints' rest offsets
from it, rolls them its own way and steps its own chord lengths, so the evaluator's curve is
built here instead, from pieces Blender evaluates exactly:

- the four Bezier points (carried by the start and end controls, the mid control's shift of
  the inner two, the rooted shift of the first two) are bones summed with Copy Location
  offsets in pose space;
- a point of the curve at a parameter u is de Casteljau's: the quadratic points Q0(u), Q1(u)
  are Copy Location stacks of the control points whose influences are the Bernstein weights'
  shares so far, B(u) = lerp(Q0, Q1, u), and the tangent is the direction Q0 -> Q1; beyond
  u = 1 the curve goes on straight along its end derivative, as the evaluator's does;
- the arc-length table is the evaluator's (the same samples, distances summed in
  registers: mechanism bones whose location holds numbers), and its inverse (parameter_at)
  a sum of clamped ramps, one per segment;
- the normal is parallel-transported as the evaluator does it: Copy Rotation of the last
  step's frame, then Damped Track onto the next tangent (the smallest rotation), over the
  evaluator's steps; a joint's frame is its step's normal turned onto its own tangent the
  same way, and the linear twist that meets the end normal is a swing-twist driver variable;
- the keep-length joints (stretch 0) are the evaluator's bracketed Newton steps on the chord
  from the previous joint, NEWTON of them from a guess, each a curve query and
  registers; an open bracket takes the root on the straight continuation in closed form;
- the solved chain (positions blended by stretch, frames at the blended parameter aimed at
  the next joint, girth on the half-float grid, the end joint in the end control's
  orientation) is written into the joints as the two-bone IK's is (bpy_build.py).
"""
from __future__ import annotations

import math

from bpy_expr import lit, to_half_expr
from mathutils import Matrix, Vector

NEWTON = 4  # Newton steps on a keep-length joint's chord
TERMS = 6  # clamped ramps per driver of the arc-length inverse (255 characters)


class Spline:
    """One spline IK operator's mechanism."""

    def __init__(self, b, k: int, op: dict):
        self.b, self.k, self.op = b, k, op
        self.tag = f"MCH-{op['prim'].rsplit('/', 1)[-1]}"
        self.joints = op["joints"]
        self.count = 0
        self.samples, self.frames = op["samples"], op["frames"]  # the evaluator's
        self.level: dict[str, int] = {}  # bone -> how many registers deep it reads
        self.free: dict[int, list] = {}  # depth -> [register bone, channels used]
        self.fixed: dict[float, tuple] = {}  # a fixed parameter -> its quadratic points
        rest = [Vector(p) for p in op["restPoints"]]
        self.size = max((rest[3] - rest[0]).length, 1e-6)
        self.far = 1e3 * self.size  # how far X points sit: heads a few cm apart turn them < 1e-4 rad
        self.scale_o = b.object_matrix().to_scale()[0]

    # ------------------------------------------------------------ small pieces

    def name(self, what: str) -> str:
        self.count += 1
        return f"{self.tag}.{what}{self.count}"

    def point(self, what: str, at, parent=None) -> str:
        m = Matrix.Identity(4)
        m.translation = Vector(at)
        return self.b.bone(self.name(what), m, parent)

    def con(self, bone, kind, target=None, influence=None, **props):
        self.b.job(self.b.constrain, bone, kind, target, influence, **props)

    def copy_loc(self, bone, target, influence=None, **props):
        self.con(bone, "COPY_LOCATION", target, influence, owner_space="POSE", target_space="POSE", **props)

    def driven(self, bone, kind, target, expression, variables, **props):
        self.b.job(self.b.constrain_driven, bone, kind, target, expression, variables, **props)

    def depth(self, variables) -> int:
        """How many registers deep the bones that variables read are (0: none)."""
        found = 0
        for v in variables:
            bones = v[2:4] if v[1] == "distance" else v[2:3] if v[1] == "transform" else ()
            for bone in bones:
                found = max(found, self.level.get(bone, 0))
        return found

    def set_register(self, expression, variables, what="reg"):
        """A register (bone, channel) that a driver sets. Blender orders drivers per bone, so a
        register's bone holds only values of one depth (1 + the deepest register read):
        none of them reads another's bone, nor anything that depends on it."""
        depth = 1 + self.depth(variables)
        free = self.free.get(depth)
        if free is None or free[1] == 3:
            free = self.free[depth] = [self.b.bone(self.name(what), Matrix.Identity(4), None), 0]
            self.level[free[0]] = depth
        bone, c = free[0], free[1]
        free[1] += 1
        self.b.job(self.b.drive, bone, "location", c, expression, variables)
        return bone, c

    def deepen(self, bones, u) -> None:
        """Bones that depend on parameter u are as deep as its register."""
        depth = 0 if isinstance(u, float) else self.level[u[0]]
        for bone in bones:
            self.level[bone] = max(self.level.get(bone, 0), depth)

    @staticmethod
    def read(name, reg):
        return (name, "transform", reg[0], "LOC_" + "XYZ"[reg[1]], "TRANSFORM_SPACE")

    def value(self, u, name: str, variables: list) -> str:
        """A parameter (a float or a register) as expression text."""
        if isinstance(u, float):
            return f"({lit(u)})"
        variables.append(self.read(name, u))
        return name

    def world(self, prefix: str, bone: str) -> list:
        return [(f"{prefix}{a.lower()}", "transform", bone, f"LOC_{a}", "WORLD_SPACE") for a in "XYZ"]

    # ------------------------------------------------------------ the curve

    def stack(self, what: str, points, weights, at) -> str:
        """A bone at an affine combination of points: a Copy Location stack, each point taking
        its weight's share of the weight so far. weights: floats, or expression texts in the
        clamped parameter `c` with their variables."""
        bone = self.point(what, at)
        for i, p in enumerate(points):
            if i == 0:
                self.copy_loc(bone, p)
                continue
            share = weights[i]
            if isinstance(share, float):
                if share > 0.0:
                    self.con(bone, "COPY_LOCATION", p, {"const": share}, owner_space="POSE", target_space="POSE")
            else:
                self.driven(bone, "COPY_LOCATION", p, share[0], share[1], owner_space="POSE", target_space="POSE")
        return bone

    def bernstein_point(self, u: float, at) -> str:
        w = 1.0 - u
        c = (w ** 3, 3 * w * w * u, 3 * w * u * u, u ** 3)
        shares = [1.0]
        total = c[0]
        for i in range(1, 4):
            total += c[i]
            shares.append(c[i] / total if total > 0.0 else 0.0)
        return self.stack("sample", self.P, shares, at)

    def quadratics(self, u, at) -> tuple:
        """Q0(u), Q1(u): de Casteljau's second level (the tangent runs from Q0 to Q1); a fixed
        parameter's pair is made once per chain."""
        if isinstance(u, float):
            if u not in self.fixed:
                c = min(max(u, 0.0), 1.0)
                self.fixed[u] = self._quadratic_pair(2 * c / (1 + c), c * c, at)
            return self.fixed[u]
        variables = [self.read("u", u)]
        return self._quadratic_pair(("clamp(2*clamp(u,0,1)/(1+clamp(u,0,1)),0,1)", variables),
                                    ("pow(clamp(u,0,1),2)", variables), at)

    def _quadratic_pair(self, s1, s2, at) -> tuple:
        return (self.stack("q0", self.P[:3], [1.0, s1, s2], at),
                self.stack("q1", self.P[1:], [1.0, s1, s2], at))

    def onto_curve(self, bone, u, q1, within: bool = False) -> None:
        """Move bone (at Q0(u)) onto B(u) = lerp(Q0, Q1, clamp(u)), and beyond u = 1 straight
        on along the end derivative 3 (P3 - P2)."""
        if isinstance(u, float):
            if u > 1.0:
                raise ValueError("a fixed spline parameter beyond the curve")
            if u > 0.0:
                self.con(bone, "COPY_LOCATION", q1, {"const": u}, owner_space="POSE", target_space="POSE")
            return
        variables = [self.read("u", u)]
        self.driven(bone, "COPY_LOCATION", q1, "clamp(u,0,1)", variables, owner_space="POSE", target_space="POSE")
        if within:
            return
        beyond = self.b.bone(self.name("beyond"), Matrix.Translation(self.b._rest_head(self.P[3])), self.end_axis)
        self.b.job(self.b.drive, beyond, "location", 1, f"max(u-1,0)*3*d/{lit(self.scale_o)}",
                   variables + [("d", "distance", self.P[2], self.P[3])])
        self.driven(bone, "COPY_LOCATION", beyond, "(1 if u>1 else 0)", variables, owner_space="POSE",
                    target_space="POSE")

    def carried(self, u, m: int, sample: int, frame: bool = False, within: bool = False):
        """Where joint m sits at parameter u: (its point, the frame bone (X normal, Y tangent,
        the character's scale; frame=True, or where the joint has a rest offset from the
        curve to turn), the quadratic points). within: u is never past the curve's end."""
        n = self.joints.index(m)
        at = Vector(self.op["restPoints"][0])
        frame_rest = Matrix(self.op["restFrames"][n]).to_4x4()
        rest_joint = Vector(self.b.joints[m]["bind"][3][:3])
        offset = Vector(self.op["offsets"][n])
        frame_rest.translation = rest_joint - offset
        q0, q1 = self.quadratics(u, at)
        bone = self.b.bone(self.name("frame"), frame_rest, None)
        self.copy_loc(bone, q0)
        if not frame and offset.length <= 1e-9 * self.size:  # on the curve itself: no frame to turn
            self.onto_curve(bone, u, q1, within)
            self.deepen([q0, q1, bone], u)
            return bone, None, q0, q1
        self.con(bone, "COPY_ROTATION", self.normals[sample], None, owner_space="POSE", target_space="POSE")
        self.con(bone, "DAMPED_TRACK", q1, None, track_axis="TRACK_Y")
        self.onto_curve(bone, u, q1, within)
        if self.carrier is not None:
            self.con(bone, "COPY_SCALE", self.carrier, None, owner_space="POSE", target_space="POSE")
        variables = [("t", "transform", self.twist, "ROT_Y", "LOCAL_SPACE", "SWING_TWIST_Y")]
        angle = f"t*clamp({self.value(u, 'u', variables)},0,1)"  # the twist about the tangent
        if not frame:  # only the point: its rest offset turned by the twist, as channels of one bone
            at_rest = frame_rest.copy()
            at_rest.translation = rest_joint
            pos = self.b.bone(self.name("at"), at_rest, bone)
            ox, _, oz = frame_rest.to_3x3().transposed() @ offset  # in the frame: x normal, z binormal
            for axis, text in ((0, f"{lit(ox)}*(cos({angle})-1)+{lit(oz)}*sin({angle})"),
                               (2, f"{lit(oz)}*(cos({angle})-1)-{lit(ox)}*sin({angle})")):
                self.b.job(self.b.drive, pos, "location", axis, text, variables)
            self.deepen([q0, q1, bone, pos], u)
            return pos, None, q0, q1
        turned = self.b.bone(self.name("twist"), frame_rest, bone)
        self.b.job(self.b.drive, turned, "rotation_euler", 1, angle, variables)
        self.b.job(self.b.set_mode, turned, "XYZ")
        pos = self.b.bone(self.name("at"), Matrix.Translation(rest_joint), turned)
        self.deepen([q0, q1, bone, turned, pos], u)
        return pos, turned, q0, q1

    # ------------------------------------------------------------ assembly

    def build(self) -> None:
        b, op, k = self.b, self.op, self.k
        first, last = self.joints[0], self.joints[-1]
        start, end = b.stand[op["start"]], b.stand[op["end"]]
        rest = op["restPoints"]
        c = op["carrier"]
        self.carrier = b.world_bone(c, k) if c >= 0 else None
        cs = [("cs", "transform", self.carrier, "SCALE_AVG", "WORLD_SPACE")] if c >= 0 else []
        cs_text = "cs" if c >= 0 else lit(self.scale_o)
        # the control points
        carried = [self.point("rest", rest[i], start if i < 2 else end) for i in range(4)]
        shifts = {1: [], 2: []}
        if op["mid"] is not None:
            mid = b.origin[op["mid"]]
            parent = b.stand[op["midParent"]] if op["midParent"] else None
            mid_rest = self.point("midrest", b._rest_head(mid), parent)
            for i in (1, 2):
                shifts[i] += [(mid, False), (mid_rest, True)]
        root = None
        if b.joints[first]["parent"] >= 0:  # rooted: the curve starts where the first joint's parent carries it
            root = b.world_bone(first, k)
            shifts[1] += [(root, False), (carried[0], True)]
        self.P = []
        for i in range(4):
            p = self.point("p", rest[i])
            self.copy_loc(p, root if (i == 0 and root) else carried[i])
            for target, minus in shifts.get(i, []):
                self.copy_loc(p, target, use_offset=True, invert_x=minus, invert_y=minus, invert_z=minus)
            self.P.append(p)
        self.end_axis = self.point("endaxis", rest[3])  # +Y along P3 - P2, at P3
        self.copy_loc(self.end_axis, self.P[3])
        self.con(self.end_axis, "DAMPED_TRACK", self.P[2], None, track_axis="TRACK_NEGATIVE_Y")
        # the normals, parallel-transported from the first joint's X axis as the start control turns it
        start_x = self._x_point(b.helper_on(op["start"], first, ".splinex"))
        end_x = self._x_point(b.helper_on(op["end"], last, ".splinex"))
        self.normals, previous = [], None
        for s in range(self.frames + 1):
            q0, q1 = self.quadratics(s / self.frames, rest[0])
            f = self.point("normal", rest[0])
            self.copy_loc(f, q0)
            if previous is None:  # the first: the start's X axis rejected from the tangent
                self.con(f, "DAMPED_TRACK", q1, None, track_axis="TRACK_Y")
                self.con(f, "LOCKED_TRACK", start_x, None, lock_axis="LOCK_Y", track_axis="TRACK_X")
            else:  # then the last one's turned by the smallest rotation onto this tangent
                self.con(f, "COPY_ROTATION", previous, None, owner_space="POSE", target_space="POSE")
                self.con(f, "DAMPED_TRACK", q1, None, track_axis="TRACK_Y")
            self.normals.append(previous := f)
        self.twist = self.point("endtwist", rest[0], f)
        self.con(self.twist, "LOCKED_TRACK", end_x, None, lock_axis="LOCK_Y", track_axis="TRACK_X")
        # the arc-length table: sums of sample distances, in blocks (a short chain of registers)
        samples = [self.bernstein_point(s / (self.samples - 1), rest[0]) for s in range(self.samples)]
        arcs, base = [0.0], None
        for s in range(1, self.samples):
            lo = (s - 1) // 8 * 8
            variables = [(f"d{i}", "distance", samples[i], samples[i + 1]) for i in range(lo, s)]
            if base is not None:
                variables.append(self.read("a", base))
            arcs.append(self.set_register("+".join(v[0] for v in variables), variables))
            if s % 8 == 0:
                base = arcs[-1]
        length = arcs[-1]
        # the joints
        fractions, lengths = op["fractions"], op["lengths"]
        stretch_vars = []
        stretch = self.b.expr(op["stretch"], "st", stretch_vars)
        kept, spanned, params = [], [], []
        for n, m in enumerate(self.joints):
            sample = self.frame_sample(fractions[n])
            if n == 0:
                pos, _, q0, q1 = self.carried(0.0, m, 0)
                kept.append(pos), spanned.append(pos), params.append((0.0, 0.0))
                continue
            if n == len(self.joints) - 1:
                u_span = 1.0
            else:
                u_span = self._parameter_at(self.set_register(f"{lit(fractions[n])}*L", [self.read("L", length)]), arcs)
            spanned.append(self.carried(u_span, m, sample, within=True)[0])
            # the guess: the previous joint's parameter u0 plus the rest chord's share of the
            # spanned bone's parameter span, then Newton's steps kept above u0: the root is the
            # evaluator's, the first point after u0 at the chord length
            u0 = params[-1][0]
            variables = list(cs) + [self.read("L", length)]
            a, g, h = (self.value(x, name, variables) for x, name in ((u0, "a"), (u_span, "g"), (params[-1][1], "h")))
            span = f"{lit(fractions[n] - fractions[n - 1])}*L"  # the spanned bone's arc length
            u = self.set_register(f"{a}+({g}-{h})*{lit(lengths[n - 1])}*{cs_text}/max({span},1e-30)", variables,
                                  f"guess{n}_")
            lo, hi = u0, 1e30  # the evaluator's bracket: below the root, above it (open)
            chord = f"{lit(lengths[n - 1])}*{cs_text}"
            beyond = self._root_beyond(spanned[-1] if n == len(self.joints) - 1 else
                                       self.carried(1.0, m, sample)[0], kept[-1], chord, cs)
            for _ in range(NEWTON):
                pos, _, q0, q1 = self.carried(u, m, sample)
                variables = [self.read("u", u), ("D", "distance", pos, kept[-1])] + cs + \
                    self.world("a", pos) + self.world("b", kept[-1]) + self.world("p", q0) + self.world("q", q1)
                slope = "(3*((ax-bx)*(qx-px)+(ay-by)*(qy-py)+(az-bz)*(qz-pz)))"
                step = self.set_register(f"(u-(D-{chord})*D/{slope} if {slope}>0 else -1)", variables, f"step{n}_")
                variables = [self.read("u", u), ("D", "distance", pos, kept[-1])] + cs
                lo_text, hi_text = self.value(lo, "l", variables), self.value(hi, "h", variables)
                lo = self.set_register(f"({lo_text} if D>{chord} else max({lo_text},u))", variables, f"lo{n}_")
                hi = self.set_register(f"(min({hi_text},u) if D>{chord} else {hi_text})", variables, f"hi{n}_")
                variables = [self.read("c", step), self.read("u", u), self.read("l", lo), self.read("h", hi),
                             ("D", "distance", pos, kept[-1])] + cs
                a = self.value(u0, "a", variables)
                # converged (to float32): stay, as the evaluator stops; else its bracketed step
                variables.append(self.read("e", beyond))
                # no upper bound yet: the root on the straight continuation when it lies further
                # on (the evaluator grows its bracket toward it instead, in more steps)
                last = u
                u = self.set_register(f"(u if abs(D-{chord})<=1e-6*{chord} else (c if c>=l and c<=h else "
                                      f"(0.5*(l+h) if h<1e29 else (e if e>u else u+2*(u-{a})+0.001))))",
                                      variables, f"newton{n}_")
            kept.append(self._step_along(pos, q0, q1, last, u))
            params.append((u, u_span))
        # positions blended by stretch, and the blended parameters' frames
        at = []
        for n, m in enumerate(self.joints):
            bone = self.point("pos", self.b._rest_head(self.b.joints[m]["name"]))
            self.copy_loc(bone, kept[n])
            if n > 0:
                self.con(bone, "COPY_LOCATION", spanned[n], op["stretch"], owner_space="POSE", target_space="POSE")
            self.level[bone] = max(self.level.get(kept[n], 0), self.level.get(spanned[n], 0))
            at.append(bone)
        solved = []
        volume_vars = []
        volume = self.b.expr(op["volume"], "vo", volume_vars)
        held = None
        parent = None
        local_scales = [None]  # each solved joint's scale over its solved parent's, read exactly
        for n, m in enumerate(self.joints):
            jrest = self.b.joint_rest[m]
            bone = self.b.bone(self.name("solved"), jrest, parent)
            self.copy_loc(bone, at[n])
            sc = self.point("girth", (0, 0, 0))
            if n < len(self.joints) - 1:
                keep, span = params[n]
                variables = list(stretch_vars)
                ku = self.value(keep, "k", variables)
                su = self.value(span, "s", variables)
                u = self.set_register(f"{ku}+({su}-{ku})*clamp({stretch},0,1)", variables, f"blend{n}_") \
                    if not (isinstance(keep, float) and isinstance(span, float)) else keep
                sample = self.frame_sample(fractions[n])
                turned = self.carried(u, m, sample, frame=True)[1]
                aim = self.b.bone(self.name("aim"), jrest, turned)
                self.copy_loc(aim, at[n])  # aimed from the joint itself at the next one
                self.con(aim, "DAMPED_TRACK", at[n + 1], None, track_axis="TRACK_Y")
                self.con(bone, "COPY_ROTATION", aim, None, owner_space="POSE", target_space="POSE")
                variables = [("d", "distance", at[n], at[n + 1])] + cs + volume_vars
                raw = self.set_register(
                    f"exp(-0.5*clamp({volume},0,1)*log(max(d/({lit(lengths[n])}*{cs_text}),1e-6)))", variables)
                variables = [self.read("r", raw)]
                if held is None:  # the girth so far: a product of half floats, each step its own register
                    held = self.set_register(to_half_expr("r"), variables)
                else:
                    variables.append(self.read("h", held))
                    step = self.set_register(to_half_expr("r/h"), variables)
                    local_scales.append(([self.read("st", step)], "st"))
                    held = self.set_register("h*f", [self.read("h", held), self.read("f", step)])
                variables = [self.read("h", held)]
                scale_text = f"h*{cs_text}/{lit(self.scale_o)}"
            else:
                self.con(bone, "COPY_ROTATION", self.b.helper_on(op["end"], m, ".splinex"), None,
                         owner_space="POSE", target_space="POSE")
                variables = []
                scale_text = f"{cs_text}/{lit(self.scale_o)}"
                if held is not None:
                    last_step = self.set_register(to_half_expr("1/h"), [self.read("h", held)])
                    local_scales.append(([self.read("st", last_step)], "st"))
                    variables = [self.read("h", held), self.read("f", last_step)]
                    scale_text = f"h*f*{scale_text}"
                else:
                    local_scales.append(None)
            variables += cs
            for axis in range(3):
                self.b.job(self.b.drive, sc, "scale", axis, scale_text, variables)
            self.con(bone, "COPY_SCALE", sc, None, owner_space="POSE", target_space="POSE")
            solved.append(bone)
            parent = bone
        self._write(solved, local_scales)

    def frame_sample(self, fraction: float) -> int:
        """The transported normal a joint's frame turns from (the evaluator's frame_sample)."""
        return min(max(int(math.floor(fraction * self.frames + 0.5)), 0), self.frames)

    def _x_point(self, bone: str) -> str:
        """A bone FAR along bone's X axis: Locked Track toward it is toward that axis."""
        m = self.b.bones[bone]["matrix"]
        at = m.translation + m.col[0].to_3d() * self.far
        x = Matrix.Translation(at)
        return self.b.bone(self.name("x"), x, bone)

    def _step_along(self, pos, q0, q1, before, after) -> str:
        """The joint at parameter `after` from its point `pos` at `before` (Newton's last
        step, a few 1e-6 of the curve at most once converged): along the curve's derivative
        there, 3 (Q1 - Q0), to first order (the step's square is below float32's noise)."""
        bone = self.point("kept", self.b._rest_head(pos))
        self.copy_loc(bone, pos)
        variables = [self.read("a", before), self.read("b", after)]
        for sign, plus, minus in ((1, q1, q0), (-1, q0, q1)):
            share = f"clamp({3 * sign}*(b-a),0,1)"
            self.driven(bone, "COPY_LOCATION", plus, share, variables, owner_space="POSE", target_space="POSE",
                        use_offset=True)
            self.driven(bone, "COPY_LOCATION", minus, share, variables, owner_space="POSE", target_space="POSE",
                        use_offset=True, invert_x=True, invert_y=True, invert_z=True)
        self.level[bone] = max(self.level.get(pos, 0), self.level[after[0]])
        return bone

    def _root_beyond(self, end, previous, chord: str, cs: list) -> tuple:
        """The parameter past u = 1 where the joint (at `end` for u = 1) is `chord` from the
        previous joint, on the curve's straight continuation X(1) + (u - 1) 3 (P3 - P2): a
        line through a sphere, in closed form (0 where it does not reach)."""
        w = self.world("a", end) + self.world("b", previous) + self.world("p", self.P[3]) + self.world("q", self.P[2])
        b = self.set_register("3*((ax-bx)*(px-qx)+(ay-by)*(py-qy)+(az-bz)*(pz-qz))", w)
        c = self.set_register(f"D*D-{chord}*{chord}",
                              [("D", "distance", end, previous)] + cs)
        variables = [self.read("b", b), self.read("c", c), ("d", "distance", self.P[2], self.P[3])]
        return self.set_register("(1+(-b+sqrt(max(b*b-9*d*d*c,0)))/(9*d*d) if d>0 else 0)", variables)

    def _parameter_at(self, target, arcs: list) -> tuple:
        """The parameter at arc length `target` (a register, at most the curve's length): the
        evaluator's piecewise-linear inverse of its arc table (parameter_at), a sum of one
        clamped ramp per segment."""
        parts = []
        for lo in range(0, self.samples - 1, TERMS):
            hi = min(lo + TERMS, self.samples - 1)
            variables = [self.read("s", target)]
            names = {}
            for i in range(lo, hi + 1):
                if i == 0:
                    names[i] = "0"
                else:
                    names[i] = f"a{i - lo}"
                    variables.append(self.read(names[i], arcs[i]))
            terms = [f"clamp((s-{names[i]})/max({names[i + 1]}-{names[i]},1e-9),0,1)" for i in range(lo, hi)]
            parts.append(self.set_register("+".join(terms), variables))
        variables = [self.read(f"c{i}", r) for i, r in enumerate(parts)]
        text = f"({'+'.join(v[0] for v in variables)})/{self.samples - 1}"
        return self.set_register(text, variables, "span")

    def _write(self, solved: list, local_scales: list) -> None:
        """The solved chain into the joints, blended by the operator's influence (as set_chain:
        the first against its real parent, the others' locals against the solved parent)."""
        b, op, k = self.b, self.op, self.k
        infl = op["influence"]
        previous = [b.version[j] for j in self.joints]
        for n, (j, bone) in enumerate(zip(self.joints, solved)):
            written = b.write(j, k, infl)
            if n == 0:
                b.job(b.constrain, written, "COPY_TRANSFORMS", bone, infl)
                b.half_blend(written, j, k, previous[n], infl, b.over_parent(bone, written))
            else:
                b.job(b.constrain, written, "COPY_TRANSFORMS", bone, infl, owner_space="LOCAL", target_space="LOCAL")
                # the solved local scale is a half float: read from its register, not from float32
                # matrices, whose rounding noise would flip the blended scale's half-float step
                exact = local_scales[n] or ([("st", "transform", bone, "SCALE_AVG", "LOCAL_SPACE")], "st")
                b.half_blend(written, j, k, previous[n], infl, exact)


def build_spline(builder, k: int, op: dict) -> None:
    Spline(builder, k, op).build()
