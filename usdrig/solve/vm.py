"""The compiled evaluator: one pass over a Program per frame, exactly as schema.usda
specifies each operator.

Per frame: sample every slot; driven keys add their outputs to the channels they drive;
joints start at their rest locals; every control-rig Xform gets its world (local ops,
parent, then its constraint) and each joint operator, in run order (schedule.py), blends
its result in by its influence; a control that rides on a joint is computed just before
the first operator that needs it, once the operators that place that joint have run. Joint worlds are computed lazily and invalidated below a change,
so an operator always sees the pose left by the ones before it. The control side is in
frame_controls.py, the joint side in frame_joints.py. numba compiles this once per machine
(cached on disk); nothing here allocates inside the frame loop.
"""
from __future__ import annotations

import math

from .frame_controls import apply_driven_keys, constant_slots, control_worlds, sample_slots
from .frame_joints import fk_driver, fk_length, spline_ik, twist_distribution, two_bone_ik, world_of
from .jit import kernel
from .linalg import clip, copy4, quat_from_rows, scale_of
from .program import FK, SPLINE_IK, TWO_BONE_IK


@kernel(nogil=True)
def run(p, times, work, controls_out, kept, kept_out, local_out, world_out, rest):
    """Evaluate every time: control worlds into controls_out (T, nx, 4, 4), or a (1, nx, 4,
    4) scratch reused every frame when they are not all wanted, the worlds of the Xform
    rows `kept` into kept_out (T, len(kept), 4, 4) (the controls a caller asked for, without
    storing every offset and space), and, unless rest, the joints' local_out and world_out
    (T, n, 4, 4)."""
    v, outputs, scratch, weights = work.values, work.outputs, work.scratch, work.weights
    jt = p.joints
    n = jt.parent.shape[0]
    valid, stack = work.valid, work.stack
    constant_slots(p.slots, v)
    phases = p.xforms.phase_first
    for f in range(times.shape[0]):
        sample_slots(p.slots, times[f], v)
        if not rest:
            apply_driven_keys(p.driven_keys, p.slots, v, outputs)
        controls = controls_out[f if controls_out.shape[0] == times.shape[0] else 0]
        local, world = local_out[f], world_out[f]  # no joints at all when rest
        pose = (jt, local, world, valid, stack)
        if rest:
            control_worlds(p, v, controls, True, scratch, weights, 0, phases[phases.shape[0] - 1], pose)
            keep_rows(controls, kept, kept_out[f])
            continue
        for j in range(n):
            copy4(jt.rest_local[j], local[j])
            valid[j] = False
        st = p.stack
        for o in range(st.kind.shape[0]):
            # the controls riding on joints that the operators so far have placed
            control_worlds(p, v, controls, False, scratch, weights, phases[o], phases[o + 1], pose)
            influence = clip(v[st.influence[o]], 0.0, 1.0)
            if influence <= 0.0:
                continue
            kind, i = st.kind[o], st.index[o]
            if kind == FK:
                fk_driver(p.fk, i, controls, pose, influence, scratch)
                if p.fk.length_joint[i] >= 0:
                    fk_length(p.fk, i, v, pose, influence)
            elif kind == TWO_BONE_IK:
                two_bone_ik(p.ik, i, v, controls, pose, influence, scratch, work.chain)
            elif kind == SPLINE_IK:
                spline_ik(p.spline, i, v, controls, pose, influence, scratch, work.chain, work)
            else:
                twist_distribution(p.twist, i, pose, influence, scratch)
        last = st.kind.shape[0]
        control_worlds(p, v, controls, False, scratch, weights, phases[last], phases[phases.shape[0] - 1], pose)
        keep_rows(controls, kept, kept_out[f])
        total = 0.0
        for j in range(n):
            world_of(jt, local, world, valid, stack, j)
            for r in range(4):
                for c in range(4):
                    total += world[j, r, c]
        if not math.isfinite(total) and work.bad[0] < 0:  # NaN and inf reach the sum
            work.bad[0] = f


@kernel(inline="always")
def keep_rows(controls, kept, out):
    """The worlds of the Xform rows a caller asked for."""
    for k in range(kept.shape[0]):
        copy4(controls[kept[k]], out[k])


@kernel
def decompose_into(local, translations, quats, scales):
    """Translations, unit quaternions (x, y, z, w; w >= 0) and uniform scales of a
    (T, n, 4, 4) stack of similarity transforms: what a SkelAnimation stores."""
    for f in range(local.shape[0]):
        for j in range(local.shape[1]):
            m = local[f, j]
            s = scale_of(m)
            q = quat_from_rows(m, s)
            for k in range(3):
                translations[f, j, k] = m[3, k]
            for k in range(4):
                quats[f, j, k] = q[k]
            scales[f, j] = s
