"""Indexing one file: what to read, hashing, profiling and the entry row it gives."""

from __future__ import annotations

import contextlib
import hashlib
import os
import threading
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from typing import Any

from .. import _core
from ..errors import FMDistanceError, MotionFileError
from ..io import _formats
from ..io._files import open_regular
from ..io._rate import DEFAULT_FPS
from ..io.fbx import split_take
from ..motion import Skeleton
from ..profile import profile as _profile
from . import _batch, _options, _windows
from ._library import profile_row
from ._scan import FoundFile
from ._store import absolute

_HASH_CHUNK = 1 << 20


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
    if os.sep == "/" and "#" not in path:  # the common case by string work (basename, then splitext's rule)
        name = path[path.rfind("/") + 1 :]
        dot = name.rfind(".")
        return name[:dot] if dot > 0 and name[:dot].lstrip(".") else name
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
        from ..glitch import glitch_columns  # lazy: loads pandas, when a file is profiled, not for a rerun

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
