"""The order a frame runs in: the joint operators, and the control-rig Xforms that follow
joints placed between them.

A control can ride on a joint (a constraint target that names a skeleton joint: the neck
and arm spaces follow the chest joint, the finger controls the hand joint), so controls
and joints cannot simply be solved one after the other. The joint operators keep their
stack order (usdrig:order, then skeleton order) wherever it matters: an operator runs
after every earlier one that writes one of its joints or their ancestors. On top of that,
an operator that reads a control riding on joint J runs after every operator that writes
J or an ancestor of J, whatever their orders. Each such control gets a phase: the number
of operators that must have run before its world is known; the frame loop computes it
just before the operator at that position. A dependency that would need an operator both
before and after another is a cycle, reported with the prims involved.
"""
from __future__ import annotations

import heapq

import numpy as np

from ..errors import UsdrigError


def ancestors_or_self(parents: np.ndarray, joints) -> set[int]:
    out: set[int] = set()
    for j in joints:
        while j >= 0 and j not in out:
            out.add(j)
            j = int(parents[j])
    return out


def joint_dependencies(xform_order, xform_parent, joint_targets, xform_targets) -> dict:
    """Xform path -> the joints its world depends on (through parents, constraint targets
    and bases); xform_order lists parents and targets first."""
    deps: dict = {}
    for path in xform_order:
        found = set(joint_targets.get(path, ()))
        parent = xform_parent.get(path)
        if parent is not None:
            found |= deps[parent]
        for target in xform_targets.get(path, ()):
            found |= deps.get(target, set())
        deps[path] = found
    return deps


def schedule(operators, parents: np.ndarray, deps: dict, file: str):
    """(the operators in run order, {xform path: phase}) for operators in stack order, each
    with .writes (joints), .touches (joints it writes or reads), .reads (Xform paths) and
    .prim."""
    count = len(operators)
    writers: dict[int, list[int]] = {}
    for k, op in enumerate(operators):
        for j in op.writes:
            writers.setdefault(j, []).append(k)
    after: list[set[int]] = [set() for _ in range(count)]  # after[k]: operators that must precede k
    for k, op in enumerate(operators):
        for j in ancestors_or_self(parents, op.touches):  # stack order where joints meet
            after[k].update(q for q in writers.get(j, ()) if q < k)
        for path in op.reads:  # controls riding on joints: every writer of those joints first
            for joint in deps.get(path, ()):
                for j in ancestors_or_self(parents, [joint]):
                    for q in writers.get(j, ()):
                        if q == k:
                            raise UsdrigError(f"{file}:{op.prim.GetPath()}: dependency cycle: it reads {path}, "
                                              f"which rides on a joint this operator moves")
                        after[k].add(q)
    waiting = [len(a) for a in after]
    then: list[list[int]] = [[] for _ in range(count)]
    for k, before in enumerate(after):
        for q in before:
            then[q].append(k)
    ready = [k for k in range(count) if waiting[k] == 0]
    heapq.heapify(ready)
    order: list[int] = []
    while ready:  # Kahn's algorithm, earliest stack position first: the stack order where free
        k = heapq.heappop(ready)
        order.append(k)
        for n in then[k]:
            waiting[n] -= 1
            if waiting[n] == 0:
                heapq.heappush(ready, n)
    if len(order) < count:
        stuck = next(operators[k] for k in range(count) if waiting[k] > 0)
        raise UsdrigError(f"{file}:{stuck.prim.GetPath()}: dependency cycle between joint operators and the "
                          f"controls that ride on their joints")
    position = {k: n for n, k in enumerate(order)}
    last_write: dict[int, int] = {}
    for j, ks in writers.items():
        last_write[j] = max(position[k] for k in ks)
    phases = {}
    for path, joints in deps.items():
        phase = 0
        for joint in joints:
            for j in ancestors_or_self(parents, [joint]):
                if j in last_write:
                    phase = max(phase, last_write[j] + 1)
        phases[path] = phase
    return [operators[k] for k in order], phases
