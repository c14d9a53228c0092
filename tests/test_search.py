"""Search and leave-one-out evaluation: agreement with scikit-learn, and the CMU data."""

from __future__ import annotations

import warnings

import fmdistance
import numpy as np
import pytest
from conftest import DATA, needs_cmu
from fmdistance.datasets import synthetic
from fmdistance.errors import FMDistanceError, FMDistanceWarning
from fmdistance.evaluation import leave_one_out
from fmdistance.search import MotionSearch, nearest, resolve_query
from fmdistance.table import ProfileTable
from sklearn.model_selection import LeaveOneOut, cross_val_predict
from sklearn.neighbors import KNeighborsClassifier, NearestNeighbors


@pytest.fixture(scope="module")
def table():
    """48 generated takes, 8 of each class (seeded as the demo library is)."""
    kinds = [k for k in synthetic.CLASSES for _ in range(8)]
    seeds = [ci * 100 + i for ci in range(len(synthetic.CLASSES)) for i in range(8)]
    profiles = [fmdistance.profile(synthetic.make_motion(k, seed=s)) for k, s in zip(kinds, seeds, strict=True)]
    return ProfileTable.from_profiles(profiles, labels=kinds, names=[f"take{i:02d}" for i in range(len(kinds))])


def test_nearest_matches_sklearn_brute_force():
    rng = np.random.default_rng(0)
    X = rng.normal(size=(500, 7))
    Q = rng.normal(size=(20, 7))
    idx, dist = nearest(X, Q, 5)
    d_ref, i_ref = NearestNeighbors(n_neighbors=5, algorithm="brute").fit(X).kneighbors(Q)
    np.testing.assert_array_equal(idx, i_ref)
    np.testing.assert_allclose(dist, d_ref, rtol=1e-9)


def brute_force(X: np.ndarray, Q: np.ndarray, exclude_self: bool) -> list[list[int]]:
    """Every row of X for each query, sorted by (squared distance, row index): exact on small integers."""
    out = []
    for i, q in enumerate(Q):
        d = ((X - q) ** 2).sum(axis=1)
        out.append(sorted((j for j in range(len(X)) if not (exclude_self and i == j)), key=lambda j: (d[j], j)))
    return out


@pytest.mark.parametrize("exclude_self", [False, True])
def test_nearest_breaks_ties_by_the_lower_index_on_thousands_of_tied_cases(exclude_self):
    """Small integer coordinates: most distances tie, and some rows are the same take twice."""
    rng = np.random.default_rng(2024 + exclude_self)
    cases = mismatches = 0
    while cases < 2000:
        n = int(rng.integers(2, 16))
        X = rng.integers(0, 3, size=(n, int(rng.integers(1, 4)))).astype(float)
        X[rng.integers(0, n)] = X[rng.integers(0, n)]  # the same row twice
        want = brute_force(X, X, exclude_self)
        for k in range(1, (n - 1 if exclude_self else n) + 1):
            idx, dist = nearest(X, X, k, exclude_self=exclude_self)
            ref = np.array([w[:k] for w in want])
            mismatches += not np.array_equal(idx, ref)
            cases += 1
            ref_d = np.sqrt(np.take_along_axis(((X[:, None] - X[None]) ** 2).sum(axis=2), ref, axis=1))
            np.testing.assert_array_equal(dist, ref_d)
    assert mismatches == 0, f"{mismatches} of {cases} cases break ties otherwise than by the lower index"


def test_identical_rows_tie_exactly_in_floating_point():
    """The same take many times over: its copies have one distance to a query wherever they sit in
    the library (a matrix product alone does not promise that), so they come in index order."""
    rng = np.random.default_rng(7)
    base = rng.normal(size=(100, 61)) * rng.uniform(0.1, 50.0, size=61)
    copies = rng.integers(0, 100, size=3000)
    X = base[copies]
    Q = base[:40] + rng.normal(scale=1e-3, size=(40, 61))
    idx, dist = nearest(X, Q, 60)
    for i, q in enumerate(Q):
        d_base = np.sqrt(((base - q) ** 2).sum(axis=1))  # one distance per distinct row
        want = sorted(range(len(X)), key=lambda j: (d_base[copies[j]], j))[:60]
        assert idx[i].tolist() == want
        np.testing.assert_allclose(dist[i], d_base[copies[want]], rtol=1e-12)
        same = copies[idx[i][:-1]] == copies[idx[i][1:]]
        assert np.all(dist[i][:-1][same] == dist[i][1:][same])  # bit for bit


def test_nearest_refuses_non_finite_values():
    X = np.array([[0.0], [1.0], [np.nan]])
    with pytest.raises(FMDistanceError, match="NaN or infinite"):
        nearest(X, np.array([[0.5]]), 3)


def test_nearest_ties_and_exclude_self():
    X = np.array([[0.0], [1.0], [1.0], [2.0]])
    idx, dist = nearest(X, np.array([[1.0]]), 3)
    assert idx.tolist() == [[1, 2, 0]]  # equal distances: lower index first
    idx, _ = nearest(X, X, 1, exclude_self=True)
    assert idx[:, 0].tolist() == [1, 2, 1, 1]
    with pytest.raises(FMDistanceError):
        nearest(X[:1], X[:1], 1, exclude_self=True)


def test_search_ranks_like_a_brute_force_search(table):
    from fmdistance.features import FMDistance

    s = MotionSearch(feature_set="61-LOG-cons-nqua-norm").fit(table)
    X = FMDistance(feature_set="61-LOG-cons-nqua-norm").fit_transform(table)
    for i in range(len(table)):
        res = s.query(i, k=5)
        d = np.linalg.norm(X - X[i], axis=1)
        d[i] = np.inf  # an entry is not its own neighbour
        want = np.lexsort((np.arange(len(d)), d))[:5]
        assert res["index"].tolist() == want.tolist()
        np.testing.assert_allclose(res["distance"], d[want], rtol=1e-9)
        assert res["rank"].tolist() == [1, 2, 3, 4, 5]
        assert res["label"].tolist() == table.meta["label"].iloc[want].tolist()


@pytest.mark.parametrize(
    ("feature_set", "at_least", "at_most"),
    [("61-LOG-cons-nqua-norm", 0.8, 1.0), ("61-LIN-cons-nqua-norm", 0.5, 0.7), ("3-LOG-est-nqua-norm", 0.35, 0.6)],
)
def test_search_finds_the_own_class_as_the_feature_set_allows(table, feature_set, at_least, at_most):
    """Precision of the 4 nearest: high for the paper's best set, lower without the log, low with 3
    numbers per take; a search that ignored the features, or lost the log, would leave its band."""
    s = MotionSearch(feature_set=feature_set).fit(table)
    labels = table.meta["label"]
    precision = np.mean([np.mean(s.query(i, k=4)["label"] == labels[i]) for i in range(len(table))])
    assert at_least <= precision <= at_most, precision


def test_search_pca_all_components_equals_no_pca(table):
    a = MotionSearch(feature_set="61-LOG-cons-nqua-norm").fit(table)
    with pytest.warns(FMDistanceWarning, match=f"pca=61 is more than the {len(table)} principal components.*clipped"):
        b = MotionSearch(feature_set="61-LOG-cons-nqua-norm", pca=61).fit(table)
    assert b.pca_.n_components_ == len(table)
    ra, rb = a.query(3, k=6), b.query(3, k=6)
    assert ra["index"].tolist() == rb["index"].tolist()
    np.testing.assert_allclose(ra["distance"], rb["distance"], rtol=1e-8)


@pytest.mark.parametrize("feature_set", ["61-LOG-cons-nqua-norm", "3-LOG-est-nqua-norm", "62-POS-unnorm"])
def test_leave_one_out_equals_sklearn(table, feature_set):
    from fmdistance.features import FMDistance

    r = leave_one_out(table, feature_set)
    X = FMDistance(feature_set=feature_set).fit(table).transform(table)
    y = table.labels.astype(str)
    pred = cross_val_predict(KNeighborsClassifier(1, algorithm="brute"), X, y, cv=LeaveOneOut())
    assert r.errors == int((pred != y).sum())
    assert r.confusion.to_numpy().sum() == r.n == len(y)
    assert np.trace(r.confusion.to_numpy()) == r.n - r.errors
    assert set(r.recall.index) == set(y)


def test_leave_one_out_needs_labels(table):
    t = table.subset([0])
    with pytest.raises(FMDistanceError, match="labelled"):
        leave_one_out(t)


def test_resolve_query_by_name_path_and_file(table, tmp_path):
    assert resolve_query(table, "take03") == 3
    with pytest.raises(FMDistanceError, match="neither a file nor an entry"):
        resolve_query(table, "nope")
    path = synthetic.write_demo_take(tmp_path / "q.bvh", "walk", seed=99)
    assert isinstance(resolve_query(table, str(path)), fmdistance.EnergyProfile)


@needs_cmu
def test_cmu_leave_one_out_accuracy(tmp_path):
    """Real data: labels from paper226.csv where present, else from index.csv descriptions."""
    from fmdistance.datasets.cmu import cmu_labels
    from fmdistance.library import Library, index_library

    labels = cmu_labels(DATA / "index.csv", DATA / "paper226.csv")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        index_library([DATA / "asfamc"], tmp_path / "cmu.fmd", labels=labels, fps_table=DATA / "index.csv")
    table = Library.open(tmp_path / "cmu.fmd").table()
    table = table.subset(np.flatnonzero(table.meta["label"].notna().to_numpy()))
    r = leave_one_out(table, "61-LOG-cons-nqua-norm")
    print(r.summary())
    assert r.n >= 120
    assert r.accuracy > 0.8
