"""usdrig: a USD-native procedural auto-rigger for bipeds and quadrupeds.

Importing the package registers the schema plugin, before any stage is opened.
"""
__version__ = "0.1.0"

from . import schema  # noqa: F401  (registers the plugin)
from .errors import UsdrigError  # noqa: E402

__all__ = ["UsdrigError", "__version__", "evaluate"]


def evaluate(stage, times):
    """Joint local transforms (n_times, n_joints, 4, 4) of the rig on a stage at times.

    The evaluator (and numba, which compiles it) loads on first use, not on import.
    """
    from .solve.evaluator import evaluate as solve  # noqa: PLC0415

    return solve(stage, times)
