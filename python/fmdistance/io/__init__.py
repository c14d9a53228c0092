"""Readers (and writers) of motion files. All format knowledge lives here."""

from __future__ import annotations

import os
from pathlib import Path

from ..errors import MotionFileError, UnsupportedFormatError
from ..motion import Motion
from ._files import open_regular
from .amc import read_amc
from .asf import AsfSkeleton, read_asf
from .bvh import read_bvh

__all__ = ["read", "read_bvh", "read_amc", "read_asf", "detect_format", "AsfSkeleton"]

FORMATS = ("bvh", "amc")


def detect_format(path: str | os.PathLike) -> str:
    """``"bvh"`` or ``"amc"`` from the extension, else from the first bytes."""
    p = Path(os.fsdecode(path) if isinstance(path, bytes) else path)
    ext = p.suffix.lower().lstrip(".")
    if ext in FORMATS:
        return ext
    if ext == "asf":
        raise UnsupportedFormatError("an ASF is a skeleton, not a motion: read its AMC files", path=path)
    with open_regular(p) as f:  # a FIFO or device is refused, not waited on
        try:
            head = f.read(256).lstrip(b"\xef\xbb\xbf \t\r\n")
        except OSError as e:
            raise MotionFileError(f"cannot be read: {e.strerror or e}", path=path) from None
    if head[:9].upper() == b"HIERARCHY":
        return "bvh"
    if head[:1] in (b"#", b":") or head[:1].isdigit():
        return "amc"
    raise UnsupportedFormatError("not a BVH or AMC file (expected .bvh or .amc)", path=path)


def read(
    path: str | os.PathLike,
    fps: float | None = None,
    *,
    asf: str | os.PathLike | AsfSkeleton | None = None,
    skip_frames: int = 0,
    format: str | None = None,
) -> Motion:
    """Reads a BVH or AMC file into a :class:`~fmdistance.Motion`.

    Parameters
    ----------
    path : path-like
        A ``.bvh`` or ``.amc`` file.
    fps : float, optional
        Frame rate; overrides a BVH's ``Frame Time``. AMC files carry none:
        without it 120 fps is assumed and ``fps_source`` says ``"assumed"``.
        A rate outside 10-1,000 fps, sparse keyframes and held frames are
        noted in ``Motion.warnings`` (see :mod:`fmdistance.checks`).
    asf : path-like or AsfSkeleton, optional
        The skeleton of an AMC (default: ``SS.asf`` beside ``SS_TT.amc``).
    skip_frames : int
        Frames to drop from the start, such as a leading T-pose.
    format : {"bvh", "amc"}, optional
        Overrides detection from the extension.

    Examples
    --------
    >>> import tempfile, pathlib, fmdistance
    >>> from fmdistance.datasets import synthetic
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> path = synthetic.write_demo_take(d / "walk.bvh", "walk", seed=0)
    >>> m = fmdistance.read(path)
    >>> m.fps, m.fps_source, m.n_channels
    (120.0, 'file', 62)
    """
    if isinstance(path, bytes):  # a bytes path (os.fsencode): the str form, undecodable bytes escaped
        path = os.fsdecode(path)
    if isinstance(asf, bytes):
        asf = os.fsdecode(asf)
    fmt = (format or detect_format(path)).lower()
    if not isinstance(skip_frames, int) or skip_frames < 0:
        raise MotionFileError(f"skip_frames must be a whole number >= 0, got {skip_frames!r}", path=path)
    if fmt == "bvh":
        return read_bvh(path, fps, skip_frames=skip_frames)
    if fmt == "amc":
        return read_amc(path, fps, asf=asf, skip_frames=skip_frames)
    raise UnsupportedFormatError(f"unknown format {format!r} (expected one of {', '.join(FORMATS)})", path=path)
