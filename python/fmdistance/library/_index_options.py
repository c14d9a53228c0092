"""The options of an indexing run, checked once, and the reading threads a machine can use."""

from __future__ import annotations

import json
import os
import re
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..errors import FMDistanceError
from ..io._rate import check_fps
from ..profile import DEFAULT_TIME_BASE, _check_up, check_time_base
from . import _options, _store, _windows
from ._index_files import _Want, _want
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
