"""Game-engine export: a bound character's deform skeleton, skins and baked shots as glTF 2.0."""
from .command import ExportResult, export

__all__ = ["ExportResult", "export"]
