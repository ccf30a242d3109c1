"""The reference evaluator (numpy): reads the rig from USD and solves poses."""
from .evaluator import Evaluation, Evaluator, evaluate

__all__ = ["Evaluation", "Evaluator", "evaluate"]
