"""What a long computation is doing, on standard error: one line per stage (rich), with a bar where
the stage has a known number of steps.

:class:`StageProgress` is a callable ``progress(stage, done, total)`` as the analyses take it
(:func:`~fmdistance.analysis.sweep`, :func:`~fmdistance.analysis.build_report`): a new ``stage`` ends
the previous one and starts a line; ``done`` and ``total`` move its bar (``total`` None: no bar, the
elapsed time only). Disabled (``enabled=False``), it does nothing.
"""

from __future__ import annotations

from typing import Any

__all__ = ["StageProgress"]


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
            from rich.console import Console
            from rich.progress import (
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
