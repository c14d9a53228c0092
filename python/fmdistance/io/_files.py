"""Opening input files safely: regular files only, and bounds on what a reader accepts.

A FIFO named ``x.bvh`` would block a reader forever, and ``/dev/zero`` would
feed it without end; :func:`open_regular` opens without blocking, checks that
the path is a regular file (after following links, as a user expects of a link
to a take) and only then reads. The same bounds hold in the Rust core
(``crates/fmcore/src/limits.rs``).
"""

from __future__ import annotations

import contextlib
import os
import stat
from typing import BinaryIO

from ..errors import MotionFileError, MotionFileNotFoundError, NotRegularFileError

__all__ = ["open_regular", "read_regular", "not_regular_reason", "NotRegularFileError", "MAX_NAME_CHARS", "MAX_VALUE"]

#: Longest joint, bone or skeleton name accepted (characters); real rigs use a few dozen.
MAX_NAME_CHARS = 1000
#: Largest magnitude of a value in a motion or skeleton file; beyond it energies could overflow.
MAX_VALUE = 1e15
#: Largest ASF file read (bytes); real ones are a few kilobytes.
MAX_ASF_BYTES = 64 << 20


def not_regular_reason(mode: int) -> str | None:
    """What a file of this ``st_mode`` is when it is not a regular file, else ``None``."""
    if stat.S_ISREG(mode):
        return None
    if stat.S_ISFIFO(mode):
        return "a FIFO (named pipe), not a regular file: reading it could wait forever"
    if stat.S_ISCHR(mode):
        return "a character device, not a regular file: reading it could never end"
    if stat.S_ISBLK(mode):
        return "a block device, not a regular file"
    if stat.S_ISSOCK(mode):
        return "a socket, not a regular file"
    if stat.S_ISDIR(mode):
        return "a folder, not a motion file"
    return "not a regular file"


def open_regular(path: str | os.PathLike) -> BinaryIO:
    """Opens ``path`` for reading in binary if it is a regular file (links followed).

    Raises
    ------
    MotionFileNotFoundError, NotRegularFileError, MotionFileError
        With the path: missing, not a regular file, or not readable.
    """
    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0) | getattr(os, "O_BINARY", 0)
    try:
        fd = os.open(path, flags)  # O_NONBLOCK: opening a FIFO without a writer does not wait
    except FileNotFoundError:
        raise MotionFileNotFoundError("no such file", path=path) from None
    except IsADirectoryError:
        raise NotRegularFileError("a folder, not a motion file", path=path) from None
    except OSError as e:
        raise MotionFileError(f"cannot be read: {e.strerror or e}", path=path) from None
    try:
        reason = not_regular_reason(os.fstat(fd).st_mode)
        if reason is not None:
            raise NotRegularFileError(reason, path=path)
        with contextlib.suppress(ImportError, OSError):
            import fcntl  # lazy: POSIX only

            fcntl.fcntl(fd, fcntl.F_SETFL, fcntl.fcntl(fd, fcntl.F_GETFL) & ~os.O_NONBLOCK)
        return os.fdopen(fd, "rb")
    except BaseException:
        os.close(fd)
        raise


def read_regular(path: str | os.PathLike, limit: int) -> bytes:
    """The bytes of a regular file of at most ``limit`` bytes (else :class:`MotionFileError`)."""
    with open_regular(path) as f:
        try:
            data = f.read(limit + 1)
        except OSError as e:
            raise MotionFileError(f"cannot be read: {e.strerror or e}", path=path) from None
    if len(data) > limit:
        raise MotionFileError(f"larger than {limit >> 20} MB: not a file of this kind", path=path)
    return data
