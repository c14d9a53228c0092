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

import os
import re
import time
from collections.abc import Callable, Iterable, Mapping
from concurrent.futures import FIRST_COMPLETED, Future, ThreadPoolExecutor, wait
from pathlib import Path
from typing import Any

from .. import checks as _checks
from ..errors import FMDistanceError
from ..io.writers import remove_stale_temporaries
from ..motion import Skeleton
from ..profile import DEFAULT_TIME_BASE
from . import _batch, _windows
from ._index_files import (  # noqa: F401
    _HASH_CHUNK,
    _OWN_RATE,
    _UP_FROM_OPTION,
    _AsfState,
    _base_row,
    _batch_result,
    _batch_results,
    _Cancelled,
    _entry_name,
    _error_text,
    _failed_row,
    _indexed_row,
    _kept_row,
    _process,
    _profile_options,
    _Result,
    _same_asf,
    _same_options,
    _sha256,
    _Stop,
    _Task,
    _task_hop,
    _Want,
    _want,
)
from ._index_options import JOBS_PER_CORE, IndexOptions, _check_output, _cores, _settings, make_options, max_jobs  # noqa: F401
from ._index_plan import (  # noqa: F401
    _RUN_COLUMNS,
    _STAT_COLUMNS,
    RACY_SECONDS,
    IndexPlan,
    PreviousLibrary,
    RemovalRefusedError,
    _nothing_changed,
    _stored_window_hops,
    check_removals,
    load_previous,
    load_previous_stats,
    plan,
)
from ._index_report import IndexProgress, IndexReport, _rich_progress  # noqa: F401
from ._library import Library, _skeleton_entry
from ._lock import LibraryLock
from ._problems import collect_problems
from ._rig import add_rig_columns
from ._scan import FoundFile, find_motion_files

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

#: Plain BVH and AMC files go through the native batch path (:mod:`._batch`); False: file by file.
_BATCH = True


# ---------------------------------------------------------------- stage 0: options


# ---------------------------------------------------------------- stage 1: scan


def scan(roots: Iterable[str | os.PathLike]) -> tuple[list[FoundFile], list[str]]:
    """The motion files under ``roots`` and notes on what was skipped (:func:`find_motion_files`)."""
    return find_motion_files(roots)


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
