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
import time
from collections.abc import Callable, Iterable, Mapping
from concurrent.futures import FIRST_COMPLETED, Future, ThreadPoolExecutor, wait
from pathlib import Path
from typing import Any

from .. import checks as _checks
from ..io.writers import remove_stale_temporaries
from ..motion import Skeleton
from . import _batch, _windows
from ._dask import profile_on_dask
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
from ._index_options import (  # noqa: F401
    JOBS_PER_CORE,
    IndexOptions,
    RunOptions,
    _check_output,
    _cores,
    _settings,
    make_options,
    max_jobs,
    with_overrides,
)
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
    options: IndexOptions | None = None,
    **overrides: Any,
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
    options : IndexOptions, optional
        Every other option of the run (labels, frame rates, ``jobs``, ``rebuild``, ``prune``, progress,
        ...; see :class:`IndexOptions` for each); default: the defaults of :class:`IndexOptions`.
    **overrides
        Fields of :class:`IndexOptions` given one by one (``fps=60, jobs=2``), set on ``options``.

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
    asked = with_overrides(options, overrides, "index_library")
    run = make_options(roots, asked)
    out = _check_output(output, parts=asked.part_rows is not None)
    found, notes = scan(roots)
    report = IndexReport(output=out, files=len(found), jobs=run.jobs, notes=notes)
    if run.jobs_asked is not None:
        report.notes.append(f"jobs {run.jobs_asked} is more than this machine can use: reading with "
                            f"{run.jobs} ({JOBS_PER_CORE} per core)")  # fmt: skip
    with LibraryLock(out, wait=asked.wait, on_wait=asked.on_wait):
        for tmp in remove_stale_temporaries(out):
            report.notes.append(f"removed {tmp.name}, a temporary file left by an earlier run that was killed")
        quick = None if run.rebuild else load_previous_stats(out)
        if quick is not None:  # a stat-only look first: a rerun where nothing changed reads no array
            todo = plan(found, quick[0], run)
            if _nothing_changed(todo, quick[0], run.settings, quick[1], run, found, report):
                _finish_report(report, roots, found, todo, quick[0], run, asked.labels)
                report.seconds = time.perf_counter() - t0
                return report
        previous = load_previous(out, rebuild=run.rebuild)
        todo = plan(found, previous, run)
        check_removals(previous, todo.removed, roots, prune=run.prune)

        total, bytes_total = len(todo.tasks), sum(t.size for t, _ in todo.tasks)
        bar, callback = (None, None)
        if asked.progress is True and total:
            bar, callback = _rich_progress()
        elif callable(asked.progress):
            callback = asked.progress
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
            if asked.dask_scheduler is not None:
                results = profile_on_dask(todo.tasks, scheduler=asked.dask_scheduler, work=profile_batch,
                                          on_done=on_done)  # fmt: skip
                report.notes.append(f"files profiled on the Dask cluster {asked.dask_scheduler}")
            else:
                results = profile_batch(todo.tasks, jobs=run.jobs, on_done=on_done)
        finally:
            if bar is not None:
                bar.stop()
        rows, skeletons = merge(todo, results, previous, report)
        metadata = {f.path: run.metadata_of(f) for f in found}
        for r in rows:  # the label CSV's other columns, as this run's labels
            r["metadata"] = metadata.get(r["path"])
        report.notes.extend(add_rig_columns(rows, skeletons, body_map=run.body_map, unmapped=run.unmapped))
        _report_problems(report, roots, found, rows, run, asked.labels)
        store(rows, skeletons, run.settings, out, asked.part_rows)
    report.seconds = time.perf_counter() - t0
    return report


def _report_problems(report: IndexReport, roots, found: list[FoundFile], rows: list[dict[str, Any]],
                     options: RunOptions, labels) -> None:  # fmt: skip
    report.notes.extend(_checks.library_notes(rows))
    report.flagged = _checks.flagged_rows(rows)
    labelling = bool(options.label_map) or options.label_rx is not None or labels is not None
    collect_problems(report, roots, found, rows, options.label_map, labelling=labelling)


def _finish_report(report: IndexReport, roots, found: list[FoundFile], todo: IndexPlan, previous: PreviousLibrary,
                   options: RunOptions, labels) -> None:  # fmt: skip
    """The report of a run that found nothing to change (the library is left as it is, not rewritten)."""
    rows, _ = merge(todo, [], previous, report)
    _report_problems(report, roots, found, rows, options, labels)
