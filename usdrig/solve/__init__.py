"""The reference evaluator: reads the rig from USD, compiles it, and solves poses (docs/evaluator.md)."""
from .evaluator import Evaluation, Evaluator, evaluate

__all__ = ["Evaluation", "Evaluator", "evaluate"]
