"""usdrig: a USD-native procedural auto-rigger for bipeds and quadrupeds.

Importing the package registers the schema plugin, before any stage is opened.
"""
__version__ = "0.1.0"

from . import schema  # noqa: F401  (registers the plugin)
from .errors import UsdrigError  # noqa: E402

__all__ = ["UsdrigError", "__version__"]
