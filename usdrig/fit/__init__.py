"""`usdrig fit`: a template's widgets placed from a character's meshes."""
from .command import FitResult, fit

__all__ = ["FitResult", "fit"]
