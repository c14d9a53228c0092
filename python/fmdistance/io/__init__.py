"""Readers (and writers) of motion files. All format knowledge lives here."""

from __future__ import annotations

import os
from pathlib import Path

from ..errors import MotionFileError, UnsupportedFormatError
from ..motion import Motion
from . import _formats, _open
from ._limits import array_limit, max_array_bytes, set_max_array_bytes
from .amc import read_amc
from .asf import AsfSkeleton, read_asf
from .bvh import read_bvh
from .c3d import read_c3d
from .fbx import read_fbx, split_take
from .gltf import read_gltf
from .npz import read_npz

__all__ = [
    "read", "read_bvh", "read_amc", "read_asf", "read_npz", "read_c3d", "read_fbx", "read_gltf", "detect_format",
    "AsfSkeleton", "max_array_bytes", "set_max_array_bytes", "array_limit",
]  # fmt: skip

#: The formats' names (see :mod:`fmdistance.io._formats`, the registry).
FORMATS = _formats.names()
_MAGIC = ((b"\x1f\x8b", "gzip"), (b"BZh", "bz2"), (b"\xfd7zXZ\x00", "xz"))


def _sniff(head: bytes, path) -> str | None:
    """A format from a file's first (decompressed) bytes."""
    f = _formats.sniff(head)
    return f.name if f is not None else None


def detect_format(path: str | os.PathLike) -> str:
    """``"bvh"``, ``"amc"``, ``"npz"``, ``"c3d"``, ``"fbx"`` or ``"gltf"`` from the extension (that of the
    name without a ``.gz``/``.bz2``/``.xz`` suffix, or of a ``.zip``'s one member), else from the first
    bytes. A take of a file of several (``walk.fbx#Run``) is of its file's format."""
    p = Path(os.fsdecode(path) if isinstance(path, bytes) else path)

    base, take = split_take(p)
    if take is not None:
        p = Path(base)
    name = _open.inner_name(p)
    fmt = _formats.by_extension(Path(name).suffix)
    if fmt is not None:
        return fmt.name
    ext = Path(name).suffix.lower().lstrip(".")
    if ext == "asf":
        raise UnsupportedFormatError("an ASF is a skeleton, not a motion: read its AMC files", path=path)
    head = _open.read_head(p, 512)
    fmt = _sniff(head, path)
    if fmt is None:
        packed = next((c for magic, c in _MAGIC if head.startswith(magic)), None)
        hint = f"; it looks {packed}-compressed: name it with its suffix (such as .bvh.gz)" if packed else ""
        raise UnsupportedFormatError(
            f"not a motion file fmdistance reads (expected {', '.join(_formats.extensions())}, "
            "optionally .gz/.bz2/.xz/.zip)" + hint,
            path=path,
        )
    return fmt


def read(
    path: str | os.PathLike,
    fps: float | None = None,
    *,
    asf: str | os.PathLike | AsfSkeleton | None = None,
    skip_frames: int = 0,
    format: str | None = None,
) -> Motion:
    """Reads a motion file into a :class:`~fmdistance.Motion`.

    Parameters
    ----------
    path : path-like
        A ``.bvh``, ``.amc``, AMASS/SMPL ``.npz`` (:mod:`fmdistance.io.npz`), ``.c3d``
        (:mod:`fmdistance.io.c3d`, needs ``fmdistance[c3d]``), ``.fbx`` (:mod:`fmdistance.io.fbx`,
        needs ``fmdistance[fbx]``) or glTF ``.glb``/``.gltf`` (:mod:`fmdistance.io.gltf`) file (one take
        of several as ``file.fbx#take``), optionally compressed
        (``.gz``, ``.bz2``, ``.xz``, or a ``.zip`` of one file): read transparently, and
        :attr:`Motion.compression` says which.
    fps : float, optional
        Frame rate; overrides the file's (BVH ``Frame Time``, ``mocap_framerate``, C3D
        ``POINT:RATE``). AMC files carry none: without it 120 fps is assumed and
        ``fps_source`` says ``"assumed"``; an ``.npz`` without a rate needs it.
        A rate outside 10-1,000 fps, sparse keyframes and held frames are
        noted in ``Motion.warnings`` (see :mod:`fmdistance.checks`).
    asf : path-like or AsfSkeleton, optional
        The skeleton of an AMC (default: ``SS.asf`` beside ``SS_TT.amc``).
    skip_frames : int
        Frames to drop from the start, such as a leading T-pose.
    format : {"bvh", "amc", "npz", "c3d", "fbx", "gltf"}, optional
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
    f = _formats.by_name(fmt)  # the registry: each format's reader and what it takes
    if f is not None:
        m = f.read(path, fps, skip_frames=skip_frames, **({"asf": asf} if f.skeleton_file else {}))

        m.compression = _open.compression_of(split_take(path)[0])
        return m
    raise UnsupportedFormatError(f"unknown format {format!r} (expected one of {', '.join(FORMATS)})", path=path)
