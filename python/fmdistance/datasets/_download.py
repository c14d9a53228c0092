"""Downloading CMU Graphics Lab trials (ASF + AMC) resumably, with checksums: the mirror (manifest,
report, the retry loop and :func:`download_cmu`); its HTTP client is :mod:`._http`, the catalogue of
trials :mod:`._catalog`.

The CMU server lays its files out as ``subjects/SS/SS.asf`` (one skeleton per
subject) and ``subjects/SS/SS_TT.amc`` (one motion per trial); the same layout
``SS/SS.asf``, ``SS/SS_TT.amc`` is kept under the destination folder, so the
indexer finds each AMC's ASF beside it.

How a download stays consistent:

* A file is written to ``NAME.part`` and renamed to ``NAME`` only when it is
  complete (its length is what the server said), so no half file ever sits
  under its final name. An interrupted transfer (the connection dropped, the
  program stopped) leaves the ``.part``; the next attempt or run asks for the
  rest with an HTTP ``Range`` request (with ``If-Range`` where the server gave
  an ``ETag`` or ``Last-Modified``, so a file changed meanwhile is fetched
  whole). A server that ignores ``Range`` (answers ``200``, not ``206``) sends
  the whole file again, which replaces the ``.part``.
* ``MANIFEST.csv`` in the destination records every complete file: ``path``
  (relative, ``/`` separators), ``bytes``, ``sha256`` and the ``url`` it came
  from; ``checksums.sha256`` holds the same hashes in ``sha256sum -c`` form.
  Both are rewritten atomically after each file. CMU publishes no checksums:
  the hash is of the bytes received, and guards the local copy from then on.
* A rerun skips files whose size and SHA-256 match the manifest, and fetches
  again files that are missing, not in the manifest, or corrupted.
* Nothing waits or grows without end: a server that answers no headers within
  ``timeout`` seconds, or sends the body slower than ``min_rate`` bytes per
  second over any ``timeout`` seconds, is cut (and resumed like any
  interrupted transfer); a file larger than a CMU file can be (an ASF over
  1 MB, an AMC over 64 MB) is refused, announced or not, and its part removed;
  a full disk stops the run with a clear error and removes the partial file.
* Nothing is written outside ``dest``: a symbolic link (or a hard-linked
  ``.part``) anywhere under it is never written through; that file fails with
  the reason. Compressed answers (``Content-Encoding``) are refused, since they
  can be neither resumed nor checked byte for byte, and a redirect to anything
  but http(s) is reported as such.
* ``frame_rates.csv`` (``trial,fps`` from CMU's index) and ``labels.csv``
  (``trial,label,category_code`` for trials among the paper's 226) are written
  for the complete AMC files, so that
  ``fmdistance index DEST -o DEST/cmu.fmd --labels DEST/labels.csv --fps-table DEST/frame_rates.csv``
  works.

The data was obtained from mocap.cs.cmu.edu; the database was created with
funding from NSF EIA-0196217. The paper's 226 trials and 12 categories
(``paper226()``) are a reconstruction from CMU's own trial descriptions, with a
``confidence`` column saying how sure each assignment is.
"""

from __future__ import annotations

import contextlib
import os
import stat
import tempfile
import time
import urllib.error
import urllib.parse
import urllib.request
from collections.abc import Callable, Iterable
from pathlib import Path

from .._progress import progress_bar
from ..errors import FMDistanceError, show_path

# the catalogue (_catalog) and the HTTP client (_http) were parts of this module: their names stay here
from ._catalog import (
    _TRIAL_RE,  # noqa: F401
    _index_map,  # noqa: F401
    _paper_map,  # noqa: F401
    _sort_key,
    cmu_index,
    normalize_trial,
    paper226,
    paper226_labels,
    trials_for,
)
from ._http import (
    DEFAULT_MIRROR,
    MAX_BYTES,  # noqa: F401
    MIN_RATE,
    MirrorUnreachable,
    _check_mirror,
    _discard,
    _DiskFull,
    _fetch_once,
    _Incomplete,
    _is_plain_file,
    _looks_like_html,
    _no_link,
    _NotFound,
    _opener,
    _Refused,
    _Restart,
    _safe_folder,
    _Unreachable,
)
from ._manifest import (  # noqa: F401
    CHECKSUMS_NAME,
    FRAME_RATES_NAME,
    LABELS_NAME,
    MANIFEST_COLUMNS,
    MANIFEST_NAME,
    DownloadReport,
    _atomic_text,
    _read_manifest,
    _save_manifest,
    _sha256,
    _write_manifest,
    _write_tables,
)

__all__ = [
    "DEFAULT_MIRROR",
    "DownloadReport",
    "paper226",
    "paper226_labels",
    "cmu_index",
    "trials_for",
    "normalize_trial",
    "download_cmu",
    "MirrorUnreachable",
]


#: Seconds before the first retry of a failed request; doubled for each further one (at most 8 s).
_BACKOFF_S = 0.5
#: Requests for one file at most, however many of them made progress.
_MAX_REQUESTS_PER_FILE = 64


def _prepare_dest(dest: str | os.PathLike) -> Path:
    d = Path(dest).expanduser()
    if d.exists() and not d.is_dir():
        raise FMDistanceError(f"destination {show_path(d)} exists and is not a folder")
    try:
        d.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(prefix=".fmdistance-write-test.", dir=d)
        os.close(fd)
        os.unlink(probe)
    except OSError as e:
        raise FMDistanceError(f"destination {show_path(d)} is not writable: {e.strerror or e}") from None
    return d.resolve()


def _lock(dest: Path):
    """An open lock file held for the run, so that two downloads into one folder do not share ``.part`` files."""
    path = dest / ".fmdistance-download.lock"
    try:  # never through a link planted under that name
        fd = os.open(path, os.O_RDWR | os.O_CREAT | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_CLOEXEC", 0), 0o644)
    except OSError as e:
        raise FMDistanceError(f"cannot create the lock file {show_path(path)}: {e.strerror or e}") from None
    f = os.fdopen(fd, "a+b")  # held open until the run ends
    try:
        import fcntl  # lazy: POSIX only
    except ImportError:  # pragma: no cover - not POSIX: no lock
        return f
    try:
        fcntl.flock(f.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        f.close()
        raise FMDistanceError(f"another download into {show_path(dest)} is running; wait for it to end") from None
    return f


def _plan(trials: list[str], base: str) -> list[tuple[str, str]]:
    """(relative path, URL) of every file: each subject's ASF, then its trials' AMC files."""
    files: list[tuple[str, str]] = []
    seen: set[str] = set()
    for t in trials:
        subject = t.split("_")[0]
        if subject not in seen:
            seen.add(subject)
            files.append((f"{subject}/{subject}.asf", f"{base}/{subject}/{subject}.asf"))
        files.append((f"{subject}/{t}.amc", f"{base}/{subject}/{t}.amc"))
    return files


def _n_requests(n: int) -> str:
    return f"{n} request" if n == 1 else f"{n} requests"


def _fetch(
    opener: urllib.request.OpenerDirector,
    url: str,
    final: Path,
    *,
    dest: Path,
    retries: int,
    timeout: float,
    min_rate: float,
    on_bytes: Callable[[int], None],
) -> tuple[str, int, bool, int]:
    """Fetches ``url`` to ``final`` via ``final.part``: returns (sha256, size, resumed, bytes received).

    A request that moves the ``.part`` beyond anything it held before does not
    count against ``retries``; one that does not (an error, a cut without
    progress, a transfer cut for being too slow) does, with a growing pause
    before the next.
    """
    part = final.with_name(final.name + ".part")
    meta = final.with_name(final.name + ".part.json")
    _no_link(final, dest)
    failures, requests, received, resumed_any, restarted = 0, 0, 0, False, False
    best = part.stat().st_size if _is_plain_file(part) else 0
    while True:
        requests += 1
        try:
            resumed, got = _fetch_once(
                opener, url, part, meta, dest=dest, timeout=timeout, min_rate=min_rate, on_bytes=on_bytes
            )
            received += got
            resumed_any |= resumed
            break
        except _Restart as e:
            if restarted:
                raise _Incomplete(f"{e} (after {_n_requests(requests)})") from None
            restarted = True
            best = 0
        except _Incomplete as e:
            received += e.received
            size = part.stat().st_size if _is_plain_file(part) else 0
            progressed = size > best and not e.slow
            best = max(best, size)
            if not progressed:
                failures += 1
            if failures > retries or requests >= _MAX_REQUESTS_PER_FILE:
                kept = f"; {size} bytes kept in {part.name}, a rerun resumes" if size else ""
                raise _Incomplete(f"{e} (after {_n_requests(requests)}){kept}") from None
            if not progressed:
                time.sleep(min(_BACKOFF_S * 2 ** (failures - 1), 8.0))
        except _Unreachable as e:
            failures += 1
            if failures > retries or requests >= _MAX_REQUESTS_PER_FILE:
                raise _Unreachable(f"{e} (after {_n_requests(requests)})") from None
            time.sleep(min(_BACKOFF_S * 2 ** (failures - 1), 8.0))
        except _DiskFull:
            _discard(part, meta)  # the partial file is removed: a full disk must not keep it
            raise
    if part.stat().st_size == 0:
        _discard(part, meta)
        raise _NotFound(f"the server sent an empty file: {url}")
    if _looks_like_html(part):
        _discard(part, meta)
        raise _NotFound(f"the server sent a web page, not a motion file: {url}")
    sha = _sha256(part)
    size = part.stat().st_size
    _no_link(final, dest)
    os.replace(part, final)  # a rename: never through a link
    _discard(meta)
    return sha, size, resumed_any, received


def _local_state(final: Path, entry: dict[str, str] | None) -> str:
    """``"ok"`` (matches the manifest), ``"corrupt"`` (differs), ``"unknown"`` (not in it) or ``"missing"``.

    Only a plain file counts (``lstat``): a link or a FIFO under that name is not followed or read."""
    try:
        st = os.lstat(final)
    except OSError:
        return "missing"
    if stat.S_ISLNK(st.st_mode) or not stat.S_ISREG(st.st_mode):
        return "foreign"
    if entry is None:
        return "unknown"
    try:
        if st.st_size != int(entry["bytes"]) or _sha256(final) != entry["sha256"]:
            return "corrupt"
    except OSError:
        return "corrupt"
    return "ok"


class _Bar:
    """A rich progress bar on standard error (files done, megabytes received), or nothing."""

    def __init__(self, enabled: bool, total: int) -> None:
        self.progress = None
        self.received = 0
        if enabled:
            self.progress = progress_bar("{task.description:<16}", "{task.fields[mb]:.1f} MB")
            self.task = self.progress.add_task("CMU", total=total, mb=0.0)
            self.progress.start()

    def bytes(self, n: int) -> None:
        self.received += n
        if self.progress is not None:
            self.progress.update(self.task, mb=self.received / 1e6)

    def advance(self, name: str) -> None:
        if self.progress is not None:
            self.progress.update(self.task, advance=1, description=name)

    def close(self) -> None:
        if self.progress is not None:
            self.progress.stop()


def download_cmu(
    trials: str | os.PathLike | Iterable[str],
    dest: str | os.PathLike,
    *,
    mirror: str = DEFAULT_MIRROR,
    progress: bool = False,
    retries: int = 3,
    timeout: float = 30,
    min_rate: float = MIN_RATE,
) -> DownloadReport:
    """Downloads CMU trials (each subject's ASF and each trial's AMC) into ``dest``.

    Parameters
    ----------
    trials : str, path-like or iterable of str
        Trial ids (``05_02``), or a specification for :func:`trials_for`
        (``"paper226"``, ``"all"``, a subject, a comma list, a file). Ids given
        one by one as an iterable need not be in CMU's index (another mirror
        may hold more); a specification's must.
    dest : path-like
        The folder (created if needed): files go to ``SS/SS.asf`` and
        ``SS/SS_TT.amc``, with ``MANIFEST.csv``, ``checksums.sha256``,
        ``frame_rates.csv`` and ``labels.csv`` beside (see the module doc).
    mirror : str
        Base URL with CMU's layout ``{mirror}/SS/SS_TT.amc``.
    progress : bool
        A progress bar on standard error.
    retries : int
        Further requests for a file after one that failed without progress
        (a request that brings more bytes of it does not count).
    timeout : float
        Seconds to wait for a connection, for the headers of an answer, or for
        data.
    min_rate : float
        Slowest transfer accepted, in bytes per second over any ``timeout``
        seconds; a slower one is cut (and counts against ``retries``).

    Returns
    -------
    DownloadReport
        A file missing on the server (HTTP 404) or failing after its retries
        is in ``failed`` with its reason, and does not stop the others.

    Raises
    ------
    FMDistanceError
        A bad trial id or specification, a mirror that is not an http(s) URL
        or cannot be reached at all (nothing answered before the first file
        failed), a destination that cannot be written, or a disk that fills
        up (the partial file is removed, complete files are kept).
    """
    t0 = time.perf_counter()
    if isinstance(trials, str | os.PathLike):
        ids = trials_for(trials)
    else:
        ids = sorted({normalize_trial(t) for t in trials}, key=_sort_key)
    if not ids:
        raise FMDistanceError("no trials to download")
    if retries < 0:
        raise FMDistanceError(f"retries must be 0 or more, got {retries}")
    if not timeout > 0:
        raise FMDistanceError(f"timeout must be a positive number of seconds, got {timeout}")
    if not min_rate >= 0:
        raise FMDistanceError(f"min_rate must be 0 or more bytes per second, got {min_rate}")
    base = _check_mirror(mirror)
    made = _missing_folders(Path(dest).expanduser())
    dest = _prepare_dest(dest)
    had_manifest = (dest / MANIFEST_NAME).exists()
    manifest = _read_manifest(dest)
    files = _plan(ids, base)
    report = DownloadReport(dest=dest, mirror=base, trials=ids)
    opener = _opener(base)
    reached = False  # whether the mirror has answered any request of this run
    lock = _lock(dest)
    bar = _Bar(progress, len(files))

    def on_bytes(n: int) -> None:
        report.bytes += n
        bar.bytes(n)

    try:
        for rel, url in files:
            if not (dest / rel).parent.exists():
                made.append((dest / rel).parent)
            try:
                final = _safe_folder(dest, rel)  # a real folder under dest: no link on the way
                state = _local_state(final, manifest.get(rel))
                if state == "ok":
                    report.skipped.append(rel)
                    bar.advance(rel)
                    continue
                if state == "foreign":
                    _no_link(final, dest)  # raises, saying what is in the way
                if state == "corrupt":
                    report.redownloaded.append(rel)
                    manifest.pop(rel, None)
                    _discard(final)
                    _save_manifest(dest, manifest)
                sha, size, resumed, _got = _fetch(
                    opener, url, final, dest=dest, retries=retries, timeout=timeout, min_rate=min_rate,
                    on_bytes=on_bytes,
                )  # fmt: skip
                manifest[rel] = {"path": rel, "bytes": str(size), "sha256": sha, "url": url}
                _save_manifest(dest, manifest)
            except _DiskFull as e:
                done = len(report.downloaded) + len(report.skipped)
                raise FMDistanceError(
                    f"the disk of {show_path(dest)} is full ({e}): stopped at {rel}, whose partial file was "
                    f"removed; the {done} file(s) complete before it are kept and recorded in {MANIFEST_NAME}. "
                    "Free some space and rerun the same command to go on"
                ) from None
            except _Refused as e:
                reached = True
                report.failed.append((rel, str(e)))
            except _NotFound as e:
                reached = True
                report.failed.append((rel, str(e)))
            except _Incomplete as e:
                reached = True
                report.failed.append((rel, str(e)))
            except _Unreachable as e:
                if not reached:
                    raise MirrorUnreachable(
                        f"cannot reach the mirror {base}: {e}. Check the URL (--mirror) and the network"
                    ) from None
                report.failed.append((rel, f"cannot connect to {url}: {e}"))
            else:
                reached = True
                report.downloaded.append(rel)
                if resumed:
                    report.resumed.append(rel)
            bar.advance(rel)
    finally:
        bar.close()
        try:
            if manifest or had_manifest:
                with contextlib.suppress(OSError):
                    _write_manifest(dest, manifest)
                    _write_tables(dest, manifest)
        finally:
            lock.close()
            if not manifest and not had_manifest:
                _leave_nothing(dest, made)
    report.seconds = time.perf_counter() - t0
    return report


def _missing_folders(path: Path) -> list[Path]:
    """The folders of ``path`` (itself included) that do not exist yet, outermost first."""
    out: list[Path] = []
    p = path.absolute()
    while not p.exists() and p != p.parent:
        out.append(p)
        p = p.parent
    return out[::-1]


def _leave_nothing(dest: Path, made: list[Path]) -> None:
    """After a run that downloaded nothing: removes the lock file and the folders the run made, if empty
    (a ``.part`` of an interrupted transfer is kept, and so is its folder)."""
    with contextlib.suppress(OSError):
        (dest / ".fmdistance-download.lock").unlink()
    for folder in sorted({p.resolve() if p.exists() else p for p in made}, key=lambda p: -len(p.parts)):
        with contextlib.suppress(OSError):
            folder.rmdir()  # only when empty
