"""The approximate index (search._ann, issue 23): the whole beam re-ranked exactly, efSearch tuned to a
recall target on held-out rows at build time and stored with the graph."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from fmdistance.errors import FMDistanceError
from fmdistance.search import MotionSearch, _ann, nearest

pytest.importorskip("faiss", reason="approximate search needs faiss (pip install 'fmdistance[ann]')")


def clustered(n: int, seed: int, d: int = 64, clusters: int = 40, noise: float = 1.5) -> np.ndarray:
    rng = np.random.default_rng(seed)
    centres = np.random.default_rng(0).normal(size=(clusters, d))
    return (centres[rng.integers(0, clusters, size=n)] + noise * rng.normal(size=(n, d))).astype(np.float32)


def recall_at(index, X: np.ndarray, Q: np.ndarray, k: int = 10) -> float:
    got, _ = index.query(Q, k)
    truth, _ = nearest(X, Q, k)
    return float(np.mean([len(set(a) & set(b)) / k for a, b in zip(got, truth, strict=True)]))


@pytest.fixture(scope="module")
def data() -> tuple[np.ndarray, np.ndarray, dict]:
    """Overlapping clusters in 64 dimensions and a sparse graph (M = 8): the least efSearch does not reach
    recall 0.99 here, so the tuning has to widen the beam."""
    X = clustered(5000, 1)
    return X, clustered(300, 2), {t: _ann.build(X, exact=False, target_recall=t, m=8) for t in (0.9, 0.99)}


@pytest.mark.parametrize("target", [0.9, 0.99])
def test_recall_on_new_queries_reaches_the_target(data, target) -> None:
    X, Q, built = data
    index = built[target]
    assert index.kind == "faiss-hnsw" and index.target_recall == target and index.held_out_ == 500
    assert index.recall_estimate_ >= target and index.note is None  # measured at build time, on held-out rows
    assert recall_at(index, X, Q) >= target - 0.01  # and it holds for queries the build never saw


def test_a_higher_target_widens_the_beam(data) -> None:
    built = data[2]
    assert built[0.9].ef_search < built[0.99].ef_search and built[0.99].ef_search > _ann.EF_SEARCH


def test_every_candidate_of_the_beam_is_reranked_exactly(data) -> None:
    """Each answer is the exact k nearest of all the candidates faiss returned (not of its first k)."""
    X, Q, built = data
    index = built[0.99]
    k = 10
    idx, dist = index.query(Q, k)
    cand = index._candidates(Q, k, index.ef_search)
    assert cand.shape[1] == max(index.ef_search, k)
    for i in range(len(Q)):
        c = cand[i][cand[i] >= 0]
        d = np.sqrt(((X[c].astype(np.float64) - Q[i].astype(np.float64)) ** 2).sum(axis=1))
        best = c[np.lexsort((c, d))[:k]]
        np.testing.assert_array_equal(idx[i], best)
        np.testing.assert_allclose(dist[i], np.sort(d)[:k], rtol=1e-12)


def test_tuning_is_stored_with_the_graph(data, tmp_path: Path) -> None:
    X, Q, built = data
    index = built[0.99]
    index.save(tmp_path / "g.hnsw")
    back = _ann.load(tmp_path / "g.hnsw", X)
    assert back.tuning() == index.tuning() and back.ef_search == index.ef_search
    a, b = index.query(Q[:20], 5), back.query(Q[:20], 5)
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])
    with pytest.raises(FMDistanceError, match="recall target"):
        _ann.build(X, exact=False, target_recall=1.5)


def test_motion_search_passes_its_recall_target() -> None:
    X = clustered(2000, 3, d=8, noise=0.3)
    s = MotionSearch(exact=False, recall=0.8)
    s.features_, s._index = X.astype(np.float64), None
    assert s.index_.target_recall == 0.8 and s.index_.recall_estimate_ >= 0.8
