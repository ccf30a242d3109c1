"""`usdrig switch`: change a space or follow attribute without the pose popping.

A space switch is a UsdrigConstraint whose weights are driven by control attributes
(followNeck, followBody, followChest, followSpine, poleFollow, followHead, ...: whatever
the constraints' usdrig:weightAttrs name, so any rig's switches work), or whose influence
is (autoClavicle); an IK/FK switch (ikFk) is match's. Changing the attribute moves the
constrained space and every control that hangs in it (and, below a control that only
translates, such as the eye aim, the controls under it). switch sets the attribute at the
times asked for and re-keys those controls so each keeps its world transform (its
rotation, for a control without a translate channel), which keeps every joint where it
was; the evaluator then checks it. With --time T or --frames S:E the frame before (T - 1,
S - 1) is keyed with the old values too, so the shot up to the switch stays as it was;
--keys works at every key of the attribute and of the controls it moves.
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass

import numpy as np
from pxr import Usd

from . import schema
from .errors import UsdrigError
from .rekey import (
    Keys,
    PoseError,
    Variables,
    channels_for_local,
    controls_in,
    meters_per_unit,
    refine,
    size_of,
    spaces_weighted_by,
    times_to_key,
    transform_channels,
)
from .shot import ShotCopy, rotate_op
from .solve import Evaluator
from .solve.probe import Probe


@dataclass
class SwitchResult:
    """What switch did: the controls it re-keyed, and how far the joints moved at each time."""

    controls: list[str]
    residuals: list[tuple[float, float]]  # (time, metres): the largest joint displacement
    turns: list[tuple[float, float]]  # (time, degrees): the largest joint rotation


def _attribute(prim: Usd.Prim, name: str, where: str, value: float) -> Usd.Attribute:
    full = name if name.startswith(schema.ATTR_NAMESPACE) else schema.ATTR_NAMESPACE + name
    attr = prim.GetAttribute(full)
    if not attr:
        raise UsdrigError(f"{where}: no attribute '{name}'")
    if not math.isfinite(value):
        raise UsdrigError(f"--to {value}: not a finite number")
    limits = attr.GetHardLimits()
    lo, hi = limits.GetMinimum(), limits.GetMaximum()
    if lo is not None and hi is not None and not lo <= value <= hi:
        short = full[len(schema.ATTR_NAMESPACE):]
        raise UsdrigError(f"{where}: --to {value:g} is outside {short}'s range {lo:g}..{hi:g}")
    return attr


def switch(shot_file: str | os.PathLike, control: str, attr: str, value: float, out: str | os.PathLike,
           time: float | None = None, frames: tuple[float, float] | None = None, keys: bool = False) -> SwitchResult:
    """Set control.attr to value at the times asked for, re-keying the controls it moves
    so the joints keep their pose; writes a copy of the shot's root layer to out."""
    copy = ShotCopy(shot_file, out)
    stage = copy.stage
    prim = copy.controls.get(control)
    if prim is None:
        raise UsdrigError(f"{shot_file}: no control '{control}'")
    where = f"{shot_file}:{prim.GetPath()}"
    attribute = _attribute(prim, attr, where, value)
    if any(p.GetTypeName() in ("UsdrigTwoBoneIk", "UsdrigSplineIk") and p.GetRelationship("usdrig:influenceAttr")
           and attribute.GetPath() in p.GetRelationship("usdrig:influenceAttr").GetTargets() for p in stage.Traverse()):
        raise UsdrigError(f"{where}: {attribute.GetName()} is an IK/FK switch: `usdrig match` changes it "
                          f"without a pop")
    spaces = spaces_weighted_by(stage, attribute)
    if not spaces:
        raise UsdrigError(f"{where}: {attribute.GetName()} is not a space or follow attribute (no "
                          f"UsdrigConstraint's usdrig:weightAttrs or usdrig:influenceAttr reads it)")
    moved = list(dict.fromkeys(c for s in spaces for c in controls_in(s)))
    for c in moved:  # one that cannot turn back (translate only: the eye aim) carries the ones below it
        if rotate_op(c) is None:
            moved += [below for below in controls_in(c) if below not in moved]
    evaluator = Evaluator(stage, str(shot_file))
    keyed = [attribute] + [a for c in moved for a in c.GetAttributes() if a.GetName().startswith("xformOp:")]
    times, hold = times_to_key(time, frames, keys, keyed, where)
    before = evaluator.evaluate(times)
    size = size_of(evaluator.rig.bind_world)
    every_joint = np.arange(len(evaluator.rig.tokens))
    new = Keys(copy)
    for k, t in enumerate(times):
        probe = Probe(evaluator, t)
        switched = {probe.slots_of(attribute)[0]: float(value)}
        variables = Variables([ch for c in moved for ch in transform_channels(probe, c, size)])
        x = variables.values(probe)
        solved = {}
        for c in moved:  # the closed form: each control's local for its old world in its new parent
            _, worlds = probe.evaluate(variables.slots + list(switched),  # the ones above it solved
                                       np.append(variables.vector(solved, x), value)[None])
            parent = worlds[0, evaluator.index[c.GetParent().GetPath()]]
            local = before.controls[c.GetPath()][k] @ np.linalg.inv(parent)
            reference = {ch.name: variables.of(ch, x) for ch in variables.channels if ch.prim == c}
            for name, v in channels_for_local(c, local, t, reference).items():
                solved[str(c.GetAttribute(name).GetPath())] = v
        error = PoseError(every_joint, before.world[k], 0.1 * size)
        x, _ = refine(probe, variables, variables.vector(solved, x), error, switched, tolerance=1e-10 * size)
        for ch in variables.channels:
            new.add(ch.attr, t, variables.of(ch, x))
        new.add(attribute, t, value)
    new.write(hold)
    after = evaluator.evaluate(times)  # the values as written (float rotations included)
    scale = meters_per_unit(stage)
    error = PoseError(every_joint, before.world[0], 1.0)
    residuals, turns = [], []
    for k, t in enumerate(times):
        error.target = before.world[k]
        residuals.append((t, float(error.distances(after.world[k]).max()) * scale))
        turns.append((t, float(error.angles(after.world[k]).max())))
    copy.save()
    return SwitchResult([c.GetName() for c in moved], residuals, turns)
