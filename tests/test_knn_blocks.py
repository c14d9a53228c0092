"""The blockwise exact kernel (search._exact.ExactIndex): equal to a float64 brute force across block
boundaries, with ties, exclusions (self, groups), float32 and memory-mapped libraries."""

from __future__ import annotations

import numpy as np
import pytest
from fmdistance.errors import FMDistanceError
from fmdistance.search import ExactIndex, _exact, nearest


def brute(X, Q, k, *, exclude_self=False, gx=None, gq=None):
    """Every pair's squared distance summed column by column in float64 (the kernel's exact
    rule), sorted by (distance, index)."""
    X64 = np.asarray(X, dtype=np.float64)
    Q64 = np.asarray(Q, dtype=np.float64)
    idx, dist = [], []
    for i, q in enumerate(Q64):
        d = np.zeros(len(X64))
        for j in range(X64.shape[1]):
            d += (q[j] - X64[:, j]) ** 2
        ok = np.ones(len(X64), dtype=bool)
        if exclude_self:
            ok[i] = False
        if gx is not None:
            ok &= gx != gq[i]
        cand = np.flatnonzero(ok)
        order = cand[np.lexsort((cand, d[cand]))][:k]
        idx.append(order)
        dist.append(np.sqrt(d[order]))
    return np.array(idx), np.array(dist)


@pytest.fixture(params=["tiny-blocks", "default-blocks"])
def blocks(request, monkeypatch):
    """Small blocks make every boundary case (partial blocks, rows opening late) show on small data."""
    if request.param == "tiny-blocks":
        monkeypatch.setattr(_exact, "_BQ", 7)
        monkeypatch.setattr(_exact, "_BX", 11)
        monkeypatch.setattr(_exact, "_FEW", 3)
    return request.param


@pytest.mark.parametrize("k", [1, 2, 5])
@pytest.mark.parametrize("n_queries", [2, 40])
def test_blockwise_equals_brute_force_on_random_vectors(blocks, k, n_queries):
    rng = np.random.default_rng(k * 100 + n_queries)
    X = rng.normal(size=(97, 6)) * rng.uniform(0.1, 10, size=6)
    Q = rng.normal(size=(n_queries, 6))
    got = nearest(X, Q, k)
    want = brute(X, Q, k)
    np.testing.assert_array_equal(got[0], want[0])
    np.testing.assert_array_equal(got[1], want[1])  # bit for bit: the exact pass is float64, pair by pair


@pytest.mark.parametrize("k", [1, 3])
def test_blockwise_leave_one_out_with_ties_and_copies(blocks, k):
    rng = np.random.default_rng(7 + k)
    X = rng.integers(0, 3, size=(60, 3)).astype(float)  # most distances tie
    X[40:50] = X[5]  # one take indexed ten times
    got = nearest(X, X, k, exclude_self=True)
    want = brute(X, X, k, exclude_self=True)
    np.testing.assert_array_equal(got[0], want[0])
    np.testing.assert_array_equal(got[1], want[1])


@pytest.mark.parametrize("k", [1, 4])
def test_groups_exclude_the_query_group(blocks, k):
    rng = np.random.default_rng(11)
    X = rng.integers(0, 4, size=(50, 2)).astype(float)
    g = rng.integers(0, 6, size=50)
    got = nearest(X, X, k, groups=g)
    want = brute(X, X, k, gx=g, gq=g)
    np.testing.assert_array_equal(got[0], want[0])
    assert not np.any(g[got[0]] == g[:, None])
    # queries that are not the library's rows, with groups of their own
    Q = rng.integers(0, 4, size=(9, 2)).astype(float)
    gq = rng.integers(0, 6, size=9)
    got = nearest(X, Q, k, groups=g, query_groups=gq)
    np.testing.assert_array_equal(got[0], brute(X, Q, k, gx=g, gq=gq)[0])


def test_groups_with_too_few_candidates_outside_the_group_fill_minus_one(blocks):
    X = np.arange(6, dtype=float)[:, None]
    idx, dist = nearest(X, X, 3, groups=[0, 0, 0, 0, 1, 1])
    assert idx[0].tolist() == [4, 5, -1] and np.isinf(dist[0, 2])  # two candidates outside group 0
    assert idx[5].tolist() == [3, 2, 1] and np.isfinite(dist[5]).all()
    with pytest.raises(FMDistanceError, match="one value per library row"):
        nearest(X, X, 1, groups=[0, 1])


@pytest.mark.parametrize("where", [0, 30, 59])
def test_non_finite_rows_are_refused(blocks, where):
    rng = np.random.default_rng(where)
    X = rng.normal(size=(60, 4))
    for bad in (np.nan, np.inf):
        Y = X.copy()
        Y[where, 1] = bad
        with pytest.raises(FMDistanceError, match="NaN or infinite"):
            nearest(Y, X[:3], 2)
        with pytest.raises(FMDistanceError, match="NaN or infinite"):
            nearest(X, Y[where : where + 1], 2)


def test_float32_and_memory_mapped_libraries(blocks, tmp_path):
    rng = np.random.default_rng(3)
    X = (rng.normal(size=(80, 5)) * 3).astype(np.float32)
    path = tmp_path / "x.npy"
    np.save(path, X)
    mm = np.load(path, mmap_mode="r")
    Q = rng.normal(size=(30, 5)).astype(np.float32)
    want = brute(X, Q, 3)
    for lib in (X, mm):
        idx, dist = ExactIndex(lib).query(Q, 3)
        np.testing.assert_array_equal(idx, want[0])
        np.testing.assert_array_equal(dist, want[1])


def test_an_index_answers_many_calls_alike(blocks):
    rng = np.random.default_rng(5)
    X = rng.normal(size=(70, 3))
    index = ExactIndex(X)
    one = np.vstack([index.query(q, 2)[0] for q in X[:20]])
    np.testing.assert_array_equal(one, index.query(X[:20], 2)[0])
    np.testing.assert_array_equal(one, brute(X, X[:20], 2)[0])


def test_large_norm_outliers_do_not_hide_near_neighbours(blocks):
    """The screening bound is per pair: one huge row must not widen (or break) the others' search."""
    rng = np.random.default_rng(9)
    X = rng.normal(size=(50, 4))
    X[17] *= 1e6
    got = nearest(X, X, 2, exclude_self=True)
    np.testing.assert_array_equal(got[0], brute(X, X, 2, exclude_self=True)[0])


@pytest.mark.parametrize("k", [1, 2, 4])
@pytest.mark.parametrize("grouped", [False, True])
def test_a_library_of_repeated_takes_settles_on_its_first_copies(blocks, k, grouped):
    """Each take many times over (a set indexed again and again): a query whose k nearest are exact copies
    stops being screened, and its neighbours are still the lowest-index copies."""
    rng = np.random.default_rng(11 + k)
    base = rng.normal(size=(9, 4))
    X = base[rng.integers(0, 9, size=90)]
    X[::7] += 1e-9 * rng.normal(size=X[::7].shape)  # near-ties beside the exact copies
    gx = (np.arange(90) % 4) if grouped else None
    got = nearest(X, X, k, exclude_self=True, groups=gx)
    want = brute(X, X, k, exclude_self=True, gx=gx, gq=gx)
    np.testing.assert_array_equal(got[0], want[0])
    np.testing.assert_array_equal(got[1], want[1])
