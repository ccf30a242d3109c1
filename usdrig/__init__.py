"""usdrig: a USD-native procedural auto-rigger for bipeds and quadrupeds.

Importing the package registers the schema plugin, before any stage is opened. The
evaluator (`Evaluator`, `Poses`, `evaluate`) and numba, which compiles it, load on first
use, not on import: `usdrig build` and `init` never pay for them.
"""
__version__ = "0.1.0"

from . import schema  # noqa: F401  (registers the plugin)
from .errors import UsdrigError  # noqa: E402

__all__ = ["Evaluator", "Poses", "UsdrigError", "__version__", "evaluate"]

_LAZY = ("Evaluator", "Poses")


def __getattr__(name: str):
    """usdrig.Evaluator and usdrig.Poses, imported when first asked for (PEP 562)."""
    if name in _LAZY:
        from .solve import api  # noqa: PLC0415

        return getattr(api, name)
    raise AttributeError(f"module 'usdrig' has no attribute '{name}'")


def evaluate(stage, times):
    """Joint local transforms (n_times, n_joints, 4, 4) of the rig on a stage at times: a
    one-shot convenience that loads the rig on every call; usdrig.Evaluator loads it once."""
    from .solve.evaluator import evaluate as solve  # noqa: PLC0415

    return solve(stage, times)
