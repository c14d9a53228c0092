"""AMC reader: frames for the bone layout of an ASF (or the standard CMU layout)."""

from __future__ import annotations

import os
import warnings
from functools import lru_cache
from pathlib import Path

import numpy as np

from .. import _core
from ..checks import check_motion
from ..errors import AssumedValueWarning, FMDistanceWarning
from ..motion import Motion, Skeleton
from . import _native, _open
from ._rate import DEFAULT_FPS, check_fps
from .asf import AsfSkeleton, read_asf
from .cmu import standard_skeleton

__all__ = ["read_amc", "find_asf", "amc_skeleton"]


def find_asf(amc_path: str | os.PathLike) -> Path | None:
    """The ASF that belongs to an AMC: ``SS.asf`` beside ``SS_TT.amc``, else the only ASF in the folder.

    Compressed ones (``SS.asf.gz``, ...) are found too, after an uncompressed one.
    """
    p = Path(amc_path)
    folder = p.parent
    name = p.name[: -len(p.suffix)] if _open.compression_of(p) else p.name
    subject = Path(name).stem.split("_")[0]
    for ext in ("", *_open.COMPRESSIONS):
        for cand in (folder / f"{subject}.asf{ext}", folder / f"{subject}.ASF{ext}"):
            if cand.is_file():
                return cand
    try:
        asfs = sorted(q for q in folder.iterdir() if _is_asf_name(q.name))
    except OSError:
        return None
    return asfs[0] if len(asfs) == 1 else None


def _is_asf_name(name: str) -> bool:
    low = name.lower()
    return any(low.endswith(".asf" + ext) for ext in ("", *_open.COMPRESSIONS) if ext != ".zip")


def amc_skeleton(amc_path, asf: str | os.PathLike | AsfSkeleton | None = None) -> tuple[AsfSkeleton, list[str]]:
    """The ASF skeleton for an AMC, and notes on how it was found."""
    notes: list[str] = []
    if isinstance(asf, AsfSkeleton):
        return asf, notes
    if asf is None:
        asf = find_asf(amc_path)
        if asf is None:
            notes.append("no ASF found beside the AMC: read with the standard CMU 31-bone layout")
            return standard_skeleton(), notes
    return _cached_asf(asf), notes


def _cached_asf(path) -> AsfSkeleton:
    """ASFs are shared by many takes: parse each once per (path, size, mtime)."""
    p = Path(path)
    try:
        st = p.stat()
    except OSError:
        return read_asf(p)
    return _read_asf_cached(str(p.resolve()), st.st_size, st.st_mtime_ns)


@lru_cache(maxsize=256)
def _read_asf_cached(path: str, size: int, mtime_ns: int) -> AsfSkeleton:
    return read_asf(path)


def angle_scale_unit(info: dict, skel: Skeleton, notes: list[str]) -> str:
    unit = skel.angle_unit
    if info["degrees"] is not None:
        amc_unit = "deg" if info["degrees"] else "rad"
        if amc_unit != unit:
            notes.append(f"the AMC says {amc_unit} but the ASF says {unit}: {amc_unit} used")
        unit = amc_unit
    return unit


def resolve_fps(fps: float | None, path) -> tuple[float, str, list[str]]:
    fps = check_fps(fps, path)
    if fps is None:
        return DEFAULT_FPS, "assumed", [f"AMC files carry no frame rate: {DEFAULT_FPS:g} fps assumed"]
    return fps, "argument", []


def read_amc(
    path: str | os.PathLike,
    fps: float | None = None,
    *,
    asf: str | os.PathLike | AsfSkeleton | None = None,
    skip_frames: int = 0,
) -> Motion:
    """Reads an AMC file into a :class:`~fmdistance.Motion`.

    Parameters
    ----------
    path : path-like
    fps : float, optional
        The capture rate. AMC files carry none; without it 120 fps is assumed
        and ``Motion.fps_source`` is ``"assumed"``.
    asf : path-like or AsfSkeleton, optional
        The skeleton. By default ``SS.asf`` beside ``SS_TT.amc``; without one
        the standard CMU layout is used, with a warning.
    skip_frames : int
        Frames to drop from the start.
    """
    if isinstance(path, bytes):
        path = os.fsdecode(path)
    skel_asf, notes = amc_skeleton(path, asf)
    with _open.source(path) as src:
        info, data = _native.call(path, _core.read_amc, src, list(skel_asf.layout))
    skel = skel_asf.skeleton
    unit = angle_scale_unit(info, skel, notes)
    if unit != skel.angle_unit:
        skel = Skeleton(skel.joints, skel.channels, unit, skel.length_unit, skel.length_scale, skel.root)
    rate, source, fps_notes = resolve_fps(fps, path)
    for n in notes:
        warnings.warn(f"{path}: {n}", AssumedValueWarning if "standard CMU" in n else FMDistanceWarning, stacklevel=2)
    m = Motion(
        channels=np.ascontiguousarray(data[skip_frames:]),
        skeleton=skel,
        fps=rate,
        fps_source=source,
        path=Path(path),
        format="amc",
        warnings=notes + fps_notes,
        skipped_frames=skip_frames,
    )
    m.warnings += check_motion(m)
    return m
