"""Reading an uploaded file at a bounded cost: in a worker process, with limits, a few at a time.

An upload is a file from anyone who can reach the server, so what reading it may cost is bounded:

* before it is read, the counts a BVH header declares (channels, frames) against the limits;
* it is read and profiled in a fresh worker process (``forkserver``: forked from a small process that
  has imported fmdistance once, so it starts in milliseconds) whose address space is capped, which is
  killed when it runs past the time limit, and which exits after the one file, so the memory it took
  goes back to the system;
* at most ``concurrent`` uploads are read at once; a request that finds them all busy for the whole
  time limit is told so (503).

Errors name the uploaded file as the user named it, never the server's temporary folder.
"""

from __future__ import annotations

import contextlib
import multiprocessing as mp
import os
import re
import threading
import warnings
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..errors import FMDistanceError

__all__ = ["UploadLimits", "UploadReader", "UploadBusy", "UploadFailed"]

_TMP_NAME = re.compile(r"(/[^\s'\"]*)?/fmdistance-upload-[^/\s'\"]*/?")


@dataclass(frozen=True, kw_only=True)
class UploadLimits:
    """What reading one uploaded file may cost.

    Attributes
    ----------
    max_channels : int
        Most channels (a BVH's ``CHANNELS`` summed; a captured rig has a few hundred).
    max_frames : int
        Most frames (two hours at 240 fps is 1.7 million).
    max_values : int
        Most frames x channels (the frames' memory is 8 bytes each).
    seconds : float
        Longest time reading and profiling one file may take.
    memory_bytes : int
        The most memory reading one upload may add to the worker process (its address-space limit
        beyond what it holds when it starts; the frames may take a third of it); 0: no limit.
    concurrent : int
        Uploads read at once.
    """

    max_channels: int = 20_000
    max_frames: int = 2_000_000
    max_values: int = 60_000_000
    seconds: float = 60.0
    memory_bytes: int = 3 << 30
    concurrent: int = 2


class UploadFailed(FMDistanceError):
    """The uploaded file cannot be read within the limits, or is not a motion file (the message says)."""


class UploadBusy(FMDistanceError):
    """Every upload slot stayed busy for the whole time limit."""


def scrub(text: str, tmp: str | os.PathLike | None = None) -> str:
    """A message with the server's temporary upload folder taken out of it."""
    if tmp is not None:
        for form in {str(tmp), os.path.realpath(tmp)}:
            text = text.replace(form + os.sep, "").replace(form, "")
    return _TMP_NAME.sub("", text)


_COUNT = re.compile(rb"\bCHANNELS[ \t]+(\d{1,12})")
_FRAMES = re.compile(rb"\bFrames:[ \t]*(\d{1,20})")


def check_declared(data: bytes, shown: str, limits: UploadLimits) -> None:
    """Refuses a BVH whose header declares more channels or frames than the limits, before it is read."""
    end = data.find(b"MOTION")
    head = data if end < 0 else data[:end]
    channels = sum(int(m.group(1)) for m in _COUNT.finditer(head))
    if channels > limits.max_channels:
        raise UploadFailed(f"{shown}: {channels:,} channels; this server reads uploads of at most "
                           f"{limits.max_channels:,}")  # fmt: skip
    m = _FRAMES.search(data, end if end >= 0 else 0, (end if end >= 0 else 0) + 4096)
    frames = int(m.group(1)) if m else 0
    if frames > limits.max_frames:
        raise UploadFailed(f"{shown}: {frames:,} frames; this server reads uploads of at most {limits.max_frames:,}")
    if channels and frames and channels * frames > limits.max_values:
        raise UploadFailed(f"{shown}: {frames:,} frames of {channels:,} channels; this server reads uploads of at "
                           f"most {limits.max_values:,} values")  # fmt: skip


def _work(conn, path: str, asf: str | None, fps: float | None, limits: UploadLimits) -> None:
    """The worker: reads and profiles one file, sends back ("ok", result) or ("error", message)."""
    try:
        # lazy: the worker's (preloaded by the forkserver); an import error goes back as the upload's error
        from ..errors import TooLargeError
        from ..io import read, set_max_array_bytes
        from ..profile import profile
        from ._poses import _motion_poses

        try:
            import resource  # lazy: POSIX only
        except ImportError:  # pragma: no cover - not POSIX: time and concurrency still bound it
            resource = None
        if limits.memory_bytes and resource is not None:
            try:
                with open("/proc/self/statm") as f:  # what the worker holds already (address space)
                    held = int(f.read().split()[0]) * os.sysconf("SC_PAGE_SIZE")
            except OSError:  # pragma: no cover - not Linux
                held = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024 * 4
            resource.setrlimit(resource.RLIMIT_AS, (held + limits.memory_bytes, held + limits.memory_bytes))
            set_max_array_bytes(min(limits.max_values * 8, limits.memory_bytes // 3))
        else:
            set_max_array_bytes(limits.max_values * 8)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            m = read(path, fps=fps, asf=asf)
            if m.n_channels > limits.max_channels or m.n_frames > limits.max_frames:
                raise UploadFailed(f"{Path(path).name}: {m.n_frames:,} frames of {m.n_channels:,} channels; this "
                                   f"server reads uploads of at most {limits.max_frames:,} frames and "
                                   f"{limits.max_channels:,} channels")  # fmt: skip
            p = profile(m)
        facts = {"n_frames": int(m.n_frames), "fps": float(m.fps), "fps_source": m.fps_source,
                 "duration": float(m.duration)}  # fmt: skip
        poses = _motion_poses(m, p.up_axis, p.skipped_frames)
        notes = [*p.warnings, *(str(c.message) for c in caught)]
        conn.send(("ok", (p, poses, facts, notes)))
    except TooLargeError:
        conn.send(("memory", ""))
    except FMDistanceError as e:
        conn.send(("error", str(e)))
    except MemoryError:
        conn.send(("memory", ""))
    except Exception as e:  # noqa: BLE001 - a bug, not bad input: said, never a traceback
        conn.send(("error", f"{Path(path).name}: cannot be read ({type(e).__name__}: {e})"))
    finally:
        conn.close()


class UploadReader:
    """Reads uploads in worker processes within :class:`UploadLimits` (see the module's notes)."""

    def __init__(self, limits: UploadLimits) -> None:
        self.limits = limits
        self._slots = threading.BoundedSemaphore(max(int(limits.concurrent), 1))
        self._ctx = None

    def _context(self):
        if self._ctx is None:
            method = "forkserver" if "forkserver" in mp.get_all_start_methods() else "spawn"
            ctx = mp.get_context(method)
            if method == "forkserver":
                ctx.set_forkserver_preload(["fmdistance.web._uploads", "fmdistance.web._service", "fmdistance.io",
                                            "fmdistance.profile"])  # fmt: skip
            self._ctx = ctx
        return self._ctx

    @contextlib.contextmanager
    def hold(self) -> Iterator[None]:
        """Takes one upload slot for the block (as a read does; UploadBusy when none frees in time)."""
        if not self._slots.acquire(timeout=self.limits.seconds):
            raise UploadBusy(f"the server is reading {self.limits.concurrent} other uploads: try again in a moment")
        try:
            yield
        finally:
            self._slots.release()

    def read(self, path: Path, asf: Path | None, fps: float | None, shown: str) -> dict[str, Any]:
        """``{"profile", "poses", "facts", "notes"}`` of one file; :class:`UploadFailed` or
        :class:`UploadBusy` (messages with the temporary folder taken out)."""
        lim = self.limits
        with self.hold():
            ctx = self._context()
            here, there = ctx.Pipe(duplex=False)
            proc = ctx.Process(target=_work, args=(there, str(path), str(asf) if asf else None, fps, lim),
                               daemon=True, name="fmdistance-upload")  # fmt: skip
            proc.start()
            there.close()
            try:
                got = here.recv() if here.poll(lim.seconds) else None
            except (EOFError, OSError):
                got = ("died", "")
            finally:
                if proc.is_alive() and got is None:
                    proc.kill()
                proc.join(5)
                if proc.is_alive():  # pragma: no cover - a worker that ignores SIGKILL
                    proc.kill()
                here.close()
        tmp = path.parent
        if got is None:
            raise UploadFailed(f"{shown}: reading it took longer than this server allows an upload "
                               f"({lim.seconds:g} s)")  # fmt: skip
        kind, payload = got
        if kind == "ok":
            p, poses, facts, notes = payload
            return {"profile": p, "poses": poses, "facts": facts, "notes": [scrub(n, tmp) for n in notes]}
        if kind in ("memory", "died"):
            mib = lim.memory_bytes / 2**20
            raise UploadFailed(f"{shown}: reading it needs more memory than this server gives one upload "
                               f"({mib:,.0f} MiB)" if lim.memory_bytes else f"{shown}: the reader stopped")  # fmt: skip
        raise UploadFailed(scrub(str(payload), tmp).replace(path.name, shown))

    def close(self) -> None:
        """Nothing to stop: every worker exits after its one file."""
