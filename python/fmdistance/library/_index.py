"""Indexing: folders of motion files -> a library file, incrementally and in parallel.

What a run does, file by file (a file is keyed by its absolute path):

* **new** -> hashed and profiled;
* **same size, mtime and inode** as stored, its ASF (for an AMC) unchanged and the
  options that shape its profile (frame rate and its source, ``skip_frames``)
  unchanged -> kept without reading it;
* **size or mtime changed** but the same SHA-256 -> kept, stat updated
  (counted unchanged, and in ``IndexReport.rehashed``);
* **content changed**, **ASF changed** or **options changed** -> profiled again;
* **gone** (or no longer under any of the roots) -> dropped;
* **failed before** -> tried again only when it, its ASF or the options
  changed, or with ``retry_failed=True``.

A file whose mtime lies within :data:`RACY_SECONDS` of the moment the previous
library was written is hashed even if its stat matches (it may have changed
again within the file system's timestamp resolution).

A run is a pipeline of small stages, each a function a test can stand on:
:func:`scan` (find the files) -> :func:`plan` (what to keep, what to read) ->
:func:`check_removals` (refuse to drop much without ``prune``) ->
:func:`profile_batch` (read the files, in parallel) -> :func:`merge` (the new
rows and skeletons) -> :func:`store` (write atomically). :func:`index_library`
runs them while holding the library's lock (:class:`LibraryLock`).

Labels and ``up_axis`` never need the file: they are worked out anew on every
run from the options given, for every entry. The library a run leaves is the
one a run from scratch with the same options would leave; a rerun with the
same options is ``index_library(output=path, **Library.open(path).settings)``.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import re
import threading
import time
from collections import Counter
from collections.abc import Callable, Iterable, Iterator, Mapping
from concurrent.futures import FIRST_COMPLETED, Future, ThreadPoolExecutor, wait
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .. import _core
from .. import checks as _checks
from .._version import __version__
from ..errors import FMDistanceError, MotionFileError
from ..io import _formats
from ..io._files import open_regular
from ..io._rate import DEFAULT_FPS, check_fps
from ..io.amc import find_asf
from ..io.fbx import split_take
from ..io.writers import remove_stale_temporaries
from ..motion import Note, Skeleton
from ..profile import DEFAULT_TIME_BASE, _check_up, check_time_base
from ..profile import profile as _profile
from . import _batch, _options, _store, _windows
from ._library import Library, _skeleton_entry, profile_row
from ._lock import LibraryLock
from ._problems import collect_problems
from ._rig import add_rig_columns
from ._scan import FoundFile, find_motion_files
from ._store import absolute

__all__ = [
    "index_library",
    "IndexReport",
    "IndexProgress",
    "IndexOptions",
    "IndexPlan",
    "PreviousLibrary",
    "RemovalRefusedError",
    "RACY_SECONDS",
    "make_options",
    "scan",
    "load_previous",
    "plan",
    "check_removals",
    "profile_batch",
    "merge",
    "store",
]

#: Files modified this close (seconds) to the previous write of the library are re-hashed on the next run.
RACY_SECONDS = 2.0
#: Plain BVH and AMC files go through the native batch path (:mod:`._batch`); False: file by file.
_BATCH = True
_HASH_CHUNK = 1 << 20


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


# ---------------------------------------------------------------- helpers


#: Reading threads per core worth running (reading waits on the disk now and then); more only costs memory.
JOBS_PER_CORE = 4


def max_jobs() -> int:
    """The most files read at once that this machine can use: :data:`JOBS_PER_CORE` per core."""
    return JOBS_PER_CORE * _cores()


def _cores() -> int:
    """Cores this process may run on (the affinity mask where there is one, as in a container)."""
    try:
        return max(len(os.sched_getaffinity(0)), 1)
    except (AttributeError, OSError):
        return os.cpu_count() or 1


class _Cancelled(Exception):
    """The run was interrupted: a worker stops where it is."""


def _sha256(path: str, stop: _Stop | None = None) -> str:
    h = hashlib.sha256()
    with open_regular(path) as f:  # a file replaced by a FIFO or device since the scan is refused
        while chunk := f.read(_HASH_CHUNK):
            if stop is not None and stop.is_set():
                raise _Cancelled
            h.update(chunk)
    return h.hexdigest()


def _error_text(e: BaseException, path: str) -> str:
    """The reason of a failure, without repeating the file's own path."""
    if isinstance(e, MotionFileError) and e.path is not None and absolute(e.path) == path:
        where = f"line {e.line}" + (f", column {e.column}" if e.column else "") + ": " if e.line else ""
        return where + e.message
    if isinstance(e, OSError) and not isinstance(e, FMDistanceError):
        return f"cannot be read: {e.strerror or e}"
    return str(e)


@dataclass
class _AsfState:
    path: str | None
    size: int | None = None
    mtime_ns: int | None = None
    sha256: str | None = None
    error: str | None = None

    def ensure_hash(self) -> str | None:
        if self.path is not None and self.sha256 is None and self.error is None:
            try:
                self.sha256 = _sha256(self.path)
            except MotionFileError as e:
                self.error = e.message
            except OSError as e:
                self.error = e.strerror or str(e)
        return self.sha256


@dataclass
class _Want:
    """What the profile of one file is to be made with."""

    fps: float | None  # passed to profile(); None: the file's own rate (BVH) or the assumed one (AMC)
    fps_value: float | None  # stored fps for comparison (None for a BVH's own rate)
    fps_source: str
    skip_frames: int | None
    window_hop: float = 0.0  # seconds between window blocks (0: none; fmdistance.subsequence)
    time_base: str = "seconds"  # fmdistance.profile's time base


@dataclass
class _Task:
    found: FoundFile
    size: int
    mtime_ns: int
    want: _Want
    asf: _AsfState | None
    prev: dict[str, Any] | None
    #: The content may equal the previous entry's and nothing else changed: keep it if the hash says so.
    may_keep: bool
    up_axis: str | None  # None: the file's own (formats that say theirs)
    hop: int | None = None  # the window hop in frames, once known (:func:`_profile_options`)
    inode: int | None = None


def _same_options(prev: dict[str, Any], want: _Want) -> bool:
    if prev.get("skip_frames") != want.skip_frames or prev.get("fps_source") != want.fps_source:
        return False
    if (prev.get("window_hop") or 0.0) != want.window_hop and prev.get("status") == "ok":
        return False
    if (prev.get("time_base") or "paper") != want.time_base and prev.get("status") == "ok":
        return False  # an entry made before time bases were recorded used the paper's filter
    return want.fps_source == "file" or prev.get("fps") == want.fps_value


def _same_asf(prev: dict[str, Any], asf: _AsfState | None) -> bool:
    """Whether an AMC's skeleton file is the one, with the content, its entry was made with."""
    if asf is None:  # a BVH
        return True
    if prev.get("asf") != asf.path:
        return False
    if asf.path is None:
        return True
    if asf.error is not None:
        return False
    if (prev.get("asf_size"), prev.get("asf_mtime_ns")) == (asf.size, asf.mtime_ns):
        return prev.get("asf_sha256") is not None
    return asf.ensure_hash() == prev.get("asf_sha256")


#: Formats whose files carry their own frame rate (all but AMC), kept unless ``override_bvh_fps``.
_OWN_RATE = tuple(f.name for f in _formats.FORMATS if f.own_rate)
#: Formats whose files do not say their vertical axis: ``up_axis`` applies to them; the others keep their own.
_UP_FROM_OPTION = tuple(f.name for f in _formats.FORMATS if not f.own_up)


def _want(
    f: FoundFile, fps: float | None, fps_map: Mapping[str, float], override_bvh_fps: bool, skip_frames: int | None
) -> _Want:
    if f.format in _OWN_RATE and not override_bvh_fps:
        return _Want(None, None, "file", skip_frames)
    table_fps = _options.match_key(fps_map, f.rel, f.path)
    if table_fps is not None:
        return _Want(float(table_fps), float(table_fps), "table", skip_frames)  # type: ignore[arg-type]
    if fps is not None:
        return _Want(fps, fps, "argument", skip_frames)
    if f.format in _OWN_RATE:
        return _Want(None, None, "file", skip_frames)
    return _Want(None, DEFAULT_FPS, "assumed", skip_frames)


def _entry_name(path: str) -> str:
    """``walk`` for ``/x/walk.bvh``; ``walk#Run`` for a take of a file of several (``/x/walk.fbx#Run``)."""
    base, take = split_take(path)
    stem = os.path.splitext(os.path.basename(base))[0]  # Path.stem, without a Path per row
    return stem + (f"#{take}" if take is not None else "")


def _base_row(t: _Task, label: str | None, asf_sha256: str | None = None) -> dict[str, Any]:
    asf = t.asf
    return {
        "path": t.found.path,
        "name": _entry_name(t.found.path),
        "root": t.found.root,
        "format": t.found.format,
        "label": label,
        "size": t.size,
        "mtime_ns": t.mtime_ns,
        "inode": t.inode,
        "asf": asf.path if asf else None,
        "asf_size": asf.size if asf else None,
        "asf_mtime_ns": asf.mtime_ns if asf else None,
        "asf_sha256": (asf_sha256 or asf.sha256) if asf else None,
        "skip_frames": t.want.skip_frames,
    } | ({"up_axis": t.up_axis} if t.up_axis is not None else {})


def _kept_row(prev: dict[str, Any], t: _Task, label: str | None) -> dict[str, Any]:
    """The previous entry with this run's stat, label and up axis (its ASF is known to be unchanged)."""
    return dict(prev) | _base_row(t, label, prev.get("asf_sha256"))


def _failed_row(t: _Task, label: str | None, e: BaseException, sha: str | None) -> dict[str, Any]:
    kind = type(e).__name__
    if not isinstance(e, FMDistanceError | OSError):
        kind = f"internal {kind}"
    return _base_row(t, label) | {
        "status": "failed",
        "error": _error_text(e, t.found.path),
        "error_kind": kind,
        "fps": t.want.fps_value,
        "fps_source": t.want.fps_source,
        "sha256": sha,
        "warnings": [],
    }


# ---------------------------------------------------------------- the work of one file (runs in a thread)


@dataclass
class _Result:
    outcome: str  # "indexed", "unchanged", "failed"
    row: dict[str, Any]
    skeleton: Skeleton | None = None
    bytes_read: int = 0


def _profile_options(t: _Task, hop: bool = True) -> dict[str, Any]:
    """The :func:`fmdistance.profile` options of a task (both the per-file and the batch path use them);
    ``hop=False``: without ``window_hop`` (the batch core works it out from the rate it reads)."""
    opts = {
        "fps": t.want.fps,
        "asf": t.asf.path if t.asf is not None else None,
        "skip_frames": t.want.skip_frames,
        "up_axis": t.up_axis,
        "format": t.found.format,
        "time_base": t.want.time_base,
    }
    if hop:
        opts["window_hop"] = _task_hop(t)
    return opts


def _task_hop(t: _Task) -> int:
    """The task's window hop in frames (a BVH's rate read from its header once)."""
    if t.hop is None:
        t.hop = _windows.profile_hop(t.want.window_hop, t.want.fps, t.found.path, t.found.format)
    return t.hop


def _process(t: _Task, label: str | None, stop: _Stop | None = None) -> _Result:
    path = t.found.path
    try:
        sha = _sha256(split_take(path)[0], stop)  # a take (walk.fbx#Run): its file's content
    except (OSError, MotionFileError) as e:
        return _Result("failed", _failed_row(t, label, e, None))
    if t.may_keep and t.prev is not None and sha == t.prev.get("sha256"):
        return _Result("unchanged", _kept_row(t.prev, t, label), bytes_read=t.size)
    if stop is not None and stop.is_set():
        raise _Cancelled
    try:
        with stop.scope() if stop is not None else contextlib.nullcontext():
            p = _profile(path, **_profile_options(t))
    except (FMDistanceError, OSError) as e:
        if stop is not None and stop.is_set():
            raise _Cancelled from None
        return _Result("failed", _failed_row(t, label, e, sha), bytes_read=t.size)
    except Exception as e:  # a bug, not bad input: still recorded, so one file cannot stop the run
        return _Result("failed", _failed_row(t, label, e, sha), bytes_read=t.size)
    return _Result("indexed", _indexed_row(t, label, p, sha), skeleton=p.skeleton, bytes_read=t.size)


def _batch_results(
    staged: list[tuple[_Task, str | None, dict[str, Any]]], specs, stop: _Stop, jobs: int
) -> list[tuple[_Task, _Result]]:
    """The entries of a batch the core profiled (:mod:`._batch`): what :func:`_process` gives for each."""
    out: list[Any] = []
    ok = []
    for t, label, d in staged:
        r = _batch_result(t, label, d, specs, stop)
        out.append((t, r))
        if isinstance(r, tuple):
            ok.append(len(out) - 1)
    glitch = _batch.glitch_entries([(*out[i][1][:3], out[i][0].want.skip_frames) for i in ok], threads=jobs)
    for i, g in zip(ok, glitch, strict=True):
        t, (p, _frames, _steps, sha, label) = out[i]
        out[i] = (t, _Result("indexed", _indexed_row(t, label, p, sha, g), skeleton=p.skeleton, bytes_read=t.size))
    return out


def _batch_result(t: _Task, label: str | None, d: dict[str, Any], specs, stop: _Stop) -> _Result | tuple:
    """The entry of a file the core profiled in a batch, or (profile, frames, steps, sha, label) of
    one to finish with its glitch columns."""
    sha = d.get("sha256")
    opts = _profile_options(t)
    job = {"path": t.found.path} | opts
    if sha is None:  # not read at all
        e = _batch.finish_error(job, d)
        if isinstance(e, InterruptedError) or stop.is_set():
            raise _Cancelled
        return _Result("failed", _failed_row(t, label, e, None))
    try:
        p, frames = _batch.finish_one(job, d, specs, hop=opts.get("window_hop", 0))
        if p is None:  # rare: redone by the per-file path
            return _process(t, label, stop)
    except (FMDistanceError, OSError) as e:
        if isinstance(e, InterruptedError) or stop.is_set():
            raise _Cancelled from None
        return _Result("failed", _failed_row(t, label, e, sha), bytes_read=t.size)
    except Exception as e:  # a bug, not bad input: still recorded, so one file cannot stop the run
        return _Result("failed", _failed_row(t, label, e, sha), bytes_read=t.size)
    return p, frames, d["steps"], sha, label


def _indexed_row(t: _Task, label: str | None, p, sha: str, glitch: dict[str, Any] | None = None) -> dict[str, Any]:
    """The entry of a file profiled in this run: file facts, then what :func:`profile_row` takes from the profile.

    New per-entry columns come from the profile: add them to :func:`profile_row` (and to ``COLUMNS``).
    ``glitch``: the glitch columns found on the frames already read (else the file is read again).
    """
    row = _base_row(t, label) | profile_row(p, "") | {"sha256": sha} | _windows.row_windows(p, t.want.window_hop)
    if glitch is None:
        from ..glitch import glitch_columns  # (pandas: loaded when a file is profiled, not for a rerun)

        glitch = glitch_columns(t.found.path, p, asf=t.asf.path if t.asf is not None else None, format=t.found.format)
    row |= glitch
    if t.want.fps_source == "table":
        row["fps_source"] = "table"
    return row


class _Stop:
    """Set on Ctrl-C: workers stop hashing, and the native reader of each stops reading at its next chunk."""

    def __init__(self) -> None:
        self.event = threading.Event()
        make = getattr(_core, "CancelFlag", None)
        self.flag = make() if make is not None else None

    def set(self) -> None:
        self.event.set()
        if self.flag is not None:
            self.flag.set()

    def is_set(self) -> bool:
        return self.event.is_set()

    @contextlib.contextmanager
    def scope(self) -> Iterator[None]:
        """The native reader of this thread watches the flag while in the block."""
        if self.flag is None:
            yield
            return
        _core.set_thread_cancel(self.flag)
        try:
            yield
        finally:
            _core.set_thread_cancel(None)


# ---------------------------------------------------------------- progress display


def _rich_progress() -> tuple[Any, Callable[[IndexProgress], None]]:
    from .._progress import progress_bar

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


# ---------------------------------------------------------------- stage 0: options


@dataclass(frozen=True)
class IndexOptions:
    """The checked options of a run (see :func:`index_library` for each)."""

    jobs: int
    label_map: dict[str, str]
    label_rx: re.Pattern | None
    fps: float | None
    fps_map: dict[str, float]
    override_bvh_fps: bool
    skip_frames: int | None  # None: leading bind-pose frames found and dropped
    up_axis: str
    retry_failed: bool
    rebuild: bool
    prune: bool
    #: What the library stores as its settings (a rerun with them gives the same library).
    settings: dict[str, Any]
    body_map: str | os.PathLike | None = None
    unmapped: str = "drop"
    window_hop: float = 0.0
    time_base: str = "seconds"
    #: key -> the label CSV's other columns (entry metadata: style, subject, ...).
    meta_map: dict[str, dict[str, str]] = field(default_factory=dict)
    #: The jobs asked for, when more than the machine can use (then ``jobs`` is :func:`max_jobs`).
    jobs_asked: int | None = None

    def label_of(self, f: FoundFile) -> str | None:
        hit = _options.match_key(self.label_map, f.rel, f.path)
        return str(hit) if hit is not None else _options.pattern_label(self.label_rx, f.rel)

    def metadata_of(self, f: FoundFile) -> str | None:
        """The file's metadata from the label CSV, as a JSON object, or None."""
        hit = _options.match_key(self.meta_map, f.rel, f.path)
        return json.dumps(hit, sort_keys=True) if hit else None

    def want(self, f: FoundFile) -> _Want:
        w = _want(f, self.fps, self.fps_map, self.override_bvh_fps, self.skip_frames)
        w.window_hop = self.window_hop
        w.time_base = self.time_base
        return w


def _settings(
    roots, labels, key_column, label_column, label_pattern, label_from, fps, fps_table, override, skip, up,
    body_map=None, unmapped="drop", window_hop=0.0, windows=None, time_base="seconds",
) -> dict[str, Any]:  # fmt: skip
    def source(x):
        if x is None or isinstance(x, Mapping):
            return None if x is None else {str(k): v for k, v in x.items()}
        return absolute(x)

    return {
        "roots": [absolute(r) for r in roots],
        "labels": source(labels),
        "label_key_column": key_column,
        "label_column": label_column,
        "label_pattern": label_pattern.pattern if isinstance(label_pattern, re.Pattern) else label_pattern,
        "label_from": label_from,
        "fps": fps,
        "fps_table": source(fps_table),
        "override_bvh_fps": bool(override),
        "skip_frames": skip,
        "up_axis": up,
        "body_map": absolute(body_map) if body_map is not None else None,
        "unmapped": unmapped,
        "window_hop": window_hop,
        "windows": windows,
        "time_base": time_base,
    }


def make_options(
    roots: list[str | os.PathLike],
    *,
    jobs: int | None = None,
    labels: str | os.PathLike | Mapping[str, str] | None = None,
    label_key_column: str | None = None,
    label_column: str | None = None,
    label_pattern: str | re.Pattern | None = None,
    label_from: str | None = None,
    fps: float | None = None,
    fps_table: str | os.PathLike | Mapping[str, float] | None = None,
    override_bvh_fps: bool = False,
    skip_frames: int | None = None,
    keep_leading_frames: bool = False,
    up_axis: str = "y",
    retry_failed: bool = False,
    rebuild: bool = False,
    prune: bool = False,
    body_map: str | os.PathLike | None = None,
    unmapped: str = "drop",
    window_hop: float | None = _windows.DEFAULT_HOP,
    windows: Iterable[float] | None = None,
    time_base: str = DEFAULT_TIME_BASE,
) -> IndexOptions:
    """Checks the options of a run and reads its label and frame-rate tables.

    Raises
    ------
    FMDistanceError
        For a bad value, naming it; nothing has been read or written yet.
    """
    up = _check_up(up_axis)
    if skip_frames is not None and (
        isinstance(skip_frames, bool) or not isinstance(skip_frames, int) or skip_frames < 0
    ):
        raise FMDistanceError(
            f"skip_frames must be a whole number >= 0 (or None: find bind-pose frames), got {skip_frames!r}"
        )
    if skip_frames is None and keep_leading_frames:
        skip_frames = 0  # every frame kept: no bind-pose detection
    if jobs is None:
        jobs = _cores()
    if isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1:
        raise FMDistanceError(f"jobs must be a whole number >= 1, got {jobs!r}")
    jobs_asked = None
    if jobs > max_jobs():
        jobs_asked, jobs = jobs, max_jobs()
    fps = check_fps(fps, "all files")
    label_map: dict[str, str] = {}
    meta_map: dict[str, dict[str, str]] = {}
    if labels is not None:
        label_map = _options.read_labels(labels, key_column=label_key_column, label_column=label_column)
        if not isinstance(labels, Mapping):
            meta_map = _options.read_label_metadata(labels, key_column=label_key_column, label_column=label_column)
    rx = _options.label_regex(label_pattern, label_from)
    fps_map = _options.read_fps_table(fps_table) if fps_table is not None else {}
    window_hop = _windows.check_hop(window_hop)
    windows = _windows.check_lengths(windows)
    time_base = check_time_base(time_base)
    settings = _settings(
        roots, labels, label_key_column, label_column, label_pattern, label_from, fps, fps_table,
        override_bvh_fps, skip_frames, up, body_map, unmapped, window_hop, windows, time_base,
    )  # fmt: skip
    return IndexOptions(
        jobs=jobs, label_map=label_map, label_rx=rx, fps=fps, fps_map=fps_map,
        override_bvh_fps=bool(override_bvh_fps), skip_frames=skip_frames, up_axis=up,
        retry_failed=bool(retry_failed), rebuild=bool(rebuild), prune=bool(prune), settings=settings,
        body_map=body_map, unmapped=unmapped, window_hop=window_hop, meta_map=meta_map, jobs_asked=jobs_asked,
        time_base=time_base,
    )  # fmt: skip


def _check_output(output: str | os.PathLike, parts: bool = False) -> Path:
    out = Path(absolute(output))
    if parts and out.exists() and not out.is_dir():
        raise FMDistanceError(f"output {output} is a file; a library of parts (part_rows) is a folder")
    if parts and out.is_dir() and any(out.iterdir()) and not _store.is_parts_library(out):
        raise FMDistanceError(f"output {output} is a folder that is not an fmdistance library")
    if out.is_dir() and not _store.is_parts_library(out) and not (parts and not any(out.iterdir())):
        raise FMDistanceError(f"output {output} is a folder; give a file name such as library.fmd")
    if not out.parent.is_dir():
        raise FMDistanceError(f"the folder of {output} does not exist")
    return out


# ---------------------------------------------------------------- stage 1: scan


def scan(roots: Iterable[str | os.PathLike]) -> tuple[list[FoundFile], list[str]]:
    """The motion files under ``roots`` and notes on what was skipped (:func:`find_motion_files`)."""
    return find_motion_files(roots)


# ---------------------------------------------------------------- stage 2: the previous library and the plan


@dataclass
class PreviousLibrary:
    """What a run knows of the library it replaces (empty when there is none)."""

    #: path -> row of every previous entry.
    rows: dict[str, dict[str, Any]] = field(default_factory=dict)
    skeletons: dict[str, Skeleton] = field(default_factory=dict)
    #: Written by this very fmdistance version (else every file is profiled again).
    same_code: bool = False
    #: Files modified after this (ns) may have changed within the timestamp resolution: hash them.
    racy_after: int | None = None
    #: ``rebuild``: its rows are not reused (only :func:`check_removals` looks at them).
    ignored: bool = False


def load_previous(out: Path, *, rebuild: bool = False) -> PreviousLibrary:
    """The library at ``out``, if any.

    Raises
    ------
    FMDistanceError
        When ``out`` exists but is not a readable library, unless ``rebuild``
        (then it is ignored): a foreign or damaged file is never overwritten
        silently.
    """
    if not out.exists():
        return PreviousLibrary()
    try:
        lib = Library.open(out)
    except FMDistanceError as e:
        if rebuild:
            return PreviousLibrary(ignored=True)
        raise FMDistanceError(f"{e}. To index into {out} anyway, replacing it, run again with "
                              "rebuild=True") from None
    try:
        racy_after = out.stat().st_mtime_ns - int(RACY_SECONDS * 1e9)
    except OSError:
        racy_after = None
    rows = {r["path"]: r for r in lib.records()}
    _windows.attach_previous_windows(out, rows)
    return PreviousLibrary(
        rows=rows,
        skeletons=dict(lib._skeletons),
        same_code=lib.meta.get("fmdistance") == __version__,
        racy_after=racy_after,
        ignored=rebuild,
    )


#: Columns a rerun reads to decide that nothing changed (no energy arrays, no windows blocks).
_STAT_COLUMNS = [c for c in _store.COLUMNS if c not in (*_store.ARRAY_COLUMNS, "mean_rotation", "heading")]


def load_previous_stats(out: Path) -> tuple[PreviousLibrary, dict[str, Any]] | None:
    """The library at ``out`` without its arrays (every other column, the skeletons as stored dicts) and
    its settings, with each entry's window hop from the windows file's ``path``/``sha256``/``hop_seconds``
    columns: what :func:`plan` needs to see that nothing changed. None when there is none, or it cannot
    be read so (the full :func:`load_previous` then says why)."""
    if not out.exists():
        return None
    try:
        table, meta, skeletons = _store.read_library_file(out, columns=_STAT_COLUMNS)
        racy_after = out.stat().st_mtime_ns - int(RACY_SECONDS * 1e9)
    except (FMDistanceError, OSError):
        return None
    base = Path(absolute(out)).parent
    rows: dict[str, dict[str, Any]] = {}
    for r in table.to_pylist():
        for c in _store.PATH_COLUMNS:
            r[c] = _store.load_path(r[c], base)
        rows[r["path"]] = r
    hops = _stored_window_hops(out, base)
    for path, r in rows.items():
        hit = hops.get(path)
        if hit is not None and r.get("status") == "ok" and hit[0] == r.get("sha256"):
            r["window_hop"] = hit[1]
    # an older layout (format version) is written anew even when nothing else changed
    same = meta.get("fmdistance") == __version__ and meta.get("version") == _store.FORMAT_VERSION
    prev = PreviousLibrary(rows=rows, skeletons=skeletons, same_code=same, racy_after=racy_after)
    return prev, dict(meta.get("settings") or {})


def _stored_window_hops(out: Path, base: Path) -> dict[str, tuple[str | None, float]]:
    """path -> (sha256, hop seconds) of the entries that have window blocks (three small columns read)."""
    import pyarrow.parquet as pq

    target = _windows.windows_path(out)
    if not target.exists():
        return {}
    try:
        t = pq.ParquetFile(target).read(columns=["path", "sha256", "hop_seconds"])  # (read_table loads pandas)
    except Exception:  # noqa: BLE001 - a damaged windows file: the full run redoes the windows
        return {}
    paths = [_store.load_path(p, base) for p in t.column("path").to_pylist()]
    return dict(zip(paths, zip(t.column("sha256").to_pylist(), t.column("hop_seconds").to_pylist(), strict=True),
                    strict=True))  # fmt: skip


#: Columns of an entry a run works out without reading the file: equal to the stored ones, nothing to write.
_RUN_COLUMNS = ("path", "name", "root", "format", "label", "size", "mtime_ns", "inode", "asf", "asf_size",
                "asf_mtime_ns", "asf_sha256", "skip_frames", "up_axis", "metadata", "humanoid", "rig")  # fmt: skip


def _nothing_changed(todo: IndexPlan, previous: PreviousLibrary, settings: Mapping[str, Any], stored: Mapping,
                     options: IndexOptions, found: list[FoundFile], report: IndexReport) -> bool:  # fmt: skip
    """Whether the library already is the one this run would write: the same settings, no file to read,
    none gone, and every entry's stat, label, metadata and rig columns as stored (``todo.rows`` get them)."""
    if not previous.same_code or todo.tasks or todo.removed or todo.failed_now or set(todo.rows) != set(previous.rows):
        return False
    if json.loads(json.dumps(settings, sort_keys=True, default=str)) != stored:
        return False
    metadata = {f.path: options.metadata_of(f) for f in found}
    rows = list(todo.rows.values())
    for r in rows:
        r["metadata"] = metadata.get(r["path"])
    try:
        skeletons = {k: _store.skeleton_from_dict(d) for k, d in previous.skeletons.items()}
        notes = add_rig_columns(rows, skeletons, body_map=options.body_map, unmapped=options.unmapped)
    except (KeyError, TypeError, ValueError, IndexError, AttributeError):
        return False  # damaged skeletons: the full run says so
    for r in rows:
        old = previous.rows[r["path"]]
        if any(r.get(c) != old.get(c) for c in _RUN_COLUMNS):
            return False
    report.notes.extend(notes)
    return True


@dataclass
class IndexPlan:
    """What a run will do with each file found."""

    #: path -> entry decided without reading the file (kept as it was, or failed to stat).
    rows: dict[str, dict[str, Any]] = field(default_factory=dict)
    #: Files to read (hash, and profile unless the hash says the content is unchanged), with their labels.
    tasks: list[tuple[_Task, str | None]] = field(default_factory=list)
    #: Files that failed in planning (their stat), counted as failures of this run.
    failed_now: int = 0
    #: Previous entries whose files were not found: dropped.
    removed: list[str] = field(default_factory=list)


def plan(found: list[FoundFile], previous: PreviousLibrary, options: IndexOptions) -> IndexPlan:
    """Decides, file by file, what can be kept as it is and what must be read (see the module doc)."""
    prev_rows = {} if previous.ignored else previous.rows
    out = IndexPlan(removed=sorted(set(previous.rows) - {f.path for f in found}))
    asf_cache: dict[str | None, _AsfState] = {}

    def asf_state(amc: str) -> _AsfState:
        p = find_asf(amc)
        key = absolute(p) if p is not None else None
        if key not in asf_cache:
            st = _AsfState(key)
            if key is not None:
                try:
                    s = os.stat(key)
                    st.size, st.mtime_ns = s.st_size, s.st_mtime_ns
                except OSError as e:
                    st.error = e.strerror or str(e)
            asf_cache[key] = st
        return asf_cache[key]

    for f in found:
        label = options.label_of(f)
        want = options.want(f)
        asf = asf_state(f.path) if f.format == "amc" else None
        up_f = options.up_axis if f.format in _UP_FROM_OPTION else None  # .npz and .c3d keep their own
        prev = prev_rows.get(f.path)
        try:
            s = os.stat(split_take(f.path)[0])  # now, not at the scan: the plan is made from the files as they are
        except OSError as e:
            t = _Task(f, None, None, want, asf, prev, False, up_f)  # type: ignore[arg-type]
            out.rows[f.path] = _failed_row(t, label, e, None)
            out.failed_now += 1
            continue
        t = _Task(f, s.st_size, s.st_mtime_ns, want, asf, prev, False, up_f, inode=s.st_ino)
        if prev is None or (prev.get("status") == "failed" and options.retry_failed):
            out.tasks.append((t, label))
            continue
        if not previous.same_code or not _same_options(prev, want) or not _same_asf(prev, asf):
            out.tasks.append((t, label))
            continue
        stat_same = (prev.get("size"), prev.get("mtime_ns")) == (t.size, t.mtime_ns) and prev.get("sha256")
        if prev.get("inode") is not None and t.inode is not None and prev["inode"] != t.inode:
            stat_same = False  # replaced by another file of the same size and mtime (a copy, a restore)
        racy = previous.racy_after is not None and t.mtime_ns >= previous.racy_after
        if stat_same and not racy:
            out.rows[f.path] = _kept_row(prev, t, label)
            continue
        t.may_keep = True
        out.tasks.append((t, label))
    # ASFs hashed here, once each; then the largest files first, so that the pool ends together
    for t, _label in out.tasks:
        if t.asf is not None:
            t.asf.ensure_hash()
    out.tasks.sort(key=lambda tl: -(tl[0].size or 0))
    return out


class RemovalRefusedError(FMDistanceError):
    """A run would drop more than half of the library, or every entry of a folder, and ``prune`` was not given."""


def check_removals(previous: PreviousLibrary, removed: list[str], roots: list[str], *, prune: bool) -> None:
    """Refuses (before anything is read) a run that would drop much of the library without ``prune``.

    Much is more than half of the entries, or every entry under one folder: an
    unmounted disk or a renamed folder looks just like deleted files, and a
    library is slow to rebuild.

    Raises
    ------
    RemovalRefusedError
        Saying what would be dropped and why, and that ``prune`` (``--prune``)
        drops it; nothing is written.
    """
    if prune or not removed or not previous.rows:
        return
    gone = Counter(previous.rows[p].get("root") for p in removed)
    had = Counter(r.get("root") for r in previous.rows.values())
    emptied = sorted(str(root) for root, n in gone.items() if n == had[root])
    if not emptied and 2 * len(removed) <= len(previous.rows):
        return
    given = {absolute(r) for r in roots}
    why = []
    for root in emptied[:5]:
        inside = root in given or any(root.startswith(g.rstrip(os.sep) + os.sep) for g in given)
        what = "no motion files were found under it (is a disk unmounted, or the folder renamed?)" if inside else (
            "it is no longer under the folders given"
        )
        why.append(f"all {had[root]} entries of {root}: {what}")
    if len(emptied) > 5:
        why.append(f"and the entries of {len(emptied) - 5} more folder(s)")
    if not why:
        why.append("their files are gone")
    raise RemovalRefusedError(
        f"refusing to remove {len(removed)} of the {len(previous.rows)} entries of the library "
        f"(" + "; ".join(why) + "). Nothing was written; the library is as it was. If the files are "
        "meant to be gone, rerun with prune=True to remove their entries"
    )


# ---------------------------------------------------------------- stage 3: profile a batch


def profile_batch(
    tasks: list[tuple[_Task, str | None]],
    *,
    jobs: int = 1,
    on_done: Callable[[_Task, _Result], None] | None = None,
) -> list[_Result]:
    """Reads the planned files (``jobs`` threads): one :class:`_Result` per task, in the order they finished.

    ``on_done(task, result)`` is called in the calling thread after each file.
    A ``KeyboardInterrupt`` stops the workers at once (hashing and the native
    readers watch a flag) and waits for them, so nothing runs on after it.
    """
    results: list[_Result] = []
    stop = _Stop()

    def finished(t: _Task, r: _Result) -> None:
        results.append(r)
        if on_done is not None:
            on_done(t, r)

    if not tasks:
        return results
    in_batch = [_BATCH and _batch.batchable(t.found.format, t.found.path, t.may_keep) for t, _ in tasks]
    fast = [tl for tl, b in zip(tasks, in_batch, strict=True) if b]
    slow = [tl for tl, b in zip(tasks, in_batch, strict=True) if not b]
    if fast:
        ups = {t.up_axis for t, _ in fast}

        def on_batch(ix: list[int], got: list[dict[str, Any]], specs) -> None:
            staged = [(*fast[i], d) for i, d in zip(ix, got, strict=True)]
            for t, r in _batch_results(staged, specs, stop, jobs):
                finished(t, r)

        # a BVH's window hop in frames depends on the rate in its header: the core works it out from the
        # seconds as it reads the file (no header read here); an AMC's is known before
        jobs_ = [{"path": t.found.path} | _profile_options(t, hop=False) for t, _ in fast]
        up = ups.pop() if len(ups) == 1 else None
        by_hop: dict[tuple[int, float], list[int]] = {}  # one core call takes one window hop: (frames, seconds)
        for i, (t, _) in enumerate(fast):
            key = (0, t.want.window_hop or 0.0) if t.found.format == "bvh" else (_task_hop(t), 0.0)
            by_hop.setdefault(key, []).append(i)
        try:
            for (hop, hop_s), members in by_hop.items():

                def on_group(ix: list[int], got: list[dict[str, Any]], specs, members=members) -> None:
                    for i, d in zip(ix, got, strict=True):
                        t = fast[members[i]][0]
                        t.hop = int(d["hop"]) if "hop" in d else _task_hop(t)
                    on_batch([members[i] for i in ix], got, specs)

                _batch.run_batches(
                    [jobs_[i] for i in members], [fast[i][0].size or 0 for i in members], threads=jobs, up=up,
                    cancel=stop.flag, on_batch=on_group, hop=hop, hop_s=hop_s,
                )  # fmt: skip
        except BaseException:
            stop.set()
            raise
    if not slow:
        return results
    tasks = slow
    # workers even for jobs=1: the calling thread stays free to take Ctrl-C while a file is read
    pool = ThreadPoolExecutor(max_workers=min(jobs, len(tasks)), thread_name_prefix="fmdistance-index")
    try:
        pending: dict[Future, _Task] = {pool.submit(_process, t, label, stop): t for t, label in tasks}
        while pending:
            ready, _ = wait(pending, timeout=0.5, return_when=FIRST_COMPLETED)
            for fut in ready:
                finished(pending.pop(fut), fut.result())
    except BaseException:
        stop.set()  # the running workers stop at their next chunk; the queued ones are cancelled
        pool.shutdown(wait=True, cancel_futures=True)
        raise
    pool.shutdown(wait=True)
    return results


# ---------------------------------------------------------------- stage 4: merge


def merge(
    plan_: IndexPlan, results: list[_Result], previous: PreviousLibrary, report: IndexReport
) -> tuple[list[dict[str, Any]], dict[str, Skeleton]]:
    """The rows (sorted by path) and skeletons of the new library; fills the counts of ``report``."""
    rows = dict(plan_.rows)
    skeletons: dict[str, Skeleton] = {}
    report.failed_now += plan_.failed_now
    keys: dict[int, tuple[Skeleton, str]] = {}  # takes of one rig share their Skeleton: its key once
    for r in results:
        report.bytes += r.bytes_read
        if r.outcome == "indexed":
            hit = keys.get(id(r.skeleton))
            if hit is None or hit[0] is not r.skeleton:
                key, _ = _skeleton_entry(r.skeleton, skeletons)  # type: ignore[arg-type]
                keys[id(r.skeleton)] = hit = (r.skeleton, key)  # type: ignore[assignment]
            r.row["skeleton_key"] = hit[1]
            report.indexed_paths.append(r.row["path"])
        elif r.outcome == "unchanged":
            report.rehashed += 1
        else:
            report.failed_now += 1
        rows[r.row["path"]] = r.row
    for r in rows.values():
        key = r.get("skeleton_key")
        if r.get("status") == "ok" and key not in skeletons:
            skeletons[key] = previous.skeletons[key]
    ordered = [rows[p] for p in sorted(rows)]
    report.removed_paths = list(plan_.removed)
    report.removed = len(report.removed_paths)
    report.indexed = len(report.indexed_paths)
    report.indexed_paths.sort()
    report.failed = [(r["path"], f"[{r['error_kind']}] {r['error']}") for r in ordered if r.get("status") != "ok"]
    report.unchanged = report.files - report.indexed - len(report.failed)
    report.ok = sum(r.get("status") == "ok" for r in ordered)
    return ordered, skeletons


# ---------------------------------------------------------------- stage 5: store


def store(
    rows: list[dict[str, Any]],
    skeletons: Mapping[str, Skeleton],
    settings: Mapping[str, Any],
    out: Path,
    part_rows: int | None = None,
) -> Path:
    """Writes the library atomically (read back before it replaces the old one); with ``part_rows``,
    or where ``out`` already is a folder of parts, as Parquet parts and a manifest. Then its window blocks."""
    path = Library(rows, skeletons, settings=settings).save(out, part_rows=part_rows)
    _windows.store_windows(rows, out, settings.get("window_hop") or 0.0)
    return path


# ---------------------------------------------------------------- the run


def index_library(
    roots: Iterable[str | os.PathLike],
    output: str | os.PathLike,
    *,
    jobs: int | None = None,
    labels: str | os.PathLike | Mapping[str, str] | None = None,
    label_key_column: str | None = None,
    label_column: str | None = None,
    label_pattern: str | re.Pattern | None = None,
    label_from: str | None = None,
    fps: float | None = None,
    fps_table: str | os.PathLike | Mapping[str, float] | None = None,
    override_bvh_fps: bool = False,
    skip_frames: int | None = None,
    keep_leading_frames: bool = False,
    up_axis: str = "y",
    retry_failed: bool = False,
    rebuild: bool = False,
    prune: bool = False,
    wait: bool | float = True,
    on_wait: Callable[[str], None] | None = None,
    progress: bool | Callable[[IndexProgress], None] = False,
    body_map: str | os.PathLike | None = None,
    unmapped: str = "drop",
    dask_scheduler: str | None = None,
    part_rows: int | None = None,
    window_hop: float | None = _windows.DEFAULT_HOP,
    windows: Iterable[float] | None = None,
    time_base: str = DEFAULT_TIME_BASE,
) -> IndexReport:
    """Indexes the motion files under ``roots`` (``.amc``, ``.bvh``, ``.npz``, ``.c3d``, also compressed)
    into the library file ``output``.

    Every file's energy profile (:func:`fmdistance.profile`) and metadata are
    stored, one row per file, in a Parquet file written atomically. If
    ``output`` already holds a library, only new and changed files are read,
    entries of files that are gone are dropped, and the rest is kept (see the
    module documentation for the exact rules). A file that cannot be profiled
    is stored with its error and does not stop the run.

    Parameters
    ----------
    roots : iterable of path-like
        Folders, walked recursively (hidden names skipped), or single files.
        The library holds exactly the files found under them: entries of files
        under other folders are dropped (but see ``prune``).
    output : path-like
        The library file (conventionally ``*.fmd``). Paths of files under its
        folder are stored relative to it, other paths absolute.
    jobs : int, optional
        Files read at once (threads; the reading releases the GIL). Default:
        all cores this process may use.
    labels : path-like or mapping, optional
        A CSV of keys and labels (see :func:`fmdistance.library.read_labels`),
        or a mapping. A key names a file by its stem (``02_01``), file name,
        path relative to its root (with or without the extension) or absolute
        path.
    label_key_column, label_column : str, optional
        The CSV's columns (by default ``trial``/``name``/``file``/``path`` and
        ``label``, else the first two).
    label_pattern : str or compiled pattern, optional
        A regular expression searched in the path relative to the root (``/``
        separators); its group ``label`` (or its only group) is the label, e.g.
        ``(?P<label>[^/]+)/`` for the first folder. Used for files that
        ``labels`` does not name.
    label_from : {"folder"}, optional
        Shortcut: the name of the folder the file is in (none for a file
        directly in its root).
    fps : float, optional
        Frame rate of AMC files that ``fps_table`` does not name (source
        ``"argument"``). AMC files carry none: without either, 120 fps is
        assumed (source ``"assumed"``).
    fps_table : path-like or mapping, optional
        A CSV with a key column and ``fps``, such as the CMU ``index.csv``
        (source ``"table"``), keys as for ``labels``.
    override_bvh_fps : bool
        Also apply ``fps_table`` and ``fps`` to BVH files (for files whose
        ``Frame Time`` is wrong, such as 1.0 written by tools that never set
        it). By default a BVH keeps the rate its ``Frame Time`` says (source
        ``"file"``). Takes whose rate is outside 10-1,000 fps, or that hold
        keyframes, are indexed with a warning in their entry and listed in
        :attr:`IndexReport.flagged` (see :mod:`fmdistance.checks`).
    skip_frames : int, optional
        Frames dropped from the start of every file. By default leading bind-pose frames are found
        on each take and dropped (:mod:`fmdistance.bindpose`), and the entry records how many.
    keep_leading_frames : bool
        Keep every frame (no bind-pose detection) when ``skip_frames`` is not given.
    up_axis : {"y", "z", "x"}
        Vertical axis of BVH and AMC files, stored with each entry (it does not change the
        energies). AMASS ``.npz`` (z) and C3D (``POINT:Y_SCREEN``) entries keep their own.
    retry_failed : bool
        Profile again files that failed before even if nothing changed.
    rebuild : bool
        Do not reuse an existing library at ``output`` (also one that cannot be
        read) and profile everything.
    prune : bool
        Allow the run to drop more than half of the entries, or every entry of
        a folder. Without it such a run is refused (:class:`RemovalRefusedError`)
        before anything is read, since an unmounted disk or a renamed folder
        looks just like deleted files.
    wait : bool or float
        Another run writing the same library holds its lock
        (:class:`~fmdistance.library.LibraryLock`): wait for it (``True``),
        fail at once (``False``, :class:`~fmdistance.library.LibraryBusyError`),
        or wait at most this many seconds.
    on_wait : callable, optional
        Called with a message naming the holder when the run has to wait.
    progress : bool or callable
        ``True``: a progress bar on standard error (rich) with files/s and MB/s.
        A callable gets an :class:`IndexProgress` after each file read.
    body_map : path-like, optional
        A joint mapping file (:func:`fmdistance.rig.read_mapping_file`) for rigs that names and the
        tree do not map. It decides the ``humanoid`` and ``rig`` columns and is stored in the settings,
        so that searches and evaluations of the library use it by default.
    unmapped : {"drop", "warn", "error"}
        Rigs with joints (with rotation channels) the map cannot place: say nothing, list them in
        the report's notes, or stop before writing. Stored in the settings as the library's default.
    dask_scheduler : str, optional
        Profile the files on a Dask cluster: a scheduler address (``tcp://host:8786``) or ``"local"``
        (a ``LocalCluster`` on this machine). The files must be where the workers see them, under
        the same paths. The library is the one a local run writes (:mod:`._dask`); needs the
        ``dask`` extra.
    part_rows : int, optional
        Write the library as a folder ``output`` of Parquet parts of this many entries each and a
        manifest (for libraries too large for one file); each part is written and read back on its
        own, the manifest last. An ``output`` that already is such a folder stays one. Every command
        reads both kinds.
    window_hop : float, optional
        Seconds between the window blocks stored beside the library for subsequence search
        (:mod:`fmdistance.subsequence`; default 0.25; 0 or None: none).
    windows : iterable of float, optional
        Window lengths in seconds that ``find`` and ``segment`` use by default (1, 2, 4, 8);
        recorded in the settings (windows of any length are made from the blocks when read).
    time_base : {"seconds", "paper"}
        The profiles' filter (:func:`fmdistance.profile`): in seconds (the default; energies do not
        depend on the frame rate) or the paper's 5-frame filter. Recorded per entry; entries made
        with the other one are profiled again.

    Returns
    -------
    IndexReport
        :attr:`IndexReport.nothing_indexed` says that files were found but none
        could be profiled.

    Raises
    ------
    FMDistanceError
        For bad options, a root that does not exist, an existing ``output``
        that is not a readable library (unless ``rebuild``), a run that would
        drop much of the library without ``prune``, or a library that another
        run holds when not waiting; nothing is written.
    KeyboardInterrupt
        Passed on at once (the files being read are abandoned); the library
        file is left as it was.
    """
    t0 = time.perf_counter()
    roots = list(roots)
    options = make_options(
        roots, jobs=jobs, labels=labels, label_key_column=label_key_column, label_column=label_column,
        label_pattern=label_pattern, label_from=label_from, fps=fps, fps_table=fps_table,
        override_bvh_fps=override_bvh_fps, skip_frames=skip_frames, keep_leading_frames=keep_leading_frames,
        up_axis=up_axis, retry_failed=retry_failed, rebuild=rebuild, prune=prune, body_map=body_map, unmapped=unmapped,
        window_hop=window_hop, windows=windows, time_base=time_base,
    )  # fmt: skip
    if part_rows is not None and (isinstance(part_rows, bool) or not isinstance(part_rows, int) or part_rows < 1):
        raise FMDistanceError(f"part_rows must be a whole number >= 1, got {part_rows!r}")
    out = _check_output(output, parts=part_rows is not None)
    found, notes = scan(roots)
    report = IndexReport(output=out, files=len(found), jobs=options.jobs, notes=notes)
    if options.jobs_asked is not None:
        report.notes.append(f"jobs {options.jobs_asked} is more than this machine can use: reading with "
                            f"{options.jobs} ({JOBS_PER_CORE} per core)")  # fmt: skip
    with LibraryLock(out, wait=wait, on_wait=on_wait):
        for tmp in remove_stale_temporaries(out):
            report.notes.append(f"removed {tmp.name}, a temporary file left by an earlier run that was killed")
        quick = None if options.rebuild else load_previous_stats(out)
        if quick is not None:  # a stat-only look first: a rerun where nothing changed reads no array
            todo = plan(found, quick[0], options)
            if _nothing_changed(todo, quick[0], options.settings, quick[1], options, found, report):
                _finish_report(report, roots, found, todo, quick[0], options, labels)
                report.seconds = time.perf_counter() - t0
                return report
        previous = load_previous(out, rebuild=options.rebuild)
        todo = plan(found, previous, options)
        check_removals(previous, todo.removed, roots, prune=options.prune)

        total, bytes_total = len(todo.tasks), sum(t.size for t, _ in todo.tasks)
        bar, callback = (None, None)
        if progress is True and total:
            bar, callback = _rich_progress()
        elif callable(progress):
            callback = progress
        done = bytes_done = 0

        def on_done(t: _Task, r: _Result) -> None:
            nonlocal done, bytes_done
            done += 1
            bytes_done += t.size
            if callback is not None:
                elapsed = time.perf_counter() - t0
                callback(IndexProgress(done, total, bytes_done, bytes_total, elapsed, t.found.path, r.outcome))

        if bar is not None:
            bar.start()
        try:
            if dask_scheduler is not None:
                from ._dask import profile_on_dask  # why: the Dask path (and its imports) only when asked

                results = profile_on_dask(todo.tasks, scheduler=str(dask_scheduler), work=profile_batch,
                                          on_done=on_done)  # fmt: skip
                report.notes.append(f"files profiled on the Dask cluster {dask_scheduler}")
            else:
                results = profile_batch(todo.tasks, jobs=options.jobs, on_done=on_done)
        finally:
            if bar is not None:
                bar.stop()
        rows, skeletons = merge(todo, results, previous, report)
        metadata = {f.path: options.metadata_of(f) for f in found}
        for r in rows:  # the label CSV's other columns, as this run's labels
            r["metadata"] = metadata.get(r["path"])
        report.notes.extend(add_rig_columns(rows, skeletons, body_map=options.body_map, unmapped=options.unmapped))
        _report_problems(report, roots, found, rows, options, labels)
        store(rows, skeletons, options.settings, out, part_rows)
    report.seconds = time.perf_counter() - t0
    return report


def _report_problems(report: IndexReport, roots, found: list[FoundFile], rows: list[dict[str, Any]],
                     options: IndexOptions, labels) -> None:  # fmt: skip
    report.notes.extend(_checks.library_notes(rows))
    report.flagged = _checks.flagged_rows(rows)
    labelling = bool(options.label_map) or options.label_rx is not None or labels is not None
    collect_problems(report, roots, found, rows, options.label_map, labelling=labelling)


def _finish_report(report: IndexReport, roots, found: list[FoundFile], todo: IndexPlan, previous: PreviousLibrary,
                   options: IndexOptions, labels) -> None:  # fmt: skip
    """The report of a run that found nothing to change (the library is left as it is, not rewritten)."""
    rows, _ = merge(todo, [], previous, report)
    _report_problems(report, roots, found, rows, options, labels)
