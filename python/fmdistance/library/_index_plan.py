"""The previous library and the plan of a run: what to keep, what to read, what to drop."""

from __future__ import annotations

import json
import os
from collections import Counter
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pyarrow.parquet as pq

from .._version import __version__
from ..errors import FMDistanceError
from ..io.amc import find_asf
from ..io.fbx import split_take
from ..motion import Skeleton
from . import _store, _windows
from ._index_files import _UP_FROM_OPTION, _AsfState, _failed_row, _kept_row, _same_asf, _same_options, _Task
from ._index_options import RunOptions
from ._index_report import IndexReport
from ._library import Library
from ._rig import add_rig_columns
from ._scan import FoundFile
from ._store import absolute

#: Files modified this close (seconds) to the previous write of the library are re-hashed on the next run.
RACY_SECONDS = 2.0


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
                     options: RunOptions, found: list[FoundFile], report: IndexReport) -> bool:  # fmt: skip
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


def plan(found: list[FoundFile], previous: PreviousLibrary, options: RunOptions) -> IndexPlan:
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
