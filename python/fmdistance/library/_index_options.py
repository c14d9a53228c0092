"""The options of an indexing run (:class:`IndexOptions`), checked once, and the reading threads a machine can use."""

from __future__ import annotations

import json
import os
import re
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any

from ..errors import FMDistanceError
from ..io._rate import check_fps
from ..profile import DEFAULT_TIME_BASE, _check_up, check_time_base
from . import _options, _store, _windows
from ._index_files import _Want, _want
from ._rig import _UNMAPPED
from ._scan import FoundFile
from ._store import absolute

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


@dataclass(frozen=True, kw_only=True)
class IndexOptions:
    """What an indexing run is asked to do: every option of :func:`~fmdistance.library.index_library` but the
    folders and the output.

    Made once (``fmdistance index`` makes it from its flags) and passed down as it is; each value is
    checked when it is made, so a bad one fails before anything is read or written. Values are kept
    checked: ``fps`` and ``window_hop`` as floats (``window_hop=None`` as 0.0), ``up_axis`` in lower
    case, ``windows`` sorted as a tuple. Change one with :func:`dataclasses.replace` (checked again).

    Parameters
    ----------
    jobs : int, optional
        Files read at once (threads; the reading releases the GIL). Default: all cores this process may
        use; more than 4 per core are cut to that many (said in the report's notes).
    labels : path-like or mapping, optional
        A CSV of keys and labels (see :func:`fmdistance.library.read_labels`), or a mapping. A key names
        a file by its stem (``02_01``), file name, path relative to its root (with or without the
        extension) or absolute path. The CSV's other columns are stored as each entry's metadata.
    label_key_column, label_column : str, optional
        The CSV's columns (by default ``trial``/``name``/``file``/``path`` and ``label``, else the first
        two).
    label_pattern : str or compiled pattern, optional
        A regular expression searched in the path relative to the root (``/`` separators); its group
        ``label`` (or its only group) is the label, e.g. ``(?P<label>[^/]+)/`` for the first folder. Used
        for files that ``labels`` does not name.
    label_from : {"folder"}, optional
        Shortcut: the name of the folder the file is in (none for a file directly in its root).
    fps : float, optional
        Frame rate of AMC files that ``fps_table`` does not name (source ``"argument"``). AMC files carry
        none: without either, 120 fps is assumed (source ``"assumed"``).
    fps_table : path-like or mapping, optional
        A CSV with a key column and ``fps``, such as the CMU ``index.csv`` (source ``"table"``), keys as
        for ``labels``.
    override_bvh_fps : bool
        Also apply ``fps_table`` and ``fps`` to BVH files (for files whose ``Frame Time`` is wrong, such
        as 1.0 written by tools that never set it). By default a BVH keeps the rate its ``Frame Time``
        says (source ``"file"``). Takes whose rate is outside 10-1,000 fps, or that hold keyframes, are
        indexed with a warning in their entry and listed in :attr:`~fmdistance.library.IndexReport.flagged` (see
        :mod:`fmdistance.checks`).
    skip_frames : int, optional
        Frames dropped from the start of every file. By default leading bind-pose frames are found on
        each take and dropped (:mod:`fmdistance.bindpose`), and the entry records how many.
    keep_leading_frames : bool
        Keep every frame (no bind-pose detection) when ``skip_frames`` is not given.
    up_axis : {"y", "z", "x"}
        Vertical axis of BVH and AMC files, stored with each entry (it does not change the energies).
        AMASS ``.npz`` (z) and C3D (``POINT:Y_SCREEN``) entries keep their own.
    retry_failed : bool
        Profile again files that failed before even if nothing changed.
    rebuild : bool
        Do not reuse an existing library at ``output`` (also one that cannot be read) and profile
        everything.
    prune : bool
        Allow the run to drop more than half of the entries, or every entry of a folder. Without it such
        a run is refused (:class:`~fmdistance.library.RemovalRefusedError`) before anything is read,
        since an unmounted disk or a renamed folder looks just like deleted files.
    wait : bool or float
        Another run writing the same library holds its lock (:class:`~fmdistance.library.LibraryLock`):
        wait for it (``True``), fail at once (``False``, :class:`~fmdistance.library.LibraryBusyError`),
        or wait at most this many seconds.
    on_wait : callable, optional
        Called with a message naming the holder when the run has to wait.
    progress : bool or callable, optional
        ``True``: a progress bar on standard error (rich) with files/s and MB/s. A callable gets an
        :class:`~fmdistance.library.IndexProgress` after each file read.
    body_map : path-like, optional
        A joint mapping file (:func:`fmdistance.rig.read_mapping_file`) for rigs that names and the tree
        do not map. It decides the ``humanoid`` and ``rig`` columns and is stored in the settings, so
        that searches and evaluations of the library use it by default.
    unmapped : {"drop", "warn", "error"}
        Rigs with joints (with rotation channels) the map cannot place: say nothing, list them in the
        report's notes, or stop before writing. Stored in the settings as the library's default.
    dask_scheduler : str, optional
        Profile the files on a Dask cluster: a scheduler address (``tcp://host:8786``) or ``"local"`` (a
        ``LocalCluster`` on this machine). The files must be where the workers see them, under the same
        paths. The library is the one a local run writes (:mod:`._dask`); needs the ``dask`` extra.
    part_rows : int, optional
        Write the library as a folder ``output`` of Parquet parts of this many entries each and a
        manifest (for libraries too large for one file); each part is written and read back on its own,
        the manifest last. An ``output`` that already is such a folder stays one. Every command reads
        both kinds.
    window_hop : float, optional
        Seconds between the window blocks stored beside the library for subsequence search
        (:mod:`fmdistance.subsequence`; default 0.25; 0 or None: none).
    windows : iterable of float, optional
        Window lengths in seconds that ``find`` and ``segment`` use by default (1, 2, 4, 8); recorded in
        the settings (windows of any length are made from the blocks when read).
    time_base : {"seconds", "paper"}
        The profiles' filter (:func:`fmdistance.profile`): in seconds (the default; energies do not
        depend on the frame rate) or the paper's 5-frame filter. Recorded per entry; entries made with
        the other one are profiled again.

    Raises
    ------
    FMDistanceError
        For a bad value, naming its parameter (``fps=``, ``jobs=``, ...).

    Examples
    --------
    >>> import dataclasses
    >>> from fmdistance.library import IndexOptions
    >>> o = IndexOptions(fps=60, label_from="folder", windows=[4, 1, 2])
    >>> o.fps, o.windows, o.up_axis
    (60.0, (1.0, 2.0, 4.0), 'y')
    >>> dataclasses.replace(o, rebuild=True).rebuild
    True
    >>> IndexOptions(jobs=0)
    Traceback (most recent call last):
    ...
    fmdistance.errors.FMDistanceError: jobs must be a whole number >= 1, got 0
    """

    jobs: int | None = None
    labels: str | os.PathLike | Mapping[str, str] | None = None
    label_key_column: str | None = None
    label_column: str | None = None
    label_pattern: str | re.Pattern | None = None
    label_from: str | None = None
    fps: float | None = None
    fps_table: str | os.PathLike | Mapping[str, float] | None = None
    override_bvh_fps: bool = False
    skip_frames: int | None = None
    keep_leading_frames: bool = False
    up_axis: str = "y"
    retry_failed: bool = False
    rebuild: bool = False
    prune: bool = False
    wait: bool | float = True
    on_wait: Callable[[str], None] | None = None
    progress: bool | Callable[[Any], None] | None = False
    body_map: str | os.PathLike | None = None
    unmapped: str = "drop"
    dask_scheduler: str | None = None
    part_rows: int | None = None
    window_hop: float | None = _windows.DEFAULT_HOP
    windows: Iterable[float] | None = None
    time_base: str = DEFAULT_TIME_BASE

    def __post_init__(self) -> None:
        def whole(name: str, low: int, what: str = "") -> None:
            v = getattr(self, name)
            if v is not None and (isinstance(v, bool) or not isinstance(v, int) or v < low):
                raise FMDistanceError(f"{name} must be a whole number >= {low}{what}, got {v!r}")

        def keep(name: str, value: Any) -> None:
            object.__setattr__(self, name, value)  # the checked value (the class is frozen)

        whole("jobs", 1)
        whole("skip_frames", 0, " (or None: find bind-pose frames)")
        whole("part_rows", 1)
        keep("fps", check_fps(self.fps, "all files"))
        keep("up_axis", _check_up(self.up_axis))
        keep("window_hop", _windows.check_hop(self.window_hop))
        lengths = _windows.check_lengths(self.windows)
        keep("windows", tuple(lengths) if lengths is not None else None)
        keep("time_base", check_time_base(self.time_base))
        _options.label_regex(self.label_pattern, self.label_from)  # a bad pattern fails here, not mid-run
        if self.unmapped not in _UNMAPPED:
            raise FMDistanceError(f"unmapped must be one of {list(_UNMAPPED)}, got {self.unmapped!r}")
        if not (isinstance(self.wait, bool | int | float) and (isinstance(self.wait, bool) or self.wait >= 0)):
            raise FMDistanceError(f"wait must be True, False or seconds >= 0, got {self.wait!r}")
        if self.on_wait is not None and not callable(self.on_wait):
            raise FMDistanceError(f"on_wait must be a function of a message, or None, got {self.on_wait!r}")
        if not (self.progress is None or isinstance(self.progress, bool) or callable(self.progress)):
            raise FMDistanceError(f"progress must be True, False (or None) or a function, got {self.progress!r}")
        if self.dask_scheduler is not None and not isinstance(self.dask_scheduler, str):
            raise FMDistanceError(
                f"dask_scheduler must be an address (tcp://host:8786) or 'local', got {self.dask_scheduler!r}"
            )


_FIELDS = frozenset(f.name for f in fields(IndexOptions))


def with_overrides(options: IndexOptions | None, overrides: Mapping[str, Any], caller: str) -> IndexOptions:
    """``options`` (default: :class:`IndexOptions`) with ``overrides`` (keyword arguments of ``caller``) set."""
    unknown = sorted(set(overrides) - _FIELDS)
    if unknown:
        raise TypeError(f"{caller}() got an unexpected keyword argument {unknown[0]!r}")
    if options is None:
        return IndexOptions(**overrides)
    if not isinstance(options, IndexOptions):
        raise TypeError(f"{caller}(): options must be an IndexOptions, got {type(options).__name__}")
    return replace(options, **overrides) if overrides else options


@dataclass(frozen=True)
class RunOptions:
    """The options of a run made ready: :class:`IndexOptions` with its label and frame-rate tables read."""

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


def _settings(roots, o: IndexOptions, skip_frames: int | None) -> dict[str, Any]:
    def source(x):
        if x is None or isinstance(x, Mapping):
            return None if x is None else {str(k): v for k, v in x.items()}
        return absolute(x)

    pattern = o.label_pattern
    return {
        "roots": [absolute(r) for r in roots],
        "labels": source(o.labels),
        "label_key_column": o.label_key_column,
        "label_column": o.label_column,
        "label_pattern": pattern.pattern if isinstance(pattern, re.Pattern) else pattern,
        "label_from": o.label_from,
        "fps": o.fps,
        "fps_table": source(o.fps_table),
        "override_bvh_fps": bool(o.override_bvh_fps),
        "skip_frames": skip_frames,
        "up_axis": o.up_axis,
        "body_map": absolute(o.body_map) if o.body_map is not None else None,
        "unmapped": o.unmapped,
        "window_hop": o.window_hop,
        "windows": list(o.windows) if o.windows is not None else None,
        "time_base": o.time_base,
    }


def make_options(
    roots: list[str | os.PathLike], options: IndexOptions | None = None, /, **overrides: Any
) -> RunOptions:
    """The options of a run made ready: checked (:class:`IndexOptions`), label and frame-rate tables read.

    ``overrides`` are fields of :class:`IndexOptions`, set on ``options`` (or on the defaults).

    Raises
    ------
    FMDistanceError
        For a bad value, naming it; nothing has been read or written yet.
    """
    o = with_overrides(options, overrides, "make_options")
    skip_frames = o.skip_frames
    if skip_frames is None and o.keep_leading_frames:
        skip_frames = 0  # every frame kept: no bind-pose detection
    jobs = _cores() if o.jobs is None else o.jobs
    jobs_asked = None
    if jobs > max_jobs():
        jobs_asked, jobs = jobs, max_jobs()
    label_map: dict[str, str] = {}
    meta_map: dict[str, dict[str, str]] = {}
    if o.labels is not None:
        label_map = _options.read_labels(o.labels, key_column=o.label_key_column, label_column=o.label_column)
        if not isinstance(o.labels, Mapping):
            meta_map = _options.read_label_metadata(o.labels, key_column=o.label_key_column,
                                                    label_column=o.label_column)  # fmt: skip
    rx = _options.label_regex(o.label_pattern, o.label_from)
    fps_map = _options.read_fps_table(o.fps_table) if o.fps_table is not None else {}
    return RunOptions(
        jobs=jobs, label_map=label_map, label_rx=rx, fps=o.fps, fps_map=fps_map,
        override_bvh_fps=bool(o.override_bvh_fps), skip_frames=skip_frames, up_axis=o.up_axis,
        retry_failed=bool(o.retry_failed), rebuild=bool(o.rebuild), prune=bool(o.prune),
        settings=_settings(roots, o, skip_frames), body_map=o.body_map, unmapped=o.unmapped,
        window_hop=o.window_hop, meta_map=meta_map, jobs_asked=jobs_asked, time_base=o.time_base,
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
