"""Which layers of a stage's stack are the rig's own, and which were put over or beside it.

A rig is a root layer carrying build's provenance (customLayerData usdrig with an
inputHash, see build.py) and the layers it sublayers. Everything else in the stack (a
shot, an animation layer, a layer beside the rig) is the user's: validate judges its
metadata, rest_stage.py strips its keys, shot_typos.py checks its names.
"""
from __future__ import annotations

from pxr import Sdf, Usd


def rig_layer(stage: Usd.Stage) -> Sdf.Layer | None:
    """The rig's root layer: the strongest layer of the stack holding build's provenance, or None."""
    for layer in stage.GetLayerStack(includeSessionLayers=False):
        data = layer.customLayerData.get("usdrig")
        if isinstance(data, dict) and "inputHash" in data:
            return layer
    return None


def sublayer_tree(layer: Sdf.Layer, seen: set[str] | None = None) -> set[str]:
    """Identifiers of a layer and of every layer below it through subLayers."""
    seen = set() if seen is None else seen
    if layer.identifier not in seen:
        seen.add(layer.identifier)
        for sub in layer.subLayerPaths:
            found = Sdf.Layer.FindOrOpen(layer.ComputeAbsolutePath(sub))
            if found is not None:
                sublayer_tree(found, seen)
    return seen


def split_stack(stage: Usd.Stage, rig: Sdf.Layer | None = None) -> tuple[list[Sdf.Layer], list[Sdf.Layer]]:
    """(the rig's own layers, the other layers), each strongest first; ([], []) without a
    rig. `rig`: its root layer where the caller knows it (default: rig_layer(stage))."""
    rig = rig_layer(stage) if rig is None else rig
    if rig is None:
        return [], []
    own_ids = sublayer_tree(rig)
    stack = stage.GetLayerStack(includeSessionLayers=False)
    return [l for l in stack if l.identifier in own_ids], [l for l in stack if l.identifier not in own_ids]
