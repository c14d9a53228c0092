"""What an indexing run tells its caller: progress events, the closing report, the progress bar."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .. import checks as _checks
from ..motion import Note


@dataclass(frozen=True)
class IndexProgress:
    """One finished file of an indexing run, as handed to a progress callback."""

    #: Files finished so far and to be read in this run (unchanged files are not counted).
    done: int
    total: int
    #: Bytes of those files.
    bytes_done: int
    bytes_total: int
    #: Seconds since the run began.
    elapsed: float
    path: str
    #: ``"indexed"``, ``"unchanged"`` (content hash equal) or ``"failed"``.
    outcome: str


@dataclass
class IndexReport:
    """What an indexing run did. Every file found is counted once, in
    ``indexed``, ``unchanged`` or ``failed``: ``files == indexed + unchanged + len(failed)``."""

    output: Path
    #: Files profiled in this run.
    indexed: int = 0
    #: Files kept from the previous library (``rehashed`` of them after checking their content).
    unchanged: int = 0
    #: Entries dropped: their files are gone or no longer under the roots.
    removed: int = 0
    #: (path, reason) of every file without a profile, whether it failed in this run or before.
    failed: list[tuple[str, str]] = field(default_factory=list)
    #: Files found under the roots.
    files: int = 0
    #: Bytes of the files read (hashed, and profiled where needed) in this run.
    bytes: int = 0
    seconds: float = 0.0
    rehashed: int = 0
    #: Failures of this run (the rest of ``failed`` were kept from before without retrying).
    failed_now: int = 0
    jobs: int = 1
    indexed_paths: list[str] = field(default_factory=list)
    removed_paths: list[str] = field(default_factory=list)
    #: Folders that could not be read, files skipped, temporary files of killed runs removed, and similar notes.
    notes: list[str] = field(default_factory=list)
    #: (path, notes) of the entries flagged by :mod:`fmdistance.checks` (rate out of range, keyframes).
    flagged: list[tuple[str, list[Note]]] = field(default_factory=list)
    #: Quiet problems by kind (a plural noun phrase, see ``_problems``) -> the files, keys or folders concerned;
    #: ``fmdistance index`` prints each kind once, with its count.
    warnings: dict[str, list[str]] = field(default_factory=dict)

    def warn(self, kind: str, item: str) -> None:
        """Records one ``item`` (a path, a key) under a kind of quiet problem; each kind is said once, counted."""
        self.warnings.setdefault(kind, []).append(item)

    #: Entries of the library written that have a profile (0 with files found: nothing could be indexed).
    ok: int = 0

    @property
    def nothing_indexed(self) -> bool:
        """Files were found but the library holds no profile of any: every file failed."""
        return self.files > 0 and self.ok == 0

    @property
    def files_per_second(self) -> float:
        """Files hashed or profiled per second of the run."""
        return (self.indexed + self.rehashed + self.failed_now) / self.seconds if self.seconds > 0 else 0.0

    @property
    def mb_per_second(self) -> float:
        return self.bytes / 1e6 / self.seconds if self.seconds > 0 else 0.0

    def summary(self, max_failed: int = 20) -> str:
        """A few lines for a person: counts, throughput, and each failure with its reason."""
        kept_failed = len(self.failed) - self.failed_now
        lines = [
            f"{self.output}: {self.files} file(s): indexed {self.indexed}, unchanged {self.unchanged}, "
            f"failed {len(self.failed)}" + (f" ({kept_failed} not retried)" if kept_failed else "") + f", "
            f"removed {self.removed}",
            f"read {self.bytes / 1e6:.1f} MB in {self.seconds:.2f} s with {self.jobs} job(s) "
            f"({self.files_per_second:.0f} files/s, {self.mb_per_second:.0f} MB/s)",
        ]
        if self.failed:
            kinds: dict[str, int] = {}
            for _p, msg in self.failed:
                kind = msg[1 : msg.index("]")] if msg.startswith("[") and "]" in msg else "error"
                kinds[kind] = kinds.get(kind, 0) + 1
            by_kind = ", ".join(f"{k} {n}" for k, n in sorted(kinds.items(), key=lambda kn: -kn[1]))
            lines.append(f"failed ({by_kind}):")
            for path, msg in self.failed[:max_failed]:
                lines.append(f"  {path}: {msg}")
            if len(self.failed) > max_failed:
                lines.append(f"  ... and {len(self.failed) - max_failed} more")
        lines.extend(_checks.summary_lines(self.flagged, max_failed))
        lines.extend(f"note: {n}" for n in self.notes)
        return "\n".join(lines)


# ---------------------------------------------------------------- progress display


def _rich_progress() -> tuple[Any, Callable[[IndexProgress], None]]:
    from .._progress import progress_bar  # lazy: looked up when the bar is drawn (a test records its calls)

    def rate(task) -> str:
        elapsed = task.elapsed or 0.0
        if elapsed <= 0:
            return "-- files/s  -- MB/s"
        return f"{task.completed / elapsed:,.0f} files/s {task.fields.get('bytes', 0) / 1e6 / elapsed:,.1f} MB/s"

    bar = progress_bar("indexing", rate, remaining=True)
    task_id: list[Any] = []

    def update(ev: IndexProgress) -> None:
        if not task_id:
            task_id.append(bar.add_task("indexing", total=ev.total, bytes=0))
        bar.update(task_id[0], completed=ev.done, bytes=ev.bytes_done)

    return bar, update
