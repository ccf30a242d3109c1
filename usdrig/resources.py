"""Locate the templates and the schema plugin, installed or in a source checkout."""
from pathlib import Path

_PACKAGE = Path(__file__).resolve().parent
_CHECKOUT = _PACKAGE.parent


def _data_dir(name: str) -> Path:
    installed = _PACKAGE / "data" / name
    if installed.is_dir():
        return installed
    return _CHECKOUT / name


def schemas_dir() -> Path:
    """The codeless schema plugin folder (put it on PXR_PLUGINPATH_NAME for DCCs)."""
    return _data_dir("schemas")


def templates_dir() -> Path:
    return _data_dir("templates")
