"""validate's behaviour rules: what a rig does when animated, not only how it is built.

A rig can pass every structural rule and still misbehave: a right-side driven key keyed
differently from the left, a twist fraction above 1, an operator that re-drives a limb
after its IK, a space that shears what hangs from it. These rules pose the rig at seeded
random values (seeded_poses.py: every pose at its own time on the session layer, solved in
one batched evaluator call, so the cost grows with the rig, not with the number of rules)
and check invariants that hold for any correctly built rig:

- behaviour.finite: every joint and control world is finite;
- behaviour.shear: joint and control worlds are similarity transforms (a rotation times
  one uniform scale: girth scales are uniform, docs/rig.md);
- behaviour.lengths: while stretch, lock, FK length and spring are 0, every bone keeps its
  bind length times the character's scale (the root joint's world scale): two-bone and
  spline IK keep their lengths at stretch 0, FK chains always. A joint that an FK driver
  with 'transform' channels moves may leave its parent only when its control translates
  (the hips, a scapula);
- behaviour.on-joint: at rest every FK driver's control, every IK goal and every spline
  end control sits on the joint it drives;
- behaviour.mirror: equal values on left and right controls, centre controls
  mirror-symmetric, give mirror-image joints: X_R = D X_L D with D = diag(-1, 1, 1) (a
  right joint's world is its left partner's reflected, its X axis negated; a centre joint
  is its own mirror image);
- behaviour.reach: a two-bone IK at full influence reaches its goal whenever the goal is
  within reach and below the soft zone (schema.usda, UsdrigTwoBoneIk: the ease starts at
  max(r (1 - softness/100), the rest extension); inside it the goal is, by design, not
  reached);
- behaviour.soft-ik (a warning, at rest): a two-bone IK with a softness is bent at rest, its
  rest extension at most 99.9 % of its reach (its soft zone never starts nearer than the
  rest extension, so a limb straight at rest leaves its softness nothing to act over);
- behaviour.twist: as the FK control of a twist distribution's axis joint turns it about
  its own +Y from -179 to 179 degrees, each twist joint turns, measured against the other
  joint of the pair, by between none and all of that twist, continuously (no flip).

A finding names the part, the control(s) and the figure (how far off, in which pose); a
defect that carries down a chain is reported where it starts (a joint whose parent is
fine), once per joint with its worst pose.
"""
from __future__ import annotations

import numpy as np
from pxr import Sdf, Usd, UsdGeom

from . import schema
from .naming import mirror_name
from .seeded_poses import RIGID, RIGID_INPUTS, SYMMETRIC, Batch, solve

RULES: dict[str, tuple[str, str]] = {
    "behaviour.finite": ("error", "every joint and control stays finite in seeded random poses"),
    "behaviour.shear": ("error", "joint and control worlds stay a rotation times a uniform scale (no shear) in "
                                 "random poses"),
    "behaviour.lengths": ("error", "bones keep their rest lengths (times the character's scale) in random poses "
                                   "while stretch, lock and FK length are 0"),
    "behaviour.on-joint": ("error", "at rest every FK control, IK goal and spline end control sits on its joint"),
    "behaviour.mirror": ("error", "equal values on left and right controls (centre ones symmetric) give "
                                  "mirror-image joints"),
    "behaviour.reach": ("error", "a two-bone IK reaches its goal whenever the goal is in reach (below the soft "
                                 "zone)"),
    "behaviour.twist": ("error", "twist joints take between none and all of a swept twist (-179..179 degrees), "
                                 "continuously"),
    "behaviour.soft-ik": ("warning", "a two-bone IK with a softness is bent at rest, so the softness can act"),
}
POSED = tuple(rule for rule in RULES if rule not in ("behaviour.on-joint", "behaviour.soft-ik"))
RELATIVE = 1e-6  # tolerance: lengths relative to the bone, positions to the character's height
ROTATION = 1e-6  # tolerance on rotation matrix entries (about 6e-5 degrees)
REACH_MARGIN = 1e-3  # of the reach: goals this close to a bound of the reachable range are not judged
TWIST_SLACK = 0.5  # degrees: a twist joint's share may exceed 0..1 of the twist by this much
SOFT_ROOM = 1e-3  # of the reach: a rest extension nearer full extension than this leaves softness no room
_D = np.diag([-1.0, 1.0, 1.0, 1.0])


def poses(stage: Usd.Stage, evaluator, controls: list[Usd.Prim], report) -> Batch | None:
    """The seeded poses, solved, when any rule that needs them is asked for."""
    if not set(POSED) & report.rules or not controls:
        return None
    goals = [t for data in evaluator.rig.operators if data.type_name == "UsdrigTwoBoneIk"
             for t in _targets(data.prim, "usdrig:goal")[:1]]
    return solve(stage, evaluator, controls, [c.GetPath() for c in controls] + goals)


class Who:
    """What a finding names: a joint's part and the controls that drive it."""

    def __init__(self, stage: Usd.Stage, rig):
        self.rig, self.names = rig, [t.rsplit("/", 1)[-1] for t in rig.tokens]
        self.part: dict[str, Usd.Prim] = {}
        for prim in stage.Traverse():
            if schema.has_api(prim, schema.PART_API):
                for token in prim.GetAttribute(schema.PART_JOINTS).Get() or []:
                    self.part.setdefault(str(token), prim)
        self.controls: dict[int, list[str]] = {}
        for data in rig.operators:
            for name in {"UsdrigFkDriver": ("usdrig:control",), "UsdrigTwoBoneIk": ("usdrig:goal",),
                         "UsdrigSplineIk": ("usdrig:endControl",)}.get(data.type_name, ()):
                for target in _targets(data.prim, name)[:1]:
                    control = control_of(stage.GetPrimAtPath(target))
                    for j in data.joints:
                        if control is not None and control.GetName() not in self.controls.setdefault(j, []):
                            self.controls[j].append(control.GetName())

    def part_name(self, j: int) -> str:
        part = self.part.get(self.rig.tokens[j])
        return part.GetName() if part is not None else "-"

    def prim(self, j: int) -> Sdf.Path:
        part = self.part.get(self.rig.tokens[j])
        return part.GetPath() if part is not None else self.rig.skeleton.GetPath()

    def joint(self, j: int) -> str:
        """'forearm_L (part arm_L, controls fk_forearm_L, ik_hand_L)'; a joint no operator
        drives names the controls of the nearest driven joint above it."""
        k = j
        while k >= 0 and not self.controls.get(k):
            k = int(self.rig.parents[k])
        controls = self.controls.get(k, [])
        said = f"control{'s' if len(controls) > 1 else ''} {', '.join(controls)}" if controls else "no control"
        return f"{self.names[j]} (part {self.part_name(j)}, {said})"


def control_of(prim: Usd.Prim) -> Usd.Prim | None:
    """The control a prim is, or hangs from (a foot-roll pivot: its IK foot)."""
    while prim and not prim.IsPseudoRoot():
        if schema.has_api(prim, schema.CONTROL_API):
            return prim
        prim = prim.GetParent()
    return None


def _targets(prim: Usd.Prim, name: str) -> list[Sdf.Path]:
    rel = prim.GetRelationship(name)
    return list(rel.GetForwardedTargets()) if rel else []


def _pose(batch: Batch, f: int) -> str:
    return f"seeded pose at time {batch.times[f]:g} ({batch.kinds[f]})"


def _origins(bad: np.ndarray, parents: np.ndarray) -> np.ndarray:
    """(T, joints) failures that do not come from the parent: where a defect starts."""
    above = np.zeros_like(bad)
    has = parents >= 0
    above[:, has] = bad[:, parents[has]]
    return bad & ~above


def _report_worst(report, rule, who, batch, error, bad, say) -> None:
    """One finding per joint where bad starts, at its worst frame: say(j, frame, error)."""
    origins = _origins(bad, batch.rig.parents)
    for j in np.flatnonzero(origins.any(axis=0)):
        frames = np.flatnonzero(origins[:, j])
        f = int(frames[np.argmax(error[frames, j])])
        report.add(rule, who.prim(j), f"{who.joint(j)}: {say(j, f, error[f, j])}, worst in {len(frames)} of "
                   f"{len(batch.times)} seeded poses: {_pose(batch, f)}")


# --------------------------------------------------------------------------- rules on the batch

def finite(batch: Batch | None, who: Who, report) -> None:
    if batch is None or "behaviour.finite" not in report.rules:
        return
    bad = ~np.isfinite(batch.world).all(axis=(2, 3))
    _report_worst(report, "behaviour.finite", who, batch, bad.astype(float), bad, lambda j, f, e: "not finite")
    paths = [p for p in batch.xforms if schema.has_api(batch.stage.GetPrimAtPath(p), schema.CONTROL_API)]
    bad = ~np.isfinite(np.stack([batch.xforms[p] for p in paths], axis=1)).all(axis=(2, 3)) if paths else None
    if paths:
        _report_controls(report, "behaviour.finite", batch, paths, bad.astype(float), bad, "not finite")


def _shear(m: np.ndarray) -> np.ndarray:
    """How far (..., 4, 4) matrices are from a rotation times a uniform scale: the largest
    entry of A A^T / s^2 - I, A the rotation rows, s^2 their mean squared length (0 for a
    similarity; not finite counts as 0, behaviour.finite reports it)."""
    rows = [m[..., i, :3] for i in range(3)]
    dots = {(i, j): np.einsum("...k,...k->...", rows[i], rows[j]) for i in range(3) for j in range(i, 3)}
    s2 = (dots[0, 0] + dots[1, 1] + dots[2, 2]) / 3.0
    with np.errstate(invalid="ignore", divide="ignore"):
        out = np.max([np.abs(d / s2 - (i == j)) for (i, j), d in dots.items()], axis=0)
    return np.where(np.isfinite(out), out, 0.0)


def shear(batch: Batch | None, who: Who, report) -> None:
    if batch is None or "behaviour.shear" not in report.rules:
        return
    error = _shear(batch.world)
    _report_worst(report, "behaviour.shear", who, batch, error, error > ROTATION,
                  lambda j, f, e: f"its world is sheared by {e:.3g} (axes off orthogonal or unequal)")
    paths = [p for p in batch.xforms if schema.has_api(batch.stage.GetPrimAtPath(p), schema.CONTROL_API)]
    errors = _shear(np.stack([batch.xforms[p] for p in paths], axis=1)) if paths else np.zeros((0, 0))
    _report_controls(report, "behaviour.shear", batch, paths, errors, errors > ROTATION, "sheared")


def _report_controls(report, rule, batch: Batch, paths, error: np.ndarray, bad: np.ndarray, what: str) -> None:
    """One finding per part for its controls that go wrong (a space above them does it to
    all): the worst control, how many, and the pose."""
    parts: dict[str, list[int]] = {}
    for k in np.flatnonzero(bad.any(axis=0)):
        part = batch.stage.GetPrimAtPath(paths[k]).GetAttribute(schema.CONTROL_PART).Get()
        parts.setdefault(str(part), []).append(int(k))
    for part, members in parts.items():
        worst = max(members, key=lambda k: (float(np.nanmax(np.where(bad[:, k], error[:, k], 0.0))), -k))
        f = int(np.argmax(np.where(bad[:, worst], error[:, worst], -1.0)))
        others = f" and {len(members) - 1} more of its controls" if len(members) > 1 else ""
        report.add(rule, paths[worst], f"control {paths[worst].name} (part {part}){others}: {what} "
                   f"({error[f, worst]:.3g}) in {int(bad[:, worst].sum())} of {len(batch.times)} seeded poses, "
                   f"worst {_pose(batch, f)}")


def _character_scale(batch: Batch) -> np.ndarray:
    """(T, joints): the world scale of each joint's skeleton root over its bind scale."""
    rig = batch.rig
    root = np.arange(len(rig.tokens))
    while np.any(rig.parents[root] >= 0):
        root = np.where(rig.parents[root] >= 0, rig.parents[root], root)
    scale = np.linalg.norm(batch.world[:, :, 0, :3], axis=-1) / np.linalg.norm(rig.bind_world[:, 0, :3], axis=-1)
    return scale[:, root]


def _free_joints(batch: Batch) -> tuple[set[int], dict[int, np.ndarray]]:
    """Joints whose bone may change length: (always: a 'transform' FK driver's joint whose
    control translates; per frame: the subtree of an operator whose length inputs are not
    0 in that frame, joint -> (T,) bool)."""
    rig, stage = batch.rig, batch.stage
    always, sometimes = set(), {}
    below = _subtrees(rig.parents)
    for data in rig.operators:
        if data.type_name == "UsdrigFkDriver" and data.joints:
            if str(data.prim.GetAttribute("usdrig:channels").Get() or "rotate") == "transform":
                control = control_of(stage.GetPrimAtPath(_targets(data.prim, "usdrig:control")[0])) \
                    if _targets(data.prim, "usdrig:control") else None
                declared = [str(c) for c in control.GetAttribute(schema.CONTROL_CHANNELS).Get() or []] \
                    if control is not None else []
                if any(c.startswith("xformOp:translate") for c in declared):
                    always.add(data.joints[0])
        on = np.zeros(len(batch.times), bool)
        for name in RIGID_INPUTS:
            if data.prim.GetAttribute(f"usdrig:{name}") or data.prim.GetRelationship(f"usdrig:{name}Attr"):
                on |= batch.input(data.prim, name, 0.0) != 0.0
        if on.any() and data.joints:
            for j in below[min(data.joints)]:
                sometimes[j] = sometimes.get(j, np.zeros(len(on), bool)) | on
    return always, sometimes


def _subtrees(parents: np.ndarray) -> list[list[int]]:
    children = [[] for _ in parents]
    for j, p in enumerate(parents):
        if p >= 0:
            children[p].append(j)
    out = []
    for j in range(len(parents)):
        found, stack = [j], list(children[j])
        while stack:
            k = stack.pop()
            found.append(k)
            stack.extend(children[k])
        out.append(found)
    return out


def lengths(batch: Batch | None, who: Who, report) -> None:
    if batch is None or "behaviour.lengths" not in report.rules:
        return
    rig = batch.rig
    joints = np.flatnonzero(rig.parents >= 0)
    parents = rig.parents[joints]
    rest = np.linalg.norm(rig.bind_world[joints, 3, :3] - rig.bind_world[parents, 3, :3], axis=-1)
    posed = np.linalg.norm(batch.world[:, joints, 3, :3] - batch.world[:, parents, 3, :3], axis=-1)
    expected = rest * _character_scale(batch)[:, joints]
    scale = np.maximum(rest, RELATIVE * batch.height)
    error = np.zeros((len(batch.times), len(rig.tokens)))
    error[:, joints] = np.abs(posed - expected) / scale
    judged = np.zeros_like(error, bool)
    judged[:, joints] = batch.frames(RIGID)[:, None]
    always, sometimes = _free_joints(batch)
    judged[:, sorted(always)] = False
    for j, on in sometimes.items():
        judged[on, j] = False
    bad = judged & (error > RELATIVE) & np.isfinite(error)
    metres = _metres(batch.stage)

    def say(j, f, e):
        bone = rest[np.searchsorted(joints, j)]
        return (f"the bone from {who.names[rig.parents[j]]} changes length by {e * bone * metres:.3g} m "
                f"({100 * e:.3g} % of {bone * metres:.3g} m)")
    _report_worst(report, "behaviour.lengths", who, batch, error, bad, say)


def mirror(batch: Batch | None, who: Who, report) -> None:
    if batch is None or "behaviour.mirror" not in report.rules:
        return
    names = {n: j for j, n in enumerate(who.names)}
    partner = np.arange(len(who.names))
    for n, j in names.items():
        partner[j] = names.get(mirror_name(n), j)
    frames = batch.frames(SYMMETRIC)
    world = batch.world[frames]
    reflected = _D @ world[:, partner] @ _D
    diff = np.abs(world - reflected)
    error = np.maximum(diff[..., :3, :3].max(axis=(-2, -1)), diff[..., 3, :3].max(axis=-1) / batch.height)
    error = np.where(np.isfinite(error), error, 0.0)
    bad = error > RELATIVE
    pairs = np.zeros((len(batch.times), len(who.names)))
    pairs[frames] = error
    judged = np.zeros_like(pairs, bool)
    judged[frames] = bad
    right = np.array([n.endswith("_R") and partner[j] != j for j, n in enumerate(who.names)])
    judged[:, right] = False  # a pair is reported once, on its left joint
    metres = _metres(batch.stage)

    def say(j, f, e):
        reflection = _D @ batch.world[f, partner[j]] @ _D
        off = np.linalg.norm(batch.world[f, j, 3, :3] - reflection[3, :3]) * metres
        turn = _angle(batch.world[f, j], reflection)
        if partner[j] == j:
            return f"a centre joint {off:.3g} m and {turn:.3g} degrees off its own mirror image"
        return (f"its mirror partner {who.names[partner[j]]} (part {who.part_name(partner[j])}) is {off:.3g} m "
                f"and {turn:.3g} degrees off its mirror image")
    _report_worst(report, "behaviour.mirror", who, batch, pairs, judged, say)


def reach(batch: Batch | None, who: Who, report) -> None:
    if batch is None or "behaviour.reach" not in report.rules:
        return
    rig, metres = batch.rig, _metres(batch.stage)
    bind = rig.bind_world
    for data in rig.operators:
        if data.type_name != "UsdrigTwoBoneIk" or len(data.joints) != 3:
            continue
        goal = next(iter(_targets(data.prim, "usdrig:goal")), None)
        if goal not in batch.xforms:
            continue
        r, m, e = data.joints
        inputs = {n: batch.input(data.prim, n, d) for n, d in
                  (("influence", 1.0), ("softness", 0.0), *((n, 0.0) for n in RIGID_INPUTS))}
        frames = batch.frames(RIGID) & (np.clip(inputs["influence"], 0, 1) == 1.0)
        for name in RIGID_INPUTS:
            frames &= inputs[name] == 0.0
        parent = rig.parents[r]
        c = np.ones(len(batch.times)) if parent < 0 else \
            np.linalg.norm(batch.world[:, parent, 0, :3], axis=-1) / np.linalg.norm(bind[parent, 0, :3])
        l1, l2 = np.linalg.norm(bind[m, 3, :3] - bind[r, 3, :3]), np.linalg.norm(bind[e, 3, :3] - bind[m, 3, :3])
        reach_ = c * (l1 + l2)
        soft = np.maximum(reach_ * (1.0 - inputs["softness"] / 100.0), c * np.linalg.norm(bind[e, 3, :3] - bind[r, 3, :3]))
        offset = bind[e] @ np.linalg.inv(batch.rest[goal])
        target = (offset @ batch.xforms[goal])[:, 3, :3]
        distance = np.linalg.norm(target - batch.world[:, r, 3, :3], axis=-1)
        inside = frames & (distance < soft - REACH_MARGIN * reach_) & (distance > c * abs(l1 - l2) + REACH_MARGIN * reach_)
        miss = np.linalg.norm(batch.world[:, e, 3, :3] - target, axis=-1)
        bad = inside & (miss > RELATIVE * batch.height)
        if bad.any():
            f = int(np.flatnonzero(bad)[np.argmax(miss[bad])])
            control = control_of(batch.stage.GetPrimAtPath(goal))
            report.add("behaviour.reach", data.prim.GetPath(),
                       f"{data.prim.GetName()} (part {who.part_name(e)}, control "
                       f"{control.GetName() if control is not None else goal.name}): {who.names[e]} misses its goal "
                       f"by {miss[f] * metres:.3g} m with the goal in reach ({distance[f] / reach_[f]:.3g} of the "
                       f"reach, the soft zone from {soft[f] / reach_[f]:.3g}) in {int(bad.sum())} of "
                       f"{int(inside.sum())} such poses, worst {_pose(batch, f)}")


def twist(batch: Batch | None, who: Who, report) -> None:
    if batch is None or "behaviour.twist" not in report.rules:
        return
    rounds: dict[tuple, list] = {}
    for sweep in batch.sweeps:
        rounds.setdefault((sweep.frames.start, sweep.frames.stop), []).append(sweep)
    for sweeps in rounds.values():  # the sweeps of a round share frames: one measure for them all
        joints = [j for s in sweeps for j in [s.axis] + s.joints]
        uppers = [s.upper for s in sweeps for _ in [s.axis] + s.joints]
        angles = sweeps[0].angles
        measured = _unwrapped(_twist_angles(batch.world[sweeps[0].frames], batch.rig.bind_world, joints, uppers),
                              int(np.argmin(np.abs(angles))))
        first = 0
        for sweep in sweeps:
            columns = measured[:, first:first + 1 + len(sweep.joints)]
            first += 1 + len(sweep.joints)
            problems = _twist_problems(sweep, columns, who)
            if problems:
                report.add("behaviour.twist", sweep.op.GetPath(),
                           f"{sweep.op.GetName()} (part {who.part_name(sweep.axis)}, control "
                           f"{sweep.control.GetName()} swept -179..179 about {who.names[sweep.axis]}'s +Y): "
                           + "; ".join(problems))


def _twist_problems(sweep, measured: np.ndarray, who: Who) -> list[str]:
    """What is wrong with one sweep's twist joints: a jump between two steps, or a turn
    outside none..all of the axis joint's twist (a fraction above 1, or the wrong way)."""
    driver, joints = measured[:, 0], measured[:, 1:]
    step = np.abs(np.diff(sweep.angles)).max()
    jumps = np.abs(np.diff(joints, axis=0))
    with np.errstate(invalid="ignore", divide="ignore"):
        share = joints / driver[:, None]
    judged = np.abs(driver) > 10.0
    problems = []
    for k, j in enumerate(sweep.joints):
        jump = int(np.argmax(jumps[:, k]))
        if jumps[jump, k] > 2.0 * step + TWIST_SLACK:
            problems.append(f"{who.names[j]} jumps by {jumps[jump, k]:.3g} degrees between twists of "
                            f"{sweep.angles[jump]:.3g} and {sweep.angles[jump + 1]:.3g}")
            continue
        over = judged & ((joints[:, k] * np.sign(driver) < -TWIST_SLACK)
                         | (np.abs(joints[:, k]) > np.abs(driver) + TWIST_SLACK))
        if over.any():
            f = int(np.flatnonzero(over)[np.argmax(np.abs(share[over, k] - 0.5))])
            problems.append(f"{who.names[j]} turns by {joints[f, k]:.3g} degrees ({share[f, k]:.3g} of the "
                            f"twist) at a twist of {driver[f]:.3g}")
    return problems


def _twist_angles(world, bind, joints, uppers) -> np.ndarray:
    """(T, len(joints)) degrees: each joint's turn about its own +Y since rest, measured
    against its upper joint (the swing-twist decomposition of that relative motion)."""
    def rotation(m):
        a = m[..., :3, :3]
        return a / np.linalg.norm(a, axis=-1, keepdims=True)
    rel = rotation(world[:, joints]) @ np.swapaxes(rotation(world[:, uppers]), -1, -2)  # row vectors
    rel0 = rotation(bind[joints]) @ np.swapaxes(rotation(bind[uppers]), -1, -2)
    return _twist_about_y(rel @ np.swapaxes(rel0, -1, -2))  # the motion in the joint's own rest frame


def _twist_about_y(r: np.ndarray) -> np.ndarray:
    """Degrees of the twist about +Y of row-vector rotations (..., 3, 3): 2 atan2(q_y, q_w),
    with |q_w|, |q_y| from the diagonal and the sign of q_w q_y from the off-diagonal (no
    division: exact at a half turn too)."""
    m = np.swapaxes(r, -1, -2)  # column-vector form
    d0, d1, d2 = m[..., 0, 0], m[..., 1, 1], m[..., 2, 2]
    w = np.sqrt(np.maximum(0.0, 1.0 + d0 + d1 + d2))
    y = np.sqrt(np.maximum(0.0, 1.0 - d0 + d1 - d2)) * np.where(m[..., 0, 2] - m[..., 2, 0] < 0.0, -1.0, 1.0)
    return np.degrees(2.0 * np.arctan2(y, w))


def _unwrapped(degrees: np.ndarray, middle: int) -> np.ndarray:
    """(T, k) angles along a sweep made continuous (each step the shortest turn), counted
    from the sweep's middle (no twist), where every measure starts near 0."""
    out = np.empty_like(degrees)
    out[middle:] = np.unwrap(degrees[middle:], period=360.0, axis=0)
    out[:middle + 1] = np.unwrap(degrees[middle::-1], period=360.0, axis=0)[::-1]
    return out


# --------------------------------------------------------------------------- at rest

def on_joint(stage: Usd.Stage, evaluator, who: Who, report) -> None:
    """FK drivers' controls (and the pivots they follow), IK goals and spline end controls
    at rest sit on the joints they drive; the drivers keep any rest offset, so one placed
    off its joint still evaluates to the bind pose and only shows to the animator."""
    if "behaviour.on-joint" not in report.rules:
        return
    rig = evaluator.rig
    height = float(np.ptp(rig.bind_world[:, 3, :3], axis=0).max()) or 1.0
    metres = _metres(stage)
    checks = {"UsdrigFkDriver": ("usdrig:control", 0), "UsdrigTwoBoneIk": ("usdrig:goal", 2),
              "UsdrigSplineIk": ("usdrig:endControl", -1)}
    for data in rig.operators:
        if data.type_name not in checks or not data.joints:
            continue
        name, which = checks[data.type_name]
        target = next(iter(_targets(data.prim, name)), None)
        if target is None or target not in evaluator.index:
            continue
        j = data.joints[which]
        off = float(np.linalg.norm(evaluator.rest_world(target)[3, :3] - rig.bind_world[j, 3, :3]))
        if off > RELATIVE * height:
            control = control_of(stage.GetPrimAtPath(target))
            what = target.name if control is None or control.GetPath() == target else \
                f"{target.name} (under control {control.GetName()})"
            report.add("behaviour.on-joint", control.GetPath() if control is not None else target,
                       f"{what} (part {who.part_name(j)}) is {off * metres:.3g} m off {who.names[j]}, the joint "
                       f"{data.prim.GetName()} drives with it, at rest")


def soft_ik(stage: Usd.Stage, evaluator, who: Who, report) -> None:
    """A two-bone IK's soft zone starts at the farther of (100 - softness) % of the reach
    and the rest extension (schema: UsdrigTwoBoneIk; docs/rig.md), so that the rest pose
    stays the bind pose. A limb straight at rest (its widgets in a line) leaves no room:
    whatever its softness, the limb snaps to full extension. Warned where a softness is
    animatable (an attribute drives it) or set above 0."""
    if "behaviour.soft-ik" not in report.rules:
        return
    bind = evaluator.rig.bind_world[:, 3, :3]
    for data in evaluator.rig.operators:
        if data.type_name != "UsdrigTwoBoneIk" or len(data.joints) != 3:
            continue
        prim = data.prim
        driver = next(iter(_targets(prim, "usdrig:softnessAttr")), None)
        own = prim.GetAttribute("usdrig:softness")
        if driver is None and not (own and own.HasValue() and (own.Get(0.0) or 0.0) > 0.0):
            continue
        r, m, e = data.joints
        reach = np.linalg.norm(bind[m] - bind[r]) + np.linalg.norm(bind[e] - bind[m])
        extension = np.linalg.norm(bind[e] - bind[r]) / reach
        if 1.0 - extension >= SOFT_ROOM:
            continue
        bend = 180.0 - _bend(bind[r], bind[m], bind[e])
        control = control_of(stage.GetPrimAtPath(driver.GetPrimPath())) if driver is not None else None
        said = f"control {control.GetName()}, attribute {driver.name.rsplit(':', 1)[-1]}" if control is not None \
            else "its own softness"
        room = 1.0 - extension
        report.add("behaviour.soft-ik", prim.GetPath(),
                   f"{prim.GetName()} (part {who.part_name(e)}, {said}): {who.names[r]}-{who.names[m]}-"
                   f"{who.names[e]} is nearly straight at rest ({100 * extension:.6g} % of its reach, bent "
                   f"{bend:.3g} degrees), so whatever its softness it eases over at most {100 * room:.2g} % of "
                   f"the reach ({room * reach * _metres(stage) * 1000:.2g} mm): the soft zone starts no nearer "
                   f"than the rest extension (docs/rig.md); the widgets need a bend at {who.names[m]}")


def _bend(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> float:
    """Degrees of the angle at b between a and c (180: straight)."""
    u, v = a - b, c - b
    return float(np.degrees(np.arccos(np.clip(u @ v / (np.linalg.norm(u) * np.linalg.norm(v)), -1.0, 1.0))))


def _angle(a: np.ndarray, b: np.ndarray) -> float:
    """Degrees between the rotations of two 4x4 matrices (their scales divided out)."""
    ra = a[:3, :3] / np.linalg.norm(a[:3, :3], axis=1, keepdims=True)
    rb = b[:3, :3] / np.linalg.norm(b[:3, :3], axis=1, keepdims=True)
    return float(np.degrees(np.arccos(np.clip((np.trace(ra @ rb.T) - 1.0) / 2.0, -1.0, 1.0))))


def _metres(stage: Usd.Stage) -> float:
    return float(UsdGeom.GetStageMetersPerUnit(stage))
