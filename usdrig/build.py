"""`usdrig build`: a widget stage -> layered rig output (root layer + three sublayers).

Output layers, strongest first: the root layer (stage metadata, defaultPrim, the
character's SkelRoot with its extent, provenance) sublayering '<stem>.operators.<build>.usda'
(constraint stack and control-side operators), '<stem>.controls.<build>.usda' (controls,
offsets, spaces, pivots) and '<stem>.skeleton.<build>.usda' (the Skeleton and the body part
groups). <build> is a hash of the layers' content; the four files are committed as one unit
(layerstack.write_stack), so nothing is written unless everything succeeds and a reader never
sees layers of two builds.
"""
from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pxr import Sdf, Usd, UsdGeom, UsdSkel, Vt

from . import __version__, schema, widgets
from .bounds import extent as extent_of
from .layers import AtomicWriter, apply_metadata, check_output_layer, stage_metadata
from .rig import RigBuilder
from .skeleton import JointPlan, author_skeleton, plan_joints, skeleton_path
from .layerstack import write_stack

RIG_GROUP = "Rig"


@dataclass
class BuildResult:
    files: list[Path]
    plan: JointPlan
    character: str
    counts: dict[str, int]


def character_name(plan_name: str) -> str:
    return plan_name.capitalize()


def _new_layer(name: str) -> tuple[Sdf.Layer, Usd.Stage]:
    layer = Sdf.Layer.CreateAnonymous(name)
    return layer, Usd.Stage.Open(layer)


def _author_parts(stage: Usd.Stage, plan: JointPlan, character: str) -> None:
    group = UsdGeom.Xform.Define(stage, f"/{character}/{RIG_GROUP}")
    for instance in sorted(plan.parts):
        part_type, side = plan.parts[instance]
        prim = UsdGeom.Xform.Define(stage, group.GetPath().AppendChild(instance)).GetPrim()
        prim.AddAppliedSchema(schema.PART_API)
        prim.CreateAttribute(schema.PART_TYPE, Sdf.ValueTypeNames.Token, variability=Sdf.VariabilityUniform).Set(part_type)
        prim.CreateAttribute(schema.PART_SIDE, Sdf.ValueTypeNames.Token, variability=Sdf.VariabilityUniform).Set(side)
        tokens = [j.token for j in plan.joints if j.part == instance]
        prim.CreateAttribute(schema.PART_JOINTS, Sdf.ValueTypeNames.TokenArray,
                             variability=Sdf.VariabilityUniform).Set(Vt.TokenArray(tokens))
        prim.CreateRelationship(schema.PART_SKELETON, custom=False).SetTargets([skeleton_path(character)])


def build(widget_file: str | os.PathLike, out: str | os.PathLike, keep_asymmetry: bool = False) -> BuildResult:
    """Build the rig layers from a widget layer; nothing is written unless everything succeeds."""
    out = check_output_layer(out)
    ws = widgets.read(widget_file)
    joints = plan_joints(widgets.resolve(ws, keep_asymmetry))
    character = character_name(ws.plan)
    skel_layer, skel_stage = _new_layer(f"{out.stem}.skeleton{out.suffix}")
    author_skeleton(skel_stage, joints, character)
    _author_parts(skel_stage, joints, character)
    rig = RigBuilder(joints, character, ws.scale, ws.conv.up, ws.conv.forward)
    rig.build()

    root_layer, root_stage = _new_layer(out.name)
    metadata = stage_metadata(ws.stage)  # every layer says its units, up axis and time codes
    for layer in (root_layer, skel_layer, rig.controls_layer, rig.ops_layer):
        apply_metadata(layer, metadata)
    root = UsdSkel.Root.Define(root_stage, f"/{character}")
    root_stage.SetDefaultPrim(root.GetPrim())
    root.CreateExtentAttr(extent_of(np.array([j.position for j in joints.joints])))
    root_layer.customLayerData = {"usdrig": {
        "version": __version__, "template": ws.plan, "input": Path(widget_file).name,
        "inputHash": ws.input_hash(), "keepAsymmetry": bool(keep_asymmetry)}}
    del root_stage  # sublayers are named last, with no stage open to recompose

    inputs = [layer.realPath for layer in ws.stage.GetLayerStack(includeSessionLayers=False) if layer.realPath]
    with AtomicWriter(protected=inputs) as writer:
        _, files = write_stack(writer, out, root_layer, [
            ("operators", rig.ops_layer), ("controls", rig.controls_layer), ("skeleton", skel_layer)])
    return BuildResult(files, joints, character, dict(rig.counts))
