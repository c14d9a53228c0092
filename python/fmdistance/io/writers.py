"""Writers for BVH and ASF/AMC, so generated or edited motions become real files, and the
one atomic file write every module of fmdistance uses (:func:`atomic_write`).

An atomic write goes to a temporary file beside the target, named
``.NAME.PID.RANDOM.tmp`` (``PID``: the writing process), which is flushed and
fsynced, optionally checked, renamed over the target, and the folder fsynced:
a reader sees the old file or the new one, never a part, also after a crash or
power loss. A process killed while writing leaves its temporary file;
:func:`remove_stale_temporaries` removes those whose process is gone.
"""

from __future__ import annotations

import contextlib
import os
import re
import stat
import tempfile
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import IO

import numpy as np

from ..motion import Motion, Skeleton

__all__ = ["write_bvh", "write_amc", "atomic_write", "fsync_folder", "remove_stale_temporaries"]

#: A temporary file without a process id (written before ids were added) this old is stale.
_UNOWNED_STALE_S = 3600.0


def fsync_folder(folder: str | os.PathLike) -> None:
    """Flushes a folder's entries (a rename in it) to disk; a no-op where folders cannot be opened (Windows)."""
    with contextlib.suppress(OSError):
        fd = os.open(folder, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


@contextlib.contextmanager
def atomic_write(
    path: str | os.PathLike,
    mode: str = "w",
    *,
    newline: str | None = "\n",
    verify: Callable[[Path], None] | None = None,
) -> Iterator[IO]:
    """Opens a temporary file beside ``path``; on success renames it over ``path``.

    Parameters
    ----------
    path : path-like
        The target; its folder must exist. A symbolic link at ``path`` is
        replaced by the file, never written through.
    mode : {"w", "wb"}
        Text (UTF-8) or binary.
    newline : str, optional
        For text: how ``\\n`` is written (default: as is, on every platform).
    verify : callable, optional
        Called with the temporary file's path after it is written and synced,
        before the rename; an exception it raises leaves the target untouched.

    The file gets the target's permission bits, or ``0o644`` for a new file.
    Any exception (``KeyboardInterrupt`` included) removes the temporary file
    and leaves the target as it was.

    >>> import pathlib, tempfile
    >>> p = pathlib.Path(tempfile.mkdtemp()) / "a.txt"
    >>> with atomic_write(p) as f:
    ...     _ = f.write("hello")
    >>> p.read_text(), oct(p.stat().st_mode & 0o777), sorted(x.name for x in p.parent.iterdir())
    ('hello', '0o644', ['a.txt'])
    """
    if mode not in ("w", "wb"):
        raise ValueError(f"mode must be 'w' or 'wb', got {mode!r}")
    target = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.{os.getpid()}.", suffix=".tmp", dir=target.parent)
    try:
        # mkstemp makes the file private (0600): give it the target's mode, or the usual 0644
        try:
            mode_bits = stat.S_IMODE(os.stat(target).st_mode)
        except OSError:
            mode_bits = 0o644
        os.chmod(tmp, mode_bits)
        text = {} if "b" in mode else {"encoding": "utf-8", "newline": newline}
        with os.fdopen(fd, mode, **text) as f:
            yield f
            f.flush()
            os.fsync(f.fileno())
        if verify is not None:
            verify(Path(tmp))
        os.replace(tmp, target)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise
    fsync_folder(target.parent)


def _alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # exists, another user's
        return True
    except OSError:
        return True
    return True


def remove_stale_temporaries(path: str | os.PathLike) -> list[Path]:
    """Removes the temporary files that killed writes of ``path`` left, and returns them.

    A temporary file of ``path`` is ``.NAME.PID.RANDOM.tmp`` beside it; it is
    stale when process ``PID`` no longer runs (or, for a name without a process
    id, when it is over an hour old). Files of running writers are left alone.
    """
    target = Path(path)
    rx = re.compile(re.escape(f".{target.name}.") + r"(?:(\d+)\.)?[^/]*\.tmp$")
    removed: list[Path] = []
    try:
        names = os.listdir(target.parent)
    except OSError:
        return removed
    now = time.time()
    for name in names:
        m = rx.fullmatch(name)
        if m is None:
            continue
        p = target.parent / name
        try:
            st = os.lstat(p)
        except OSError:
            continue
        if not stat.S_ISREG(st.st_mode):
            continue
        pid = m.group(1)
        stale = not _alive(int(pid)) if pid is not None else now - st.st_mtime > _UNOWNED_STALE_S
        if stale:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(p)
                removed.append(p)
    return removed


def _children(skel: Skeleton) -> dict[int | None, list[int]]:
    kids: dict[int | None, list[int]] = {}
    for i, j in enumerate(skel.joints):
        kids.setdefault(j.parent, []).append(i)
    return kids


def _bvh_columns(skel: Skeleton, i: int) -> list[tuple[int, str]]:
    """(column, BVH channel name) of joint i: translations x, y, z, then rotations in composition order."""
    j = skel.joints[i]
    trans = {skel.channels[c].axis: c for c in j.columns if skel.channels[c].kind == "translation"}
    rot = {skel.channels[c].axis: c for c in j.columns if skel.channels[c].kind == "rotation"}
    out = [(trans[a], f"{a.upper()}position") for a in "xyz" if a in trans]
    out += [(rot[a.lower()], f"{a.upper()}rotation") for a in j.rotation_order]
    return out


def write_bvh(path: str | os.PathLike, motion: Motion, *, precision: int = 6) -> Path:
    """Writes a motion as BVH (angles in degrees); channel lengths other than angles and
    translations (ASF ``l``) are left out."""
    skel = motion.skeleton
    kids = _children(skel)
    order: list[int] = []
    lines: list[str] = ["HIERARCHY"]

    def emit(i: int, depth: int) -> None:
        j = skel.joints[i]
        pad = "\t" * depth
        lines.append(f"{pad}{'ROOT' if j.parent is None else 'JOINT'} {j.name}")
        lines.append(f"{pad}{{")
        lines.append(f"{pad}\tOFFSET " + " ".join(f"{v:.6f}" for v in j.offset))
        cols = _bvh_columns(skel, i)
        order.extend(c for c, _ in cols)
        lines.append(f"{pad}\tCHANNELS {len(cols)}" + "".join(f" {n}" for _, n in cols))
        for k in kids.get(i, []):
            emit(k, depth + 1)
        for e in j.end_sites:
            off = " ".join(f"{v:.6f}" for v in e)
            lines.extend([f"{pad}\tEnd Site", f"{pad}\t{{", f"{pad}\t\tOFFSET {off}", f"{pad}\t}}"])
        lines.append(f"{pad}}}")

    for r in kids.get(None, []):
        emit(r, 0)
    data = motion.channels[:, order]
    if skel.angle_unit == "rad":
        rot = np.array([skel.channels[c].kind == "rotation" for c in order])
        data = data.copy()
        data[:, rot] = np.degrees(data[:, rot])
    lines += ["MOTION", f"Frames: {motion.n_frames}", f"Frame Time: {1.0 / motion.fps:.10g}"]
    with atomic_write(path) as f:
        f.write("\n".join(lines) + "\n")
        np.savetxt(f, data, fmt=f"%.{precision}f", delimiter=" ")
    return Path(path)


_DOF = {"translation": "t", "rotation": "r", "length": "l"}


def write_amc(path: str | os.PathLike, motion: Motion, *, precision: int = 6) -> Path:
    """Writes a motion as AMC (one line per joint with channels, in the skeleton's column order)."""
    skel = motion.skeleton
    bones = [(j.name, list(j.columns)) for j in skel.joints if j.columns]
    fmt = f"%.{precision}f"
    with atomic_write(path) as f:
        f.write("# AMC written by fmdistance\n:FULLY-SPECIFIED\n")
        f.write(":DEGREES\n" if skel.angle_unit == "deg" else ":RADIANS\n")
        for i, row in enumerate(motion.channels, start=1):
            f.write(f"{i}\n")
            for name, cols in bones:
                f.write(name + " " + " ".join(fmt % v for v in row[cols]) + "\n")
    return Path(path)
