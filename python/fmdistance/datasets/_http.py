"""The download's HTTP client: one guarded request of a file (size and rate limits, resumption by
ranges, loopback-only redirects, no links or special files written), and the errors it tells apart."""

from __future__ import annotations

import contextlib
import errno
import http.client
import ipaddress
import json
import os
import re
import socket
import stat
import threading
import time
import urllib.error
import urllib.parse
import urllib.request
from collections.abc import Callable
from pathlib import Path

from .._version import __version__
from ..errors import FMDistanceError, show_path
from ..io.writers import atomic_write

#: Where CMU serves the files: ``{mirror}/SS/SS.asf`` and ``{mirror}/SS/SS_TT.amc``.
DEFAULT_MIRROR = "http://mocap.cs.cmu.edu/subjects"
_CHUNK = 1 << 16
#: Largest file accepted, by suffix: what a CMU file can be, with room to spare (the largest AMC is ~25 MB).
MAX_BYTES = {".asf": 1 << 20, ".amc": 64 << 20}
#: Default slowest transfer accepted (bytes per second, averaged over each ``timeout`` seconds).
MIN_RATE = 1024


def _user_agent() -> str:
    return f"fmdistance/{__version__} (CMU mocap downloader)"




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
