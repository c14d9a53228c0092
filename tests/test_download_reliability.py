"""Issue 8, the downloader against a hostile server on 127.0.0.1 started by the test: no waiting without
end, no size without bound, nothing written outside --dest, compressed answers and odd redirects said
as such, a full disk (a small file system) stopped cleanly."""

from __future__ import annotations

import gzip
import json
import os
import shutil
import subprocess
import sys
import textwrap
import threading
import time
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path

import fmdistance
import pytest
from fmdistance.datasets import _download, download_cmu
from fmdistance.datasets.synthetic import write_demo_take
from fmdistance.errors import FMDistanceError

SRC = str(Path(fmdistance.__file__).resolve().parents[1])
#: A download still running after this long is a hang (a bound on a stuck call, not a speed check).
HANG_S = 120


@pytest.fixture(autouse=True)
def no_backoff(monkeypatch):
    monkeypatch.setattr(_download, "_BACKOFF_S", 0.0)


class Hostile(BaseHTTPRequestHandler):
    """Serves ``server.files`` (path -> bytes), each the way ``server.modes`` says."""

    protocol_version = "HTTP/1.1"

    def log_message(self, *args) -> None:
        pass

    def do_GET(self) -> None:
        srv = self.server
        rel = self.path.lstrip("/")
        mode = srv.modes.get(rel, "plain")
        srv.requests.append(rel)
        data = srv.files.get(rel)
        if data is None:
            self.send_error(404)
            return
        try:
            if mode == "trickle":  # 1 byte every 0.1 s, for ever (as long as the client listens)
                self.send_response(200)
                self.send_header("Content-Length", str(len(data)))
                self.end_headers()
                for b in data:
                    self.wfile.write(bytes([b]))
                    self.wfile.flush()
                    time.sleep(0.1)
            elif mode == "slow_headers":  # a status line, then headers 1 byte at a time
                self.wfile.write(b"HTTP/1.1 200 OK\r\n")
                for _ in range(10_000):
                    self.wfile.write(b"X")
                    self.wfile.flush()
                    time.sleep(0.1)
            elif mode == "no_length":  # a body without Content-Length, ended by closing
                self.close_connection = True
                self.wfile.write(b"HTTP/1.1 200 OK\r\nConnection: close\r\n\r\n" + data)
            elif mode == "gzip":
                body = gzip.compress(data)
                self.send_response(200)
                self.send_header("Content-Encoding", "gzip")
                self.send_header("Content-Length", str(len(body)))
                self.end_headers()
                self.wfile.write(body)
            elif mode == "ftp":
                self.send_response(302)
                self.send_header("Location", f"ftp://127.0.0.1/{rel}")
                self.send_header("Content-Length", "0")
                self.end_headers()
            else:
                self.send_response(200)
                self.send_header("Content-Length", str(len(data)))
                self.end_headers()
                self.wfile.write(data)
        except (BrokenPipeError, ConnectionResetError):
            pass


class HostileServer(ThreadingHTTPServer):
    daemon_threads = True

    def __init__(self) -> None:
        super().__init__(("127.0.0.1", 0), Hostile)
        self.files: dict[str, bytes] = {}
        self.modes: dict[str, str] = {}
        self.requests: list[str] = []

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.server_address[1]}"


@pytest.fixture(scope="module")
def takes(tmp_path_factory) -> dict[str, bytes]:
    d = tmp_path_factory.mktemp("served")
    write_demo_take(d / "07" / "07_01.amc", "walk", seed=1)
    write_demo_take(d / "07" / "07_02.amc", "run", seed=2)
    return {f"07/{p.name}": p.read_bytes() for p in (d / "07").iterdir()}


@pytest.fixture
def server(takes):
    srv = HostileServer()
    srv.files.update(takes)
    t = threading.Thread(target=srv.serve_forever, daemon=True)
    t.start()
    yield srv
    srv.shutdown()
    srv.server_close()


def bounded(fn, *args, **kwargs):
    """Runs ``fn`` in a thread and fails (instead of hanging the suite) if it does not end."""
    out: dict = {}

    def run():
        try:
            out["value"] = fn(*args, **kwargs)
        except BaseException as e:  # noqa: BLE001 - handed to the test thread
            out["error"] = e

    t = threading.Thread(target=run, daemon=True)
    t.start()
    t.join(HANG_S)
    assert not t.is_alive(), f"{fn.__name__} still running after {HANG_S} s"
    if "error" in out:
        raise out["error"]
    return out["value"]


def failed(report) -> dict[str, str]:
    return dict(report.failed)


def files_under(d: Path) -> list[str]:
    return sorted(str(p.relative_to(d)) for p in d.rglob("*") if not p.name.startswith("."))


# ---------------------------------------------------------------- 11. deadlines


def test_a_trickling_server_is_cut(server, tmp_path: Path) -> None:
    """1 byte every 0.1 s used to keep a download waiting for ever despite --timeout."""
    server.modes["07/07_01.amc"] = "trickle"
    r = bounded(download_cmu, ["07_01"], tmp_path / "d", mirror=server.url, timeout=1, retries=1)
    reason = failed(r)["07/07_01.amc"]
    assert "too slow" in reason and "less than 1024 bytes/s" in reason and "after 2 requests" in reason
    assert "07/07.asf" in r.downloaded
    assert server.requests.count("07/07_01.amc") == 2


def test_a_server_that_never_ends_its_headers_is_cut(server, tmp_path: Path) -> None:
    server.modes["07/07.asf"] = "slow_headers"
    r = bounded(download_cmu, ["07_01"], tmp_path / "d", mirror=server.url, timeout=1, retries=0)
    assert "no complete answer from the server within 1 s" in failed(r)["07/07.asf"]
    assert r.downloaded == ["07/07_01.amc"]


# ---------------------------------------------------------------- 12. sizes and a full disk


def test_a_body_without_length_is_capped(server, tmp_path: Path, monkeypatch) -> None:
    """Without Content-Length any size was accepted (300 MB saved as a complete 02.asf)."""
    monkeypatch.setitem(_download.MAX_BYTES, ".asf", 2000)
    server.files["07/07.asf"] = b"# huge\n" * 10_000
    server.modes["07/07.asf"] = "no_length"
    r = bounded(download_cmu, ["07_01"], tmp_path / "d", mirror=server.url, timeout=5)
    assert "goes on past 2000 bytes, more than a CMU file of this kind can be" in failed(r)["07/07.asf"]
    assert not (tmp_path / "d" / "07" / "07.asf").exists()
    assert not list((tmp_path / "d" / "07").glob("07.asf.part*"))  # the partial file is removed
    server.modes["07/07.asf"] = "plain"  # announced: refused before the body
    r = bounded(download_cmu, ["07_01"], tmp_path / "d", mirror=server.url, timeout=5)
    assert "the server announces 70000 bytes for" in failed(r)["07/07.asf"]
    assert "is at most 2000 bytes: refused" in failed(r)["07/07.asf"]
    assert server.requests.count("07/07.asf") == 2


ENOSPC_CHILD = textwrap.dedent(
    """
    import json, os, sys
    from fmdistance.cli import main
    dest, url = sys.argv[1:]
    rc = main(["datasets", "cmu", "--trials", "07_01,07_02", "--dest", dest, "--mirror", url, "--no-progress",
               "--timeout", "10"])
    files = {}
    for folder, _dirs, names in os.walk(dest):
        for n in names:
            p = os.path.join(folder, n)
            files[os.path.relpath(p, dest)] = os.path.getsize(p)
    print(json.dumps({"rc": rc, "files": files}))
    """
)


def test_a_full_disk_stops_cleanly_and_removes_the_part(server, takes, tmp_path: Path) -> None:
    """On a 320 KB file system, the second AMC does not fit: the run stops with a clear error (no
    traceback), removes that partial file and keeps what was complete."""
    if shutil.which("unshare") is None:
        pytest.skip("unshare is not installed: no small file system to fill")
    probe = subprocess.run(["unshare", "-rm", "sh", "-c", f"mount -t tmpfs -o size=64k none {tmp_path}"],
                           capture_output=True, text=True)  # fmt: skip
    if probe.returncode != 0:
        pytest.skip(f"cannot mount a small tmpfs here (unshare -rm): {probe.stderr.strip()}")
    size = len(takes["07/07_01.amc"])
    big = (takes["07/07_01.amc"] * (200_000 // size + 1))[:200_000]  # 200 KB each: one fits in 320 KB, two do not
    server.files["07/07_01.amc"] = big
    server.files["07/07_02.amc"] = big
    dest = tmp_path / "small"
    dest.mkdir()
    script = tmp_path / "child.py"
    script.write_text(ENOSPC_CHILD)
    cmd = f"mount -t tmpfs -o size=320k none {dest} && exec {sys.executable} {script} {dest} {server.url}"
    r = subprocess.run(["unshare", "-rm", "sh", "-c", cmd], capture_output=True, text=True, timeout=HANG_S,
                       env=os.environ | {"PYTHONPATH": SRC})  # fmt: skip
    assert "Traceback" not in r.stderr, r.stderr
    result = json.loads(r.stdout.strip().splitlines()[-1])
    assert result["rc"] == 1, r.stderr
    assert "is full" in r.stderr and "stopped at 07/07_02.amc, whose partial file was removed" in r.stderr
    assert result["files"].get("07/07_01.amc") == len(big)  # complete, and kept
    assert not [f for f in result["files"] if f.endswith(".part") or f.endswith(".part.json")]
    manifest = [f for f in result["files"] if f == "MANIFEST.csv"]
    assert manifest, result["files"]


# ---------------------------------------------------------------- 13. links under --dest


def test_a_planted_part_link_is_never_written_through(server, tmp_path: Path) -> None:
    """A planted 07_01.amc.part symbolic link made the download append to a file outside --dest."""
    outside = tmp_path / "outside"
    outside.mkdir()
    victim = outside / "victim.txt"
    victim.write_text("precious\n")
    dest = tmp_path / "d"
    (dest / "07").mkdir(parents=True)
    (dest / "07" / "07_01.amc.part").symlink_to(victim)
    (dest / "07" / "07_02.amc").symlink_to(outside / "planted.amc")  # the final name, a link too
    r = bounded(download_cmu, ["07_01", "07_02"], dest, mirror=server.url, timeout=5)
    assert victim.read_text() == "precious\n" and sorted(p.name for p in outside.iterdir()) == ["victim.txt"]
    assert "07/07_01.amc.part is a symbolic link" in failed(r)["07/07_01.amc"]
    assert "07/07_02.amc is a symbolic link" in failed(r)["07/07_02.amc"]
    assert r.downloaded == ["07/07.asf"]
    assert (dest / "07" / "07_01.amc.part").is_symlink()  # left as it was, for its owner to look at


def test_a_hard_linked_part_is_refused(server, tmp_path: Path) -> None:
    outside = tmp_path / "victim.amc"
    outside.write_bytes(b"1\n")
    dest = tmp_path / "d"
    (dest / "07").mkdir(parents=True)
    os.link(outside, dest / "07" / "07_01.amc.part")
    r = bounded(download_cmu, ["07_01"], dest, mirror=server.url, timeout=5)
    assert "hard link to another file" in failed(r)["07/07_01.amc"]
    assert outside.read_bytes() == b"1\n"


def test_a_linked_subject_folder_is_not_written_into(server, tmp_path: Path) -> None:
    outside = tmp_path / "outside"
    outside.mkdir()
    dest = tmp_path / "d"
    dest.mkdir()
    (dest / "07").symlink_to(outside, target_is_directory=True)
    r = bounded(download_cmu, ["07_01"], dest, mirror=server.url, timeout=5)
    assert list(outside.iterdir()) == []
    assert set(failed(r)) == {"07/07.asf", "07/07_01.amc"}
    assert all("07/ is a symbolic link" in why for why in failed(r).values())
    assert server.requests == []  # refused before asking


def test_links_at_the_manifest_are_replaced_not_followed(server, tmp_path: Path) -> None:
    outside = tmp_path / "elsewhere.csv"
    outside.write_text("keep me\n")
    dest = tmp_path / "d"
    dest.mkdir()
    (dest / "MANIFEST.csv").symlink_to(outside)
    os.mkfifo(dest / "checksums.sha256")  # a FIFO where a file is written: replaced, never opened
    r = bounded(download_cmu, ["07_01"], dest, mirror=server.url, timeout=5)
    assert r.ok and outside.read_text() == "keep me\n"
    assert not (dest / "MANIFEST.csv").is_symlink() and "07/07_01.amc" in (dest / "MANIFEST.csv").read_text()
    assert (dest / "checksums.sha256").is_file()


# ---------------------------------------------------------------- 14. compressed answers and redirects


def test_a_gzip_answer_is_refused_and_not_stored(server, tmp_path: Path) -> None:
    """Content-Encoding: gzip bodies were stored raw under the motion file's name."""
    server.modes["07/07_01.amc"] = "gzip"
    r = bounded(download_cmu, ["07_01"], tmp_path / "d", mirror=server.url, timeout=5)
    assert "compressed (Content-Encoding: gzip)" in failed(r)["07/07_01.amc"]
    assert not (tmp_path / "d" / "07" / "07_01.amc").exists()
    assert files_under(tmp_path / "d" / "07") == ["07.asf"]


def test_a_redirect_to_ftp_is_said_as_such(server, tmp_path: Path) -> None:
    """It was reported as "cannot reach the mirror"."""
    server.modes["07/07.asf"] = "ftp"
    r = bounded(download_cmu, ["07_01"], tmp_path / "d", mirror=server.url, timeout=5)
    why = failed(r)["07/07.asf"]
    assert f"redirected {server.url}/07/07.asf (HTTP 302) to ftp://127.0.0.1/07/07.asf" in why
    assert "only http:// and https://" in why
    assert r.downloaded == ["07/07_01.amc"]


def test_cli_min_rate_option(server, tmp_path: Path) -> None:
    server.modes["07/07_01.amc"] = "trickle"
    from fmdistance.cli import main

    argv = ["datasets", "cmu", "--trials", "07_01", "--dest", str(tmp_path / "d"), "--mirror", server.url,
            "--timeout", "1", "--retries", "0", "--min-rate", "4096", "--no-progress"]  # fmt: skip
    rc = bounded(main, argv)
    assert rc == 1
    with pytest.raises(FMDistanceError, match="min_rate"):
        download_cmu(["07_01"], tmp_path / "e", mirror=server.url, min_rate=-1)
