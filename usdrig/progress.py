"""A progress bar for long commands (rich), silent with --quiet or when not on a terminal."""
from __future__ import annotations

import sys


class Progress:
    def __init__(self, label: str, total: int, quiet: bool):
        self._bar = None
        if quiet or not sys.stderr.isatty():
            return
        from rich.progress import Progress as RichProgress

        self._bar = RichProgress(transient=True)
        self._bar.start()
        self._task = self._bar.add_task(label, total=total)

    def advance(self, done: int, label: str | None = None) -> None:
        """Set how much is done (and, if given, what the bar says: a batch's failures)."""
        if self._bar is not None:
            self._bar.update(self._task, completed=done, **({} if label is None else {"description": label}))

    def close(self) -> None:
        if self._bar is not None:
            self._bar.stop()
