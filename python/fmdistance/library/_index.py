"""Indexing: folders of motion files -> a library file, incrementally and in parallel.

What a run does, file by file (a file is keyed by its absolute path):

* **new** -> hashed and profiled;
* **same size and mtime** as stored, its ASF (for an AMC) unchanged and the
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

Labels and ``up_axis`` never need the file: they are worked out anew on every
run from the options given, for every entry. The library a run leaves is the
one a run from scratch with the same options would leave; a rerun with the
same options is ``index_library(output=path, **Library.open(path).settings)``.
"""

from __future__ import annotations

import hashlib
import os
import re
import time
from collections.abc import Callable, Iterable, Mapping
from concurrent.futures import FIRST_COMPLETED, Future, ThreadPoolExecutor, wait
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .. import __version__
from .. import checks as _checks
from ..errors import FMDistanceError, MotionFileError
from ..glitch import glitch_columns
from ..io._rate import DEFAULT_FPS, check_fps
from ..io.amc import find_asf
from ..motion import Note, Skeleton
from ..profile import _check_up
from ..profile import profile as _profile
from . import _options
from ._library import Library, _skeleton_entry, profile_row
from ._problems import collect_problems
from ._rig import add_rig_columns
from ._scan import FoundFile, find_motion_files
from ._store import absolute

__all__ = ["index_library", "IndexReport", "IndexProgress", "RACY_SECONDS"]

#: Files modified this close (seconds) to the previous write of the library are re-hashed on the next run.
RACY_SECONDS = 2.0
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
    #: Folders that could not be read, and similar notes.
    notes: list[str] = field(default_factory=list)
    #: (path, notes) of the entries flagged by :mod:`fmdistance.checks` (rate out of range, keyframes).
    flagged: list[tuple[str, list[Note]]] = field(default_factory=list)
    #: Quiet problems by kind (a plural noun phrase, see ``_problems``) -> the files, keys or folders concerned;
    #: ``fmdistance index`` prints each kind once, with its count.
    warnings: dict[str, list[str]] = field(default_factory=dict)

    def warn(self, kind: str, item: str) -> None:
        """Records one ``item`` (a path, a key) under a kind of quiet problem; each kind is said once, counted."""
        self.warnings.setdefault(kind, []).append(item)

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


def _cores() -> int:
    """Cores this process may run on (the affinity mask where there is one, as in a container)."""
    try:
        return max(len(os.sched_getaffinity(0)), 1)
    except (AttributeError, OSError):
        return os.cpu_count() or 1


def _sha256(path: str) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        while chunk := f.read(_HASH_CHUNK):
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
            except OSError as e:
                self.error = e.strerror or str(e)
        return self.sha256


@dataclass
class _Want:
    """What the profile of one file is to be made with."""

    fps: float | None  # passed to profile(); None: the file's own rate (BVH) or the assumed one (AMC)
    fps_value: float | None  # stored fps for comparison (None for a BVH's own rate)
    fps_source: str
    skip_frames: int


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


def _same_options(prev: dict[str, Any], want: _Want) -> bool:
    if prev.get("skip_frames") != want.skip_frames or prev.get("fps_source") != want.fps_source:
        return False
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
_OWN_RATE = ("bvh", "npz", "c3d")
#: Formats whose files do not say their vertical axis: ``up_axis`` applies to them; the others keep their own.
_UP_FROM_OPTION = ("bvh", "amc")


def _want(
    f: FoundFile, fps: float | None, fps_map: Mapping[str, float], override_bvh_fps: bool, skip_frames: int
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


def _base_row(t: _Task, label: str | None, asf_sha256: str | None = None) -> dict[str, Any]:
    asf = t.asf
    return {
        "path": t.found.path,
        "name": Path(t.found.path).stem,
        "root": t.found.root,
        "format": t.found.format,
        "label": label,
        "size": t.size,
        "mtime_ns": t.mtime_ns,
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


def _process(t: _Task, label: str | None) -> _Result:
    path = t.found.path
    try:
        sha = _sha256(path)
    except OSError as e:
        return _Result("failed", _failed_row(t, label, e, None))
    if t.may_keep and t.prev is not None and sha == t.prev.get("sha256"):
        return _Result("unchanged", _kept_row(t.prev, t, label), bytes_read=t.size)
    try:
        p = _profile(
            path,
            fps=t.want.fps,
            asf=t.asf.path if t.asf is not None else None,
            skip_frames=t.want.skip_frames,
            up_axis=t.up_axis,
            format=t.found.format,
        )
    except (FMDistanceError, OSError) as e:
        return _Result("failed", _failed_row(t, label, e, sha), bytes_read=t.size)
    except Exception as e:  # a bug, not bad input: still recorded, so one file cannot stop the run
        return _Result("failed", _failed_row(t, label, e, sha), bytes_read=t.size)
    row = _base_row(t, label) | profile_row(p, "") | {"sha256": sha}
    row |= glitch_columns(path, p, asf=t.asf.path if t.asf is not None else None, format=t.found.format)
    if t.want.fps_source == "table":
        row["fps_source"] = "table"
    return _Result("indexed", row, skeleton=p.skeleton, bytes_read=t.size)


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


# ---------------------------------------------------------------- the run


def _settings(
    roots, labels, key_column, label_column, label_pattern, label_from, fps, fps_table, override, skip, up,
    body_map=None, unmapped="drop",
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
    }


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
    skip_frames: int = 0,
    up_axis: str = "y",
    retry_failed: bool = False,
    rebuild: bool = False,
    progress: bool | Callable[[IndexProgress], None] = False,
    body_map: str | os.PathLike | None = None,
    unmapped: str = "drop",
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
        under other folders are dropped.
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
    skip_frames : int
        Frames dropped from the start of every file.
    up_axis : {"y", "z", "x"}
        Vertical axis of BVH and AMC files, stored with each entry (it does not change the
        energies). AMASS ``.npz`` (z) and C3D (``POINT:Y_SCREEN``) entries keep their own.
    retry_failed : bool
        Profile again files that failed before even if nothing changed.
    rebuild : bool
        Ignore an existing library at ``output`` (also one that cannot be read)
        and profile everything.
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

    Returns
    -------
    IndexReport

    Raises
    ------
    FMDistanceError
        For bad options, a root that does not exist, or an existing ``output``
        that is not a readable library (unless ``rebuild``); nothing is written.
    KeyboardInterrupt
        Passed on; the library file is left as it was.
    """
    t0 = time.perf_counter()
    roots = list(roots)
    up = _check_up(up_axis)
    if isinstance(skip_frames, bool) or not isinstance(skip_frames, int) or skip_frames < 0:
        raise FMDistanceError(f"skip_frames must be a whole number >= 0, got {skip_frames!r}")
    if jobs is None:
        jobs = _cores()
    if isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1:
        raise FMDistanceError(f"jobs must be a whole number >= 1, got {jobs!r}")
    fps = check_fps(fps, "all files")
    label_map = {}
    if labels is not None:
        label_map = _options.read_labels(labels, key_column=label_key_column, label_column=label_column)
    rx = _options.label_regex(label_pattern, label_from)
    fps_map = _options.read_fps_table(fps_table) if fps_table is not None else {}
    out = Path(absolute(output))
    if out.is_dir():
        raise FMDistanceError(f"output {output} is a folder; give a file name such as library.fmd")
    if not out.parent.is_dir():
        raise FMDistanceError(f"the folder of {output} does not exist")

    previous: Library | None = None
    racy_after: int | None = None
    if out.exists() and not rebuild:
        previous = Library.open(out)  # raises for a foreign or damaged file: never overwrite it silently
        try:
            racy_after = out.stat().st_mtime_ns - int(RACY_SECONDS * 1e9)
        except OSError:
            racy_after = None
    same_code = previous is not None and previous.meta.get("fmdistance") == __version__
    prev_rows = {r["path"]: r for r in previous.records()} if previous is not None else {}
    prev_skeletons = dict(previous._skeletons) if previous is not None else {}

    found, notes = find_motion_files(roots)
    report = IndexReport(output=out, files=len(found), jobs=jobs, notes=notes)

    def label_of(f: FoundFile) -> str | None:
        hit = _options.match_key(label_map, f.rel, f.path)
        return str(hit) if hit is not None else _options.pattern_label(rx, f.rel)

    # plan: which files can be kept as they are, which must be read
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

    rows: dict[str, dict[str, Any]] = {}
    skeletons: dict[str, Skeleton] = {}
    tasks: list[tuple[_Task, str | None]] = []
    for f in found:
        label = label_of(f)
        want = _want(f, fps, fps_map, override_bvh_fps, skip_frames)
        asf = asf_state(f.path) if f.format == "amc" else None
        up_f = up if f.format in _UP_FROM_OPTION else None
        prev = prev_rows.get(f.path)
        try:
            s = os.stat(f.path)
        except OSError as e:
            t = _Task(f, None, None, want, asf, prev, False, up_f)  # type: ignore[arg-type]
            rows[f.path] = _failed_row(t, label, e, None)
            report.failed_now += 1
            continue
        t = _Task(f, s.st_size, s.st_mtime_ns, want, asf, prev, False, up_f)
        if prev is None or (prev.get("status") == "failed" and retry_failed):
            tasks.append((t, label))
            continue
        if not same_code or not _same_options(prev, want):
            tasks.append((t, label))
            continue
        if not _same_asf(prev, asf):
            tasks.append((t, label))
            continue
        stat_same = (prev.get("size"), prev.get("mtime_ns")) == (t.size, t.mtime_ns) and prev.get("sha256")
        racy = racy_after is not None and t.mtime_ns >= racy_after
        if stat_same and not racy:
            rows[f.path] = _kept_row(prev, t, label)
            continue
        t.may_keep = True
        tasks.append((t, label))

    # read what must be read, largest first, in parallel (ASFs hashed here, once each)
    for t, _label in tasks:
        if t.asf is not None:
            t.asf.ensure_hash()
    tasks.sort(key=lambda tl: -(tl[0].size or 0))
    total, bytes_total = len(tasks), sum(t.size for t, _ in tasks)
    bar, callback = (None, None)
    if progress is True and total:
        bar, callback = _rich_progress()
    elif callable(progress):
        callback = progress
    done = bytes_done = 0
    results: list[_Result] = []

    def finished(t: _Task, r: _Result) -> None:
        nonlocal done, bytes_done
        done += 1
        bytes_done += t.size
        results.append(r)
        if callback is not None:
            elapsed = time.perf_counter() - t0
            callback(IndexProgress(done, total, bytes_done, bytes_total, elapsed, t.found.path, r.outcome))

    if bar is not None:
        bar.start()
    try:
        if jobs == 1 or total <= 1:
            for t, label in tasks:
                finished(t, _process(t, label))
        else:
            pool = ThreadPoolExecutor(max_workers=min(jobs, total), thread_name_prefix="fmdistance-index")
            try:
                pending: dict[Future, _Task] = {pool.submit(_process, t, label): t for t, label in tasks}
                while pending:
                    ready, _ = wait(pending, timeout=0.5, return_when=FIRST_COMPLETED)
                    for fut in ready:
                        finished(pending.pop(fut), fut.result())
            finally:
                pool.shutdown(wait=False, cancel_futures=True)
    finally:
        if bar is not None:
            bar.stop()

    for r in results:
        report.bytes += r.bytes_read
        if r.outcome == "indexed":
            key, _ = _skeleton_entry(r.skeleton, skeletons)  # type: ignore[arg-type]
            r.row["skeleton_key"] = key
            report.indexed_paths.append(r.row["path"])
        elif r.outcome == "unchanged":
            report.rehashed += 1
        else:
            report.failed_now += 1
        rows[r.row["path"]] = r.row
    for r in rows.values():
        key = r.get("skeleton_key")
        if r.get("status") == "ok" and key not in skeletons:
            skeletons[key] = prev_skeletons[key]

    ordered = [rows[p] for p in sorted(rows)]
    report.notes.extend(add_rig_columns(ordered, skeletons, body_map=body_map, unmapped=unmapped))
    report.removed_paths = sorted(set(prev_rows) - set(rows))
    report.removed = len(report.removed_paths)
    report.indexed = len(report.indexed_paths)
    report.indexed_paths.sort()
    report.failed = [(r["path"], f"[{r['error_kind']}] {r['error']}") for r in ordered if r.get("status") != "ok"]
    report.unchanged = report.files - report.indexed - len(report.failed)
    report.flagged = _checks.flagged_rows(ordered)
    collect_problems(report, roots, found, ordered, label_map, labelling=labels is not None or rx is not None)
    settings = _settings(
        roots, labels, label_key_column, label_column, label_pattern, label_from, fps, fps_table,
        override_bvh_fps, skip_frames, up, body_map, unmapped,
    )  # fmt: skip
    Library(ordered, skeletons, settings=settings).save(out)
    report.seconds = time.perf_counter() - t0
    return report
