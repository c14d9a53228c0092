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


def copies_library(rng, n, d, n_base, *, offset=0.0):
    """``n`` rows drawn from ``n_base`` distinct rows (groups of exact copies of many sizes), some of them
    singletons, shuffled through the library; ``offset`` is added to the first column of all."""
    base = rng.normal(size=(n_base, d))
    X = base[rng.integers(0, n_base, size=n)]
    X[rng.choice(n, size=n // 5, replace=False)] = rng.normal(size=(n // 5, d))  # rows without copies
    X[:, 0] += offset
    return X


def assert_brute(got, want):
    np.testing.assert_array_equal(got[0], want[0])
    np.testing.assert_array_equal(got[1], want[1])


@pytest.mark.parametrize("k", [1, 2, 5])
@pytest.mark.parametrize("exclude_self", [True, False])
def test_copies_are_merged_and_expanded_by_distance_then_index(blocks, k, exclude_self):
    """Many groups of identical rows (a library indexed with copies): equal to the brute force with the
    library's rows as queries (leave-one-out or not) and with queries of their own."""
    rng = np.random.default_rng(20 + k)
    X = copies_library(rng, 150, 5, 30)
    assert_brute(nearest(X, X, k, exclude_self=exclude_self), brute(X, X, k, exclude_self=exclude_self))
    Q = np.vstack([X[rng.integers(0, 150, size=40)], rng.normal(size=(40, 5))])
    assert_brute(nearest(X, Q, k), brute(X, Q, k))
    index = ExactIndex(X)  # the merged rows' index is kept between calls, and groups do not disturb it
    g, gq = np.arange(150) % 3, np.arange(80) % 3
    for _ in range(2):
        assert_brute(index.query(Q, k), brute(X, Q, k))
        assert_brute(index.query(Q, k, groups=g, query_groups=gq), brute(X, Q, k, gx=g, gq=gq))


@pytest.mark.parametrize("k", [1, 3])
def test_copies_with_groups_merge_only_rows_of_the_same_group(blocks, k):
    """Identical rows in different groups are different candidates: each group's copies are left out of its
    own queries only."""
    rng = np.random.default_rng(40 + k)
    X = copies_library(rng, 140, 4, 20)
    g = rng.integers(0, 5, size=140)
    for exclude_self in (False, True):
        got = nearest(X, X, k, exclude_self=exclude_self, groups=g)
        assert_brute(got, brute(X, X, k, exclude_self=exclude_self, gx=g, gq=g))
    Q = X[rng.integers(0, 140, size=70)]
    gq = rng.integers(0, 5, size=70)
    assert_brute(nearest(X, Q, k, groups=g, query_groups=gq), brute(X, Q, k, gx=g, gq=gq))
    # group names of any kind, even ones that do not sort (None beside strings)
    names = np.array([None if v == 0 else f"subject {v}" for v in g], dtype=object)
    for gn in (names.astype(str), names):
        assert_brute(nearest(X, X, k, exclude_self=True, groups=gn), brute(X, X, k, exclude_self=True, gx=g, gq=g))


def test_a_library_of_one_row_copied_and_few_others(blocks):
    X = np.zeros((90, 3))
    X[[10, 50]] = [[1.0, 0.0, 0.0], [0.0, 2.0, 0.0]]
    X[70] = -0.0  # equal to the zero rows: the same group, at distance 0
    for k in (1, 5, 89):
        assert_brute(nearest(X, X, k, exclude_self=True), brute(X, X, k, exclude_self=True))
    idx, dist = nearest(np.ones((80, 2)), np.ones((80, 2)), 3, exclude_self=True)
    assert idx[0].tolist() == [1, 2, 3] and idx[5].tolist() == [0, 1, 2] and not dist.any()
    idx, dist = nearest(np.ones((80, 2)), np.ones((80, 2)), 2, groups=np.arange(80) % 2)
    assert idx[0].tolist() == [1, 3] and idx[1].tolist() == [0, 2]


@pytest.mark.parametrize("k", [1, 2, 4])
def test_near_ties_below_float32_resolution_are_not_dropped(blocks, k):
    """Rows whose squared distances to a query differ in the last bits only, behind a large shared
    component that float32 cannot resolve at all: the screening's error bound must keep every one of
    them for the float64 pass (a bound too tight drops true neighbours), and exact ties go to the lower
    index. Copies among them take the merged path."""
    rng = np.random.default_rng(60 + k)
    n = 160
    X = np.empty((n, 3))
    X[:, 0] = 3000.0
    X[:, 1] = 1.0 + rng.integers(-40, 40, size=n) * np.finfo(float).eps  # 1-ulp steps
    X[:, 2] = rng.choice([-0.25, 0.25, 0.5], size=n)  # mirrored values: exact ties
    X[rng.choice(n, 30, replace=False)] = X[rng.choice(n, 30)]  # and exact copies
    Q = X[rng.integers(0, n, size=50)].copy()
    Q[:, 1] += rng.integers(-3, 4, size=50) * np.finfo(float).eps
    assert_brute(nearest(X, Q, k), brute(X, Q, k))
    assert_brute(nearest(X, X, k, exclude_self=True), brute(X, X, k, exclude_self=True))
    X32 = X.astype(np.float32)  # a float32 library, as the feature cache holds
    assert_brute(nearest(X32, X32, k, exclude_self=True), brute(X32, X32, k, exclude_self=True))


def test_memory_mapped_library_with_copies_leave_one_out(blocks, tmp_path):
    rng = np.random.default_rng(8)
    X = copies_library(rng, 130, 6, 25).astype(np.float32)
    np.save(tmp_path / "x.npy", X)
    mm = np.load(tmp_path / "x.npy", mmap_mode="r")
    for k in (1, 3):
        assert_brute(nearest(mm, mm, k, exclude_self=True), brute(X, X, k, exclude_self=True))


@pytest.mark.parametrize("k", [1, 3])
def test_a_tight_cluster_far_from_the_origin_is_searched_exactly(blocks, k):
    """62 features (a 62-LOG set's size) of rows a thousandth apart around a centre 10^3 away: the float32
    expansion's rounding (several float32 units of |q|^2 + |x|^2, far above these distances) hides which
    row is nearest, so only a screening bound at least that wide keeps the true neighbours."""
    rng = np.random.default_rng(70 + k)
    centre = rng.normal(size=62) * 1000
    X = centre + rng.normal(size=(120, 62)) * 1e-3
    X[100:] = X[:20]  # copies
    Q = X[rng.integers(0, 120, size=40)] + rng.normal(size=(40, 62)) * 1e-4
    assert_brute(nearest(X, Q, k), brute(X, Q, k))
    assert_brute(nearest(X, X, k, exclude_self=True), brute(X, X, k, exclude_self=True))
