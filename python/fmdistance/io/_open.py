"""Opening motion files, compressed or not: the one place that knows about compression.

A name ending in ``.gz``, ``.bz2``, ``.xz`` or ``.zip`` (a zip archive holding one
file) is read through the matching decompressor, streamed: the parsers read the
decompressed bytes as they come, with no copy on disk. The format is the one of the
name without the compression suffix (``walk.bvh.gz`` is a BVH), or of the zip's member.
"""

from __future__ import annotations

import bz2
import contextlib
import gzip
import io
import lzma
import os
import zipfile
import zlib
from collections.abc import Iterator
from pathlib import Path
from typing import IO

from ..errors import MotionFileError, MotionFileNotFoundError, UnsupportedFormatError
from ._files import open_regular
from ._limits import read_limited

__all__ = ["COMPRESSIONS", "compression_of", "inner_name", "open_binary", "source", "read_head", "read_bytes"]

#: Compression suffixes (case-insensitive) and the decompressor each means.
COMPRESSIONS: dict[str, str] = {".gz": "gzip", ".bz2": "bz2", ".xz": "xz", ".zip": "zip"}
#: Errors a decompressor raises for corrupt or truncated data.
DECOMPRESSION_ERRORS = (EOFError, gzip.BadGzipFile, lzma.LZMAError, zipfile.BadZipFile, zlib.error)


def _path(path: str | os.PathLike) -> Path:
    return Path(os.fsdecode(path) if isinstance(path, bytes) else path)


def compression_of(path: str | os.PathLike) -> str | None:
    """``"gzip"``, ``"bz2"``, ``"xz"``, ``"zip"`` from the name's last suffix, else None.

    >>> compression_of("walk.bvh.gz"), compression_of("walk.bvh"), compression_of("take.npz")
    ('gzip', None, None)
    """
    return COMPRESSIONS.get(_path(path).suffix.lower())


def _zip_member(zf: zipfile.ZipFile, path) -> zipfile.ZipInfo:
    members = [
        m
        for m in zf.infolist()
        if not m.is_dir() and not m.filename.startswith("__MACOSX/") and not Path(m.filename).name.startswith(".")
    ]
    if len(members) != 1:
        names = ", ".join(m.filename for m in members[:5]) + (", ..." if len(members) > 5 else "")
        raise UnsupportedFormatError(
            f"a zip archive of {len(members)} files ({names or 'none'}): fmdistance reads a .zip that holds one "
            "motion file (unpack it to index a folder)",
            path=path,
        )
    return members[0]


def _os_error(e: OSError, path) -> MotionFileError:
    if isinstance(e, FileNotFoundError):
        return MotionFileNotFoundError("no such file", path=path)
    if isinstance(e, IsADirectoryError):
        return MotionFileError("is a directory, not a motion file", path=path)
    if isinstance(e, PermissionError):
        return MotionFileError("permission denied", path=path)
    return MotionFileError(f"cannot be read: {e.strerror or e}", path=path)


def corrupt(e: BaseException, path, compression: str | None) -> MotionFileError:
    """The error for compressed data that cannot be decompressed."""
    what = f"{compression} data" if compression else "compressed data"
    return MotionFileError(f"{what} is corrupt or truncated ({type(e).__name__}: {e})", path=path)


def inner_name(path: str | os.PathLike) -> str:
    """The name of what is inside: ``walk.bvh`` for ``walk.bvh.gz``, a zip's one member."""
    p = _path(path)
    comp = compression_of(p)
    if comp is None:
        return p.name
    if comp == "zip":
        try:
            with zipfile.ZipFile(p) as zf:
                return Path(_zip_member(zf, path).filename).name
        except zipfile.BadZipFile as e:
            raise corrupt(e, path, comp) from None
        except OSError as e:
            raise _os_error(e, path) from None
    return p.name[: -len(p.suffix)]


class _Checked:
    """A decompressing stream whose read errors name the file: a corrupt or truncated
    archive raises :class:`~fmdistance.errors.MotionFileError` from ``read`` itself, which
    passes unchanged through the Rust parsers that call it."""

    def __init__(self, f: IO[bytes], path, compression: str) -> None:
        self._f, self._path, self._compression = f, path, compression

    def read(self, n: int = -1) -> bytes:
        try:
            return self._f.read(n)
        except DECOMPRESSION_ERRORS as e:
            raise corrupt(e, self._path, self._compression) from None
        except OSError as e:  # bz2 and lzma say "Invalid data stream" and the like as a plain OSError
            raise corrupt(e, self._path, self._compression) from None

    def readable(self) -> bool:
        return True


@contextlib.contextmanager
def open_binary(path: str | os.PathLike, compression: str | None = None) -> Iterator[IO[bytes]]:
    """The decompressed bytes of ``path`` as a binary file object (``compression`` from the name by default).

    Errors opening or decompressing come out as :class:`~fmdistance.errors.MotionFileError`
    naming the file.
    """
    p = _path(path)
    comp = compression if compression is not None else compression_of(p)
    try:
        with contextlib.ExitStack() as stack:
            raw = stack.enter_context(open_regular(p))  # a FIFO or device is refused, not waited on
            if comp is None:
                f = raw
            elif comp == "gzip":
                f = stack.enter_context(gzip.open(raw, "rb"))
            elif comp == "bz2":
                f = stack.enter_context(bz2.open(raw, "rb"))
            elif comp == "xz":
                f = stack.enter_context(lzma.open(raw, "rb"))
            elif comp == "zip":
                zf = stack.enter_context(zipfile.ZipFile(raw))
                f = stack.enter_context(zf.open(_zip_member(zf, path)))
            else:
                raise ValueError(f"unknown compression {comp!r}")
            yield f if comp is None else _Checked(f, path, comp)  # type: ignore[misc]
    except MotionFileError:
        raise
    except DECOMPRESSION_ERRORS as e:
        raise corrupt(e, path, comp) from None
    except OSError as e:
        # bz2 and lzma say "Invalid data stream" and the like as a plain OSError
        if comp is not None and not isinstance(e, FileNotFoundError | IsADirectoryError | PermissionError):
            raise corrupt(e, path, comp) from None
        raise _os_error(e, path) from None


@contextlib.contextmanager
def source(path: str | os.PathLike) -> Iterator[str | IO[bytes]]:
    """What the Rust parsers read: the path itself, or a decompressing stream for a compressed file."""
    if compression_of(path) is None:
        yield os.fspath(path)
        return
    with open_binary(path) as f:
        yield f


def read_head(path: str | os.PathLike, n: int = 256) -> bytes:
    """The first ``n`` decompressed bytes."""
    with open_binary(path) as f:
        return f.read(n)


def read_bytes(path: str | os.PathLike) -> bytes:
    """All decompressed bytes (for formats that need the whole file, such as ``.npz`` inside a ``.gz``),
    refused once over :func:`~fmdistance.io.max_array_bytes` (a compressed bomb)."""
    with open_binary(path) as f:
        return read_limited(f, path)


def seekable(path: str | os.PathLike) -> str | io.BytesIO:
    """The path of an uncompressed file, or the decompressed bytes in memory (for readers that seek)."""
    if compression_of(path) is None:
        return os.fspath(path)
    return io.BytesIO(read_bytes(path))
