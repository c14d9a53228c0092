"""Progress on standard error (rich): :func:`progress_bar`, the one bar of the package for indexing
and downloading, and :class:`StageProgress`, the stages of a long computation.

:class:`StageProgress` is a callable ``progress(stage, done, total)`` as the analyses take it
(:func:`~fmdistance.analysis.sweep`, :func:`~fmdistance.analysis.build_report`): a new ``stage`` ends
the previous one and starts a line; ``done`` and ``total`` move its bar (``total`` None: no bar, the
elapsed time only). Disabled (``enabled=False``), it does nothing.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

__all__ = ["StageProgress", "progress_bar"]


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
    from rich.console import Console  # lazy: loads rich
    from rich.progress import (  # lazy: loads rich
        BarColumn,
        MofNCompleteColumn,
        Progress,
        ProgressColumn,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )
    from rich.text import Text  # lazy: loads rich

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


class StageProgress:
    """A rich display of the stages of a computation; use it as a context manager.

    Examples
    --------
    >>> with StageProgress(enabled=False) as say:
    ...     say("leave-one-out 1-NN of every feature set", 0, 114)
    ...     say("leave-one-out 1-NN of every feature set", 114, 114)
    >>> say.stages
    ['leave-one-out 1-NN of every feature set']
    """

    def __init__(self, *, enabled: bool = True, console: Any = None) -> None:
        self.enabled = enabled
        self.stages: list[str] = []
        self._bar = None
        self._task = None
        self._console = console

    def __enter__(self) -> StageProgress:
        if self.enabled:
            from rich.console import Console  # lazy: loads rich
            from rich.progress import (  # lazy: loads rich
                BarColumn,
                MofNCompleteColumn,
                Progress,
                SpinnerColumn,
                TextColumn,
                TimeElapsedColumn,
            )

            self._bar = Progress(
                SpinnerColumn(finished_text="[green]done"),
                TextColumn("{task.description}"),
                BarColumn(),
                MofNCompleteColumn(),
                TimeElapsedColumn(),
                console=self._console or Console(stderr=True),
                transient=False,
            )
            self._bar.start()
        return self

    def __exit__(self, *exc) -> None:
        self._finish()
        if self._bar is not None:
            self._bar.stop()
            self._bar = None

    def _finish(self) -> None:
        if self._bar is not None and self._task is not None:
            task = self._bar.tasks[-1]
            self._bar.update(self._task, total=task.total or 1, completed=task.total or 1)
        self._task = None

    def __call__(self, stage: str, done: int = 0, total: int | None = None) -> None:
        if not self.stages or self.stages[-1] != stage:
            self._finish()
            self.stages.append(stage)
            if self._bar is not None:
                self._task = self._bar.add_task(stage, total=total)
        if self._bar is not None and self._task is not None:
            self._bar.update(self._task, completed=done, total=total)
