"""Approximate nearest neighbours with faiss (HNSW), behind the interface of :class:`ExactIndex`.

One small API for every caller (whole-take search, window search):

* :func:`build` ``(X, *, exact=None)`` -> an index: exact brute force up to :data:`APPROXIMATE_ABOVE`
  vectors (or with ``exact=True``), a faiss HNSW graph above it (``exact=False`` forces it);
* ``index.query(Q, k)`` -> ``(indices, distances)``, nearest first, float64 Euclidean distances;
* ``index.kind`` names the method (``"exact"`` or ``"faiss-hnsw"``, shown in the output), ``index.exact``
  says whether results are exact.

faiss is optional (the ``ann`` extra): without it, :func:`build` falls back to exact search (and says so in
``index.note``) unless approximate search was asked for explicitly.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ..errors import FMDistanceError
from ._knn import ExactIndex, _direct_sq_distances

__all__ = ["APPROXIMATE_ABOVE", "HNSWIndex", "available", "build", "load"]

#: Libraries (or window sets) of more vectors than this are searched approximately by default.
APPROXIMATE_ABOVE = 100_000
#: HNSW graph degree, build breadth and the least search breadth. At 10^6 profile-shaped vectors
#: efSearch 128 gave recall@10 0.984 (bench/bench_scale.py --only ann), so :class:`HNSWIndex` tunes
#: efSearch on the library itself after building (:data:`TARGET_RECALL`).
HNSW_M, EF_CONSTRUCTION, EF_SEARCH = 32, 80, 128
#: The recall@10 the efSearch tuning aims at, on library rows held out of the graph while tuning.
TARGET_RECALL = 0.995
_EF_STEPS = (128, 192, 256, 384, 512, 768, 1024)


def available() -> bool:
    """Whether faiss can be imported."""
    try:
        import faiss  # noqa: F401
    except ImportError:
        return False
    return True


def _faiss():
    try:
        import faiss
    except ImportError:
        raise FMDistanceError(
            "approximate search needs faiss: pip install 'fmdistance[ann]' (or faiss-cpu), or search exactly"
        ) from None
    return faiss


class HNSWIndex:
    """A faiss HNSW graph over float32 vectors; queries are re-ranked by exact distances.

    faiss returns each query's ``ef_search`` best candidates in float32; the ``k`` nearest of them
    are then ordered by their float64 distance (computed pair by pair, as :class:`ExactIndex`
    does) and then by index, so equal vectors tie as in exact search.
    """

    exact = False

    def __init__(self, X: np.ndarray, *, m: int = HNSW_M, ef_construction: int = EF_CONSTRUCTION,
                 ef_search: int = EF_SEARCH, index=None) -> None:  # fmt: skip
        faiss = _faiss()
        self.X = X
        if index is None:
            X32 = np.ascontiguousarray(X, dtype=np.float32)
            if not np.isfinite(X32).all():
                raise FMDistanceError("cannot search: the library holds NaN or infinite values")
            index = faiss.IndexHNSWFlat(X32.shape[1], int(m))
            index.hnsw.efConstruction = int(ef_construction)
            # the last rows are held out while tuning: queries that are not in the graph, as real ones
            held = min(1000, len(X32) // 10)
            index.add(X32[: len(X32) - held])
            self.index = index
            self.ef_search, self.recall_estimate_ = self._tune(int(ef_search), held)
            index.add(X32[len(X32) - held :])
            index.hnsw.efSearch = self.ef_search  # stored with the graph by save()
        else:
            self.ef_search = max(int(ef_search), int(index.hnsw.efSearch))
            self.recall_estimate_ = None
        self.index = index
        self.kind = "faiss-hnsw"
        self.note = None

    def _tune(self, ef_min: int, held: int, k: int = 10) -> tuple[int, float]:
        """The least efSearch (from ``ef_min``) whose recall@k on the ``held`` last rows (up to 1,000), queried
        against the graph of the others, reaches :data:`TARGET_RECALL`, and that recall."""
        n = self.index.ntotal
        if held < 1 or n <= k:
            return ef_min, 1.0
        Q = np.asarray(self.X[n : n + held])
        truth = [set(t) for t in ExactIndex(self.X[:n]).query(Q, k)[0]]
        recall, ef = 0.0, ef_min
        Q32 = np.ascontiguousarray(Q, dtype=np.float32)
        for ef in [e for e in _EF_STEPS if e >= ef_min] or [ef_min]:
            self.index.hnsw.efSearch = ef
            _, got = self.index.search(Q32, k)
            recall = sum(len(set(g) & t) for g, t in zip(got, truth, strict=True)) / (k * len(truth))
            if recall >= TARGET_RECALL:
                break
        return ef, recall

    @property
    def nbytes(self) -> int:
        n, d = self.index.ntotal, self.index.d
        return int(n * d * 4 + n * self.index.hnsw.nb_neighbors(0) * 4 * 1.25)

    def query(self, queries: np.ndarray, k: int, *, exclude_self: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """The (approximately) ``k`` nearest rows of each query: (indices, distances), nearest first.

        With ``exclude_self`` query i is row i of the library and is left out of its own results.
        """
        n = self.index.ntotal
        Q = np.atleast_2d(np.asarray(queries))
        kk = min(k, n - 1 if exclude_self else n)
        if kk < 1:
            raise FMDistanceError(f"need at least {k + (1 if exclude_self else 0)} entries to search, have {n}")
        Q32 = np.ascontiguousarray(Q, dtype=np.float32)
        if not np.isfinite(Q32).all():
            raise FMDistanceError("cannot search: the library or the queries hold NaN or infinite values")
        want = min(n, max(kk + int(exclude_self), 1))
        self.index.hnsw.efSearch = max(self.ef_search, want)
        _, cand = self.index.search(Q32, want)
        m = len(Q)
        idx_out = np.empty((m, kk), dtype=np.int64)
        d_out = np.empty((m, kk))
        for i in range(m):
            c = cand[i][cand[i] >= 0]
            if exclude_self:
                c = c[c != i]
            r = np.zeros(len(c), dtype=np.int64)
            d = _direct_sq_distances(Q[i : i + 1], self.X, r, c)
            order = np.lexsort((c, d))[:kk]
            if len(order) < kk:
                raise FMDistanceError(f"approximate search found fewer than {kk} neighbours: search exactly")
            idx_out[i], d_out[i] = c[order], np.sqrt(d[order])
        return idx_out, d_out

    def save(self, path: str | os.PathLike) -> None:
        """Writes the graph (not the vectors' float64 copy) to ``path``, atomically."""
        faiss = _faiss()
        path = Path(path)
        tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
        try:
            faiss.write_index(self.index, str(tmp))
            os.replace(tmp, path)
        finally:
            if tmp.exists():
                tmp.unlink()


def load(path: str | os.PathLike, X: np.ndarray, *, ef_search: int = EF_SEARCH) -> HNSWIndex:
    """An HNSW index written by :meth:`HNSWIndex.save`, over the library vectors ``X``."""
    faiss = _faiss()
    # the vectors memory-mapped, not read (faiss >= 1.9): the graph alone is loaded
    index = faiss.read_index(str(path), getattr(faiss, "IO_FLAG_MMAP_IFC", 0))
    if index.ntotal != len(X) or index.d != X.shape[1]:
        raise FMDistanceError(f"{path}: the index does not match the library's vectors")
    return HNSWIndex(X, ef_search=ef_search, index=index)


def build(X: np.ndarray, *, exact: bool | None = None, **hnsw) -> ExactIndex | HNSWIndex:
    """The search index of the vectors ``X``: exact up to :data:`APPROXIMATE_ABOVE` rows, HNSW above.

    ``exact=True`` forces brute force, ``exact=False`` forces HNSW (an error without faiss);
    ``None`` chooses by size, and falls back to exact search when faiss is missing (``index.note``).

    >>> index = build(np.eye(3))
    >>> index.kind, index.query(np.array([[1.0, 0.0, 0.0]]), 1)[0].tolist()
    ('exact', [[0]])
    """
    X = np.asarray(X)
    if exact or (exact is None and len(X) <= APPROXIMATE_ABOVE):
        return ExactIndex(X)
    if exact is None and not available():
        index = ExactIndex(X)
        index.note = f"{len(X)} vectors searched exactly: faiss is not installed (pip install 'fmdistance[ann]')"
        return index
    return HNSWIndex(X, **hnsw)
