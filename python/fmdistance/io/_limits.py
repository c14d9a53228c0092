"""How much memory reading one file may take: the one limit every reader checks before it allocates.

A compressed file can expand to far more than it weighs (a 1.5 MB ``.bvh.xz`` of 10 GB of frames, an
``.npz`` whose ``poses.npy`` declares a 4 GB array). Readers that must hold a whole array check its
declared size (or the bytes decompressed so far) against :func:`max_array_bytes` before they ask for
the memory, and raise :class:`~fmdistance.errors.TooLargeError` naming the file; the Rust core's frame
buffers follow the same limit. Streaming paths (``profile``) hold no whole array and are not limited.

The limit is ``$FMDISTANCE_MAX_ARRAY_MB`` (MiB) when set, else :data:`DEFAULT_MAX_ARRAY_BYTES`; change
it with :func:`set_max_array_bytes` or, for a block of code, :func:`array_limit`. New readers (FBX,
glTF, ...) call :func:`check_array_bytes` (a declared shape), :func:`read_limited` (a stream they must
hold whole) or :func:`check_npy_member` (an ``.npy`` inside a zip) before allocating.
"""

from __future__ import annotations

import contextlib
import math
import os
from collections.abc import Iterator
from typing import IO

import numpy as np

from .. import _core
from ..errors import TooLargeError

__all__ = [
    "DEFAULT_MAX_ARRAY_BYTES", "array_limit", "check_array_bytes", "check_npy_member", "max_array_bytes",
    "read_limited", "set_max_array_bytes",
]  # fmt: skip

#: 4 GiB: a 100,000-frame take of 200 channels holds 160 MB of float64 frames.
DEFAULT_MAX_ARRAY_BYTES = 4 << 30
_ENV = "FMDISTANCE_MAX_ARRAY_MB"
_HOW = f"the limit is set by ${_ENV} (MiB) or fmdistance.io.set_max_array_bytes"


def _from_env() -> int:
    text = os.environ.get(_ENV, "").strip()
    try:
        return max(int(float(text) * 2**20), 8) if text else DEFAULT_MAX_ARRAY_BYTES
    except ValueError:
        return DEFAULT_MAX_ARRAY_BYTES


_limit = _from_env()


def _sync_core() -> None:
    setter = getattr(_core, "max_frame_bytes", None)
    if setter is not None:
        setter(_limit)


def max_array_bytes() -> int:
    """The most bytes one array read from a file may take."""
    return _limit


def set_max_array_bytes(n: int | None) -> int:
    """Sets the limit (bytes; None: back to ``$FMDISTANCE_MAX_ARRAY_MB`` or the default); returns the old one."""
    global _limit
    old = _limit
    _limit = _from_env() if n is None else max(int(n), 8)
    _sync_core()
    return old


@contextlib.contextmanager
def array_limit(n: int) -> Iterator[None]:
    """The limit set to ``n`` bytes for the block (tests build small bombs with a small limit)."""
    old = set_max_array_bytes(n)
    try:
        yield
    finally:
        set_max_array_bytes(old)


def _mib(n: float) -> str:
    return f"{n / 2**20:,.1f} MiB" if n < 2**30 else f"{n / 2**30:,.2f} GiB"


def check_array_bytes(what: str, shape, itemsize: int, path, limit: int | None = None) -> None:
    """Raises :class:`~fmdistance.errors.TooLargeError` when an array of ``shape`` is over the limit
    (``limit`` bytes when given, else :func:`max_array_bytes`)."""
    cap = _limit if limit is None else int(limit)
    try:
        n = math.prod(int(s) for s in shape) * int(itemsize)
    except (TypeError, ValueError):
        raise TooLargeError(f"{what} declares the shape {shape!r}, which is not an array shape", path=path) from None
    if n > cap:
        raise TooLargeError(
            f"{what} declares {tuple(int(s) for s in shape)} values ({_mib(n)}), more than the "
            f"{_mib(cap)} one array may take; {_HOW}",
            path=path,
        )


def read_limited(f: IO[bytes], path, what: str = "the decompressed file", limit: int | None = None) -> bytes:
    """All of a stream, refused (:class:`~fmdistance.errors.TooLargeError`) once it is over the limit
    (``limit`` bytes when given, else :func:`max_array_bytes`)."""
    cap = _limit if limit is None else int(limit)
    chunks, total = [], 0
    while True:
        b = f.read(min(1 << 20, cap + 1 - total))
        if not b:
            return b"".join(chunks)
        chunks.append(b)
        total += len(b)
        if total > cap:
            raise TooLargeError(f"{what} holds more than {_mib(cap)}; {_HOW}", path=path)


def check_npy_member(zf, key: str, path) -> None:
    """Checks the shape an ``.npy`` member of a zip (an ``.npz``) declares, before numpy allocates it."""
    name = key if key in zf.namelist() else f"{key}.npy"
    try:
        with zf.open(name) as m:
            version = np.lib.format.read_magic(m)
            header = np.lib.format.read_array_header_1_0 if version == (1, 0) else np.lib.format.read_array_header_2_0
            shape, _fortran, dtype = header(m)
    except Exception:  # noqa: BLE001 - a damaged or unusual member: numpy's own read says what is wrong
        return
    check_array_bytes(f"'{key}'", shape, dtype.itemsize, path)


_sync_core()
