"""Downloading CMU Graphics Lab trials (ASF + AMC) resumably, with checksums.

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
import csv
import errno
import functools
import hashlib
import http.client
import io
import ipaddress
import json
import os
import re
import socket
import stat
import tempfile
import threading
import time
import urllib.error
import urllib.parse
import urllib.request
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING

from ..errors import FMDistanceError, show_path
from ..io.writers import atomic_write

if TYPE_CHECKING:  # pandas is imported when a table is asked for, not with the package
    import pandas as pd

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

#: Where CMU serves the files: ``{mirror}/SS/SS.asf`` and ``{mirror}/SS/SS_TT.amc``.
DEFAULT_MIRROR = "http://mocap.cs.cmu.edu/subjects"
MANIFEST_NAME = "MANIFEST.csv"
CHECKSUMS_NAME = "checksums.sha256"
FRAME_RATES_NAME = "frame_rates.csv"
LABELS_NAME = "labels.csv"
MANIFEST_COLUMNS = ("path", "bytes", "sha256", "url")

_CHUNK = 1 << 16
#: Largest file accepted, by suffix: what a CMU file can be, with room to spare (the largest AMC is ~25 MB).
MAX_BYTES = {".asf": 1 << 20, ".amc": 64 << 20}
#: Default slowest transfer accepted (bytes per second, averaged over each ``timeout`` seconds).
MIN_RATE = 1024
#: Seconds before the first retry of a failed request; doubled for each further one (at most 8 s).
_BACKOFF_S = 0.5
#: Requests for one file at most, however many of them made progress.
_MAX_REQUESTS_PER_FILE = 64
_TRIAL_RE = re.compile(r"^(\d{1,3})_(\d{1,3})$")
_SUBJECT_RE = re.compile(r"^\d{1,3}$")


def _user_agent() -> str:
    try:
        from .._version import __version__
    except ImportError:  # pragma: no cover - a partial install
        __version__ = "unknown"
    return f"fmdistance/{__version__} (CMU mocap downloader)"


# --------------------------------------------------------------------------- tables shipped with the package


def _data_text(name: str) -> str:
    return resources.files("fmdistance.datasets").joinpath("data").joinpath(name).read_text(encoding="utf-8")


def _csv_rows(name: str) -> list[dict[str, str]]:
    text = _data_text(name)
    lines = [ln for ln in io.StringIO(text, newline="") if not ln.lstrip().startswith("#")]
    return [{k.strip(): (v or "").strip() for k, v in row.items()} for row in csv.DictReader(lines)]


@functools.cache
def _paper226_rows() -> tuple[dict[str, str], ...]:
    return tuple(_csv_rows("paper226.csv"))


@functools.cache
def _index_rows() -> tuple[dict[str, str], ...]:
    return tuple(_csv_rows("cmu_index.csv"))


@functools.cache
def _index_map() -> dict[str, dict[str, str]]:
    return {r["trial"]: r for r in _index_rows()}


@functools.cache
def _paper_map() -> dict[str, dict[str, str]]:
    return {r["trial"]: r for r in _paper226_rows()}


def paper226() -> pd.DataFrame:
    """The paper's 226 trials and their 12 categories, one row per trial.

    Columns ``trial`` (``SS_TT``), ``category_code`` (``A01`` to ``A12``),
    ``category_name``, ``confidence`` (``high``, ``medium`` or ``low``: the list
    is a reconstruction from CMU's descriptions, not the paper's own) and
    ``description`` (CMU's).

    >>> t = paper226()
    >>> len(t), t.category_code.nunique()
    (226, 12)
    """
    import pandas as pd

    cols = ["trial", "category_code", "category_name", "confidence", "description"]
    return pd.DataFrame([{c: r.get(c, "") for c in cols} for r in _paper226_rows()], columns=cols)


def paper226_labels(path: str | os.PathLike | None = None) -> dict[str, str]:
    """trial (``SS_TT``) -> the paper's category name, for its 226 trials.

    The one mapping from the paper's trial list to labels (``labels.csv`` of a download,
    :func:`~fmdistance.datasets.cmu.cmu_labels` and ``reproduce`` use it).

    Parameters
    ----------
    path : path-like, optional
        A CSV like the packaged list (columns ``trial`` and ``category_name``, e.g. the data's own
        ``paper226.csv``); by default the list shipped with the package.

    >>> labels = paper226_labels()
    >>> len(labels), labels["07_01"], labels["09_01"]
    (226, 'Walking', 'Running')
    """
    if path is None:
        rows = _paper226_rows()
    else:
        with open(path, newline="", encoding="utf-8") as f:
            rows = [{k.strip(): (v or "").strip() for k, v in r.items()} for r in csv.DictReader(f)]
    return {r["trial"]: r["category_name"] for r in rows}


def cmu_index() -> pd.DataFrame:
    """CMU's index of all trials: ``trial``, ``subject``, ``description`` and ``fps`` (float).

    >>> ix = cmu_index()
    >>> sorted(ix.fps.unique().tolist())
    [60.0, 120.0]
    """
    import pandas as pd

    rows = [
        {"trial": r["trial"], "subject": r["subject"], "description": r["description"], "fps": float(r["fps"])}
        for r in _index_rows()
    ]
    return pd.DataFrame(rows, columns=["trial", "subject", "description", "fps"])


# --------------------------------------------------------------------------- trial ids


def normalize_trial(trial: object) -> str:
    """A trial id as CMU writes it (``SS_TT``, zero-padded to two digits).

    >>> normalize_trial("5_2"), normalize_trial(" 143_01 ")
    ('05_02', '143_01')
    """
    text = str(trial).strip()
    m = _TRIAL_RE.match(text)
    if not m:
        raise FMDistanceError(f"{text!r} is not a CMU trial id: expected SUBJECT_TRIAL such as 05_02")
    return f"{int(m.group(1)):02d}_{int(m.group(2)):02d}"


def _normalize_subject(text: str) -> str:
    return f"{int(text):02d}"


def _sort_key(trial: str) -> tuple[int, int]:
    s, t = trial.split("_")
    return int(s), int(t)


def _subject_trials(subject: str) -> list[str]:
    subject = _normalize_subject(subject)
    found = [r["trial"] for r in _index_rows() if r["subject"] == subject]
    if not found:
        raise FMDistanceError(f"subject {subject!r} has no trials in CMU's index")
    return found


def _items_of_file(path: Path) -> list[str]:
    try:
        text = path.read_text(encoding="utf-8-sig")
    except (OSError, UnicodeDecodeError) as e:
        raise FMDistanceError(f"trial list {show_path(path)} cannot be read: {e}") from None
    lines = [ln for ln in text.splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
    if not lines:
        raise FMDistanceError(f"trial list {show_path(path)} names no trials")
    rows = list(csv.reader(lines))
    header = [h.strip().lower() for h in rows[0]]
    if "trial" in header:  # a CSV with a trial column, such as paper226.csv or a labels file
        col = header.index("trial")
        return [r[col].strip() for r in rows[1:] if len(r) > col and r[col].strip()]
    items: list[str] = []
    for r in rows:  # one id (or several, comma-separated) a line
        items += [x.strip() for x in r if x.strip()]
    return items


def _resolve(item: str, out: list[str], *, depth: int = 0) -> None:
    low = item.strip().lower()
    if low == "paper226":
        out += [r["trial"] for r in _paper226_rows()]
    elif low == "all":
        out += [r["trial"] for r in _index_rows()]
    elif _SUBJECT_RE.match(low):
        out += _subject_trials(low)
    elif _TRIAL_RE.match(low):
        out.append(normalize_trial(low))
    elif depth == 0 and "," not in item and Path(item).is_file():
        for sub in _items_of_file(Path(item)):
            _resolve(sub, out, depth=1)
    else:
        raise FMDistanceError(
            f"{item!r} is not a trial id (05_02), a subject (05), 'paper226', 'all' or an existing file of trial ids"
        )


def trials_for(spec: str | os.PathLike | Iterable[str]) -> list[str]:
    """The trial ids a specification names, sorted by subject and trial, without repeats.

    ``spec`` is ``"paper226"`` (the paper's 226 trials), ``"all"`` (every trial
    in CMU's index), a subject (``"05"``: all its trials), a trial
    (``"05_02"``), a comma-separated list of any of these, a file of them (one
    or more a line, ``#`` comments; or a CSV with a ``trial`` column), or an
    iterable of them. Every trial must be in CMU's index.

    >>> trials_for("05_03, 5_2,05_03")
    ['05_02', '05_03']
    >>> len(trials_for("paper226"))
    226
    """
    out: list[str] = []
    if isinstance(spec, os.PathLike):
        if not Path(spec).is_file():
            raise FMDistanceError(f"trial list {show_path(spec)} does not exist")
        for sub in _items_of_file(Path(spec)):
            _resolve(sub, out, depth=1)
    elif isinstance(spec, str):
        s = spec.strip()
        if not s:
            raise FMDistanceError("no trials given: use paper226, all, a subject, trial ids or a file")
        if "," in s and not Path(s).is_file():
            for part in s.split(","):
                if part.strip():
                    _resolve(part, out, depth=1)
        else:
            _resolve(s, out)
    else:
        for item in spec:
            _resolve(str(item), out, depth=1)
    known = _index_map()
    unknown = sorted({t for t in out if t not in known}, key=_sort_key)
    if unknown:
        shown = ", ".join(unknown[:10]) + (f" and {len(unknown) - 10} more" if len(unknown) > 10 else "")
        raise FMDistanceError(f"not in CMU's index of trials: {shown}")
    if not out:
        raise FMDistanceError(f"{spec!r} names no trials")
    return sorted(set(out), key=_sort_key)


# --------------------------------------------------------------------------- the report


@dataclass
class DownloadReport:
    """What a :func:`download_cmu` run did. Every file planned is in exactly one of
    ``downloaded``, ``skipped`` or ``failed`` (paths relative to ``dest``)."""

    dest: Path
    mirror: str
    trials: list[str] = field(default_factory=list)
    #: Files fetched (whole or the rest of a ``.part``) in this run.
    downloaded: list[str] = field(default_factory=list)
    #: Files already complete, with the size and SHA-256 the manifest records.
    skipped: list[str] = field(default_factory=list)
    #: (path, reason) of files not complete after this run.
    failed: list[tuple[str, str]] = field(default_factory=list)
    #: Bytes received in this run.
    bytes: int = 0
    #: Downloaded files continued from a ``.part`` with a ``Range`` request.
    resumed: list[str] = field(default_factory=list)
    #: Local files that did not match the manifest (corrupted), fetched again.
    redownloaded: list[str] = field(default_factory=list)
    seconds: float = 0.0

    @property
    def ok(self) -> bool:
        """Whether every file is complete."""
        return not self.failed

    @property
    def files(self) -> int:
        return len(self.downloaded) + len(self.skipped) + len(self.failed)

    def summary(self) -> str:
        mb = self.bytes / 1e6
        text = (
            f"{len(self.trials)} trials, {self.files} files into {show_path(self.dest)}: "
            f"{len(self.downloaded)} downloaded ({mb:.1f} MB"
            + (f", {len(self.resumed)} resumed" if self.resumed else "")
            + (f", {len(self.redownloaded)} corrupted copies replaced" if self.redownloaded else "")
            + f"), {len(self.skipped)} already complete, {len(self.failed)} failed in {self.seconds:.1f} s"
        )
        for path, reason in self.failed[:20]:
            text += f"\n  failed {path}: {reason}"
        if len(self.failed) > 20:
            text += f"\n  ... and {len(self.failed) - 20} more failures"
        return text


# --------------------------------------------------------------------------- manifest and tables


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        while chunk := f.read(1 << 20):
            h.update(chunk)
    return h.hexdigest()


def _atomic_text(path: Path):
    """An atomic UTF-8 text write of a file in the destination (the one implementation, fsynced)."""
    return atomic_write(path, "w", newline="")


def _read_manifest(dest: Path) -> dict[str, dict[str, str]]:
    """path -> row of ``MANIFEST.csv``; rows that cannot be understood are dropped (those files are fetched again)."""
    p = dest / MANIFEST_NAME
    if not _is_plain_file(p):  # missing, or a link, FIFO...: not read (and replaced when written)
        return {}
    try:
        with open(p, newline="", encoding="utf-8") as f:
            rows = list(csv.DictReader(f))
    except (OSError, UnicodeDecodeError, csv.Error):
        return {}
    out: dict[str, dict[str, str]] = {}
    for r in rows:
        path, size, sha = (r.get("path") or "").strip(), (r.get("bytes") or "").strip(), (r.get("sha256") or "")
        if path and size.isdigit() and re.fullmatch(r"[0-9a-f]{64}", sha.strip()):
            out[path] = {"path": path, "bytes": size, "sha256": sha.strip(), "url": (r.get("url") or "").strip()}
    return out


def _write_manifest(dest: Path, manifest: dict[str, dict[str, str]]) -> None:
    rows = sorted(manifest.values(), key=lambda r: r["path"])
    with _atomic_text(dest / MANIFEST_NAME) as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(MANIFEST_COLUMNS)
        for r in rows:
            w.writerow([r[c] for c in MANIFEST_COLUMNS])
    with _atomic_text(dest / CHECKSUMS_NAME) as f:
        for r in rows:
            f.write(f"{r['sha256']}  {r['path']}\n")


def _save_manifest(dest: Path, manifest: dict[str, dict[str, str]]) -> None:
    """:func:`_write_manifest`, a full disk raising :class:`_DiskFull` (the run stops cleanly)."""
    try:
        _write_manifest(dest, manifest)
    except OSError as e:
        if e.errno in (errno.ENOSPC, errno.EDQUOT):
            raise _DiskFull(e.strerror or str(e)) from None
        raise FMDistanceError(f"cannot write {show_path(dest / MANIFEST_NAME)}: {e.strerror or e}") from None


def _write_tables(dest: Path, manifest: dict[str, dict[str, str]]) -> None:
    """``frame_rates.csv`` and ``labels.csv`` for the complete AMC files in the manifest."""
    trials = sorted(
        {Path(p).stem for p in manifest if p.lower().endswith(".amc") and _TRIAL_RE.match(Path(p).stem)},
        key=_sort_key,
    )
    index, paper, labels = _index_map(), _paper_map(), paper226_labels()
    with _atomic_text(dest / FRAME_RATES_NAME) as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(["trial", "fps"])
        for t in trials:
            if t in index and index[t].get("fps"):
                w.writerow([t, f"{float(index[t]['fps']):g}"])
    with _atomic_text(dest / LABELS_NAME) as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(["trial", "label", "category_code"])
        for t in trials:
            if t in labels:
                w.writerow([t, labels[t], paper[t]["category_code"]])


# --------------------------------------------------------------------------- HTTP


class MirrorUnreachable(FMDistanceError):
    """The mirror did not answer at all before the first file failed (wrong URL, no network)."""


class _NotFound(Exception):
    """The server answered, and the file is not there (or refused): do not retry."""


class _Restart(Exception):
    """The ``.part`` was discarded because it cannot be resumed: fetch the whole file (once, without a pause)."""


class _Unreachable(Exception):
    """No HTTP answer at all (connection refused, name not found, timeout while connecting)."""


class _Refused(_NotFound):
    """The answer cannot be used as it is (too large, compressed, redirected elsewhere, a link in the way)."""


class _DiskFull(Exception):
    """The destination's disk is full (or over quota): the run stops."""


class _Incomplete(Exception):
    """The transfer stopped early, or the answer could not be used; ``.part`` may hold a prefix.

    ``received`` is the number of bytes the attempt received before it stopped."""

    def __init__(self, message: str, received: int = 0, *, slow: bool = False) -> None:
        super().__init__(message)
        self.received = received
        #: Cut for being too slow: counts against the retries even if some bytes came.
        self.slow = slow


def _check_mirror(mirror: str) -> str:
    base = str(mirror).strip().rstrip("/")
    parts = urllib.parse.urlsplit(base)
    if parts.scheme not in ("http", "https") or not parts.netloc:
        raise FMDistanceError(f"mirror must be an http:// or https:// URL such as {DEFAULT_MIRROR}, got {mirror!r}")
    if parts.query or parts.fragment:
        raise FMDistanceError(f"mirror {mirror!r} must not have a query or fragment")
    return base


def _is_loopback(host: str | None) -> bool:
    if not host:
        return False
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


class _Watch:
    """The socket of the request in flight, so that a timer can cut a server that never finishes its headers."""

    def __init__(self) -> None:
        self.sock: socket.socket | None = None
        self.cut = False

    def kill(self) -> None:
        self.cut = True
        sock = self.sock
        if sock is not None:
            with contextlib.suppress(OSError):
                sock.shutdown(socket.SHUT_RDWR)


def _watched(cls: type[http.client.HTTPConnection], watch: _Watch) -> type[http.client.HTTPConnection]:
    class Conn(cls):  # type: ignore[misc, valid-type]
        def connect(self) -> None:
            super().connect()
            watch.sock = self.sock

    return Conn


class _HTTPHandler(urllib.request.HTTPHandler):
    def __init__(self, watch: _Watch) -> None:
        super().__init__()
        self.watch = watch

    def http_open(self, req):
        return self.do_open(_watched(http.client.HTTPConnection, self.watch), req)


class _HTTPSHandler(urllib.request.HTTPSHandler):
    def __init__(self, watch: _Watch) -> None:
        super().__init__()
        self.watch = watch

    def https_open(self, req):
        return self.do_open(
            _watched(http.client.HTTPSConnection, self.watch), req, context=self._context
        )


class _Redirects(urllib.request.HTTPRedirectHandler):
    """Follows redirects to http(s) only, and says where any other would have gone."""

    def redirect_request(self, req, fp, code, msg, headers, newurl):
        target = urllib.parse.urljoin(req.full_url, newurl)
        scheme = urllib.parse.urlsplit(target).scheme.lower()
        if scheme not in ("http", "https"):
            raise _Refused(
                f"the server redirected {req.full_url} (HTTP {code}) to {target}: only http:// and https:// "
                "redirects are followed"
            )
        return super().redirect_request(req, fp, code, msg, headers, newurl)


def _opener(base: str, watch: _Watch | None = None) -> urllib.request.OpenerDirector:
    watch = watch or _Watch()
    handlers: list = [_HTTPHandler(watch), _HTTPSHandler(watch), _Redirects()]
    # a server on this machine is never reached through a proxy from the environment
    if _is_loopback(urllib.parse.urlsplit(base).hostname):
        handlers.append(urllib.request.ProxyHandler({}))
    opener = urllib.request.build_opener(*handlers)
    opener.watch = watch  # type: ignore[attr-defined]
    return opener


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
        import fcntl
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


def _reason(e: BaseException) -> str:
    """A short human reason for a network error."""
    if isinstance(e, urllib.error.URLError) and not isinstance(e, urllib.error.HTTPError):
        if not isinstance(e.reason, BaseException):
            return str(e.reason)
        e = e.reason
    if isinstance(e, TimeoutError):
        return "timed out"
    if isinstance(e, ConnectionRefusedError):
        return "connection refused"
    if isinstance(e, socket.gaierror):
        return f"host name not found ({e.strerror or e})"
    if isinstance(e, http.client.IncompleteRead):
        return f"connection closed after {len(e.partial)} bytes of the answer"
    if isinstance(e, OSError) and e.strerror:
        return e.strerror
    return str(e) or type(e).__name__


def _content_range(value: str | None) -> tuple[int, int | None] | None:
    """(first byte, total length or None) of ``bytes A-B/T``."""
    m = re.match(r"^\s*bytes\s+(\d+)-(\d+)/(\d+|\*)\s*$", value or "")
    if not m:
        return None
    return int(m.group(1)), (int(m.group(3)) if m.group(3) != "*" else None)


def _read_meta(meta: Path) -> dict:
    if not _is_plain_file(meta):
        return {}
    try:
        return json.loads(meta.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return {}


def _is_plain_file(p: Path) -> bool:
    """A regular file that is not a symbolic link (``lstat``: nothing followed)."""
    try:
        return stat.S_ISREG(os.lstat(p).st_mode)
    except OSError:
        return False


def _no_link(p: Path, dest: Path) -> None:
    """Refuses a path under ``dest`` that is a symbolic link or anything but a file (or absent)."""
    try:
        st = os.lstat(p)
    except FileNotFoundError:
        return
    except OSError as e:
        raise _Refused(f"{show_path(p)} cannot be checked: {e.strerror or e}") from None
    if stat.S_ISLNK(st.st_mode):
        raise _Refused(
            f"{show_path(p.relative_to(dest))} is a symbolic link: fmdistance never writes through links under "
            "the destination; remove it and rerun"
        )
    if not stat.S_ISREG(st.st_mode):
        raise _Refused(f"{show_path(p.relative_to(dest))} is not a regular file; remove it and rerun")


def _safe_folder(dest: Path, rel: str) -> Path:
    """The folder of ``dest/rel``, made if needed: a real folder under ``dest``, no link on the way."""
    parts = Path(rel).parts
    folder = dest
    for name in parts[:-1]:
        if name in ("", ".", "..") or os.sep in name:
            raise _Refused(f"{rel!r} is not a path under the destination")
        folder = folder / name
        try:
            st = os.lstat(folder)
        except FileNotFoundError:
            try:
                os.mkdir(folder)
            except FileExistsError:
                pass
            except OSError as e:
                if e.errno in (errno.ENOSPC, errno.EDQUOT):
                    raise _DiskFull(str(e)) from None
                raise _Refused(f"cannot make the folder {show_path(folder)}: {e.strerror or e}") from None
            st = os.lstat(folder)
        if stat.S_ISLNK(st.st_mode):
            raise _Refused(
                f"{show_path(folder.relative_to(dest))}/ is a symbolic link: fmdistance never writes through links "
                "under the destination; remove it (or make it a real folder) and rerun"
            )
        if not stat.S_ISDIR(st.st_mode):
            raise _Refused(f"{show_path(folder.relative_to(dest))} is in the way: it is not a folder")
    if not os.path.realpath(folder).startswith(str(dest)):  # pragma: no cover - guarded above
        raise _Refused(f"{show_path(folder)} is not inside {show_path(dest)}")
    return folder / parts[-1]


def _open_part(part: Path, dest: Path, append: bool) -> int:
    """Opens the ``.part`` for writing without following a link; refuses one that is linked elsewhere."""
    flags = os.O_WRONLY | os.O_CREAT | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_CLOEXEC", 0)
    flags |= os.O_APPEND if append else 0  # truncated only after the checks below
    try:
        fd = os.open(part, flags, 0o644)
    except OSError as e:
        if e.errno == errno.ELOOP or os.path.islink(part):
            raise _Refused(
                f"{show_path(part.relative_to(dest))} is a symbolic link: fmdistance never writes through links "
                "under the destination; remove it and rerun"
            ) from None
        if e.errno in (errno.ENOSPC, errno.EDQUOT):
            raise _DiskFull(e.strerror or str(e)) from None
        raise _Refused(f"cannot write {show_path(part)}: {e.strerror or e}") from None
    st = os.fstat(fd)
    if not stat.S_ISREG(st.st_mode) or st.st_nlink > 1:
        os.close(fd)
        raise _Refused(
            f"{show_path(part.relative_to(dest))} is "
            + ("a hard link to another file" if stat.S_ISREG(st.st_mode) else "not a regular file")
            + ": fmdistance never writes into it; remove it and rerun"
        )
    if not append:
        os.ftruncate(fd, 0)
    return fd


def _write_meta(meta: Path, info: dict) -> None:
    try:
        with atomic_write(meta, "w") as f:  # a rename: a link at that name is replaced, never followed
            f.write(json.dumps(info))
    except OSError as e:
        if e.errno in (errno.ENOSPC, errno.EDQUOT):
            raise _DiskFull(e.strerror or str(e)) from None
        raise _Refused(f"cannot write {show_path(meta)}: {e.strerror or e}") from None


def _discard(*paths: Path) -> None:
    for p in paths:
        with contextlib.suppress(FileNotFoundError):
            p.unlink()


def _looks_like_html(path: Path) -> bool:
    with open(path, "rb") as f:
        head = f.read(512).lstrip().lower()
    return head.startswith((b"<!doctype html", b"<html", b"<?xml", b"<head", b"<body"))


def _size(n: int) -> str:
    return f"{n >> 20} MB" if n >= 1 << 20 else f"{n} bytes"


def _max_bytes(url: str) -> int:
    return MAX_BYTES.get(os.path.splitext(urllib.parse.urlsplit(url).path)[1].lower(), max(MAX_BYTES.values()))


def _fetch_once(
    opener: urllib.request.OpenerDirector,
    url: str,
    part: Path,
    meta: Path,
    *,
    dest: Path,
    timeout: float,
    min_rate: float,
    on_bytes: Callable[[int], None],
) -> tuple[bool, int]:
    """One request; appends to or replaces ``part``. Returns (resumed, bytes received); raises when not complete."""
    _no_link(part, dest)
    _no_link(meta, dest)
    have = part.stat().st_size if part.exists() else 0
    info = _read_meta(meta) if have else {}
    if have and info.get("url") not in (None, url):
        _discard(part, meta)  # a prefix of another URL's file
        have, info = 0, {}
    limit = _max_bytes(url)
    headers = {"User-Agent": _user_agent(), "Accept-Encoding": "identity"}
    if have:
        headers["Range"] = f"bytes={have}-"
        if info.get("validator"):
            headers["If-Range"] = info["validator"]
    watch: _Watch = getattr(opener, "watch", None) or _Watch()
    watch.cut, watch.sock = False, None
    # the whole answer up to its headers within `timeout` (a socket timeout alone restarts with every byte)
    timer = threading.Timer(timeout, watch.kill)
    timer.daemon = True
    timer.start()
    try:
        resp = opener.open(urllib.request.Request(url, headers=headers), timeout=timeout)
    except _Refused:
        raise
    except urllib.error.HTTPError as e:
        with contextlib.closing(e):
            if e.code == 416 and have:
                m = re.match(r"^\s*bytes\s+\*/(\d+)\s*$", (e.headers or {}).get("Content-Range") or "")
                if m and int(m.group(1)) == have:  # the .part is already the whole file
                    return True, 0
                _discard(part, meta)  # longer than the file: not a prefix of it
                raise _Restart(f"the server cannot resume {url} from byte {have} (HTTP 416)") from None
            if e.code in (404, 410):
                raise _NotFound(f"not on the server (HTTP {e.code}): {url}") from None
            if e.code in (408, 425, 429) or e.code >= 500:
                raise _Incomplete(f"HTTP {e.code} {e.reason} from {url}") from None
            raise _NotFound(f"HTTP {e.code} {e.reason} from {url}") from None
    except (urllib.error.URLError, TimeoutError, ConnectionError, http.client.HTTPException, OSError) as e:
        if watch.cut:
            raise _Incomplete(f"no complete answer from the server within {timeout:g} s: {url}", slow=True) from None
        raise _Unreachable(_reason(e)) from None
    finally:
        timer.cancel()
    if watch.cut:  # the headers were cut short: what came is not an answer
        resp.close()
        raise _Incomplete(f"no complete answer from the server within {timeout:g} s: {url}", slow=True)
    received = 0
    with contextlib.closing(resp):
        status = resp.status
        length = resp.headers.get("Content-Length")
        length = int(length) if length and length.strip().isdigit() else None
        encoding = (resp.headers.get("Content-Encoding") or "identity").strip().lower()
        if encoding not in ("identity", ""):
            raise _Refused(
                f"the server sent {url} compressed (Content-Encoding: {encoding}) although fmdistance asked for the "
                "file as it is: refused, since a compressed answer can be neither resumed nor checked byte for byte"
            )
        if status == 206 and have:
            cr = _content_range(resp.headers.get("Content-Range"))
            if cr is None or cr[0] != have:
                _discard(part, meta)
                raise _Restart(f"the server sent another part of {url} than asked (Content-Range {cr})")
            total = cr[1] if cr[1] is not None else (have + length if length is not None else None)
            start, append, resumed = have, True, True
        elif status == 200:  # the whole file: also the answer of a server that ignores Range
            start, total, append, resumed = 0, length, False, False
        elif status == 206:
            raise _Incomplete(f"the server sent part of {url} where the whole file was asked for")
        else:
            raise _NotFound(f"unexpected HTTP {status} from {url}")
        if total is not None and total > limit:
            _discard(part, meta)
            raise _Refused(
                f"the server announces {total} bytes for {url}; a CMU file of this kind is at most "
                f"{_size(limit)}: refused"
            )
        validator = resp.headers.get("ETag") or resp.headers.get("Last-Modified")
        if validator and validator.startswith("W/"):
            validator = None  # a weak ETag cannot be used with If-Range
        _write_meta(meta, {"url": url, "validator": validator, "total": total})
        fd = _open_part(part, dest, append)
        size = start
        window_t, window_bytes = time.monotonic(), 0
        with os.fdopen(fd, "ab" if append else "wb") as f:
            try:
                while True:
                    try:
                        chunk = resp.read1(_CHUNK)  # what has arrived: a slow server cannot hold a full read
                    except (http.client.HTTPException, OSError, ValueError) as e:
                        raise _Incomplete(f"download interrupted: {_reason(e)}", received) from None
                    if not chunk:
                        break
                    if size + len(chunk) > limit:
                        f.close()
                        _discard(part, meta)
                        raise _Refused(
                            f"{url} goes on past {_size(limit)}, more than a CMU file of this kind can be: "
                            "refused, and its part removed"
                        )
                    try:
                        f.write(chunk)
                    except OSError as e:
                        if e.errno in (errno.ENOSPC, errno.EDQUOT):
                            raise _DiskFull(e.strerror or str(e)) from None
                        raise _Refused(f"cannot write {show_path(part)}: {e.strerror or e}") from None
                    size += len(chunk)
                    received += len(chunk)
                    window_bytes += len(chunk)
                    on_bytes(len(chunk))
                    now = time.monotonic()
                    if now - window_t >= timeout:
                        if window_bytes < min_rate * (now - window_t):
                            raise _Incomplete(
                                f"too slow: {window_bytes} bytes in the last {now - window_t:.0f} s "
                                f"(less than {min_rate:g} bytes/s)",
                                received,
                                slow=True,
                            )
                        window_t, window_bytes = now, 0
            finally:
                try:
                    f.flush()
                    os.fsync(f.fileno())
                except (OSError, ValueError) as e:
                    if isinstance(e, OSError) and e.errno in (errno.ENOSPC, errno.EDQUOT):
                        raise _DiskFull(e.strerror or str(e)) from None
    if total is not None and size < total:
        raise _Incomplete(f"download interrupted after {size} of {total} bytes", received)
    if total is not None and size > total:
        _discard(part, meta)
        raise _Incomplete(f"received {size} bytes where the server announced {total}", received)
    return resumed, received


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
            from .._progress import progress_bar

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
