"""An exclusive lock on a library file, so that two runs never write it at once.

The lock is ``.NAME.lock`` beside the library ``NAME``: an advisory ``flock``
held for the whole run (from reading the old library to renaming the new one
into place), with the holder's process id, host and start time written into
it so that a second run can say whom it waits for. The operating system drops
the lock when its holder exits, however it exits (``kill -9`` included), so a
lock is never left behind; the file itself stays, empty or with the last
holder's note, and means nothing by its presence.
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import os
import socket
import time
from collections.abc import Callable
from pathlib import Path

from ..errors import FMDistanceError

__all__ = ["LibraryLock", "LibraryBusyError", "lock_path"]

try:  # POSIX
    import fcntl
except ImportError:  # pragma: no cover - Windows: no advisory lock
    fcntl = None  # type: ignore[assignment]

#: Seconds between two tries while waiting for the lock.
_POLL_S = 0.1


class LibraryBusyError(FMDistanceError):
    """Another run holds the lock of the library (raised when not waiting)."""


def lock_path(library: str | os.PathLike) -> Path:
    """The lock file of a library: ``.NAME.lock`` in the same folder."""
    p = Path(library)
    return p.with_name(f".{p.name}.lock")


def _holder(fd: int) -> str:
    try:
        os.lseek(fd, 0, os.SEEK_SET)
        text = os.read(fd, 512).decode("utf-8", "replace").strip()
    except OSError:
        return ""
    return text


class LibraryLock:
    """Holds the exclusive lock of a library while in a ``with`` block.

    Parameters
    ----------
    library : path-like
        The library file (it need not exist yet).
    wait : bool or float
        ``True``: wait as long as it takes; ``False``: raise
        :class:`LibraryBusyError` at once when another run holds it; a number:
        wait at most that many seconds.
    on_wait : callable, optional
        Called once with a message (who holds the lock) when the lock is busy
        and the run waits.

    Examples
    --------
    >>> import pathlib, tempfile
    >>> lib = pathlib.Path(tempfile.mkdtemp()) / "lib.fmd"
    >>> with LibraryLock(lib):
    ...     try:
    ...         LibraryLock(lib, wait=False).acquire()
    ...     except LibraryBusyError as e:
    ...         print("busy")
    busy
    """

    def __init__(
        self,
        library: str | os.PathLike,
        *,
        wait: bool | float = True,
        on_wait: Callable[[str], None] | None = None,
    ) -> None:
        self.library = Path(library)
        self.path = lock_path(self.library)
        self.wait = wait
        self.on_wait = on_wait
        self._fd: int | None = None

    def acquire(self) -> LibraryLock:
        if fcntl is None:  # pragma: no cover
            return self
        flags = os.O_RDWR | os.O_CREAT | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_CLOEXEC", 0)
        try:
            fd = os.open(self.path, flags, 0o644)
        except OSError as e:
            raise FMDistanceError(f"cannot create the lock file {self.path}: {e.strerror or e}") from None
        try:
            deadline = None if self.wait is True or self.wait is False else time.monotonic() + float(self.wait)
            told = False
            while True:
                try:
                    fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                    break
                except BlockingIOError:
                    pass
                holder = _holder(fd) or "another process"
                if self.wait is False or (deadline is not None and time.monotonic() >= deadline):
                    raise LibraryBusyError(
                        f"{self.library} is being written by {holder}; nothing was done. "
                        "Wait for that run to end (or leave out --no-wait to wait for it)"
                    )
                if not told and self.on_wait is not None:
                    self.on_wait(f"waiting for {holder}, which is writing {self.library} ...")
                    told = True
                time.sleep(_POLL_S)
            note = (
                f"fmdistance pid {os.getpid()} on {socket.gethostname()}, since "
                f"{_dt.datetime.now().astimezone().isoformat(timespec='seconds')}\n"
            )
            os.ftruncate(fd, 0)
            os.pwrite(fd, note.encode(), 0)
        except BaseException:
            os.close(fd)
            raise
        self._fd = fd
        return self

    def release(self) -> None:
        fd, self._fd = self._fd, None
        if fd is None:
            return
        with contextlib.suppress(OSError):
            os.ftruncate(fd, 0)
        os.close(fd)  # closing drops the flock

    def __enter__(self) -> LibraryLock:
        return self.acquire()

    def __exit__(self, *exc) -> None:
        self.release()
