"""Misspelt names in a shot: opinions on controls, ops or attributes the rig does not have.

USD composes whatever a layer says: `over "ik_hnd_L"` makes a new, undefined prim,
`double3 xformOp:translat` an attribute no xformOpOrder reads, `usdrig:attr:ikfk` one that
no operator is wired to. The evaluator reads only what the rig declares, so every such
opinion is silently ignored and the animator sees a pose that does not move. This module
finds them in the layers of a stack that are not the rig's own (a shot, an animation
layer; the rig's are its root layer, the one with build's `inputHash`, and everything it
sublayers), walking those layers' specs only (Sdf.Layer.Traverse), never the whole stage:

- an over-only prim (composed, but defined by no layer) under the rig's control group,
- a `usdrig:attr:*` attribute on a control that the rig's layers do not declare,
- an `xformOp:*` attribute on a control that its composed xformOpOrder does not name.

Overs on prims other layers define (meshes, cameras, the skeleton), other attributes, and
ops the shot itself adds to a control's xformOpOrder (a rotate op of another order, see
docs/rig.md) are left alone. Commands that evaluate or rewrite a shot refuse the first
finding (`refuse`); validate reports each one as its rule shot.unknown.
"""
from __future__ import annotations

import difflib
from dataclasses import dataclass

from pxr import Sdf, Usd, UsdGeom

from . import schema
from .errors import UsdrigError
from .rig_stack import split_stack

RULE = "shot.unknown"
RULES = {RULE: ("error", "a shot's opinions name controls, xformOps and attributes the rig has "
                         "(a misspelt one is otherwise silently ignored)")}
RIG_GROUP = "Rig"  # the prim under the character that holds the control rig (build.RIG_GROUP)
XFORM_OP = "xformOp:"
INVERT = "!invert!"


@dataclass(frozen=True)
class Unknown:
    """One opinion the rig cannot read: in which file, on which prim, what is wrong."""

    file: str
    prim: str
    message: str

    def __str__(self) -> str:
        return f"{self.file}:{self.prim}: {self.message}"


def find(stage: Usd.Stage, file: str) -> list[Unknown]:
    """Every opinion of the stack's outer layers that the rig cannot read, in layer order
    (strongest first), then path order. `file`: the name the root layer goes by."""
    own, outer = split_stack(stage)
    roots = _rig_roots(own)
    if not outer or not roots:
        return []
    out: list[Unknown] = []
    for layer in outer:
        shown = file if layer == stage.GetRootLayer() else (layer.realPath or layer.identifier)
        prims: list[Sdf.Path] = []
        layer.Traverse(Sdf.Path.absoluteRootPath,
                       lambda p: prims.append(p) if p.IsPrimPath() and any(p.HasPrefix(r) for r in roots) else None)
        checker = _Checker(stage, own, roots, shown)
        for path in sorted(prims):
            out.extend(checker.prim(layer.GetPrimAtPath(path)))
    return out


def refuse(stage: Usd.Stage, file: str) -> None:
    """Raise the first finding of find() as a one-line UsdrigError."""
    found = find(stage, file)
    if found:
        raise UsdrigError(str(found[0]))


def _rig_roots(own: list[Sdf.Layer]) -> list[Sdf.Path]:
    """The control groups (`/<character>/Rig`) the rig's layers hold."""
    roots = set()
    for layer in own:
        for top in layer.rootPrims:
            path = top.path.AppendChild(RIG_GROUP)
            if layer.GetPrimAtPath(path) is not None:
                roots.add(path)
    return sorted(roots)


class _Checker:
    """The checks of one outer layer's prim specs against the composed stage."""

    def __init__(self, stage: Usd.Stage, own: list[Sdf.Layer], roots: list[Sdf.Path], file: str):
        self.stage, self.own, self.roots, self.file = stage, own, roots, file
        self._controls: dict[str, list[Sdf.Path]] | None = None

    def prim(self, spec: Sdf.PrimSpec) -> list[Unknown]:
        prim = self.stage.GetPrimAtPath(spec.path)
        if not prim and self._under_inactive(spec.path):
            return []  # the shot deactivated a part: what it says below is not read, by intent
        if not prim or not prim.IsDefined():
            # report the prim that says something (or an empty leaf), not each undefined parent
            if spec.properties or not spec.nameChildren:
                return [self._unknown(spec.path, self._no_prim(spec))]
            return []
        if not schema.has_api(prim, schema.CONTROL_API):
            return []
        out = []
        order = None
        for prop in spec.properties:
            name = prop.name
            if name.startswith(schema.ATTR_NAMESPACE) and not self._declared(prop.path):
                declared = [a.GetName() for a in prim.GetAttributes()
                            if a.GetName().startswith(schema.ATTR_NAMESPACE) and self._declared(a.GetPath())]
                out.append(self._unknown(spec.path, f"control {prim.GetName()} has no attribute {name} in the rig"
                                                    f"{_did_you_mean(name, declared)}"))
            elif name.startswith(XFORM_OP):
                if order is None:
                    order = list(dict.fromkeys(str(op).removeprefix(INVERT) for op in
                                               (UsdGeom.Xformable(prim).GetXformOpOrderAttr().Get() or [])))
                if name not in order:
                    listed = ", ".join(order) or "none"
                    out.append(self._unknown(
                        spec.path, f"control {prim.GetName()}'s xformOpOrder does not name {name}, so it is "
                                   f"ignored (its ops: {listed}){_did_you_mean(name, order)}"))
        return out

    def _under_inactive(self, path: Sdf.Path) -> bool:
        while path != Sdf.Path.absoluteRootPath:
            path = path.GetParentPath()
            prim = self.stage.GetPrimAtPath(path)
            if prim:
                return not prim.IsActive()
        return False

    def _declared(self, path: Sdf.Path) -> bool:
        return any(layer.GetPropertyAtPath(path) is not None for layer in self.own)

    def _unknown(self, path: Sdf.Path, message: str) -> Unknown:
        return Unknown(self.file, str(path), message)

    def _no_prim(self, spec: Sdf.PrimSpec) -> str:
        """'no control NAME in the rig' with the control of that name elsewhere, or the
        nearest name (the shot's opinion sits on a prim that nothing defines)."""
        name = spec.name
        controls = self._control_paths()
        if name in controls:
            where = ", ".join(str(p) for p in controls[name])
            return f"no control {name} at this path in the rig (control {name} is at {where})"
        kind = "control" if spec.properties else "prim"
        names = sorted(controls) if spec.properties else sorted(self._prim_names())
        return f"no {kind} {name} in the rig{_did_you_mean(name, names)}"

    def _control_paths(self) -> dict[str, list[Sdf.Path]]:
        """Controls by name (only on the error path: this walks the rig's prims)."""
        if self._controls is None:
            self._controls = {}
            for prim in self._rig_prims():
                if schema.has_api(prim, schema.CONTROL_API):
                    self._controls.setdefault(prim.GetName(), []).append(prim.GetPath())
        return self._controls

    def _prim_names(self) -> set[str]:
        return {prim.GetName() for prim in self._rig_prims()}

    def _rig_prims(self):
        for root in self.roots:
            prim = self.stage.GetPrimAtPath(root)
            if prim:
                yield from Usd.PrimRange(prim)


def _did_you_mean(name: str, names) -> str:
    """' (did you mean X?)' for the nearest of `names` (a case-insensitive match first), or ''."""
    names = list(names)
    same = [n for n in names if n.lower() == name.lower() and n != name]
    close = same or difflib.get_close_matches(name, names, n=1)
    return f" (did you mean {close[0]}?)" if close else ""
