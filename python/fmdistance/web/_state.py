"""What the server knows of its library: one snapshot per version of the library file, and caches.

Nothing here computes motion math: it opens the library, re-reads an entry's file with the options
it was indexed with, and calls the library API (search, analysis, kinematics). Snapshots are
replaced when the library file changes on disk (a re-index while the server runs), so the pages
always show the library as it is. Entry ids are short hashes of the entry's path (relative to the
library's folder when under it): stable across re-indexing, and never a path themselves.
"""

from __future__ import annotations

import gzip
import hashlib
import json
import math
import os
import re
import shutil
import tempfile
import threading
import time
import warnings
from collections import OrderedDict
from collections.abc import Callable, Hashable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from ..errors import FMDistanceError
from ..library import Library
from ..table import ProfileTable

__all__ = ["LibraryState", "Snapshot", "ID_PATTERN", "entry_id"]

#: Entry ids: 12 lower-case hex digits.
ID_PATTERN = re.compile(r"^[0-9a-f]{12}$")
#: Upload ids: 16 lower-case hex digits.
UPLOAD_PATTERN = re.compile(r"^[0-9a-f]{16}$")

#: Entry columns shown as they are (the rest of the non-internal columns are "metadata").
BASE_COLUMNS = (
    "name", "label", "format", "status", "error", "error_kind", "skeleton", "n_channels", "fps", "fps_source",
    "n_frames", "duration", "up_axis", "skip_frames",
)  # fmt: skip
#: Columns the pages never show (file bookkeeping).
INTERNAL_COLUMNS = (
    "path", "root", "skeleton_key", "skipped_frames", "mean_rotation", "heading", "body_root", "bind_pose_frames",
    "root_energy_x", "root_energy_y", "root_energy_z", "size", "mtime_ns", "inode", "sha256", "asf",
    "asf_size", "asf_mtime_ns", "asf_sha256",
    "warnings",
)  # fmt: skip


def _relative(path: str, base: str) -> str:
    """``path`` relative to the folder ``base`` when under it (no symbolic link followed), else itself."""
    p = os.path.abspath(path)
    return Path(os.path.relpath(p, base)).as_posix() if p.startswith(base.rstrip(os.sep) + os.sep) else p


def entry_id(path: str | None, library_dir: str, fallback: str) -> str:
    """The id of an entry: a hash of its path relative to the library's folder (else absolute)."""
    key = f"\0{fallback}" if path is None else _relative(path, library_dir)
    return hashlib.sha1(key.encode("utf-8", "surrogateescape")).hexdigest()[:12]


class CachedJSON:
    """A JSON answer serialised once, and gzipped once when a client first asks for it so."""

    def __init__(self, obj: Any) -> None:
        self.raw = json.dumps(obj, separators=(",", ":"), allow_nan=False).encode()
        self._gz: bytes | None = None

    @property
    def gz(self) -> bytes:
        if self._gz is None:
            self._gz = gzip.compress(self.raw, compresslevel=6)
        return self._gz


def _clean(v: Any) -> Any:
    """A JSON-ready scalar (NaN and NA -> None, NumPy scalars -> Python)."""
    if v is None or v is pd.NA:
        return None
    if isinstance(v, np.generic):
        v = v.item()
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


def _typed(values: list[Any]) -> list[Any]:
    """A metadata column's values (text from the label CSV) as numbers when every value given is one,
    so that it sorts and colours as numbers; else as they are."""
    given = [v for v in values if v is not None and v == v]
    if not given or not all(isinstance(v, str) for v in given):
        return values
    if any(re.match(r"^\s*[+-]?0\d", v) for v in given):
        return values  # codes such as "01": kept as written
    try:
        nums = [float(v) for v in given]
    except ValueError:
        return values
    if not all(math.isfinite(x) for x in nums):
        return values
    whole = all(x.is_integer() and not set(v.lower()) & set(".e") for x, v in zip(nums, given, strict=True))
    out = []
    for v in values:
        if v is None or v != v:
            out.append(None)
        else:
            out.append(int(float(v)) if whole else float(v))
    return out


def expand_metadata(entries: pd.DataFrame) -> tuple[pd.DataFrame, list[str]]:
    """``entries`` with each key of the label CSV's metadata (the ``metadata`` JSON objects: style, actor,
    session...) as a column of its own, numbers where every value is one, and the names of those columns
    (the JSON column itself is dropped)."""
    from ..library import metadata_columns  # lazy: 36 more modules at import

    before = set(entries.columns)
    out = metadata_columns(entries)
    added = [c for c in out.columns if c not in before]
    for c in added:
        out[c] = pd.Series(_typed(out[c].tolist()), index=out.index, dtype=object)
    return out.drop(columns=["metadata"], errors="ignore"), added


def _file_frames(r: dict[str, Any]) -> tuple[int | None, int]:
    """Frames in an entry's file (what the player plays) and the leading ones its profile left out."""
    skipped = r.get("skipped_frames")
    skipped = int(skipped) if skipped is not None and pd.notna(skipped) else 0
    n = r.get("n_frames")
    return (int(n) + skipped if n is not None and pd.notna(n) else None), skipped


def duration_of(n_frames: int | None, fps: float | None) -> float | None:
    """THE duration of a take, everywhere: ``(n_frames - 1) / fps``, seconds from the first frame to the last."""
    if n_frames is None or fps is None or not (fps > 0):
        return None
    return max(int(n_frames) - 1, 0) / float(fps)


def _records(entries: pd.DataFrame, metadata: list[str], base: str) -> list[dict[str, Any]]:
    cols = [c for c in ("id", *BASE_COLUMNS) if c in entries.columns]
    out = []
    for r in entries.to_dict("records"):
        d = {c: _clean(r[c]) for c in cols}
        n, skipped = _file_frames(r)
        if n is not None:
            # the file's frames and duration, as the player plays it; the profile's part apart
            d["profiled_frames"] = d.get("n_frames")
            d["n_frames"] = n
            d["duration"] = duration_of(n, d.get("fps"))
        if r.get("skipped_frames") is not None and pd.notna(r.get("skipped_frames")):
            d["skip_frames"] = skipped  # the frames the profile left out (a bind pose found)
        d["path"] = _relative(r["path"], base) if isinstance(r.get("path"), str) else None
        d["metadata"] = {c: _clean(r[c]) for c in metadata}
        d["warnings"] = [str(w) for w in (r.get("warnings") if r.get("warnings") is not None else [])]
        out.append(d)
    return out


class _LRU:
    """A small thread-safe least-recently-used cache of computed values."""

    def __init__(self, size: int) -> None:
        self.size = size
        self._d: OrderedDict[Hashable, Any] = OrderedDict()
        self._lock = threading.Lock()
        self._key_locks: dict[Hashable, threading.Lock] = {}

    def get(self, key: Hashable, make: Callable[[], Any]) -> Any:
        with self._lock:
            if key in self._d:
                self._d.move_to_end(key)
                return self._d[key]
            klock = self._key_locks.setdefault(key, threading.Lock())
        with klock:  # one computation per key, however many requests ask at once
            with self._lock:
                if key in self._d:
                    return self._d[key]
            value = make()
            with self._lock:
                self._d[key] = value
                self._key_locks.pop(key, None)
                while len(self._d) > self.size:
                    self._d.popitem(last=False)
            return value

    def put(self, key: Hashable, value: Any) -> None:
        with self._lock:
            self._d[key] = value
            self._d.move_to_end(key)
            while len(self._d) > self.size:
                self._d.popitem(last=False)

    def peek(self, key: Hashable) -> Any:
        with self._lock:
            return self._d.get(key)


@dataclass
class Snapshot:
    """One version of the library file, with the views the pages need."""

    library: Library
    entries: pd.DataFrame  # every entry, failed ones too, with an ``id`` column
    table: ProfileTable  # the entries with a profile, ``id`` in its meta
    row_of: dict[str, int]  # id -> row of ``entries``
    table_row_of: dict[str, int]  # id -> row of ``table``
    stamp: tuple[int, int]
    metadata_columns: list[str]
    csv_columns: list[str] = field(default_factory=list)  # those of the label CSV (style, actor, ...)
    records: list[dict[str, Any]] = field(default_factory=list)  # what /api/takes lists, in entry order
    loaded_at: float = field(default_factory=time.time)
    searches: _LRU = field(default_factory=lambda: _LRU(16))
    analyses: _LRU = field(default_factory=lambda: _LRU(32))

    @classmethod
    def load(cls, path: Path) -> Snapshot:
        try:
            st = os.stat(path)  # before reading: a change while reading is seen by the next request
        except OSError:
            st = None
        lib = Library.open(path)  # raises a clear error for a missing or damaged file
        if st is None:
            st = os.stat(path)
        entries, user_columns = expand_metadata(lib.entries)
        base = os.path.dirname(os.path.abspath(path))
        pairs = enumerate(zip(entries["path"], entries["name"], strict=True))
        ids = [entry_id(p, base, f"{n}\0{i}") for i, (p, n) in pairs]
        entries.insert(0, "id", ids)
        row_of = {i: k for k, i in enumerate(ids)}
        table = lib.table()
        ok = [ids[k] for k in range(len(entries)) if entries["status"].iloc[k] == "ok"]
        table.meta["id"] = ok
        built_in = [c for c in entries.columns if c not in ("id", *BASE_COLUMNS, *INTERNAL_COLUMNS, *user_columns)]
        extra = [*user_columns, *built_in]  # the label CSV's columns first
        records = _records(entries, extra, base)
        return cls(
            records=records,
            library=lib,
            entries=entries,
            table=table,
            row_of=row_of,
            table_row_of={i: k for k, i in enumerate(ok)},
            stamp=(st.st_mtime_ns, st.st_size),
            metadata_columns=extra,
            csv_columns=user_columns,
        )

    # ---------------------------------------------------------------- lookups
    def row(self, take_id: str) -> pd.Series:
        """The entry of an id (``KeyError`` for an unknown or malformed one)."""
        if not ID_PATTERN.match(take_id or "") or take_id not in self.row_of:
            raise KeyError(take_id)
        return self.entries.iloc[self.row_of[take_id]]

    def record(self, k: int) -> dict[str, Any]:
        """Entry row ``k`` as a JSON-ready dict of what the pages show."""
        return dict(self.records[k])

    def cached(self, key: Hashable, make: Callable[[], Any]) -> CachedJSON:
        """A JSON answer of this snapshot, made once."""
        return self.analyses.get(("json", key), lambda: CachedJSON(make()))

    def search(self, feature_set: str, pca: int | None, signature: str | None):
        """A fitted :class:`~fmdistance.MotionSearch` over the library (or one skeleton's entries), cached."""
        from ..search import MotionSearch  # lazy: 36 more modules at import

        def make():
            table = self.table
            if signature is not None:
                table = table.subset([i for i, s in enumerate(table.meta["skeleton"]) if s == signature])
            return MotionSearch(feature_set=feature_set, pca=pca).fit(table)

        return self.searches.get((feature_set, pca, signature), make)


class LibraryState:
    """The server's view of one library file: the current :class:`Snapshot`, uploads, the report.

    Parameters
    ----------
    path : path-like
        The library file (``fmdistance index -o``).
    report_dir : path-like, optional
        A report made by ``fmdistance report`` to serve; without it the server builds one on request.
    """

    def __init__(self, path: str | os.PathLike, *, report_dir: str | os.PathLike | None = None) -> None:
        self.path = Path(path)
        self._lock = threading.Lock()
        self._snapshot = Snapshot.load(self.path)
        self.uploads = _LRU(16)
        self.motions = _LRU(4)  # the last files read: poses and energy of one take share one read
        self.poses = _LRU(24)
        self.energy = _LRU(24)
        self.report = ReportBuilder(self, Path(report_dir) if report_dir is not None else None)

    def snapshot(self) -> Snapshot:
        """The current snapshot, reloaded first when the library file changed on disk."""
        try:
            st = os.stat(self.path)
            stamp = (st.st_mtime_ns, st.st_size)
        except OSError:
            return self._snapshot  # being replaced right now, or gone: keep what we have
        if stamp != self._snapshot.stamp:
            with self._lock:
                if stamp != self._snapshot.stamp:
                    self._snapshot = Snapshot.load(self.path)
                    self.motions = _LRU(4)
                    self.poses = _LRU(24)
                    self.energy = _LRU(24)
                    self.report.library_changed()
        return self._snapshot

    def close(self) -> None:
        self.report.close()


class ReportBuilder:
    """The library's report: one given on the command line, or built on request in a private folder."""

    def __init__(self, state: LibraryState, given: Path | None) -> None:
        self.state = state
        self.given = given
        self._tmp: Path | None = None
        self._lock = threading.Lock()
        self.status = "ready" if given is not None else "none"
        self.error: str | None = None
        self.started: float | None = None
        self.finished: float | None = None
        self.built_for: tuple[int, int] | None = None  # the library generation (snapshot stamp) it shows
        if given is not None and not (given / "report.html").is_file():
            raise FMDistanceError(f"{given} holds no report.html: make one with 'fmdistance report -o {given}'")

    @property
    def folder(self) -> Path | None:
        if self.given is not None:
            return self.given
        return self._tmp / "report" if self._tmp is not None else None  # the last one built, even if stale

    def start(self, snapshot: Snapshot | None = None) -> str:
        """Starts building the report of ``snapshot`` (default: the library as it is now) in the
        background (once); returns the status."""
        if self.given is not None:
            return self.status
        with self._lock:
            if self.status == "building":
                return self.status
            self.status, self.error, self.started, self.finished = "building", None, time.time(), None
        snap = snapshot if snapshot is not None else self.state.snapshot()
        self._thread = threading.Thread(target=self._build, args=(snap,), daemon=True, name="fmdistance-report")
        self._thread.start()
        return "building"

    def wait(self, timeout: float | None = None) -> str:
        """Waits for a build in progress to end; returns the status."""
        t = getattr(self, "_thread", None)
        if t is not None:
            t.join(timeout)
        return self.status

    def _build(self, snap: Snapshot) -> None:
        from ..analysis import build_report  # lazy: 36 more modules at import
        from ..features._default import default_feature_set  # lazy: 36 more modules at import

        tmp = Path(tempfile.mkdtemp(prefix="fmdistance-serve-report-"))
        try:
            title = f"FMDistance analysis of {self.state.path.name}"
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                build_report(snap.table, tmp / "report", title=title, feature_set=default_feature_set(snap.table))
        except Exception as e:  # noqa: BLE001 - any failure is shown on the page, not lost in a thread
            shutil.rmtree(tmp, ignore_errors=True)
            with self._lock:
                self.status, self.error, self.finished = "failed", f"{type(e).__name__}: {e}", time.time()
            return
        with self._lock:
            old, self._tmp = self._tmp, tmp
            self.built_for = snap.stamp
            # the library may have been indexed again while this was built: then it shows the old one
            self.status, self.finished = ("ready" if self._current(snap) else "stale"), time.time()
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)

    def _current(self, snap: Snapshot) -> bool:
        """Whether ``snap`` is the library as it is on disk now (and as the server holds it)."""
        try:
            st = os.stat(self.state.path)
        except OSError:
            return False
        return snap.stamp == (st.st_mtime_ns, st.st_size) and self.state._snapshot is snap

    def check(self) -> str:
        """The status, after seeing whether the library changed since the report was built."""
        self.state.snapshot()  # reloads (and marks the report stale) when the file changed
        with self._lock:
            if self.given is None and self.status == "ready" and self.built_for != self.state._snapshot.stamp:
                self.status = "stale"
        return self.status

    def library_changed(self) -> None:
        with self._lock:
            if self.given is None and self.status == "ready":
                self.status = "stale"

    def close(self) -> None:
        if self._tmp is not None:
            shutil.rmtree(self._tmp, ignore_errors=True)
            self._tmp = None
