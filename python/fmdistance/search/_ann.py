"""Approximate nearest neighbours with faiss (HNSW), behind the interface of :class:`ExactIndex`.

One small API for every caller (whole-take search, window search):

* :func:`build` ``(X, *, exact=None)`` -> an index: exact brute force up to :data:`APPROXIMATE_ABOVE`
  vectors (or with ``exact=True``), a faiss HNSW graph above it (``exact=False`` forces it);
* ``index.query(Q, k)`` -> ``(indices, distances)``, nearest first, float64 Euclidean distances;
* ``index.kind`` names the method (``"exact"`` or ``"faiss-hnsw"``, shown in the output), ``index.exact``
  says whether results are exact.

Subsequence search (``find``, :mod:`fmdistance.subsequence`) does not use this module: it is always
exact brute force over the windows.

faiss is optional (the ``ann`` extra): without it, :func:`build` falls back to exact search (and says so in
``index.note``) unless approximate search was asked for explicitly.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from ..errors import FMDistanceError
from ._exact import ExactIndex, _direct_sq_distances

__all__ = ["APPROXIMATE_ABOVE", "HNSWIndex", "available", "build", "load"]

#: Libraries (or window sets) of more vectors than this are searched approximately by default.
APPROXIMATE_ABOVE = 100_000
#: HNSW graph degree, build breadth and the least search breadth the tuning tries. At 10^6
#: profile-shaped vectors efSearch 128 gave recall@10 0.984 when only faiss's top 10 were re-ranked
#: (bench/bench_scale.py --only ann), so :class:`HNSWIndex` tunes efSearch on the library itself
#: after building (:data:`TARGET_RECALL`).
HNSW_M, EF_CONSTRUCTION, EF_SEARCH = 32, 80, 32
#: The recall@10 the efSearch tuning aims at by default (``target_recall=``), measured on library rows
#: held out of the graph while tuning, queried as real queries are (candidates re-ranked exactly).
TARGET_RECALL = 0.99
#: Rows held out for the tuning (at most; a tenth of a smaller library).
HELD_OUT = 1000
_EF_STEPS = (16, 24, 32, 48, 64, 96, 128, 192, 256, 384, 512, 768, 1024, 1536, 2048)
_TRAILER = b"FMDANN01"  # after the faiss graph: the tuning (JSON), its length (8 bytes), this tag


def available() -> bool:
    """Whether faiss can be imported."""
    try:
        # lazy: optional (fmdistance[ann])
        import faiss  # noqa: F401
    except ImportError:
        return False
    return True


def _faiss():
    try:
        import faiss  # lazy: optional (fmdistance[ann])
    except ImportError:
        raise FMDistanceError(
            "approximate search needs faiss: pip install 'fmdistance[ann]' (or faiss-cpu), or search exactly"
        ) from None
    return faiss


class HNSWIndex:
    """A faiss HNSW graph over float32 vectors; every candidate is re-ranked by its exact distance.

    faiss walks the graph with a beam of ``ef_search`` candidates and returns them all (at least
    ``k``); all of them are then ordered by their float64 distance (computed pair by pair, as
    :class:`ExactIndex` does) and then by index, so equal vectors tie as in exact search, and the
    ``k`` first are the answer. ``ef_search`` is tuned at build time: the least of
    :data:`_EF_STEPS` (from ``ef_search``) whose recall@10, measured that way on up to
    :data:`HELD_OUT` library rows held out of the graph, reaches ``target_recall`` (or the largest
    step, when none does; :attr:`recall_estimate_` says what was reached). The efSearch, target and
    measured recall are stored with the graph (:meth:`save`, :func:`load`).
    """

    exact = False

    def __init__(self, X: np.ndarray, *, m: int = HNSW_M, ef_construction: int = EF_CONSTRUCTION,
                 ef_search: int = EF_SEARCH, target_recall: float = TARGET_RECALL, index=None,
                 tuning: dict | None = None) -> None:  # fmt: skip
        faiss = _faiss()
        target_recall = float(target_recall)
        if not 0.0 < target_recall <= 1.0:
            raise FMDistanceError(f"the recall target must be in (0, 1], got {target_recall!r}")
        self.X = X
        self.target_recall = target_recall
        if index is None:
            X32 = np.ascontiguousarray(X, dtype=np.float32)
            if not np.isfinite(X32).all():
                raise FMDistanceError("cannot search: the library holds NaN or infinite values")
            index = faiss.IndexHNSWFlat(X32.shape[1], int(m))
            index.hnsw.efConstruction = int(ef_construction)
            # the last rows are held out while tuning: queries that are not in the graph, as real ones
            held = min(HELD_OUT, len(X32) // 10)
            index.add(X32[: len(X32) - held])
            self.index = index
            self.ef_search, self.recall_estimate_ = self._tune(int(ef_search), held)
            self.held_out_ = held
            index.add(X32[len(X32) - held :])
            index.hnsw.efSearch = self.ef_search  # stored with the graph by save()
        else:
            tuning = tuning or {}
            self.ef_search = int(tuning.get("ef_search") or index.hnsw.efSearch or ef_search)
            self.recall_estimate_ = tuning.get("recall")
            self.held_out_ = tuning.get("held_out")
            self.target_recall = float(tuning.get("target_recall", target_recall))
        self.index = index
        self.kind = "faiss-hnsw"
        self.note = None
        if self.recall_estimate_ is not None and self.recall_estimate_ < self.target_recall:
            self.note = (f"approximate search: recall@10 {self.recall_estimate_:.3f} at efSearch {self.ef_search} "
                         f"(the largest tried), below the target {self.target_recall:g}; --exact searches "
                         "exactly")  # fmt: skip

    def _candidates(self, Q: np.ndarray, want: int, ef: int) -> np.ndarray:
        """faiss's candidates of each query: its whole beam of ``max(ef, want)`` (-1 where it found fewer)."""
        n = self.index.ntotal
        width = min(n, max(int(ef), int(want)))
        self.index.hnsw.efSearch = width
        _, cand = self.index.search(np.ascontiguousarray(Q, dtype=np.float32), width)
        return cand

    def _rerank(self, Q: np.ndarray, cand: np.ndarray, kk: int, exclude_self: bool = False,
                X: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
        """The ``kk`` nearest of each query's candidates by exact float64 distance, then index."""
        X = self.X if X is None else X
        m = len(Q)
        idx_out = np.full((m, kk), -1, dtype=np.int64)
        d_out = np.full((m, kk), np.inf)
        for i in range(m):
            c = cand[i][cand[i] >= 0]
            if exclude_self:
                c = c[c != i]
            r = np.zeros(len(c), dtype=np.int64)
            d = _direct_sq_distances(Q[i : i + 1], X, r, c)
            order = np.lexsort((c, d))[:kk]
            idx_out[i, : len(order)], d_out[i, : len(order)] = c[order], np.sqrt(d[order])
        return idx_out, d_out

    def _tune(self, ef_min: int, held: int, k: int = 10) -> tuple[int, float]:
        """The least efSearch (from ``ef_min``) whose recall@k on the ``held`` last rows, queried against the
        graph of the others and re-ranked as :meth:`query` does, reaches :attr:`target_recall`; and that recall."""
        n = self.index.ntotal
        if held < 1 or n <= k:
            return ef_min, 1.0
        Q = np.asarray(self.X[n : n + held])
        truth = ExactIndex(self.X[:n]).query(Q, k)[0]
        recall, ef = 0.0, ef_min
        for ef in [e for e in _EF_STEPS if e >= ef_min] or [ef_min]:
            got, _ = self._rerank(Q, self._candidates(Q, k, ef), k, X=self.X)
            recall = float(np.mean([len(set(g) & set(t)) / k for g, t in zip(got, truth, strict=True)]))
            if recall >= self.target_recall:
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
        if not np.isfinite(np.asarray(Q, dtype=np.float32)).all():
            raise FMDistanceError("cannot search: the library or the queries hold NaN or infinite values")
        cand = self._candidates(Q, kk + int(exclude_self), self.ef_search)
        idx, dist = self._rerank(Q, cand, kk, exclude_self)
        if np.any(idx < 0):
            raise FMDistanceError(f"approximate search found fewer than {kk} neighbours: search exactly")
        return idx, dist

    def tuning(self) -> dict:
        """What the build measured: ``ef_search``, ``target_recall``, ``recall`` (recall@10), ``held_out``."""
        return {"ef_search": int(self.ef_search), "target_recall": float(self.target_recall),
                "recall": None if self.recall_estimate_ is None else float(self.recall_estimate_),
                "held_out": None if self.held_out_ is None else int(self.held_out_)}  # fmt: skip

    def save(self, path: str | os.PathLike) -> None:
        """Writes the graph (not the vectors' float64 copy) and its tuning to ``path``, atomically."""
        faiss = _faiss()
        path = Path(path)
        tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
        try:
            self.index.hnsw.efSearch = int(self.ef_search)
            faiss.write_index(self.index, str(tmp))
            meta = json.dumps(self.tuning()).encode()
            with open(tmp, "ab") as f:  # faiss reads the graph and ignores what follows it
                f.write(meta + len(meta).to_bytes(8, "little") + _TRAILER)
            os.replace(tmp, path)
        finally:
            if tmp.exists():
                tmp.unlink()


def _read_tuning(path: Path) -> dict | None:
    try:
        with open(path, "rb") as f:
            f.seek(0, os.SEEK_END)
            size = f.tell()
            if size < 16:
                return None
            f.seek(size - 16)
            tail = f.read(16)
            if tail[8:] != _TRAILER:
                return None
            n = int.from_bytes(tail[:8], "little")
            if not 0 < n < size - 16:
                return None
            f.seek(size - 16 - n)
            return json.loads(f.read(n))
    except (OSError, ValueError):
        return None


def load(path: str | os.PathLike, X: np.ndarray, *, ef_search: int = EF_SEARCH) -> HNSWIndex:
    """An HNSW index written by :meth:`HNSWIndex.save`, over the library vectors ``X``."""
    faiss = _faiss()
    # the vectors memory-mapped, not read (faiss >= 1.9): the graph alone is loaded
    index = faiss.read_index(str(path), getattr(faiss, "IO_FLAG_MMAP_IFC", 0))
    if index.ntotal != len(X) or index.d != X.shape[1]:
        raise FMDistanceError(f"{path}: the index does not match the library's vectors")
    return HNSWIndex(X, ef_search=ef_search, index=index, tuning=_read_tuning(Path(path)))


def build(X: np.ndarray, *, exact: bool | None = None, **hnsw) -> ExactIndex | HNSWIndex:
    """The search index of the vectors ``X``: exact up to :data:`APPROXIMATE_ABOVE` rows, HNSW above.

    ``exact=True`` forces brute force, ``exact=False`` forces HNSW (an error without faiss);
    ``None`` chooses by size, and falls back to exact search when faiss is missing (``index.note``).
    ``**hnsw``: :class:`HNSWIndex`'s ``m``, ``ef_construction``, ``ef_search``, ``target_recall``.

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
