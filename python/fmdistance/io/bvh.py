"""BVH reader: any channel order per joint, 0 to 6 channels, End Sites, CRLF."""

from __future__ import annotations

import contextlib
import gc
import os
import warnings
from collections import OrderedDict
from pathlib import Path
from typing import Any

import numpy as np

from .. import _core
from ..checks import check_motion
from ..errors import FMDistanceWarning
from ..motion import Channel, Joint, Motion, Skeleton
from . import _native, _open
from ._rate import check_fps, check_frame_time, fps_from_frame_time

__all__ = ["read_bvh", "bvh_skeleton"]

_KIND = {"position": "translation", "rotation": "rotation"}


def skeleton_from_header(header: dict[str, Any]) -> Skeleton:
    joints: list[Joint] = []
    channels: list[Channel] = []
    for j in header["joints"]:
        cols = []
        order = ""
        for ch in j["channels"]:
            axis = ch[0].lower()
            kind = _KIND[ch[1:].lower()]
            cols.append(len(channels))
            channels.append(Channel(j["name"], kind, axis))
            if kind == "rotation":
                order += axis.upper()
        joints.append(
            Joint(
                name=j["name"],
                parent=j["parent"],
                offset=tuple(j["offset"]),
                columns=tuple(cols),
                rotation_order=order,
                end_sites=tuple(tuple(e) for e in j["end_sites"]),
            )
        )
    return Skeleton(joints=tuple(joints), channels=tuple(channels), angle_unit="deg")


@contextlib.contextmanager
def _gc_paused():
    """No cyclic garbage collection while a header's many small objects are made (none of them cyclic):
    collections triggered by the allocations would make wide skeletons cost more than linear time."""
    was = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was:
            gc.enable()


_SKELETONS: OrderedDict[tuple[int, int], Skeleton] = OrderedDict()
_CACHE_SIZE = 256


def _cached_skeleton(header: dict[str, Any]) -> Skeleton | None:
    key = (header["fingerprint"], header.get("n_joints", len(header.get("joints", ()))))
    skel = _SKELETONS.get(key)
    if skel is None and "joints" in header:
        with _gc_paused():
            skel = skeleton_from_header(header)
        _SKELETONS[key] = skel
        if len(_SKELETONS) > _CACHE_SIZE:
            _SKELETONS.popitem(last=False)
    return skel


def bvh_skeleton(path: str | os.PathLike) -> tuple[Skeleton, dict[str, Any]]:
    """Reads only the header: the skeleton and the raw header fields."""
    path = os.fsdecode(path) if isinstance(path, bytes) else path
    with _open.source(path) as src, _gc_paused():
        header = _native.call(path, _core.bvh_header, src)
    return _cached_skeleton(header), header


def profile_bvh_file(
    path: str | os.PathLike,
    fps: float | None,
    *,
    skip_frames: int = 0,
    curves: bool = False,
    hop: int = 0,
    heading: tuple | None = None,
    resolve=None,
    time_base: str = "seconds",
):
    """Profiles a BVH in one streaming pass: (skeleton, core result, fps, fps source, notes, data warnings).

    Takes of one skeleton share a :class:`Skeleton` object (cached by a fingerprint of the header).
    """
    fps = check_fps(fps, path)
    with _open.source(path) as src:
        header, info, res, rate = _native.call(
            path, _core.profile_bvh_file, src, fps, skip_frames, curves, hop, heading, resolve, time_base
        )
    return profiled_bvh(path, fps, header, info, res, rate)


def profiled_bvh(path, fps: float | None, header: dict, info: dict, res: dict, rate: float):
    """:func:`profile_bvh_file`'s answer from what the core returned (also for a batch of files)."""
    skel = _cached_skeleton(header)
    if skel is None:  # a skeleton not seen before: read its header once more, in full
        skel, _ = bvh_skeleton(path)
    rate2, source, notes = frame_rate(header, fps, path)
    if rate2 != rate:
        raise AssertionError(f"frame rate {rate2} != {rate} for {path}")
    res["frame_time_text"] = header["frame_time_text"]  # for the rate check's message
    return skel, res, rate, source, notes, list(info["warnings"])


def frame_rate(header: dict[str, Any], fps: float | None, path) -> tuple[float, str, list[str]]:
    notes: list[str] = []
    if fps is None:
        check_frame_time(header, path)  # the file's own rate is used: a sane one, or an error naming its line
    file_fps, snapped = fps_from_frame_time(header["frame_time"])
    if snapped:
        notes.append(
            f"Frame Time {header['frame_time_text']} read as exactly {file_fps:g} fps"
        )
    fps = check_fps(fps, path)
    if fps is None:
        return file_fps, "file", notes
    if abs(fps - file_fps) > 1e-6 * fps:
        notes.append(f"fps {fps:g} given overrides the file's {file_fps:g}")
    return fps, "argument", notes


def read_bvh(path: str | os.PathLike, fps: float | None = None, *, skip_frames: int = 0) -> Motion:
    """Reads a BVH file into a :class:`~fmdistance.Motion`.

    Parameters
    ----------
    path : path-like
    fps : float, optional
        Overrides the file's ``Frame Time`` (``fps_source`` is then ``"argument"``).
        A rate outside 10-1,000 fps, sparse keyframes and held frames are noted in
        ``Motion.warnings`` (see :mod:`fmdistance.checks`).
    skip_frames : int
        Frames to drop from the start (for example 1 for a leading T-pose).
    """
    path = os.fsdecode(path) if isinstance(path, bytes) else path
    with _open.source(path) as src, _gc_paused():
        header, data, info = _native.call(path, _core.read_bvh, src)
    skeleton = _cached_skeleton(header)
    rate, source, notes = frame_rate(header, fps, path)
    notes = list(info["warnings"]) + notes
    for n in info["warnings"]:
        warnings.warn(f"{path}: {n}", FMDistanceWarning, stacklevel=2)
    m = Motion(
        channels=np.ascontiguousarray(data[skip_frames:]),
        skeleton=skeleton,
        fps=rate,
        fps_source=source,
        path=Path(path),
        format="bvh",
        frame_time_raw=header["frame_time_text"],
        warnings=notes,
        skipped_frames=skip_frames,
    )
    m.warnings += check_motion(m)
    return m
