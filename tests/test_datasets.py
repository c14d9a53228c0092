"""fmdistance.datasets download: the paper's 226 trials, and fetching CMU's layout resumably from a
local HTTP server on 127.0.0.1 (with Range, interruptions, a server that ignores Range, 404s)."""

from __future__ import annotations

import argparse
import contextlib
import csv
import hashlib
import io
import json
import re
import shutil
import socket
import threading
import time
import urllib.parse
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path

import pytest
from conftest import DATA, needs_cmu
from fmdistance.datasets import _download, cmu_index, download_cmu, paper226, trials_for
from fmdistance.datasets._cli import add_datasets_parser, cmd_datasets
from fmdistance.datasets.synthetic import write_demo_take
from fmdistance.errors import FMDistanceError
from fmdistance.library import Library, index_library

TIMEOUT = 5.0
#: Synthetic takes served under real CMU trial ids: (trial, kind, fps) — 07_xx are 120 fps walks, 60_01 is 60 fps salsa.
SYNTHETIC = (("07_01", "walk", 120.0), ("07_02", "run", 120.0), ("60_01", "wave", 60.0))
TRIALS = [t for t, _, _ in SYNTHETIC]
FILES = ["07/07.asf", "07/07_01.amc", "07/07_02.amc", "60/60.asf", "60/60_01.amc"]


@pytest.fixture(autouse=True)
def no_backoff(monkeypatch):
    monkeypatch.setattr(_download, "_BACKOFF_S", 0.0)


def sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


# --------------------------------------------------------------------------- the test server


class Handler(BaseHTTPRequestHandler):
    """Serves ``server.root`` with Range and If-Range, and misbehaves where the server is told to."""

    server: MirrorServer

    def log_message(self, *args) -> None:  # keep the test output clean
        pass

    def do_GET(self) -> None:
        srv = self.server
        rel = urllib.parse.unquote(self.path.split("?")[0]).lstrip("/")
        rng = self.headers.get("Range")
        with srv.lock:
            srv.requests.append((rel, rng))
            cut = srv.cuts.get(rel, 0)
            if cut > 0:
                srv.cuts[rel] = cut - 1
            drop = rel in srv.drop
            limit = srv.limit.get(rel)
            stall = srv.stall.pop(rel, 0.0)
        if stall:
            time.sleep(stall)
        if drop:  # close without any answer
            self.close_connection = True
            with contextlib.suppress(OSError):
                self.connection.shutdown(socket.SHUT_RDWR)
            return
        path = srv.root / rel
        if ".." in rel.split("/") or not path.is_file():
            self.send_error(404, "Not Found")
            return
        data = path.read_bytes()
        etag = '"' + hashlib.sha256(data).hexdigest()[:16] + '"'
        start, status = 0, 200
        if rng and not srv.ignore_range and self.headers.get("If-Range", etag) == etag:
            m = re.fullmatch(r"bytes=(\d+)-", rng.strip())
            assert m, rng
            start = int(m.group(1))
            if start >= len(data):
                self.send_response(416)
                self.send_header("Content-Range", f"bytes */{len(data)}")
                self.send_header("Content-Length", "0")
                self.end_headers()
                return
            status = 206
        body = data[start:]
        self.send_response(status)
        self.send_header("Content-Type", "application/octet-stream")
        self.send_header("Content-Length", str(len(body)))
        self.send_header("ETag", etag)
        if not srv.ignore_range:
            self.send_header("Accept-Ranges", "bytes")
        if status == 206:
            self.send_header("Content-Range", f"bytes {start}-{len(data) - 1}/{len(data)}")
        self.end_headers()
        if cut > 0:  # half the body, then the connection closes
            body = body[: len(body) // 2]
        elif limit is not None:  # never beyond byte `limit` of the file
            body = body[: max(limit - start, 0)]
        with contextlib.suppress(BrokenPipeError, ConnectionResetError):  # a client that timed out
            self.wfile.write(body)
            self.wfile.flush()


class MirrorServer(ThreadingHTTPServer):
    daemon_threads = True

    def __init__(self, root: Path) -> None:
        super().__init__(("127.0.0.1", 0), Handler)
        self.root = root
        self.lock = threading.Lock()
        self.requests: list[tuple[str, str | None]] = []
        #: path -> how many of its next answers stop half way through their body
        self.cuts: dict[str, int] = {}
        #: path -> file offset no answer goes beyond (the connection closes there)
        self.limit: dict[str, int] = {}
        self.drop: set[str] = set()
        self.stall: dict[str, float] = {}
        self.ignore_range = False

    @property
    def mirror(self) -> str:
        return f"http://127.0.0.1:{self.server_address[1]}/subjects"

    def asked(self, rel: str) -> list[str | None]:
        """The Range headers of the requests for ``subjects/rel``."""
        with self.lock:
            return [r for p, r in self.requests if p == f"subjects/{rel}"]


@contextlib.contextmanager
def serving(root: Path):
    srv = MirrorServer(root)
    thread = threading.Thread(target=srv.serve_forever, kwargs={"poll_interval": 0.05}, daemon=True)
    thread.start()
    try:
        yield srv
    finally:
        srv.shutdown()
        srv.server_close()
        thread.join(timeout=5)


@pytest.fixture(scope="module")
def synthetic_root(tmp_path_factory) -> Path:
    """``subjects/SS/SS.asf`` and ``subjects/SS/SS_TT.amc`` generated here: needs no shared data."""
    root = tmp_path_factory.mktemp("synthetic-mirror")
    for i, (trial, kind, fps) in enumerate(SYNTHETIC):
        subject = trial.split("_")[0]
        write_demo_take(root / "subjects" / subject / f"{trial}.amc", kind, seed=i, fps=fps)
    return root


@pytest.fixture
def server(synthetic_root):
    with serving(synthetic_root) as srv:
        yield srv


def source(root: Path, rel: str) -> Path:
    return root / "subjects" / rel


def get(srv: MirrorServer, dest: Path, trials=TRIALS, **kw):
    kw.setdefault("timeout", TIMEOUT)
    kw.setdefault("retries", 2)
    return download_cmu(trials, dest, mirror=srv.mirror, **kw)


def read_csv(path: Path) -> list[dict[str, str]]:
    with open(path, newline="", encoding="utf-8") as f:
        return list(csv.DictReader(f))


def assert_complete(dest: Path, root: Path, files=FILES) -> None:
    for rel in files:
        assert sha256(dest / rel) == sha256(source(root, rel)), rel
    assert not list(dest.rglob("*.part")) and not list(dest.rglob("*.part.json"))


# --------------------------------------------------------------------------- tables and trial ids


def test_paper226_has_226_trials_in_12_categories():
    t = paper226()
    assert list(t.columns) == ["trial", "category_code", "category_name", "confidence", "description"]
    assert len(t) == 226 and t.trial.is_unique
    assert t.category_code.nunique() == 12 and t.category_name.nunique() == 12
    assert set(t.confidence) <= {"high", "medium", "low"}
    trials = trials_for("paper226")
    assert len(trials) == 226 and set(trials) == set(t.trial)
    assert len({t.set_index("trial").category_code[x] for x in trials}) == 12


def test_paper226_labels_are_the_one_mapping(tmp_path):
    """labels.csv, cmu_labels and reproduce all label a trial by paper226_labels."""
    from fmdistance.datasets import paper226_labels
    from fmdistance.datasets.cmu import cmu_labels

    t = paper226()
    labels = paper226_labels()
    assert labels == dict(zip(t.trial, t.category_name, strict=True))
    t.head(5).to_csv(tmp_path / "mine.csv", index=False)
    assert paper226_labels(tmp_path / "mine.csv") == {r.trial: r.category_name for r in t.head(5).itertuples()}
    (tmp_path / "index.csv").write_text("trial,description,fps\n07_01,run/jog,120\n99_01,walk,120\n")
    # the paper's category wins over a label guessed from CMU's description
    assert cmu_labels(tmp_path / "index.csv", tmp_path / "mine.csv") == {
        "99_01": "Walking", **{r.trial: r.category_name for r in t.head(5).itertuples()}
    }


def test_cmu_index_frame_rates():
    ix = cmu_index().set_index("trial")
    assert set(ix.fps) == {60.0, 120.0} and (ix.fps == 120).mean() > 0.8
    assert ix.fps["60_01"] == 60 and ix.fps["07_01"] == 120
    assert set(paper226().trial) <= set(ix.index)


def test_package_data_matches_shared_copy():
    if not DATA.is_dir():
        pytest.skip(f"CMU data not found at {DATA}")
    here = Path(_download.__file__).parent / "data"
    assert (here / "paper226.csv").read_bytes() == (DATA / "paper226.csv").read_bytes()
    assert (here / "cmu_index.csv").read_bytes() == (DATA / "index.csv").read_bytes()


def test_trials_for_specifications(tmp_path):
    ix = cmu_index()
    assert trials_for("05") == sorted(ix.trial[ix.subject == "05"])
    assert trials_for("5") == trials_for("05")
    assert trials_for("07_02, 7_1,07_02") == ["07_01", "07_02"]
    assert trials_for(["60_01", "07_01"]) == ["07_01", "60_01"]
    assert len(trials_for("all")) == len(ix)
    assert trials_for("02,07_01") == sorted(ix.trial[ix.subject == "02"]) + ["07_01"]
    listing = tmp_path / "mine.txt"
    listing.write_text("# my trials\n07_01\n\n60_01, 60_02\n")
    assert trials_for(str(listing)) == trials_for(listing) == ["07_01", "60_01", "60_02"]
    table = tmp_path / "mine.csv"
    table.write_text("trial,label\n07_03,x\n07_01,y\n")
    assert trials_for(table) == ["07_01", "07_03"]
    for bad, message in [
        ("walk", "not a trial id"),
        ("07-01", "not a trial id"),
        ("07_01,nope", "not a trial id"),
        ("07_99", "not in CMU's index"),
        ("999", "no trials"),
        ("", "no trials"),
        (tmp_path / "missing.txt", "does not exist"),
    ]:
        with pytest.raises(FMDistanceError, match=message):
            trials_for(bad)


# --------------------------------------------------------------------------- downloading


def test_download_writes_files_manifest_and_tables(server, synthetic_root, tmp_path):
    dest = tmp_path / "cmu"
    report = get(server, dest)
    assert report.ok and report.failed == []
    assert sorted(report.downloaded) == sorted(FILES) and report.skipped == []
    assert report.bytes == sum(source(synthetic_root, f).stat().st_size for f in FILES)
    assert_complete(dest, synthetic_root)
    rows = {r["path"]: r for r in read_csv(dest / "MANIFEST.csv")}
    assert sorted(rows) == sorted(FILES)
    for rel, r in rows.items():
        assert r["sha256"] == sha256(source(synthetic_root, rel))
        assert int(r["bytes"]) == source(synthetic_root, rel).stat().st_size
        assert r["url"] == f"{server.mirror}/{rel}"
    sums = (dest / "checksums.sha256").read_text().splitlines()
    assert sorted(sums) == sorted(f"{r['sha256']}  {rel}" for rel, r in rows.items())
    assert read_csv(dest / "frame_rates.csv") == [
        {"trial": "07_01", "fps": "120"},
        {"trial": "07_02", "fps": "120"},
        {"trial": "60_01", "fps": "60"},
    ]
    labels = {r["trial"]: r["label"] for r in read_csv(dest / "labels.csv")}
    assert labels == {"07_01": "Walking", "07_02": "Walking", "60_01": "Salsa dancing"}
    assert len(server.requests) == len(FILES)  # one request per file, each ASF once


def test_rerun_skips_complete_files(server, synthetic_root, tmp_path):
    dest = tmp_path / "cmu"
    get(server, dest, progress=True)  # the bar goes to standard error
    n = len(server.requests)
    again = get(server, dest)
    assert again.ok and again.downloaded == [] and sorted(again.skipped) == sorted(FILES)
    assert again.bytes == 0 and len(server.requests) == n  # nothing asked of the server
    assert_complete(dest, synthetic_root)


def test_corrupted_local_file_is_downloaded_again(server, synthetic_root, tmp_path):
    dest = tmp_path / "cmu"
    get(server, dest)
    victim = dest / "07/07_02.amc"
    data = bytearray(victim.read_bytes())
    data[100] ^= 0x01  # same size, one bit flipped
    victim.write_bytes(bytes(data))
    (dest / "60/60_01.amc").unlink()  # and one missing
    again = get(server, dest)
    assert again.ok
    assert again.redownloaded == ["07/07_02.amc"]
    assert sorted(again.downloaded) == ["07/07_02.amc", "60/60_01.amc"]
    assert_complete(dest, synthetic_root)


def test_file_not_in_manifest_is_downloaded_again(server, synthetic_root, tmp_path):
    dest = tmp_path / "cmu"
    (dest / "07").mkdir(parents=True)
    (dest / "07/07_01.amc").write_text("not what the server has\n")
    report = get(server, dest, trials=["07_01"])
    assert report.ok and "07/07_01.amc" in report.downloaded
    assert_complete(dest, synthetic_root, ["07/07.asf", "07/07_01.amc"])


def test_interrupted_download_resumes_with_range(server, synthetic_root, tmp_path):
    rel = "07/07_01.amc"
    size = source(synthetic_root, rel).stat().st_size
    server.cuts[f"subjects/{rel}"] = 1  # the first answer stops half way
    dest = tmp_path / "cmu"
    report = get(server, dest, trials=["07_01"], retries=0)  # progress does not use up retries
    assert report.ok and report.resumed == [rel]
    assert server.asked(rel) == [None, f"bytes={size // 2}-"]
    assert report.bytes == size + source(synthetic_root, "07/07.asf").stat().st_size  # each byte received once
    assert_complete(dest, synthetic_root, ["07/07.asf", rel])
    assert read_csv(dest / "MANIFEST.csv")[1]["sha256"] == sha256(source(synthetic_root, rel))


def test_part_left_by_an_earlier_run_is_resumed(server, synthetic_root, tmp_path):
    rel = "07/07_02.amc"
    size = source(synthetic_root, rel).stat().st_size
    dest = tmp_path / "cmu"
    server.limit[f"subjects/{rel}"] = size // 3  # every answer stops there: the run gives up on it
    first = get(server, dest, trials=["07_02"], retries=1)
    assert [p for p, _ in first.failed] == [rel]
    assert "interrupted" in first.failed[0][1] and "rerun resumes" in first.failed[0][1]
    assert not (dest / rel).exists()  # never a half file under the final name
    part = dest / "07/07_02.amc.part"
    assert part.stat().st_size == size // 3
    assert rel not in {r["path"] for r in read_csv(dest / "MANIFEST.csv")}
    assert len(server.asked(rel)) == 3  # the first, and retries=1 more after each cut without progress
    server.limit.clear()
    have = part.stat().st_size
    second = get(server, dest, trials=["07_02"])
    assert second.ok and second.resumed == [rel] and second.skipped == ["07/07.asf"]
    assert server.asked(rel)[-1] == f"bytes={have}-"
    assert second.bytes == size - have
    assert_complete(dest, synthetic_root, ["07/07.asf", rel])


def test_bare_part_file_is_resumed(server, synthetic_root, tmp_path):
    rel = "60/60_01.amc"
    data = source(synthetic_root, rel).read_bytes()
    dest = tmp_path / "cmu"
    (dest / "60").mkdir(parents=True)
    (dest / "60/60_01.amc.part").write_bytes(data[:1000])  # no .part.json beside it
    report = get(server, dest, trials=["60_01"])
    assert report.ok and report.resumed == [rel]
    assert server.asked(rel) == ["bytes=1000-"]
    assert_complete(dest, synthetic_root, ["60/60.asf", rel])


def test_part_that_is_whole_or_too_long(server, synthetic_root, tmp_path):
    dest = tmp_path / "cmu"
    (dest / "07").mkdir(parents=True)
    whole = source(synthetic_root, "07/07_01.amc").read_bytes()
    (dest / "07/07_01.amc.part").write_bytes(whole)  # complete, but stopped before the rename
    (dest / "07/07_02.amc.part").write_bytes(source(synthetic_root, "07/07_02.amc").read_bytes() + b"junk")
    report = get(server, dest, trials=["07_01", "07_02"], retries=0)  # a 416 restart is not a retry
    assert report.ok
    assert server.asked("07/07_01.amc") == [f"bytes={len(whole)}-"]  # answered 416: the .part is the file
    assert len(server.asked("07/07_02.amc")) == 2  # 416, then the whole file
    assert_complete(dest, synthetic_root, ["07/07.asf", "07/07_01.amc", "07/07_02.amc"])


def test_server_that_ignores_range(server, synthetic_root, tmp_path):
    rel = "07/07_01.amc"
    data = source(synthetic_root, rel).read_bytes()
    dest = tmp_path / "cmu"
    (dest / "07").mkdir(parents=True)
    (dest / "07/07_01.amc.part").write_bytes(data[:5000])
    server.ignore_range = True  # answers 200 with the whole file
    report = get(server, dest, trials=["07_01"])
    assert report.ok and report.resumed == []
    assert server.asked(rel) == ["bytes=5000-"]
    assert (dest / rel).read_bytes() == data  # replaced, not appended
    assert_complete(dest, synthetic_root, ["07/07.asf", rel])


def test_server_that_ignores_range_and_cuts(server, synthetic_root, tmp_path):
    rel = "07/07_01.amc"
    server.ignore_range = True
    server.cuts[f"subjects/{rel}"] = 1
    report = get(server, tmp_path / "cmu", trials=["07_01"], retries=1)
    assert report.ok and len(server.asked(rel)) == 2
    assert_complete(tmp_path / "cmu", synthetic_root, ["07/07.asf", rel])


def test_file_changed_on_the_server_is_fetched_whole(server, synthetic_root, tmp_path):
    rel = "07/07_02.amc"
    data = source(synthetic_root, rel).read_bytes()
    dest = tmp_path / "cmu"
    (dest / "07").mkdir(parents=True)
    (dest / "07/07_02.amc.part").write_bytes(b"x" * 3000)  # a prefix of an older version of the file
    meta = {"url": f"{server.mirror}/{rel}", "validator": '"older-version"', "total": len(data) + 7}
    (dest / "07/07_02.amc.part.json").write_text(json.dumps(meta))
    report = get(server, dest, trials=["07_02"])
    assert report.ok and report.resumed == []  # If-Range did not match: a 200 with the whole file
    assert (dest / rel).read_bytes() == data


def test_missing_file_is_failed_and_the_others_complete(server, synthetic_root, tmp_path):
    dest = tmp_path / "cmu"
    report = get(server, dest, trials=["07_01", "07_03", "60_01"])  # 07_03 is not on this server
    assert [p for p, _ in report.failed] == ["07/07_03.amc"]
    assert "404" in report.failed[0][1] and "07/07_03.amc" in report.failed[0][1]
    assert len(server.asked("07/07_03.amc")) == 1  # a 404 is not retried
    assert sorted(report.downloaded) == ["07/07.asf", "07/07_01.amc", "60/60.asf", "60/60_01.amc"]
    assert not (dest / "07/07_03.amc").exists() and not (dest / "07/07_03.amc.part").exists()
    assert [r["trial"] for r in read_csv(dest / "frame_rates.csv")] == ["07_01", "60_01"]
    assert "failed 07/07_03.amc" in report.summary()


def test_dropped_connection_is_failed_without_stopping_the_others(server, synthetic_root, tmp_path):
    server.drop.add("subjects/07/07_02.amc")
    report = get(server, tmp_path / "cmu", retries=1)
    assert [p for p, _ in report.failed] == ["07/07_02.amc"]
    assert "cannot connect" in report.failed[0][1] and "after 2 requests" in report.failed[0][1]
    assert len(report.downloaded) == len(FILES) - 1


def test_stalled_server_times_out_and_is_retried(server, synthetic_root, tmp_path):
    server.stall["subjects/07/07_01.amc"] = 1.0
    report = get(server, tmp_path / "cmu", trials=["07_01"], timeout=0.3, retries=1)
    # the first request timed out (a 1 s stall, a 0.3 s timeout), the second was answered
    assert report.ok and len(server.asked("07/07_01.amc")) == 2 and report.downloaded == ["07/07.asf", "07/07_01.amc"]


def test_html_page_instead_of_a_file_is_failed(tmp_path):
    root = tmp_path / "mirror"
    (root / "subjects/07").mkdir(parents=True)
    (root / "subjects/07/07.asf").write_text("<!DOCTYPE html><html><body>Moved</body></html>")
    with serving(root) as srv:
        report = get(srv, tmp_path / "cmu", trials=["07_01"], retries=0)
    assert [p for p, _ in report.failed] == ["07/07.asf", "07/07_01.amc"]
    assert "web page" in report.failed[0][1]
    assert not (tmp_path / "cmu/07/07.asf").exists()


def test_empty_answer_is_failed(tmp_path):
    root = tmp_path / "mirror"
    (root / "subjects/07").mkdir(parents=True)
    (root / "subjects/07/07.asf").write_bytes(b"")
    with serving(root) as srv:
        report = get(srv, tmp_path / "cmu", trials=["07_01"], retries=0)
    assert "empty file" in dict(report.failed)["07/07.asf"]


def test_two_downloads_into_one_folder_are_refused(server, tmp_path):
    fcntl = pytest.importorskip("fcntl")
    dest = tmp_path / "cmu"
    dest.mkdir()
    with open(dest / ".fmdistance-download.lock", "a+b") as held:
        fcntl.flock(held.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        with pytest.raises(FMDistanceError, match="another download"):
            get(server, dest)
    assert get(server, dest).ok  # free again once the other run ends


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_mirror_that_refuses_connections(tmp_path):
    mirror = f"http://127.0.0.1:{free_port()}/subjects"  # nothing listens there
    with pytest.raises(FMDistanceError, match=r"cannot reach the mirror .*connection refused") as e:
        download_cmu(["07_01"], tmp_path / "cmu", mirror=mirror, retries=1, timeout=TIMEOUT)
    assert "(after 2 requests)" in str(e.value)  # retries=1, and it stops at the first file
    assert not list((tmp_path / "cmu").rglob("*.amc*"))


def test_nothing_downloaded_leaves_nothing_behind(server, tmp_path):
    """No network, or a server without the files: no empty MANIFEST.csv, tables, lock or folders."""
    mirror = f"http://127.0.0.1:{free_port()}/subjects"
    for dest in (tmp_path / "new" / "cmu", tmp_path / "existing"):
        (tmp_path / "existing").mkdir(exist_ok=True)
        with pytest.raises(FMDistanceError, match="cannot reach the mirror"):
            download_cmu(["07_01"], dest, mirror=mirror, retries=0, timeout=TIMEOUT)
    assert not (tmp_path / "new").exists()
    assert list((tmp_path / "existing").iterdir()) == []
    report = download_cmu(["05_02"], tmp_path / "gone", mirror=server.mirror, retries=0, timeout=TIMEOUT)
    assert len(report.failed) == 2 and not report.downloaded  # the server has neither 05/05.asf nor 05/05_02.amc
    assert not (tmp_path / "gone").exists()
    # once something was downloaded, the manifest stays, also after a run that fetched nothing more
    assert get(server, tmp_path / "some", trials=["07_01"]).ok
    assert read_csv(tmp_path / "some" / "MANIFEST.csv")
    get(server, tmp_path / "some", trials=["07_09"])
    assert {r["path"] for r in read_csv(tmp_path / "some" / "MANIFEST.csv")} == {"07/07.asf", "07/07_01.amc"}


def test_user_errors_are_fmdistance_errors(server, tmp_path):
    afile = tmp_path / "a-file"
    afile.write_text("")
    for kwargs, message in [
        ({"trials": ["walk"]}, "not a CMU trial id"),
        ({"trials": "07_99"}, "not in CMU's index"),
        ({"trials": []}, "no trials"),
        ({"dest": afile}, "not a folder"),
        ({"dest": afile / "sub"}, "not writable"),
        ({"mirror": "ftp://example.org/subjects"}, "http:// or https://"),
        ({"mirror": "mocap.cs.cmu.edu/subjects"}, "http:// or https://"),
        ({"retries": -1}, "retries"),
    ]:
        args = {"trials": ["07_01"], "dest": tmp_path / "cmu", "mirror": server.mirror, "timeout": TIMEOUT} | kwargs
        with pytest.raises(FMDistanceError, match=message):
            download_cmu(args.pop("trials"), args.pop("dest"), **args)
    assert server.requests == []


def test_downloaded_folder_indexes_with_labels_and_frame_rates(server, synthetic_root, tmp_path):
    dest = tmp_path / "cmu"
    assert get(server, dest).ok
    report = index_library([dest], dest / "lib.fmd", labels=dest / "labels.csv", fps_table=dest / "frame_rates.csv")
    assert report.failed == [] and report.indexed == 3
    e = Library.open(dest / "lib.fmd").entries.set_index("name")
    assert e.label.to_dict() == {"07_01": "Walking", "07_02": "Walking", "60_01": "Salsa dancing"}
    assert e.fps.to_dict() == {"07_01": 120.0, "07_02": 120.0, "60_01": 60.0}
    assert set(e.fps_source) == {"table"}


# --------------------------------------------------------------------------- the command line


def run_cli(argv: list[str]) -> tuple[int, str]:
    """As ``fmdistance datasets ...`` will run once cli.py adds the parser."""
    parser = argparse.ArgumentParser(prog="fmdistance")
    add_datasets_parser(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(argv)
    assert args.func is cmd_datasets
    out = io.StringIO()
    try:
        return args.func(args, out), out.getvalue()
    except FMDistanceError as e:
        return 1, f"fmdistance: error: {e}"


def test_cli_list_prints_trials_and_categories_without_downloading():
    code, text = run_cli(["datasets", "cmu", "--trials", "paper226", "--list"])
    assert code == 0
    rows = [ln.split("\t") for ln in text.splitlines() if not ln.startswith("#")]
    assert rows[0][:3] == ["trial", "category_code", "category_name"] and len(rows) == 227
    assert {r[1] for r in rows[1:]} == {f"A{i:02d}" for i in range(1, 13)}
    assert "# 226 trials" in text and "12 of the paper's categories" in text


def test_cli_downloads_and_reports(server, synthetic_root, tmp_path):
    dest = tmp_path / "cmu"
    argv = ["datasets", "cmu", "--trials", "07_01,60_01", "--dest", str(dest), "--mirror", server.mirror]
    code, text = run_cli(argv + ["--no-progress", "--timeout", "5"])
    assert code == 0, text
    assert "4 downloaded" in text and "--labels" in text
    assert_complete(dest, synthetic_root, ["07/07.asf", "07/07_01.amc", "60/60.asf", "60/60_01.amc"])
    code, text = run_cli(["datasets", "cmu", "--trials", "07_03", "--dest", str(dest), "--mirror", server.mirror])
    assert code == 1 and "404" in text and "rerun" in text
    code, text = run_cli(["datasets", "cmu", "--trials", "07_01"])
    assert code == 2


def test_cli_unreachable_mirror_is_a_clear_error(tmp_path):
    mirror = f"http://127.0.0.1:{free_port()}/subjects"
    argv = ["datasets", "cmu", "--trials", "07_01", "--dest", str(tmp_path / "d"), "--mirror", mirror]
    code, text = run_cli(argv + ["--retries", "0"])
    assert code == 1 and text.startswith("fmdistance: error: cannot reach the mirror") and "Traceback" not in text
    assert not (tmp_path / "d").exists()  # no empty MANIFEST.csv and friends


# --------------------------------------------------------------------------- real CMU files


@needs_cmu
def test_real_cmu_files_download_and_index(tmp_path):
    root = tmp_path / "mirror"
    root.mkdir()
    (root / "subjects").symlink_to(DATA / "asfamc", target_is_directory=True)
    trials = ["05_03", "16_15"]
    files = ["05/05.asf", "05/05_03.amc", "16/16.asf", "16/16_15.amc"]
    shared = {r["path"]: r["sha256"] for r in read_csv(DATA / "MANIFEST.csv")}
    dest = tmp_path / "cmu"
    with serving(root) as srv:
        srv.cuts["subjects/05/05_03.amc"] = 1
        report = download_cmu(trials, dest, mirror=srv.mirror, timeout=TIMEOUT, retries=1)
        assert report.ok and report.resumed == ["05/05_03.amc"]
        assert download_cmu(trials, dest, mirror=srv.mirror, timeout=TIMEOUT).skipped == files
    mine = {r["path"]: r["sha256"] for r in read_csv(dest / "MANIFEST.csv")}
    assert mine == {f: shared[f"asfamc/{f}"] for f in files}
    idx = index_library([dest], dest / "lib.fmd", labels=dest / "labels.csv", fps_table=dest / "frame_rates.csv")
    assert idx.failed == [] and idx.indexed == 2
    e = Library.open(dest / "lib.fmd").entries.set_index("name")
    assert e.label.to_dict() == {"05_03": "Ballet dancing", "16_15": "Walking"}
    assert set(e.fps) == {120.0}
    shutil.rmtree(root)
