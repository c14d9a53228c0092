"""Hostile input, built cheaply in code: planted pickles and damaged caches, compressed bombs (with a
small memory limit set for the test), requests a hostile web page can make a browser send, uploads
that would cost too much, and command-line output paths that are the wrong kind of thing."""

from __future__ import annotations

import gzip
import io
import json
import lzma
import os
import pickle
import shutil
import subprocess
import sys
import warnings
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmdistance.cli import EXIT_INPUT, EXIT_OK, main
from fmdistance.datasets import synthetic
from fmdistance.errors import FMDistanceWarning, TooLargeError
from fmdistance.io import array_limit, read
from fmdistance.library import Library, index_library
from fmdistance.search._cache import FeatureCache


def run(argv) -> tuple[int, str]:
    out = io.StringIO()
    rc = main([str(a) for a in argv], out=out)
    return rc, out.getvalue()


def run_child(*argv, env=None) -> subprocess.CompletedProcess:
    """``python -m fmdistance ARGV`` in its own process (an abort would kill it, not the tests)."""
    e = os.environ.copy() | (env or {})
    return subprocess.run([sys.executable, "-m", "fmdistance", *map(str, argv)], capture_output=True, text=True,
                          env=e, timeout=300)  # fmt: skip


@pytest.fixture(scope="module")
def lib(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("hostile")
    made = synthetic.write_demo_library(folder / "takes", per_class=2, formats=("bvh",), glitches=False)
    out = folder / "lib.fmd"
    index_library([folder / "takes"], out, labels={p.stem: k for p, k in made}, progress=False)
    synthetic.write_demo_take(folder / "query.bvh", "run", seed=99, glitches=False)
    return out


@pytest.fixture()
def fresh(lib, tmp_path, monkeypatch) -> Path:
    """The library with an empty cache (beside it; the user cache in this test's folder)."""
    monkeypatch.setenv("FMDISTANCE_CACHE_DIR", str(tmp_path / "user-cache"))
    shutil.rmtree(lib.parent / f".{lib.name}.cache", ignore_errors=True)
    return lib


def cache_dir(lib: Path) -> Path:
    return lib.parent / f".{lib.name}.cache"


class Hits(list):
    """(name, distance) rows that compare equal with float32 distances within 1e-5."""

    def __eq__(self, other) -> bool:
        return [n for n, _ in self] == [n for n, _ in other] and np.allclose(
            [d for _, d in self], [d for _, d in other], rtol=1e-5
        )


def search(lib: Path, query: str) -> Hits:
    rc, text = run(["search", query, "-l", lib, "-k", "4", "-O", "json"])
    assert rc == EXIT_OK, text
    return Hits((r["name"], r["distance"]) for r in json.loads(text))


def cached(lib: Path, query: str) -> Hits | None:
    from fmdistance.search._fast import cached_query

    hit = cached_query(lib, query, feature_set="61-LOG-cons-nqua-norm", k=4)
    return None if hit is None else Hits((r["name"], r["distance"]) for r in hit.rows)


# ------------------------------------------------------------------------------------------------ 1. no pickle
class _Plant:
    """Unpickling this creates a file (what a planted pickle could do)."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return (open, (str(self.marker), "w"))


def test_a_planted_pickle_in_the_cache_is_never_run(fresh, tmp_path):
    query = str(fresh.parent / "query.bvh")
    want_file, want_entry = search(fresh, query), search(fresh, "walk_01")  # fill the cache
    files = sorted(cache_dir(fresh).iterdir())
    assert any(p.name.endswith(".fm.json") for p in files) and not any(p.suffix == ".pkl" for p in files)
    marker = tmp_path / "pwned"
    payload = pickle.dumps(_Plant(marker))
    for p in files:
        if p.suffix == ".npy":  # an object array: np.load would unpickle it if allowed to
            np.save(p, np.array([_Plant(marker)], dtype=object), allow_pickle=True)
        elif p.name.endswith(".json") and not p.name.endswith((".fm.json", "meta.json")):
            stem = p.name[: -len(".json")]
            (p.parent / f"{stem}.fm.pkl").write_bytes(payload)  # where the old cache kept the transformer
            (p.parent / f"{stem}.pkl").write_bytes(payload)
    assert search(fresh, query) == want_file  # the full way, cache rewritten
    assert search(fresh, "walk_01") == want_entry
    assert not marker.exists()


def test_the_transformer_comes_back_from_json_and_npy(fresh):
    from fmdistance import profile
    from fmdistance.search import MotionSearch

    query = fresh.parent / "query.bvh"
    search(fresh, str(query))
    cache = FeatureCache(fresh)
    key = next(p.name.split(".")[1] for p in cache_dir(fresh).iterdir() if p.name.endswith(".fm.json"))
    fm = cache.transformer(key)
    table = Library.open(fresh).table()
    want = MotionSearch().fit(table).transformer_.transform([profile(query)])
    np.testing.assert_allclose(fm.transform([profile(query)]), want, rtol=1e-12)


# ------------------------------------------------------------------------------------------------ 7. damaged caches
def _damage(p: Path, how: str) -> None:
    data = p.read_bytes()
    if how == "empty":
        p.write_bytes(b"")
    elif how == "truncated":
        p.write_bytes(data[: max(len(data) // 2, 1)])
    elif how == "garbage":
        p.write_bytes(bytes(range(256)) * 4)
    elif how == "nan" and p.suffix == ".npy":
        a = np.load(p)
        np.save(p, np.full(a.shape, np.nan, dtype=a.dtype if a.dtype.kind == "f" else np.float64))
    elif how == "shape" and p.suffix == ".npy":
        np.save(p, np.load(p)[:-1])
    elif p.suffix == ".json":  # nan / shape of a manifest: counts that do not match the arrays
        d = json.loads(data)
        if "n" in d:
            d["n"] = int(d["n"]) + 1
        if "columns" in d:
            d["columns"] = d["columns"][:-1]
        p.write_text(json.dumps(d))


ROLES = {
    "meta": "meta.json", "names": "names.npy", "paths": "paths.npy", "matrix": "{key}.npy", "rows": "{key}.rows.npy",
    "manifest": "{key}.json", "fm": "{key}.fm.json", "fm_arrays": "{key}.fm.npy",
}  # fmt: skip


@pytest.mark.parametrize("how", ["empty", "truncated", "garbage", "nan", "shape"])
def test_a_damaged_cache_file_is_rebuilt_never_a_traceback(fresh, how):
    query = str(fresh.parent / "query.bvh")
    want_file, want_entry = search(fresh, query), search(fresh, "walk_01")
    assert cached(fresh, query) == want_file
    cache = FeatureCache(fresh)
    key = next(p.name.split(".")[1] for p in cache_dir(fresh).iterdir() if p.name.endswith(".fm.json"))
    paths = {role: cache_dir(fresh) / f"{cache.generation}.{name.format(key=key)}" for role, name in ROLES.items()}
    for role, p in paths.items():  # each file alone: the cache says it cannot answer (the full way then does)
        good = p.read_bytes()
        _damage(p, how)
        assert p.read_bytes() != good, role
        assert cached(fresh, query) is None, role
        p.write_bytes(good)
    for p in paths.values():
        _damage(p, how)
    assert search(fresh, "walk_01") == want_entry
    assert search(fresh, query) == want_file
    assert cached(fresh, query) == want_file  # written again, whole


# ------------------------------------------------------------------------------------------------ 6. bombs
BVH_HEAD = ("HIERARCHY\nROOT hips\n{\n OFFSET 0 0 0\n CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation "
            "Yrotation\n JOINT knee\n {\n  OFFSET 0 -4 0\n  CHANNELS 3 Zrotation Xrotation Yrotation\n  End Site\n"
            "  {\n   OFFSET 0 -4 0\n  }\n }\n}\nMOTION\nFrames: {n}\nFrame Time: 0.01\n")  # fmt: skip


def bvh_bomb(path: Path, frames: int, opener=lzma.open) -> Path:
    """A compressed BVH of ``frames`` frames of 9 channels: a few KB holding frames x 9 x 8 bytes of values."""
    with opener(path, "wt") as f:
        f.write(BVH_HEAD.replace("{n}", str(frames)))
        line = " ".join(f"{v:.1f}" for v in range(9)) + "\n"
        f.write(line * frames)
    return path


@pytest.mark.parametrize("opener,suffix", [(lzma.open, ".bvh.xz"), (gzip.open, ".bvh.gz")])
def test_a_compressed_bvh_bomb_is_a_clear_error(tmp_path, opener, suffix):
    bomb = bvh_bomb(tmp_path / f"bomb{suffix}", 40_000, opener)  # 2.9 MB of frames, a few KB on disk
    assert bomb.stat().st_size < 50_000
    with array_limit(1 << 20), pytest.raises(TooLargeError, match=r"more than 1 MiB.*FMDISTANCE_MAX_ARRAY_MB"):
        read(bomb)
    assert read(bomb).n_frames == 40_000  # the default limit: read
    r = run_child("info", bomb, env={"FMDISTANCE_MAX_ARRAY_MB": "1"})
    assert r.returncode == EXIT_INPUT and "Traceback" not in r.stderr and bomb.name in r.stderr, r.stderr
    assert "more than 1 MiB" in r.stderr
    r = run_child("profile", bomb, env={"FMDISTANCE_MAX_ARRAY_MB": "1"})  # profile streams: no limit needed
    assert r.returncode == EXIT_OK, r.stderr


def test_an_amc_bomb_is_a_clear_error(tmp_path):
    take = synthetic.write_demo_take(tmp_path / "t" / "01_01.amc", "walk", seed=1, glitches=False)
    text = take.read_text()
    head, body = text.split("\n1\n", 1)
    frame = "\n".join(body.split("\n2\n", 1)[0].splitlines()) + "\n"
    bomb = tmp_path / "t" / "01_02.amc.xz"
    with lzma.open(bomb, "wt") as f:
        f.write(head + "\n")
        for i in range(1, 20_001):
            f.write(f"{i}\n{frame}")
    with array_limit(1 << 20), pytest.raises(TooLargeError, match="more than 1 MiB"):
        read(bomb, asf=tmp_path / "t" / "01.asf")


def _npz_declaring(path: Path, shape: tuple[int, ...], real_rows: int = 4) -> Path:
    """An .npz whose poses.npy header declares ``shape`` but holds only a few rows."""
    buf = io.BytesIO()
    np.lib.format.write_array_header_1_0(buf, {"descr": "<f8", "fortran_order": False, "shape": shape})
    buf.write(np.zeros((real_rows, shape[1])).tobytes())
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("poses.npy", buf.getvalue())
        b = io.BytesIO()
        np.save(b, np.array(120.0))
        z.writestr("mocap_framerate.npy", b.getvalue())
    return path


def test_an_npz_declaring_a_huge_array_is_refused_before_it_is_allocated(tmp_path):
    bomb = _npz_declaring(tmp_path / "bomb.npz", (10**9, 156))  # 1.2 TB declared
    with pytest.raises(TooLargeError, match=r"'poses' declares \(1000000000, 156\)"):
        read(bomb)
    r = run_child("info", bomb)
    assert r.returncode == EXIT_INPUT and "Traceback" not in r.stderr and "poses" in r.stderr, r.stderr


def test_an_npz_gz_bomb_is_refused_once_over_the_limit(tmp_path):
    raw = io.BytesIO()
    np.savez(raw, poses=np.zeros((4000, 156)), trans=np.zeros((4000, 3)), mocap_framerate=120.0)
    bomb = tmp_path / "bomb.npz.gz"
    bomb.write_bytes(gzip.compress(raw.getvalue()))
    with array_limit(1 << 20), pytest.raises(TooLargeError, match=r"decompressed file holds more than 1\.0 MiB"):
        read(bomb)
    assert read(bomb).n_frames == 4000


def test_index_streams_a_bomb_within_a_limit_that_its_frames_exceed(tmp_path):
    takes = tmp_path / "takes"
    synthetic.write_demo_library(takes, per_class=1, formats=("bvh",), glitches=False)
    bvh_bomb(takes / "bomb.bvh.xz", 40_000)
    r = run_child("index", takes, "-o", tmp_path / "lib.fmd", "--jobs", "2", env={"FMDISTANCE_MAX_ARRAY_MB": "1"})
    assert r.returncode in (EXIT_OK, EXIT_INPUT) and "Traceback" not in r.stderr, r.stderr
    e = Library.open(tmp_path / "lib.fmd").entries.set_index("name")
    assert len(e) == 7 and (e["status"] == "ok").all(), e["error"]  # profiled as the frames come
    assert e.loc["bomb.bvh", "n_frames"] == 40_000


def test_a_zero_frame_npz_is_read_and_refused_clearly_when_profiled(tmp_path):
    p = tmp_path / "empty.npz"
    np.savez(p, poses=np.zeros((0, 156)), trans=np.zeros((0, 3)), mocap_framerate=120.0)
    assert read(p).n_frames == 0
    rc, _ = run(["info", p])
    assert rc == EXIT_OK
    r = run_child("profile", p)
    assert r.returncode == EXIT_INPUT and "Traceback" not in r.stderr and "frame" in r.stderr, r.stderr


# ------------------------------------------------------------------------------------------------ 7., 8. the CLI
def test_output_paths_of_the_wrong_kind_are_clear_errors(lib, tmp_path, capsys):
    a_file = tmp_path / "a_file"
    a_file.write_text("x")
    take = lib.parent / "query.bvh"
    cases = [
        (["report", "--library", lib, "-o", a_file], "is a file"),
        (["report", "--library", lib, "-o", "/dev/null"], "not a folder"),
        (["report", "--library", lib, "-o", tmp_path / "no" / "such" / "dir"], "does not exist"),
        (["energy", take, "-o", tmp_path], "is a folder"),
        (["energy", take, "-o", tmp_path / "missing" / "e.png"], "does not exist"),
        (["energy", take, "-o", "/dev/null"], "not a regular file"),
        (["demo", "--out", a_file, "--per-class", "1"], "is a file"),
    ]
    before = sorted(os.listdir("/dev"))
    for argv, says in cases:
        rc, _ = run(argv)
        err = capsys.readouterr().err
        assert rc == EXIT_INPUT and says in err and "Traceback" not in err, (argv, err)
    assert sorted(os.listdir("/dev")) == before  # no lock or temporary file beside /dev/null
    assert sorted(os.listdir(tmp_path)) == ["a_file"]


def test_bounds_in_messages_are_the_ones_checked(lib, capsys):
    for k in ("-1", "0"):
        with pytest.raises(SystemExit):
            main(["search", "walk_01", "-l", str(lib), "-k", k])
        assert ">= 1" in capsys.readouterr().err


def test_jobs_beyond_the_machine_are_capped_with_a_note(tmp_path):
    from fmdistance.library._index import max_jobs

    takes = tmp_path / "takes"
    synthetic.write_demo_library(takes, per_class=1, formats=("bvh",), glitches=False)
    report = index_library([takes], tmp_path / "lib.fmd", jobs=100_000, progress=False)
    assert report.jobs == max_jobs() and any("100000 is more than this machine can use" in n for n in report.notes)


def test_index_on_a_damaged_library_offers_rebuild(tmp_path, capsys):
    takes = tmp_path / "takes"
    synthetic.write_demo_library(takes, per_class=1, formats=("bvh",), glitches=False)
    (tmp_path / "lib.fmd").write_bytes(b"PAR1 not really")
    rc, _ = run(["index", takes, "-o", tmp_path / "lib.fmd"])
    assert rc == EXIT_INPUT and "--rebuild" in capsys.readouterr().err
    rc, _ = run(["index", takes, "-o", tmp_path / "lib.fmd", "--rebuild"])
    assert rc == EXIT_OK and len(Library.open(tmp_path / "lib.fmd").entries) == 6


def test_unknown_asf_bone_keywords_warn_once_per_file(tmp_path):
    from fmdistance.io import read_asf

    take = synthetic.write_demo_take(tmp_path / "01_01.amc", "walk", seed=1, glitches=False)
    asf = tmp_path / "01.asf"
    with warnings.catch_warnings(record=True) as clean:
        warnings.simplefilter("always")
        read_asf(asf)
    assert not [w for w in clean if issubclass(w.category, FMDistanceWarning)]
    text = asf.read_text().replace("   dof ", "   colour red\n   weight 3\n   dof ")
    assert text.count("colour red") > 3
    asf.write_text(text)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        read_asf(asf)
    said = [str(w.message) for w in caught if issubclass(w.category, FMDistanceWarning)]
    assert len(said) == 1 and "'colour'" in said[0] and "'weight'" in said[0] and asf.name in said[0]
    with pytest.warns(FMDistanceWarning, match="'colour'"):
        assert read(take, asf=asf).n_frames > 0


# ------------------------------------------------------------------------------------------------ 2-5. the web app
@pytest.fixture(scope="module")
def web(lib):
    pytest.importorskip("fastapi", reason="the web extra is not installed")
    from fastapi.testclient import TestClient
    from fmdistance.web._app import create_app
    from fmdistance.web._uploads import UploadLimits

    app = create_app(lib, upload_limits=UploadLimits(max_channels=80, max_frames=5000, seconds=120))
    with TestClient(app, base_url="http://127.0.0.1:8765") as c:
        yield c


def _upload(web, path: Path, **headers):
    return web.post("/api/search", files={"file": (path.name, path.read_bytes())}, data={"k": "3"}, headers=headers)


@pytest.mark.parametrize("host", ["evil.example.com:8765", "evil.example.com", "127.0.0.1.evil.example", "", "x:y:z"])
def test_requests_for_another_host_are_refused(web, host):
    r = web.get("/api/takes", headers={"Host": host})
    assert r.status_code == 421 and "answers only to" in r.json()["detail"]
    assert "takes" not in r.text


@pytest.mark.parametrize("host", ["127.0.0.1:8765", "localhost:8765", "LOCALHOST", "[::1]:8765"])
def test_requests_for_this_machine_are_served(web, host):
    assert web.get("/api/library", headers={"Host": host}).status_code == 200


def test_serve_answers_to_the_host_it_listens_on_and_allowed_names():
    pytest.importorskip("fastapi", reason="the web extra is not installed")
    from fmdistance.web._app import allowed_hosts

    assert "10.1.2.3" in allowed_hosts("10.1.2.3") and "evil.example.com" not in allowed_hosts("10.1.2.3")
    assert "mocap.lan" in allowed_hosts("0.0.0.0", ["mocap.lan"]) and "*ip*" in allowed_hosts("0.0.0.0")
    assert "*ip*" not in allowed_hosts("127.0.0.1")


@pytest.mark.parametrize("headers", [
    {"Origin": "http://evil.example.com"},
    {"Origin": "null"},
    {"Origin": "http://127.0.0.1:9999"},  # another port is another origin
    {"Sec-Fetch-Site": "cross-site"},
    {"Sec-Fetch-Site": "same-site"},
])  # fmt: skip
def test_cross_origin_state_changes_and_uploads_are_refused(web, lib, headers):
    r = web.post("/api/report", headers=headers)
    assert r.status_code == 403, r.text
    assert web.get("/api/report").json()["status"] == "none"  # nothing started
    r = _upload(web, lib.parent / "query.bvh", **headers)
    assert r.status_code == 403, r.text


def test_a_report_request_with_a_form_body_is_refused(web):
    for kind in ("text/plain", "application/x-www-form-urlencoded", "multipart/form-data; boundary=x"):
        r = web.post("/api/report", content=b"a=b", headers={"Content-Type": kind})
        assert r.status_code == 415, (kind, r.text)
    assert web.get("/api/report").json()["status"] == "none"


def test_a_same_origin_upload_is_served(web, lib):
    r = _upload(web, lib.parent / "query.bvh", Origin="http://127.0.0.1:8765", **{"Sec-Fetch-Site": "same-origin"})
    assert r.status_code == 200, r.text
    assert r.json()["query"]["name"] == "query.bvh" and len(r.json()["hits"]) == 3


def _bvh_of_channels(path: Path, joints: int, frames: int = 10) -> Path:
    body = "".join(f"{' ' * i}JOINT j{i}\n{' ' * i}{{\n{' ' * i} OFFSET 0 1 0\n{' ' * i} CHANNELS 3 Zrotation "
                   "Xrotation Yrotation\n" for i in range(joints))  # fmt: skip
    close = "".join(f"{' ' * i}}}\n" for i in reversed(range(joints)))
    head = (f"HIERARCHY\nROOT r\n{{\n OFFSET 0 0 0\n CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation "
            f"Yrotation\n{body} End Site\n {{\n  OFFSET 0 1 0\n }}\n{close}}}\nMOTION\nFrames: {frames}\n"
            "Frame Time: 0.01\n")  # fmt: skip
    row = " ".join(["0.5"] * (6 + 3 * joints)) + "\n"
    path.write_text(head + row * frames)
    return path


def test_an_upload_over_the_channel_or_frame_limit_is_refused_before_it_is_read(web, tmp_path):
    r = _upload(web, _bvh_of_channels(tmp_path / "wide take.bvh", 30))  # 96 channels > 80
    assert r.status_code == 400 and "96 channels" in r.json()["detail"] and "wide take.bvh" in r.json()["detail"]
    r = _upload(web, _bvh_of_channels(tmp_path / "long.bvh", 2, frames=6000))
    assert r.status_code == 400 and "6,000 frames" in r.json()["detail"]


def test_upload_errors_never_name_the_server_temporary_folder(web, tmp_path):
    bad = tmp_path / "my take.bvh"
    bad.write_text("HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0 zero\n}\n")
    r = _upload(web, bad)
    detail = r.json()["detail"]
    assert r.status_code == 400 and detail.startswith("my take.bvh") and "fmdistance-upload" not in detail
    assert "/tmp" not in detail and str(tmp_path) not in detail


def test_an_upload_is_read_within_the_time_memory_and_concurrency_limits(lib, tmp_path):
    from fmdistance.web._uploads import UploadBusy, UploadFailed, UploadLimits, UploadReader

    take = lib.parent / "query.bvh"
    tmp = Path(os.path.dirname(take))
    got = UploadReader(UploadLimits()).read(take, None, None, "q.bvh")
    assert got["facts"]["n_frames"] > 0 and got["profile"].skeleton.signature
    with pytest.raises(UploadFailed, match=r"q\.bvh: reading it took longer than this server allows"):
        UploadReader(UploadLimits(seconds=0.001)).read(take, None, None, "q.bvh")
    with pytest.raises(UploadFailed, match=r"q\.bvh: reading it needs more memory than this server gives"):
        big = _bvh_of_channels(tmp_path / "big.bvh", 10, frames=3000)  # 36 x 3000 x 8 bytes = 864 kB of frames
        UploadReader(UploadLimits(memory_bytes=1 << 20)).read(big, None, None, "q.bvh")
    reader = UploadReader(UploadLimits(concurrent=1, seconds=0.5))
    with reader.hold(), pytest.raises(UploadBusy, match="try again"):
        reader.read(take, None, None, "q.bvh")
    assert reader.read(take, None, None, "q.bvh")["facts"] == got["facts"]  # the slot is back
    assert tmp.is_dir()


def test_a_report_of_an_older_library_generation_is_stale_not_ready(lib, tmp_path):
    pytest.importorskip("fastapi", reason="the web extra is not installed")
    from fmdistance.web._state import LibraryState

    copy = tmp_path / "lib.fmd"
    shutil.copy2(lib, copy)
    state = LibraryState(copy)
    old = state.snapshot()
    st = copy.stat()
    os.utime(copy, ns=(st.st_atime_ns, st.st_mtime_ns + 10**9))  # indexed again meanwhile
    assert state.snapshot() is not old  # the server sees the new generation...
    state.report.start(old)  # ...while a report of the old one is still being built
    state.report.wait()
    assert state.report.check() == "stale"  # (a report of the current generation is "ready": test_web)
    state.close()



# ------------------------------------------------------------------------------------------------ 10. CI skips
def test_under_ci_an_unexpected_skip_fails_and_an_expected_one_does_not(tmp_path):
    tests = Path(__file__).parent
    (tmp_path / "test_skips.py").write_text(
        "import pytest\n"
        "def test_needs_a_browser():\n    pytest.skip('no chromium found (apt-get install chromium)')\n"
        "def test_needs_a_mount():\n    pytest.skip('unshare is not installed: no small file system to fill')\n"
        "def test_runs():\n    pass\n"
    )
    (tmp_path / "test_extra.py").write_text("import pytest\npytest.importorskip('no_such_module_fmd')\n")
    path = os.pathsep.join([str(tests), os.environ.get("PYTHONPATH", "")])
    argv = [sys.executable, "-m", "pytest", "-p", "conftest", "-p", "no:cacheprovider", "-q", str(tmp_path)]
    results = {}
    for ci in ("true", ""):
        env = os.environ | {"CI": ci, "PYTHONPATH": path}
        results[ci] = subprocess.run(argv, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=120)
    strict, lax = results["true"], results[""]
    assert strict.returncode == 1, strict.stdout
    assert "1 failed, 1 passed, 2 skipped" in strict.stdout and "CI does not expect" in strict.stdout
    assert "skipped: 2 (CI=true" in strict.stdout and "FAILED (skipped, which CI does not expect): test_extra.py" \
        in strict.stdout
    assert lax.returncode == 0 and "1 passed, 3 skipped" in lax.stdout and "skipped: 3" in lax.stdout, lax.stdout
