"""The one progress bar of the package (rich, on standard error), for indexing and downloading."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any


def progress_bar(description: str, *fields: str | Callable[[Any], str], remaining: bool = False):
    """A rich ``Progress`` on standard error: ``description``, a bar, done/total, the ``fields``,
    the time elapsed and (with ``remaining``) the time left.

    Parameters
    ----------
    description : str
        The first column, a rich format string such as ``"indexing"`` or ``"{task.description:<16}"``.
    *fields : str or callable
        More columns: a rich format string (``"{task.fields[mb]:.1f} MB"``), or a function of the
        task returning the text (for figures such as rates).
    remaining : bool
        Also show the estimated time left.

    Returns
    -------
    rich.progress.Progress
        Not started: call ``start()`` / ``stop()`` or use it as a context manager.
    """
    from rich.console import Console
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        ProgressColumn,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )
    from rich.text import Text

    class _Computed(ProgressColumn):
        def __init__(self, fn: Callable[[Any], str]) -> None:
            super().__init__()
            self.fn = fn

        def render(self, task) -> Text:
            return Text(self.fn(task), style="progress.data.speed")

    columns = [TextColumn(description), BarColumn(), MofNCompleteColumn()]
    columns += [TextColumn(f) if isinstance(f, str) else _Computed(f) for f in fields]
    columns.append(TimeElapsedColumn())
    if remaining:
        columns.append(TimeRemainingColumn())
    return Progress(*columns, console=Console(stderr=True), transient=False)
