"""`usdrig bind`: automatic skin weights for a character mesh, authored as UsdSkelBindingAPI."""
from __future__ import annotations

__all__ = ["BindResult", "bind"]


def __getattr__(name: str):
    """bind and BindResult load the solver's modules (scipy, trimesh) on first use, so that
    importing bind.mesh alone (export reads meshes with it) stays light."""
    if name in __all__:
        from . import command

        return getattr(command, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
