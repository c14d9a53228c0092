"""The command line's feature cache (search._cache, search._fast) and approximate search (search._ann)."""

from __future__ import annotations

import io
import json

import numpy as np
import pytest
from fmdistance.cli import EXIT_OK, main
from fmdistance.datasets import synthetic
from fmdistance.library import Library
from fmdistance.search import MotionSearch, _ann, nearest
from fmdistance.search._cache import FeatureCache, generation

faiss = pytest.importorskip("faiss", reason="faiss-cpu is not installed (the 'ann' extra): approximate search")


def run(argv):
    out = io.StringIO()
    rc = main(argv, out=out)
    return rc, out.getvalue()


@pytest.fixture()
def library(tmp_path, monkeypatch):
    monkeypatch.setenv("FMDISTANCE_CACHE_DIR", str(tmp_path / "user-cache"))
    takes = synthetic.write_demo_library(tmp_path / "takes", per_class=3, formats=("bvh",))
    (tmp_path / "labels.csv").write_text("trial,label\n" + "".join(f"{p.stem},{k}\n" for p, k in takes))
    rc, text = run(["index", str(tmp_path / "takes"), "-o", str(tmp_path / "lib.fmd"),
                    "--labels", str(tmp_path / "labels.csv")])  # fmt: skip
    assert rc == EXIT_OK, text
    return tmp_path / "lib.fmd"


def cache_files(lib):
    d = lib.parent / f".{lib.name}.cache"
    return sorted(p.name for p in d.iterdir()) if d.exists() else []


def search_json(lib, *extra):
    rc, text = run(["search", "walk_01", "-l", str(lib), "-k", "4", "-O", "json", *extra])
    assert rc == EXIT_OK, text
    return json.loads(text)


def test_the_cache_answers_like_the_full_search(library):
    first = search_json(library)  # the full way: fills the cache
    files = cache_files(library)
    assert any(f.endswith(".npy") for f in files) and any(f.endswith("meta.json") for f in files)
    table = Library.open(library).table()
    want = MotionSearch().fit(table).query(int(np.flatnonzero(table.meta["name"] == "walk_01")[0]), k=4)
    second = search_json(library)  # from the cache
    for rows in (first, second):
        assert [r["name"] for r in rows] == want["name"].tolist()
        assert [r["label"] for r in rows] == want["label"].tolist()
        np.testing.assert_allclose([r["distance"] for r in rows], want["distance"], rtol=1e-6)  # float32 cache
        assert {r["search"] for r in rows} == {"exact"}
    rc, text = run(["search", "walk_01", "-l", str(library), "-k", "4"])
    assert rc == EXIT_OK and "among 18 entries (exact search)" in text and "walk_01" not in text.split(":", 1)[1]


def test_a_changed_library_is_never_read_from_the_old_cache(library, tmp_path):
    search_json(library)
    old = generation(library)
    lib = Library.open(library)
    rows = lib.records()
    i = next(j for j, r in enumerate(rows) if r["name"] == "walk_02")
    rows[i]["label"] = "relabelled"
    Library(rows, lib._skeletons, settings=lib.settings).save(library)
    assert generation(library) != old
    got = search_json(library)  # fills the new generation
    again = search_json(library)  # the new generation's cache
    for rows in (got, again):
        assert [r["label"] for r in rows if r["name"] == "walk_02"] == ["relabelled"]  # walk_01's nearest
    assert [(r["name"], r["label"]) for r in again] == [(r["name"], r["label"]) for r in got]
    assert not [f for f in cache_files(library) if f.startswith(old)]  # the old generation's files are gone


def test_a_library_folder_that_cannot_hold_the_cache_uses_the_user_cache(library, tmp_path):
    (library.parent / f".{library.name}.cache").write_text("not a folder")  # mkdir fails, as in a read-only folder
    first = search_json(library)
    user = list((tmp_path / "user-cache").rglob("*.npy"))
    assert user, "the cache went to FMDISTANCE_CACHE_DIR"
    assert [r["name"] for r in search_json(library)] == [r["name"] for r in first]


def test_cache_files_are_complete_or_absent(library):
    search_json(library)
    cache = FeatureCache(library)
    meta = cache.meta()
    assert meta is not None and meta["n"] == 18 and len(meta["names"]) == 18
    assert not [f for f in cache_files(library) if f.endswith(".tmp")]


def test_approximate_search_recall_on_profile_shaped_vectors():
    rng = np.random.default_rng(0)
    centres = rng.normal(size=(60, 62))
    X = (centres[rng.integers(0, 60, size=20_000)] + 0.3 * rng.normal(size=(20_000, 62))).astype(np.float32)
    Q = (centres[rng.integers(0, 60, size=200)] + 0.3 * rng.normal(size=(200, 62))).astype(np.float32)
    index = _ann.build(X, exact=False)
    assert index.kind == "faiss-hnsw" and not index.exact
    idx, dist = index.query(Q, 10)
    truth, tdist = nearest(X, Q, 10)
    recall = np.mean([len(set(a) & set(b)) / 10 for a, b in zip(idx, truth, strict=True)])
    assert recall >= 0.99
    assert np.all(np.diff(dist, axis=1) >= 0)
    hit = idx == truth  # where it found the exact neighbour, the distance is the exact one
    np.testing.assert_array_equal(dist[hit], tdist[hit])
    # leave-one-out: a row is never its own neighbour
    own, _ = index.query(X[:50], 3, exclude_self=True)
    assert not np.any(own == np.arange(50)[:, None])


def test_build_chooses_by_size_and_exact_forces_brute_force(monkeypatch):
    X = np.random.default_rng(1).normal(size=(300, 5))
    assert _ann.build(X).kind == "exact"
    monkeypatch.setattr(_ann, "APPROXIMATE_ABOVE", 100)
    assert _ann.build(X).kind == "faiss-hnsw"
    assert _ann.build(X, exact=True).kind == "exact"
    s = MotionSearch(exact=False)
    assert s.exact is False


def test_cli_names_the_approximate_method_and_exact_forces_brute_force(library, monkeypatch):
    monkeypatch.setattr(_ann, "APPROXIMATE_ABOVE", 5)
    for _ in range(2):  # the full path, then the cache (which stores the graph)
        rows = search_json(library)
        assert {r["search"] for r in rows} == {"faiss-hnsw"}
    assert any(f.endswith(".hnsw") for f in cache_files(library))
    rc, text = run(["search", "walk_01", "-l", str(library), "-k", "4"])
    assert rc == EXIT_OK and "approximate search, faiss hnsw" in text
    exact = search_json(library, "--exact")
    assert {r["search"] for r in exact} == {"exact"}
    assert [r["name"] for r in exact] == [r["name"] for r in rows]  # 18 takes: the graph finds them all
