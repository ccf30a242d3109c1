"""The rig's rest pose under a shot: the stage without the shot's animation.

A shot layer keys controls; USD holds a first key before it, so evaluating a shot "at
rest" (time 0) gives its first pose, not the rig's rest; and a DCC writes an unkeyed pose
as default values of the control channels. Rules that judge the rig's rest (rig.rest,
control.positive, rig.isolation, the behaviour poses) read this stage instead: every layer
of the stack that is not part of the rig, copied into an anonymous layer without its time
samples and without the default values of control channels (a control's xformOp:* and
usdrig:attr:* values: a pose), over the rig's own layers. Everything else such a layer
authors is kept (an offset, an operator, an op order, new prims: a layer over a rig that
changes the rig is still judged). The stage the user gave is never edited; a stack with no
layers outside the rig is returned as it is. control.zero reads the given stage, so a
control posed by a default is reported once, on that control.
"""
from __future__ import annotations

from pxr import Sdf, Usd

from .rig_stack import split_stack

STAGE_METADATA = ("upAxis", "metersPerUnit", "timeCodesPerSecond", "defaultPrim")


def is_channel(name: str) -> bool:
    """A control attribute that poses it (an op's value or a custom attribute)."""
    return name.startswith(("xformOp:", "usdrig:attr:"))


def _without_animation(layer: Sdf.Layer, controls: set[Sdf.Path]) -> Sdf.Layer:
    """An anonymous copy of layer with no sublayers, no time samples and no default values
    of the controls' channels."""
    copy = Sdf.Layer.CreateAnonymous(layer.GetDisplayName())
    copy.TransferContent(layer)
    copy.subLayerPaths.clear()
    found = []

    def visit(path):
        if path.IsPropertyPath():
            spec = copy.GetAttributeAtPath(path)
            if spec is not None:
                found.append(spec)

    copy.Traverse(Sdf.Path.absoluteRootPath, visit)
    for spec in found:
        if spec.HasInfo("timeSamples"):
            spec.ClearInfo("timeSamples")
        if spec.HasInfo("default") and spec.path.GetPrimPath() in controls and is_channel(spec.name):
            spec.ClearInfo("default")
    return copy


def rest_stage(stage: Usd.Stage, rig: Sdf.Layer | None, controls: set[Sdf.Path]) -> Usd.Stage:
    """The stage judged at rest: `stage` itself, or one without the animation of the layers
    above and beside the rig (rig: the rig's root layer, see rig_stack.rig_layer; controls:
    the control prims' paths)."""
    if rig is None:
        return stage
    outer = split_stack(stage, rig)[1]
    if not outer:
        return stage
    root = Sdf.Layer.CreateAnonymous("rest")
    source = stage.GetRootLayer()
    for key in STAGE_METADATA:
        if source.pseudoRoot.HasInfo(key):
            root.pseudoRoot.SetInfo(key, source.pseudoRoot.GetInfo(key))
        elif rig.pseudoRoot.HasInfo(key):
            root.pseudoRoot.SetInfo(key, rig.pseudoRoot.GetInfo(key))
    copies = [_without_animation(layer, controls) for layer in outer]  # strongest first, as the stack was
    root.subLayerPaths[:] = [c.identifier for c in copies] + [rig.identifier]
    return Usd.Stage.Open(root)  # its layer stack holds the anonymous layers from here on
