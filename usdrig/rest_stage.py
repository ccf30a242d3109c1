"""The rig's rest pose under a shot: the stage without the shot's time samples.

A shot layer keys controls; USD holds a first key before it, so evaluating a shot "at
rest" (time 0) gives its first pose, not the rig's rest. Rules that judge the rig's rest
(rig.rest, control.positive, rig.isolation, the behaviour poses) read this stage instead:
every layer of the stack that is not part of the rig, copied into an anonymous layer with
its time samples removed (its default values, new prims and op orders kept: a layer over a
rig that changes it by defaults is still judged), over the rig's own layers. The stage the
user gave is never edited. A stack whose outer layers hold no time samples is returned as
it is.
"""
from __future__ import annotations

from pxr import Sdf, Usd

from .rig_stack import split_stack

STAGE_METADATA = ("upAxis", "metersPerUnit", "timeCodesPerSecond", "defaultPrim")


def _without_samples(layer: Sdf.Layer) -> Sdf.Layer:
    """An anonymous copy of layer with no sublayers and no time samples."""
    copy = Sdf.Layer.CreateAnonymous(layer.GetDisplayName())
    copy.TransferContent(layer)
    copy.subLayerPaths.clear()
    sampled = []

    def visit(path):
        if path.IsPropertyPath():
            spec = copy.GetAttributeAtPath(path)
            if spec is not None and spec.HasInfo("timeSamples"):
                sampled.append(spec)

    copy.Traverse(Sdf.Path.absoluteRootPath, visit)
    for spec in sampled:
        spec.ClearInfo("timeSamples")
    return copy


def rest_stage(stage: Usd.Stage, rig: Sdf.Layer | None) -> Usd.Stage:
    """The stage judged at rest: `stage` itself, or one without the time samples of the
    layers above and beside the rig (rig: the rig's root layer, see rig_stack.rig_layer)."""
    if rig is None:
        return stage
    outer = split_stack(stage, rig)[1]
    if not any(layer.ListAllTimeSamples() for layer in outer):
        return stage
    root = Sdf.Layer.CreateAnonymous("rest")
    source = stage.GetRootLayer()
    for key in STAGE_METADATA:
        if source.pseudoRoot.HasInfo(key):
            root.pseudoRoot.SetInfo(key, source.pseudoRoot.GetInfo(key))
        elif rig.pseudoRoot.HasInfo(key):
            root.pseudoRoot.SetInfo(key, rig.pseudoRoot.GetInfo(key))
    copies = [_without_samples(layer) for layer in outer]  # strongest first, as the stack was
    root.subLayerPaths[:] = [c.identifier for c in copies] + [rig.identifier]
    return Usd.Stage.Open(root)  # its layer stack holds the anonymous layers from here on
