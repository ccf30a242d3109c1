"""`usdrig bind`: automatic skin weights for a character mesh, authored as UsdSkelBindingAPI."""
from .command import BindResult, bind

__all__ = ["BindResult", "bind"]
