"""The rig as flat arrays: what the compiled evaluator (vm.py) runs, frame by frame.

Everything here is derived once from the stage (evaluator.py, operators.py); a Program holds
only int64, float64 and bool arrays, so the compiled code is typed once and cached on
disk. Every scalar the rig reads at a time (an xformOp component, an operator input, a
constraint weight, a driven key's driver) is a *slot*; a slot is a constant or a track
of time samples interpolated linearly and held outside its range (USD's rule).
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np

# xformOp kinds, in the order frame_controls.op_matrix knows them
TRANSLATE, SCALE, ROTATE_X, ROTATE_Y, ROTATE_Z = 0, 1, 2, 3, 4
ROTATE_XYZ, ROTATE_XZY, ROTATE_YXZ, ROTATE_YZX, ROTATE_ZXY, ROTATE_ZYX = 5, 6, 7, 8, 9, 10
ORIENT, TRANSFORM = 11, 12
OP_SIZE = {TRANSLATE: 3, SCALE: 3, ROTATE_X: 1, ROTATE_Y: 1, ROTATE_Z: 1, ORIENT: 4, TRANSFORM: 16,
           **{k: 3 for k in range(ROTATE_XYZ, ROTATE_ZYX + 1)}}

# joint operator kinds, in the constraint stack
FK, TWO_BONE_IK, SPLINE_IK, TWIST = 0, 1, 2, 3
# constraint kinds
PARENT, ORIENT_ONLY, POINT, AIM = 0, 1, 2, 3

SPLINE_SAMPLES = 16  # arc-length table of a spline IK curve
SPLINE_FRAMES = 4  # parallel-transport steps of its normal (SPLINE_FRAMES + 1 normals)


class Slots(NamedTuple):
    constant: np.ndarray  # (n,) the value of slots without samples
    first: np.ndarray  # (n + 1,) each slot's sample range in times/values; empty: constant
    times: np.ndarray
    values: np.ndarray
    animated: np.ndarray  # the slots with samples
    quaternions: np.ndarray  # first of the 4 slots of each animated orient op: slerped


class Xforms(NamedTuple):
    """Control-rig Xforms in dependency order (parents and constraint targets first), by
    phase: those riding on joints after the operators that move those joints."""

    parent: np.ndarray  # (nx,) -1: none
    op_first: np.ndarray  # (nx + 1,) ops of each xform, outermost first (USD's xformOpOrder)
    op_kind: np.ndarray
    op_inverse: np.ndarray  # bool
    op_channel: np.ndarray  # bool: an animatable channel, skipped at rest
    op_slot: np.ndarray  # first slot of the op's value
    constraint: np.ndarray  # (nx,) -1: none
    phase_first: np.ndarray  # (operators + 2,) the Xforms of each phase: computed before that operator runs


class Constraints(NamedTuple):
    kind: np.ndarray
    rest: np.ndarray  # (nc, 4, 4) the constrained xform's rest world
    first: np.ndarray  # (nc + 1,) its targets
    target: np.ndarray  # xform index, -1: a joint
    target_joint: np.ndarray  # joint index, -1: an Xform
    inverse_rest: np.ndarray  # (nt, 4, 4)
    rest_point: np.ndarray  # (nt, 3) each target's rest world position (what an aim aims at)
    weight: np.ndarray  # slot
    inverted: np.ndarray  # bool: the weight is 1 - value
    bounded: np.ndarray  # bool: an attribute's weight, clamped to 0..1 (a fixed one only to >= 0)
    influence: np.ndarray  # (nc,) slot: blend of the result over the hierarchy world
    base: np.ndarray  # (nc,) the Xform the weights' remainder follows, -1: the stage's world
    inverse_base_rest: np.ndarray  # (nc, 4, 4)


class DrivenKeys(NamedTuple):
    driver: np.ndarray  # slot
    driven: np.ndarray  # slot it adds to
    first: np.ndarray  # (nk + 1,) key range in xs/ys
    xs: np.ndarray
    ys: np.ndarray
    influence: np.ndarray  # slot: the output is scaled by it


class Joints(NamedTuple):
    parent: np.ndarray
    rest_local: np.ndarray  # (n, 4, 4)
    below_first: np.ndarray  # (n + 1,) descendants of each joint (worlds to invalidate)
    below: np.ndarray


class Stack(NamedTuple):
    """The joint operators in stack order."""

    kind: np.ndarray
    index: np.ndarray  # row in that kind's table
    influence: np.ndarray  # slot


class FkDrivers(NamedTuple):
    joint: np.ndarray
    control: np.ndarray
    space: np.ndarray  # control space xform (parent-space drivers), -1: none
    rotate_only: np.ndarray  # bool
    parent_space: np.ndarray  # bool
    offset: np.ndarray  # (n, 4, 4) bind world times inverse control rest world
    after: np.ndarray  # (n, 4, 4) control-space rest times inverse parent-joint bind
    # the length channel (FK stretch): the child joint whose translation carries the bone's
    # length (-1: none), the length and volume slots, the joint whose world scale is the
    # character's (-1: none) and its bind scale, and the bind scale of the joint's parent
    length_joint: np.ndarray
    length: np.ndarray
    volume: np.ndarray
    carrier: np.ndarray
    carrier_scale: np.ndarray
    parent_scale: np.ndarray


class TwoBoneIks(NamedTuple):
    joints: np.ndarray  # (n, 3) root, mid, end
    goal: np.ndarray
    pole: np.ndarray
    lock_target: np.ndarray
    goal_offset: np.ndarray  # (n, 4, 4)
    stretch: np.ndarray  # slot
    lock: np.ndarray  # slot
    twist: np.ndarray  # slot
    softness: np.ndarray  # slot, 0..100
    volume: np.ndarray  # slot, 0..1: the share of volume a stretched segment keeps
    rest_reach: np.ndarray  # (n,) rest root-to-end distance: soft IK starts no nearer
    lengths: np.ndarray  # (n, 2)
    carrier: np.ndarray  # the root joint's parent: carries the rest bend plane and the scale; -1: none
    carrier_scale: np.ndarray  # its bind scale
    rest_dir: np.ndarray  # (n, 3) rest root-to-end direction, in the carrier's bind frame
    rest_bend: np.ndarray  # (n, 3) rest bend direction, in the carrier's bind frame
    signs: np.ndarray  # (n, 2) X-axis sign of the root and mid frames
    spring: np.ndarray  # slot, 0..1: the share of the three-bone spring solution in the goal
    spring_end: np.ndarray  # the Xform at the far end of a third segment (a paw), -1: no spring
    spring_v: np.ndarray  # (n, 3) rest root-to-mid plus third segment, in the rest frame of root, end and pole
    spring_w: np.ndarray  # (n, 3) rest third segment (end joint to spring end), in that frame
    spring_hold: np.ndarray  # (n, 3) the end joint's bind position in the spring end's rest frame


class SplineIks(NamedTuple):
    first: np.ndarray  # (n + 1,) joint range
    joints: np.ndarray
    fractions: np.ndarray  # rest arc-length fraction of each joint
    offsets: np.ndarray  # (m, 3) rest joint minus rest curve point
    lengths: np.ndarray  # (m,) rest length of the bone from each joint to the next (last: 0)
    rest_frame_t: np.ndarray  # (m, 3, 3) transposed rest curve frames
    rest_rot: np.ndarray  # (m, 3, 3) bind rotations
    start: np.ndarray
    end: np.ndarray
    mid: np.ndarray  # -1: none
    inverse_start: np.ndarray  # (n, 4, 4)
    inverse_end: np.ndarray
    mid_parent: np.ndarray  # (n,) the mid control's parent Xform, -1: none
    mid_rest: np.ndarray  # (n, 3) the mid control's rest position in its parent's rest frame
    stretch: np.ndarray  # slot
    volume: np.ndarray  # slot
    rest_points: np.ndarray  # (n, 4, 3) rest Bezier control points
    x_start: np.ndarray  # (n, 3) bind X axes of the first and last joints
    x_end: np.ndarray
    rest_length: np.ndarray  # (n,)
    carrier: np.ndarray  # the first joint's parent, whose world scale is the character's; -1: none
    carrier_scale: np.ndarray  # its bind scale


class Twists(NamedTuple):
    source: np.ndarray
    reference: np.ndarray
    first: np.ndarray
    joints: np.ndarray
    fractions: np.ndarray
    rest_relative_t: np.ndarray  # (n, 3, 3) the source's bind rotation in the reference's frame, transposed
    axis_on_source: np.ndarray  # bool: the twist axis is the source's +Y (else the reference's)


class Program(NamedTuple):
    slots: Slots
    xforms: Xforms
    constraints: Constraints
    driven_keys: DrivenKeys
    joints: Joints
    stack: Stack
    fk: FkDrivers
    ik: TwoBoneIks
    spline: SplineIks
    twist: Twists


def ints(values, width: int | None = None) -> np.ndarray:
    a = np.asarray(values, dtype=np.int64)
    return np.ascontiguousarray(a.reshape((-1, width)) if width else a.reshape(-1))


def floats(values, shape: tuple = ()) -> np.ndarray:
    a = np.asarray(values, dtype=np.float64)
    return np.ascontiguousarray(a.reshape((-1,) + shape))


def bools(values) -> np.ndarray:
    return np.ascontiguousarray(np.asarray(values, dtype=np.bool_).reshape(-1))


def ranges(counts) -> np.ndarray:
    """CSR offsets of consecutive groups of these sizes."""
    return ints(np.concatenate([[0], np.cumsum(np.asarray(counts, dtype=np.int64))]))


class Work(NamedTuple):
    """Scratch memory of one run, allocated once per evaluate() call, never per frame."""

    values: np.ndarray  # (slots,)
    outputs: np.ndarray  # (driven keys,)
    scratch: np.ndarray  # (11, 4, 4)
    weights: np.ndarray  # (most targets of one constraint,)
    valid: np.ndarray  # (joints,) bool: world up to date
    stack: np.ndarray  # (joints,)
    chain: np.ndarray  # (longest chain, 4, 4) solved chain worlds
    points: np.ndarray  # (4, 3) Bezier control points
    at: np.ndarray  # (longest spline, 3)
    kept: np.ndarray  # (longest spline, 3) joint positions at rest lengths along the curve
    arc_params: np.ndarray  # (longest spline,) their curve parameters
    arc: np.ndarray  # (SPLINE_SAMPLES,)
    normals: np.ndarray  # (SPLINE_SAMPLES, 3)
    g: np.ndarray  # (3, 3)
    bad: np.ndarray  # (1,) the first frame whose joints are not finite, -1: none


def work_for(p: Program) -> Work:
    joints = len(p.joints.parent)
    longest_spline = int(np.max(np.diff(p.spline.first), initial=0))
    targets = int(np.max(np.diff(p.constraints.first), initial=0))
    return Work(np.zeros(len(p.slots.constant)), np.zeros(len(p.driven_keys.driver)), np.zeros((11, 4, 4)),
                np.zeros(max(targets, 1)), np.zeros(joints, np.bool_), np.zeros(joints, np.int64),
                np.zeros((max(3, longest_spline), 4, 4)), np.zeros((4, 3)), np.zeros((max(longest_spline, 1), 3)),
                np.zeros((max(longest_spline, 1), 3)), np.zeros(max(longest_spline, 1)),
                np.zeros(SPLINE_SAMPLES), np.zeros((SPLINE_SAMPLES, 3)),
                np.zeros((3, 3)), np.full(1, -1, np.int64))
