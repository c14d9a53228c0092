"""fmdistance serve: the server started for real on 127.0.0.1, its JSON API spoken to over HTTP.

Uploads of good and bad files, the upload cap, path traversal in every route (raw and encoded), 50
concurrent requests, a re-index while it runs, and every answer checked against the library API.
"""

from __future__ import annotations

import hashlib
import http.client
import io
import shutil
import socket
import time
import warnings
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import fmdistance
import numpy as np
import pytest

pytest.importorskip("fastapi", reason="the web extra is not installed (pip install 'fmdistance[web]')")
pytest.importorskip("uvicorn", reason="the web extra is not installed (pip install 'fmdistance[web]')")
httpx = pytest.importorskip("httpx", reason="the web tests talk HTTP with httpx (pip install httpx)")

from fmdistance import analysis, cli  # noqa: E402
from fmdistance.datasets import synthetic  # noqa: E402
from fmdistance.kinematics import forward_kinematics  # noqa: E402
from fmdistance.library import index_library  # noqa: E402
from fmdistance.search import MotionSearch, restrict_for_query  # noqa: E402
from webtools import GLITCH_FRAME, GLITCH_NAME, XSS_LABEL, Server, build_library, decode_poses, query_files  # noqa: E402

CAP_MB = 2


@pytest.fixture(scope="module")
def lib(tmp_path_factory):
    d = tmp_path_factory.mktemp("weblib")
    info = build_library(d)
    info["queries"] = query_files(d / "queries")
    return info


@pytest.fixture(scope="module")
def server(lib):
    s = Server(lib["library"], "--max-upload-mb", str(CAP_MB))
    yield s
    s.stop()


@pytest.fixture(scope="module")
def client(server):
    with httpx.Client(base_url=server.url, timeout=60) as c:
        yield c


@pytest.fixture(scope="module")
def takes(client):
    return {t["name"]: t for t in client.get("/api/takes").json()["takes"]}


@pytest.fixture(scope="module")
def table(lib):
    t = fmdistance.open_library(lib["library"]).table()
    return t


def _sha(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


# ------------------------------------------------------------------------------------------------ library
def test_it_listens_on_127_0_0_1_only_by_default(server):
    assert server.host == "127.0.0.1"
    with socket.create_connection(("127.0.0.1", server.port), timeout=5):
        pass


def test_library_info_counts_entries_skeletons_and_failures(client, lib):
    info = client.get("/api/library").json()
    assert info["entries"] == lib["n_files"]
    assert info["failed"] == 1 and info["ok"] == lib["n_files"] - 1
    assert len(info["skeletons"]) == 2  # the AMC and BVH takes lay their channels out differently
    assert sum(g["entries"] for g in info["skeletons"]) == info["ok"]
    # across two skeletons the default is a body-part set, which compares them
    assert info["default_feature_set"] == "31-LOG-est-qua-norm"
    assert "61-LOG-cons-nqua-norm" in info["feature_sets"] and info["max_upload_bytes"] == CAP_MB * 2**20
    # the sets of every registered family that compares rotations: plus and move too, no marker set
    assert info["feature_sets"] == list(fmdistance.features.set_names(rotations=True))
    assert {"plus-LOG-cons-nqua-norm", "move-LOG-cons-nqua-unnorm"} <= set(info["feature_sets"])
    assert not any(f.startswith("M-") for f in info["feature_sets"])
    # file bookkeeping (stat fields, hashes) is no metadata column
    assert not {"inode", "mtime_ns", "size", "sha256"} & set(info["metadata_columns"]), info["metadata_columns"]


def test_takes_lists_every_entry_with_its_error(client, lib):
    body = client.get("/api/takes").json()
    assert body["count"] == lib["n_files"] == len(body["takes"])
    entries = fmdistance.open_library(lib["library"]).entries
    assert sorted(t["name"] for t in body["takes"]) == sorted(entries["name"])
    broken = [t for t in body["takes"] if t["status"] == "failed"]
    assert [t["name"] for t in broken] == ["broken_01"]
    assert "line 4" in broken[0]["error"] and "zero" in broken[0]["error"]
    assert body["labels"]["walk"] == 4 and body["labels"][XSS_LABEL] == 1
    ids = [t["id"] for t in body["takes"]]
    assert len(set(ids)) == len(ids) and all(len(i) == 12 and int(i, 16) >= 0 for i in ids)
    assert client.get("/api/takes", params={"status": "failed"}).json()["count"] == 1
    assert client.get("/api/takes", params={"label": "kick"}).json()["count"] == 3
    assert client.get("/api/takes", params={"q": "glitch"}).json()["takes"][0]["name"] == GLITCH_NAME


def test_take_detail_and_unknown_ids(client, takes):
    t = takes["01_01"]
    d = client.get(f"/api/takes/{t['id']}").json()
    assert d["name"] == "01_01" and d["label"] == "walk" and d["skeleton_info"]["n_joints"] == 31
    assert len(d["top_channels"]) == 8
    assert client.get("/api/takes/0123456789ab").status_code == 404
    assert client.get("/api/takes/not-an-id").status_code == 422
    failed = client.get(f"/api/takes/{takes['broken_01']['id']}").json()
    assert failed["status"] == "failed" and failed["top_channels"] == []
    r = client.get(f"/api/takes/{takes['broken_01']['id']}/energy")
    assert r.status_code == 400 and "broken_01" in r.json()["detail"]


# ------------------------------------------------------------------------------------------------ playback
def test_poses_are_the_forward_kinematics_of_the_file(client, takes, lib):
    t = takes[GLITCH_NAME]
    d = client.get(f"/api/takes/{t['id']}/poses").json()
    got = decode_poses(d)
    m = fmdistance.read(lib["takes"] / "bvh" / f"{GLITCH_NAME}.bvh", fps=120)
    want = forward_kinematics(m)
    assert got.shape == want.positions.shape == (m.n_frames, d["n_points"], 3)
    assert d["names"] == list(want.names) and d["parents"] == list(want.parents)
    assert np.abs(got - want.positions).max() <= d["scale"] * 0.5 + 1e-9
    assert np.abs(got - got[:1]).max() > 1.0  # it moves
    assert d["sides"][d["names"].index("lfemur")] == "left" and d["sides"][0] == "centre"
    amc = client.get(f"/api/takes/{takes['01_01']['id']}/poses").json()
    assert amc["n_frames"] == takes["01_01"]["n_frames"] + takes["01_01"]["skip_frames"]


def test_energy_is_figure_8_of_the_take_with_its_spike(client, takes, lib):
    t = takes[GLITCH_NAME]
    e = client.get(f"/api/takes/{t['id']}/energy").json()
    # the energy panel is Figure 8 of the paper's 5-frame filter, as the energy command makes it
    p = fmdistance.profile(lib["takes"] / "bvh" / f"{GLITCH_NAME}.bvh", fps=120, curves=True, time_base="paper")
    curves = analysis.energy_curves(p)
    assert e["frames"] == curves.index.tolist()
    np.testing.assert_allclose(e["total"], curves.sum(axis=1).to_numpy(), rtol=1e-6)
    assert [c["name"] for c in e["channels"]] == analysis.top_channels(curves, 6)
    assert [s["frame"] for s in e["spikes"]] == [GLITCH_FRAME]
    assert "lfoot.rx" in e["spikes"][0]["channels"]
    quiet = client.get(f"/api/takes/{takes['01_01']['id']}/energy").json()
    assert quiet["spikes"] == [] and len(quiet["frames"]) == takes["01_01"]["n_frames"] - 5
    assert client.get(f"/api/takes/{t['id']}/energy", params={"variant": "sideways"}).status_code == 422


# ------------------------------------------------------------------------------------------------ search
def _expected(table, query, fs, k):
    sub, mapped, note = restrict_for_query(table, fs, query)
    res = MotionSearch(feature_set=fs).fit(sub).query(mapped, k=k)
    return res["name"].tolist(), res["distance"].to_numpy(), note


@pytest.mark.parametrize(
    "fs", ["31-LOG-cons-nqua-norm", "61-LOG-cons-nqua-norm", "3-LOG-est-nqua-norm", "plus-LOG-cons-nqua-norm"]
)
def test_neighbours_are_those_of_motion_search(client, takes, table, fs):
    t = takes["02_02"]
    r = client.get(f"/api/takes/{t['id']}/neighbours", params={"k": 4, "feature_set": fs}).json()
    names, dist, note = _expected(table, int(np.flatnonzero(table.meta["name"] == "02_02")[0]), fs, 4)
    assert [h["name"] for h in r["hits"]] == names
    np.testing.assert_allclose([h["distance"] for h in r["hits"]], dist, rtol=1e-9)
    assert r["note"] == note and (note is not None) == fs.startswith("61")
    assert "02_02" not in names and [h["rank"] for h in r["hits"]] == [1, 2, 3, 4]
    assert all(h["start_s"] is None for h in r["hits"]) and r["mode"] == "take"
    assert all(takes[h["name"]]["id"] == h["id"] for h in r["hits"])


def test_bad_search_parameters_are_clear(client, takes):
    t = takes["02_02"]["id"]
    r = client.get(f"/api/takes/{t}/neighbours", params={"feature_set": "61-LOG"})
    assert r.status_code == 400 and "unknown feature set" in r.json()["detail"]
    assert client.get(f"/api/takes/{t}/neighbours", params={"k": 0}).status_code == 422


def test_upload_search_of_a_bvh_equals_the_library_api(client, lib, table):
    q = lib["queries"]["bvh"]
    before = _sha(lib["library"])
    r = client.post("/api/search", files={"file": (q.name, q.read_bytes())}, data={"k": "5"})
    assert r.status_code == 200, r.text
    body = r.json()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        names, dist, _ = _expected(table, fmdistance.profile(q), body["feature_set"], 5)
    assert [h["name"] for h in body["hits"]] == names
    np.testing.assert_allclose([h["distance"] for h in body["hits"]], dist, rtol=1e-9)
    assert body["query"]["kind"] == "upload" and body["query"]["name"] == q.name
    # a generated run among walks, slow runs and jumps: runs are among its nearest takes
    assert "run" in [h["label"] for h in body["hits"][:3]]
    poses = client.get(f"/api/uploads/{body['query']['id']}/poses").json()
    assert poses["n_frames"] == body["query"]["n_frames"]
    assert _sha(lib["library"]) == before  # nothing was written to the library
    assert client.get("/api/library").json()["entries"] == lib["n_files"]


def test_upload_search_of_an_amc_with_and_without_its_asf(client, lib):
    qs = lib["queries"]
    files = [("file", (qs["amc"].name, qs["amc"].read_bytes())), ("asf", (qs["asf"].name, qs["asf"].read_bytes()))]
    r = client.post("/api/search", files=files, data={"k": "3", "fps": "120", "feature_set": "61-LOG-cons-nqua-norm"})
    assert r.status_code == 200, r.text
    body = r.json()
    # with the seconds filter a jump and a kick are a near tie for this generated kick (9.57 and 9.86)
    assert "kick" in [h["label"] for h in body["hits"][:2]] and body["query"]["fps_source"] == "argument"
    assert body["note"] and "skeleton" in body["note"]  # 61 compares channels: the AMC group only
    r = client.post("/api/search", files={"file": (qs["amc"].name, qs["amc"].read_bytes())})
    assert r.status_code == 200, r.text
    warned = " ".join(r.json()["query"]["warnings"])
    assert "standard CMU" in warned and "120 fps assumed" in warned


def test_bad_uploads_say_what_is_wrong_with_the_file(client, lib):
    bad = lib["queries"]["bad"]
    r = client.post("/api/search", files={"file": ("my take.bvh", bad.read_bytes())})
    assert r.status_code == 400
    detail = r.json()["detail"]
    assert detail.startswith("my take.bvh:6:") and "channel" in detail and "fmdistance-upload" not in detail
    r = client.post("/api/search", files={"file": ("notes.txt", b"\x00\x01 not motion")})
    assert r.status_code == 400 and "not a BVH or AMC" in r.json()["detail"]
    r = client.post("/api/search", files={"file": ("empty.bvh", b"")})
    assert r.status_code == 400 and "empty.bvh" in r.json()["detail"]
    two = [("file", ("a.bvh", b"x")), ("asf", ("b.asf", b":version 1.10"))]
    r = client.post("/api/search", files=two)
    assert r.status_code == 400
    assert client.post("/api/search", data={"k": "3"}).status_code == 422  # no file at all
    assert client.get("/api/uploads/00000000deadbeef/poses").status_code == 404


def test_uploads_over_the_cap_are_refused(client, server):
    big = b"HIERARCHY\n" + b"0" * (CAP_MB * 2**20 + 10)
    r = client.post("/api/search", files={"file": ("big.bvh", big)})
    assert r.status_code == 413 and "MiB" in r.json()["detail"]

    # without a Content-Length (chunked), the body is counted as it arrives
    def chunks():
        yield b"--x\r\nContent-Disposition: form-data; name=\"file\"; filename=\"big.bvh\"\r\n\r\n"
        for _ in range(CAP_MB * 4):
            yield b"0" * 2**19

    r = client.post("/api/search", content=chunks(), headers={"Content-Type": "multipart/form-data; boundary=x"})
    assert r.status_code == 413
    assert client.get("/api/library").status_code == 200  # still serving


# ------------------------------------------------------------------------------------------------ map, outliers
def test_map_is_map_data_with_outliers_marked(client, table):
    m = client.get("/api/map", params={"outliers": 3}).json()
    want = analysis.map_data(table, "3-LOG-est-nqua-norm")
    assert m["axes"] == list(want.columns[2:5]) and m["pca"] is False
    assert [p["name"] for p in m["points"]] == want["name"].tolist()
    np.testing.assert_allclose([p["x"] for p in m["points"]], want["e_all"].to_numpy(), rtol=1e-9)
    scores = analysis.outlier_scores(table, feature_set=fmdistance.features.default_feature_set(table), k=5)
    top = set(scores.sort_values("rank")["name"].head(3))
    assert {p["name"] for p in m["points"] if p["outlier"]} == top
    pca = client.get("/api/map", params={"feature_set": "31-LOG-cons-nqua-norm"}).json()
    assert pca["pca"] is True and pca["axes"][0].startswith("PC1")
    r = client.get("/api/map", params={"feature_set": "61-LOG-cons-nqua-norm"})
    assert r.status_code == 400 and "skeleton" in r.json()["detail"]
    sig = client.get("/api/library").json()["skeletons"][0]["skeleton"]
    one = client.get("/api/map", params={"feature_set": "61-LOG-cons-nqua-norm", "skeleton": sig[:6]}).json()
    assert one["pca"] is True and 0 < len(one["points"]) < len(m["points"])


def test_outliers_are_outlier_scores(client, table):
    rows = client.get("/api/outliers", params={"n": 50, "k": 3}).json()
    want = analysis.outlier_scores(table, feature_set=fmdistance.features.default_feature_set(table), k=3)
    want = want.sort_values("rank")
    assert [r["name"] for r in rows] == want["name"].tolist()
    np.testing.assert_allclose([r["score"] for r in rows], want["score"].to_numpy(), rtol=1e-9)
    assert len(client.get("/api/outliers", params={"n": 2}).json()) == 2


# ------------------------------------------------------------------------------------------------ security
TRAVERSALS = [
    "/api/takes/../../etc/passwd",
    "/api/takes/..%2F..%2F..%2Fetc%2Fpasswd",
    "/api/takes/%2e%2e/%2e%2e/etc/passwd",
    "/api/takes/%252e%252e%252f%252e%252e%252fetc%252fpasswd",
    "/api/takes/..%5C..%5Cetc%5Cpasswd/poses",
    "/api/uploads/../../../etc/passwd/poses",
    "/static/../../../../../../etc/passwd",
    "/static/%2e%2e/%2e%2e/%2e%2e/%2e%2e/%2e%2e/etc/passwd",
    "/static/..%2f..%2f..%2f..%2f..%2f..%2fetc%2fpasswd",
    "/static/%2e%2e%2f%2e%2e%2f%2e%2e%2f%2e%2e%2fetc/passwd",
    "/static//etc/passwd",
    "/report/files/../../../../etc/passwd",
    "/report/files/..%2f..%2f..%2f..%2fetc%2fpasswd",
    "/report/files/%2Fetc%2Fpasswd",
    "/take/..%2f..%2f..%2fetc%2fpasswd",
    "/take/../../etc/passwd",
    "/vendor/../../../../etc/passwd",
    "/api/takes/%00",
]


def _raw_get(server, path: str) -> tuple[int, bytes]:
    """GET with the path sent byte for byte (no client-side normalisation of .. or %2e)."""
    conn = http.client.HTTPConnection(server.host, server.port, timeout=30)
    try:
        conn.putrequest("GET", path, skip_host=True, skip_accept_encoding=True)
        conn.putheader("Host", f"{server.host}:{server.port}")
        conn.endheaders()
        r = conn.getresponse()
        return r.status, r.read()
    finally:
        conn.close()


@pytest.mark.parametrize("path", TRAVERSALS)
def test_path_traversal_is_refused(server, path):
    status, body = _raw_get(server, path)
    assert status in (400, 404, 405, 422), (path, status)
    assert b"root:" not in body and b"/bin/" not in body


def test_files_are_served_only_by_their_routes(server, lib):
    assert _raw_get(server, "/static/app.css")[0] == 200
    assert _raw_get(server, "/vendor/plotly.min.js")[0] == 200
    assert _raw_get(server, "/static/../library.fmd")[0] == 404
    rel = Path(lib["library"]).name
    assert _raw_get(server, f"/static/{rel}")[0] == 404
    status, body = _raw_get(server, "/api/takes?q=../../etc/passwd")
    assert status == 200 and b"root:" not in body


def test_pages_and_their_headers(client, takes):
    for page in ("/library", "/map", "/search", "/outliers", "/report", "/api", f"/take/{takes['01_01']['id']}"):
        r = client.get(page)
        assert r.status_code == 200 and r.headers["content-type"].startswith("text/html"), page
        assert "default-src 'self'" in r.headers["content-security-policy"]
        assert "http://" not in r.text and "https://" not in r.text  # no CDN
    assert client.get("/take/0123456789ab").status_code == 404
    home = client.get("/", follow_redirects=True)
    assert home.status_code == 200 and str(home.url).endswith("/library")
    spec = client.get("/api/openapi.json").json()
    for route in ("/api/takes", "/api/takes/{take_id}/poses", "/api/search", "/api/map", "/api/outliers"):
        assert route in spec["paths"]


def test_fifty_concurrent_requests(client, server, takes):
    ids = [t["id"] for t in takes.values() if t["status"] == "ok"][:10]
    paths = []
    for i in range(50):
        tid = ids[i % len(ids)]
        paths.append([f"/api/takes/{tid}/poses", f"/api/takes/{tid}/neighbours?k=3", f"/api/takes/{tid}/energy",
                      "/api/takes", f"/api/takes/{tid}"][i % 5])  # fmt: skip
    with httpx.Client(base_url=server.url, timeout=120) as c, ThreadPoolExecutor(50) as pool:
        results = list(pool.map(lambda p: (p, c.get(p)), paths))
    bad = [(p, r.status_code) for p, r in results if r.status_code != 200]
    assert not bad, bad
    poses = {}
    for p, r in results:
        if p.endswith("/poses"):
            poses.setdefault(p, r.json()["data"])
            assert r.json()["data"] == poses[p]  # the same answer, however many asked at once


def test_a_reindex_while_running_is_picked_up(lib, tmp_path):
    d = tmp_path / "grow"
    shutil.copytree(lib["takes"] / "amc", d / "takes")
    path = d / "lib.fmd"
    index_library([d / "takes"], path, fps=120, progress=False)
    s = Server(path)
    try:
        with httpx.Client(base_url=s.url, timeout=60) as c:
            n = c.get("/api/library").json()["entries"]
            synthetic.write_demo_take(d / "takes" / "09_01.amc", "jump", seed=99)
            time.sleep(0.01)
            index_library([d / "takes"], path, fps=120, progress=False)
            body = c.get("/api/takes").json()
            assert body["count"] == n + 1 and "09_01" in [t["name"] for t in body["takes"]]
            new = next(t for t in body["takes"] if t["name"] == "09_01")
            assert c.get(f"/api/takes/{new['id']}/poses").status_code == 200
            # a BVH against this AMC-only library: the default per-channel set has no entry of its skeleton
            q = lib["queries"]["bvh"]
            r = c.post("/api/search", files={"file": (q.name, q.read_bytes())}).json()
            assert "feature_set" in r, r
            assert r["feature_set"] == "31-LOG-est-qua-norm" and "compares channels" in r["note"]
            assert len(r["hits"]) == min(10, n + 1)
            r = c.post("/api/search", files={"file": (q.name, q.read_bytes())},
                       data={"feature_set": "61-LOG-cons-nqua-norm"})  # fmt: skip
            assert r.status_code == 400 and "compares channel by channel" in r.json()["detail"]
    finally:
        s.stop()


def test_the_report_is_built_on_request_and_served(client):
    assert client.get("/api/report").json()["status"] in ("none", "building", "ready")
    r = client.post("/api/report")
    assert r.status_code == 202 and r.json()["status"] in ("building", "ready")
    deadline = time.monotonic() + 240
    while time.monotonic() < deadline:
        s = client.get("/api/report").json()
        if s["status"] != "building":
            break
        time.sleep(1)
    assert s["status"] == "ready", s
    page = client.get(s["url"])
    assert page.status_code == 200 and "Confusion matrix of 31-LOG-est-qua-norm" in page.text
    map3d = client.get("/report/files/map3d.html")
    assert map3d.status_code == 200 and "'unsafe-inline'" in map3d.headers["content-security-policy"]
    assert "'unsafe-inline'" not in client.get("/library").headers["content-security-policy"].split("script-src")[1]
    assert client.get("/report/files/library.fmd").status_code == 404


# ------------------------------------------------------------------------------------------------ command line
def test_serve_warns_for_other_hosts_and_passes_its_options(monkeypatch, lib, capsys):
    import fmdistance.web as web

    seen = {}
    monkeypatch.setattr(web, "serve", lambda library, **kw: seen.update(kw, library=library))
    args = ["serve", "--library", str(lib["library"]), "--host", "0.0.0.0", "--port", "9999", "--max-upload-mb", "3"]
    assert cli.main(args, out=io.StringIO()) == 0
    assert "warning" in capsys.readouterr().err
    assert seen["host"] == "0.0.0.0" and seen["port"] == 9999 and seen["max_upload_bytes"] == 3 * 2**20
    assert seen["open_browser"] is False
    assert cli.main(["serve", "--library", str(lib["library"])], out=io.StringIO()) == 0
    assert seen["host"] == "127.0.0.1" and seen["port"] == 8765 and not capsys.readouterr().err


def test_serve_errors_are_clear(lib, tmp_path, capsys):
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen(1)
        port = busy.getsockname()[1]
        assert cli.main(["serve", "--library", str(lib["library"]), "--port", str(port)], out=io.StringIO()) == 1
    assert "cannot listen" in capsys.readouterr().err
    assert cli.main(["serve", "--library", str(tmp_path / "none.fmd")], out=io.StringIO()) == 1
    assert "none.fmd" in capsys.readouterr().err
    with pytest.raises(SystemExit) as e:
        cli.main(["serve", "--library", str(lib["library"]), "--port", "70000"])
    assert e.value.code == 2
