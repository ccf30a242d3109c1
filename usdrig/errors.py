"""One error type for every unusable input, so the CLI can print one line and exit 2."""


class UsdrigError(Exception):
    """An input or argument usdrig cannot use; the message is one line naming file and prim."""

    def __init__(self, message: str, exit_code: int = 2):
        super().__init__(" ".join(str(message).split()))
        self.exit_code = exit_code


def where(file: str | None, prim: str | None = None) -> str:
    """The 'file:prim' prefix every message starts with."""
    if file and prim:
        return f"{file}:{prim}"
    return file or prim or "<input>"
