"""The take and library answers of ``fmdistance serve`` (issue 27): one duration for a take everywhere, the
label CSV's metadata as real columns, and takes of rigs that are not humanoid compared with their own rig
with a one-line reason. The server runs for real on 127.0.0.1; the library is generated in code."""

from __future__ import annotations

import io

import fmdistance
import pytest

pytest.importorskip("fastapi", reason="the web extra is not installed (pip install 'fmdistance[web]')")
pytest.importorskip("uvicorn", reason="the web extra is not installed (pip install 'fmdistance[web]')")
httpx = pytest.importorskip("httpx", reason="the web tests talk HTTP with httpx (pip install httpx)")

from fmdistance import cli  # noqa: E402
from fmdistance._feature_defaults import MIXED_RIG_FEATURE_SET as CROSS_DEFAULT  # noqa: E402
from fmdistance.evaluation import resolve_protocol  # noqa: E402
from webtools import BIND_FRAMES, BIND_NAME, META_COLUMNS, Server, build_metadata_library  # noqa: E402


@pytest.fixture(scope="module")
def lib(tmp_path_factory):
    return build_metadata_library(tmp_path_factory.mktemp("metalib"))


@pytest.fixture(scope="module")
def client(lib):
    s = Server(lib["library"])
    try:
        with httpx.Client(base_url=s.url, timeout=60) as c:
            yield c
    finally:
        s.stop()


@pytest.fixture(scope="module")
def takes(client):
    return {t["name"]: t for t in client.get("/api/takes").json()["takes"]}


# ------------------------------------------------------------------------------------------------ item 1
def test_one_duration_for_a_take_the_files_frames(client, takes, lib):
    t = takes[BIND_NAME]
    m = fmdistance.read(lib["takes"] / "bvh" / f"{BIND_NAME}.bvh")
    assert t["skip_frames"] == BIND_FRAMES
    assert t["n_frames"] == m.n_frames and t["profiled_frames"] == m.n_frames - BIND_FRAMES
    assert t["duration"] == pytest.approx((m.n_frames - 1) / m.fps) == pytest.approx(m.duration)
    poses = client.get(f"/api/takes/{t['id']}/poses").json()
    assert poses["n_frames"] == t["n_frames"]  # what the player plays: (n_frames - 1) / fps too
    detail = client.get(f"/api/takes/{t['id']}").json()
    assert (detail["n_frames"], detail["duration"]) == (t["n_frames"], t["duration"])
    hits = client.get(f"/api/takes/{takes['walk_01']['id']}/neighbours", params={"k": 15}).json()["hits"]
    hit = next(h for h in hits if h["name"] == BIND_NAME)
    assert hit["duration"] == t["duration"]
    schema = client.get("/api/openapi.json").json()["components"]["schemas"]["TakeRow"]["properties"]
    assert "(n_frames - 1) / fps" in schema["duration"]["description"]


def test_info_states_the_definition(lib):
    out = io.StringIO()
    assert cli.main(["info", str(lib["takes"] / "bvh" / f"{BIND_NAME}.bvh")], out=out) == cli.EXIT_OK
    m = fmdistance.read(lib["takes"] / "bvh" / f"{BIND_NAME}.bvh")
    assert f"duration {(m.n_frames - 1) / m.fps:.3f} s ((frames - 1) / fps)" in out.getvalue()
    out = io.StringIO()
    assert cli.main(["profile", str(lib["takes"] / "bvh" / f"{BIND_NAME}.bvh")], out=out) == cli.EXIT_OK
    first = out.getvalue().splitlines()[0]  # the same frames and duration, the profiled part apart
    assert f"{m.n_frames} frames ({m.n_frames - BIND_FRAMES} profiled) at 120 fps" in first
    assert f", {(m.n_frames - 1) / m.fps:.2f} s," in first


# ------------------------------------------------------------------------------------------------ item 6
def test_metadata_columns_are_columns_not_one_json_string(client, takes, lib):
    body = client.get("/api/takes").json()
    assert body["csv_columns"] == sorted(META_COLUMNS)  # as the library stores them (JSON keys, sorted)
    assert "metadata" not in body["metadata_columns"]
    assert body["metadata_columns"][: len(META_COLUMNS)] == body["csv_columns"]
    w = takes["walk_01"]["metadata"]
    assert w["style"] == "calm" and w["actor"] == "actor1"
    assert w["session"] == "01"  # a code stays text
    assert all(isinstance(takes[s]["metadata"]["tempo"], float) for s, _ in lib["rows"])  # numbers are numbers
    assert {s: takes[s]["metadata"]["tempo"] for s, _ in lib["rows"]} == lib["tempo"]
    assert takes["crab_01"]["metadata"]["style"] is None
    info = client.get("/api/library").json()
    assert set(META_COLUMNS) <= set(info["colour_columns"]) and info["csv_columns"] == body["csv_columns"]


def test_takes_filter_by_a_metadata_column(client, takes):
    r = client.get("/api/takes", params=[("where", "style=brisk"), ("where", "actor=actor2")]).json()
    want = sorted(n for n, t in takes.items() if t["metadata"].get("style") == "brisk"
                  and t["metadata"].get("actor") == "actor2")  # fmt: skip
    assert sorted(t["name"] for t in r["takes"]) == want and r["count"] == len(want) > 0
    assert client.get("/api/takes", params={"where": "session=02"}).json()["count"] == sum(
        t["metadata"].get("session") == "02" for t in takes.values())  # fmt: skip
    assert client.get("/api/takes", params={"q": "jerky"}).json()["count"] == sum(
        t["metadata"].get("style") == "jerky" for t in takes.values())  # fmt: skip
    bad = client.get("/api/takes", params={"where": "colour=red"})
    assert bad.status_code == 400 and "COLUMN=VALUE" in bad.json()["detail"] and "style" in bad.json()["detail"]


def test_protocols_group_by_a_metadata_column(lib):
    table = fmdistance.open_library(lib["library"]).table()
    p = resolve_protocol(table, groups="actor")
    assert p.group_column == "actor" and len(set(p.fit_groups[(table.meta["actor"] == "actor1").to_numpy()])) == 1


# ------------------------------------------------------------------------------------------------ item 8
def test_a_rig_that_is_not_humanoid_is_compared_with_its_own_rig(client, takes):
    crab = takes["crab_01"]
    r = client.get(f"/api/takes/{crab['id']}/neighbours")
    assert r.status_code == 200
    body = r.json()
    assert body["feature_set"] == "61-LOG-cons-nqua-norm" and "not humanoid" in body["note"]
    assert body["hits"] == []  # no other crab
    asked = client.get(f"/api/takes/{crab['id']}/neighbours", params={"feature_set": "31-LOG-cons-nqua-norm"})
    detail = asked.json()["detail"]
    assert asked.status_code == 400 and detail.startswith("crab_01 is not humanoid (only ")
    assert "\n" not in detail and len(detail) < 250 and "dog_01" not in detail  # about this take only
    # the humans are still compared under the cross-skeleton default
    walk = client.get(f"/api/takes/{takes['walk_01']['id']}/neighbours").json()
    assert walk["feature_set"] == CROSS_DEFAULT and {"crab_01", "dog_01"}.isdisjoint(
        h["name"] for h in walk["hits"])  # fmt: skip
