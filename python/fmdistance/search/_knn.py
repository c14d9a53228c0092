from __future__ import annotations

import warnings

import numpy as np
import pandas as pd

from ..errors import FMDistanceError, FMDistanceWarning
from ..table import ProfileTable

_CHUNK = 4096  # queries per matrix product
_PAIRS = 1 << 20  # candidate pairs whose distance is recomputed at once


def _sq_distances(q: np.ndarray, X: np.ndarray, xx: np.ndarray) -> np.ndarray:
    """||q_i - x_j||^2 by the expansion ``|q|^2 + |x|^2 - 2 q.x`` (one matrix product), clipped at 0."""
    d = xx[None, :] + (q * q).sum(axis=1)[:, None] - 2.0 * (q @ X.T)
    np.maximum(d, 0.0, out=d)
    return d


def pairwise_sq_distances(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Squared Euclidean distances between the rows of ``a`` (m, d) and ``b`` (n, d), clipped at 0.

    >>> pairwise_sq_distances(np.array([[0.0, 0.0]]), np.array([[3.0, 4.0], [0.0, 1.0]]))
    array([[25.,  1.]])
    """
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    return _sq_distances(a, b, (b * b).sum(axis=1))


def _direct_sq_distances(q: np.ndarray, X: np.ndarray, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
    """||q[rows] - X[cols]||^2 pair by pair, summed over the columns in a fixed order: the same two
    vectors always give the same bits, wherever they sit (a matrix product does not promise that)."""
    out = np.zeros(len(rows))
    for s in range(0, len(rows), _PAIRS):
        r, c = rows[s : s + _PAIRS], cols[s : s + _PAIRS]
        acc = np.zeros(len(r))
        for j in range(q.shape[1]):
            diff = q[r, j] - X[c, j]
            acc += diff * diff
        out[s : s + _PAIRS] = acc
    return out


def nearest(
    X: np.ndarray,
    queries: np.ndarray,
    k: int,
    *,
    exclude_self: bool = False,
    sq_norms: np.ndarray | None = None,
    groups: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Exact k nearest rows of ``X`` for each query row: (indices, distances), nearest first.

    Ties are broken by the lower row index. With ``exclude_self``, query i must be row i of ``X``
    and is never its own neighbour (leave-one-out). ``sq_norms`` are the rows' squared norms,
    if already known (saves a pass over ``X`` per call). ``groups`` (one int per row of ``X``; query
    i must then be row i of ``X``) excludes candidate j for query i when ``groups[i] == groups[j]``
    (the query itself included); a query with fewer than ``k`` candidates left gets index -1 and
    distance inf in the slots it cannot fill.

    A matrix product screens the rows; the distances of the rows that can be among the ``k``
    nearest (those within the product's rounding error of the ``k``-th) are then computed pair by
    pair, so equal rows give equal distances and the tie rule holds exactly.

    >>> X = np.array([[0.0], [1.0], [3.0]])
    >>> nearest(X, np.array([[0.9]]), 2)
    (array([[1, 0]]), array([[0.1, 0.9]]))
    >>> nearest(np.array([[0.0], [2.0], [2.0], [4.0]]), np.array([[2.0]]), 2, exclude_self=False)[0]
    array([[1, 2]])
    >>> nearest(X, X, 1, groups=np.array([0, 0, 1]))[0].ravel()  # row 1's only other candidate is row 2
    array([2, 2, 1])
    """
    X = np.asarray(X, dtype=np.float64)
    queries = np.atleast_2d(np.asarray(queries, dtype=np.float64))
    n = X.shape[0]
    if groups is not None:
        groups = np.asarray(groups).ravel()
        if len(groups) != n or len(queries) != n:
            raise FMDistanceError(
                f"groups needs one value per row of X and the queries to be X's rows; got {len(groups)} groups, "
                f"{n} rows, {len(queries)} queries"
            )
        exclude_self = True
    kk = min(k, n - 1 if exclude_self else n)
    if kk < 1:
        raise FMDistanceError(f"need at least {k + (1 if exclude_self else 0)} entries to search, have {n}")
    idx_out = np.empty((len(queries), kk), dtype=np.int64)
    d_out = np.empty((len(queries), kk))
    xx = (X * X).sum(axis=1) if sq_norms is None else np.asarray(sq_norms, dtype=np.float64)
    # rounding error of the expansion: a few ulps of |q|^2 + |x|^2 per summed column
    err = 8.0 * (X.shape[1] + 2) * np.finfo(float).eps
    xx_max = float(xx.max(initial=0.0))
    for s in range(0, len(queries), _CHUNK):
        q = queries[s : s + _CHUNK]
        m = len(q)
        d = _sq_distances(q, X, xx)
        if exclude_self:
            d[np.arange(m), s + np.arange(m)] = np.inf
        same = None
        if groups is not None:
            same = groups[s : s + m, None] == groups[None, :]
            d[same] = np.inf
        kth = np.partition(d, kk - 1, axis=1)[:, kk - 1]
        slack = err * ((q * q).sum(axis=1) + xx_max)
        rows, cols = np.nonzero(d <= (kth + slack)[:, None])  # at least kk per row, row-major
        if np.any(np.bincount(rows, minlength=m) < kk):
            raise FMDistanceError("cannot search: the library or the queries hold NaN or infinite values")
        exact = _direct_sq_distances(q, X, rows, cols)
        if same is not None:
            exact[same[rows, cols]] = np.inf
        order = np.lexsort((cols, exact, rows))  # by query, then distance, then index
        rows, cols, exact = rows[order], cols[order], exact[order]
        start = np.searchsorted(rows, np.arange(m))
        take = (start[:, None] + np.arange(kk)[None, :]).ravel()
        idx_out[s : s + m] = cols[take].reshape(m, kk)
        d_out[s : s + m] = np.sqrt(exact[take]).reshape(m, kk)
        if same is not None:
            idx_out[s : s + m][~np.isfinite(d_out[s : s + m])] = -1
    return idx_out, d_out


class MotionSearch:
    """Nearest motions of a library under one feature set (exact search).

    Parameters
    ----------
    feature_set : str
        A feature-set name such as ``"61-LOG-cons-nqua-norm"``.
    pca : int, optional
        Keep this many principal components of the (normalised) features.
    body_map : path or mapping, optional
        The user's mapping file or overrides, passed to the feature transformer.
    unmapped : {"drop", "warn", "error"}, default="drop"
        Joints the body map cannot place and canonical joints a rig lacks: leave them out (with a
        note in :attr:`notes_`), also warn, or raise (:func:`~fmdistance.features.compute_features`).
    metric : {"euclidean", "lda"} or SavedMetric, default="euclidean"
        ``lda``: search in the space of a shrinkage LDA fitted on the library's labelled entries
        (:class:`~fmdistance.features.FMDistance` ``metric="lda"``). A
        :class:`~fmdistance.features.SavedMetric` (``fmdistance fit-metric``) brings its own
        feature set, normalisation and projection; a library of another feature layout is refused.

    Attributes
    ----------
    table_ : ProfileTable
        The library searched: the entries of the table given to :meth:`fit` that the feature set can
        compare (body-part and per-joint sets leave out rigs that are not humanoid).
    kept_ : ndarray of int
        Their indices in the table given to :meth:`fit`.
    features_ : ndarray of shape (n, d)
        Their feature vectors.
    notes_ : list of str
        What was left out: takes that are not humanoid, joints or canonical joints dropped.
    feature_set_ : str
        The feature set searched (a saved metric's own).

    Examples
    --------
    >>> import fmdistance
    >>> from fmdistance.datasets import synthetic
    >>> from fmdistance.table import ProfileTable
    >>> kinds = [k for k in ("walk", "run", "wave") for _ in range(4)]
    >>> profiles = [fmdistance.profile(synthetic.make_motion(k, seed=i)) for i, k in enumerate(kinds)]
    >>> table = ProfileTable.from_profiles(profiles, labels=kinds, names=[f"t{i}" for i in range(12)])
    >>> s = MotionSearch(feature_set="61-LOG-cons-nqua-norm").fit(table)
    >>> s.query(profiles[0], k=1)[["name", "distance"]].values.tolist()  # a library take finds itself
    [['t0', 0.0]]
    >>> s.query(4, k=3)["label"].tolist()  # an entry index: that entry is left out of its results
    ['run', 'run', 'run']
    """

    def __init__(
        self,
        *,
        feature_set: str = "61-LOG-cons-nqua-norm",
        pca: int | None = None,
        body_map=None,
        unmapped: str = "drop",
        metric="euclidean",
    ):
        self.feature_set = feature_set
        self.pca = pca
        self.body_map = body_map
        self.unmapped = unmapped
        self.metric = metric

    def fit(self, table: ProfileTable) -> MotionSearch:
        from ..features import FMDistance, SavedMetric, select_entries
        from ..features._metric import check_metric

        if len(table) == 0:
            raise FMDistanceError("the library has no entries to search")
        saved = self.metric if isinstance(self.metric, SavedMetric) else None
        if saved is not None:
            if self.feature_set not in (saved.feature_set, "61-LOG-cons-nqua-norm"):
                raise FMDistanceError(
                    f"the metric was fitted on {saved.feature_set}, not {self.feature_set}: leave the feature set "
                    "out, or fit a metric on that one"
                )
            sub, kept, notes = select_entries(table, saved.feature_set, body_map=saved.transformer.body_map)
            notes = list(notes) + saved.check(sub)
            self.transformer_ = saved.transformer
        else:
            sub, kept, notes = select_entries(table, self.feature_set, body_map=self.body_map)
            fm = FMDistance(feature_set=self.feature_set, body_map=self.body_map, unmapped=self.unmapped,
                            metric=check_metric(self.metric))  # fmt: skip
            self.transformer_ = fm.fit(sub)
        self.feature_set_ = saved.feature_set if saved is not None else self.feature_set
        X = self.transformer_.transform(sub)
        self.pca_ = None
        if self.pca is not None:
            X = self._fit_pca(X)
        self.table_ = sub
        self.kept_ = kept
        self.n_input_ = len(table)
        self.notes_ = list(notes) + list(self.transformer_.notes_)
        self.features_ = np.ascontiguousarray(X, dtype=np.float64)
        self.sq_norms_ = (self.features_ * self.features_).sum(axis=1)
        return self

    def _fit_pca(self, X: np.ndarray) -> np.ndarray:
        from sklearn.decomposition import PCA

        n_max = min(X.shape)
        if not (isinstance(self.pca, int | np.integer) and 1 <= self.pca):
            raise FMDistanceError(f"pca must be a whole number >= 1, got {self.pca!r}")
        if int(self.pca) > n_max:
            warnings.warn(
                f"pca={self.pca} is more than the {n_max} principal components of {self.feature_set_} on these "
                f"{X.shape[0]} entries ({X.shape[1]} features): clipped to {n_max}",
                FMDistanceWarning,
                stacklevel=3,
            )
        self.pca_ = PCA(n_components=min(int(self.pca), n_max), svd_solver="full").fit(X)
        return self.pca_.transform(X)

    def transform(self, queries) -> np.ndarray:
        """Feature vectors (after PCA, if any) of profiles or a ProfileTable."""
        X = self.transformer_.transform(queries)
        if self.pca_ is not None:
            X = self.pca_.transform(X)
        return X

    def _other_rig(self, qt: ProfileTable) -> bool:
        """Whether a cross-rig set meets a query of a rig the library does not have."""
        from ..features import parse_feature_set

        if not parse_feature_set(self.feature_set_).cross_skeleton:
            return False
        return bool(set(qt.meta["skeleton"].astype(str)) - set(self.table_.meta["skeleton"].astype(str)))

    def _query_across_rigs(self, qt: ProfileTable, k: int) -> pd.DataFrame:
        """The library with the query added, fitted again, so both are compared on the joints both rigs have."""
        both = MotionSearch(feature_set=self.feature_set_, pca=self.pca, body_map=self.body_map, unmapped=self.unmapped,
                            metric=self.metric)  # fmt: skip
        both.fit(self.table_.concat(qt))
        out = both.query(len(self.table_), k)
        out.attrs["note"] = (
            f"the query's rig ({qt.meta['skeleton'].iloc[0]}) is not in the library: {self.feature_set_} compares "
            "it with the library on the canonical joints both have"
        )
        return out

    def find(self, query, k: int = 10, *, library, length: float | None = None, **read) -> pd.DataFrame:
        """Subsequence search: the ``k`` windows of the takes of ``library`` (a path or Library, indexed
        with windows) nearest ``query``, one per event, under this search's feature set (see
        :class:`fmdistance.subsequence.WindowSearch`, which keeps the windows' features for more queries)."""
        from ..subsequence import WindowSearch

        ws = WindowSearch(feature_set=self.feature_set, body_map=self.body_map, unmapped=self.unmapped)
        return ws.fit(library).find(query, k, length=length, **read)

    def query(self, query, k: int = 10, *, exclude: int | None = None) -> pd.DataFrame:
        """The ``k`` nearest library entries of one query (an EnergyProfile, a one-row ProfileTable,
        or the index of an entry of the table given to :meth:`fit`, which is then left out of its own
        results). ``index`` in the result is the row of :attr:`table_`."""
        sizes = {"query": getattr(self, "n_input_", len(self.features_)), "exclude": len(self.features_)}
        for what, i in (("query", query), ("exclude", exclude)):
            n = sizes[what]
            if isinstance(i, int | np.integer) and not isinstance(i, bool) and not 0 <= int(i) < n:
                raise FMDistanceError(
                    f"{what} entry index {int(i)} is out of range: the library has {n} entries (0 to {n - 1})"
                )
        if isinstance(query, int | np.integer):
            hit = np.flatnonzero(self.kept_ == int(query))
            if not len(hit):
                raise FMDistanceError(
                    f"entry {int(query)} is not searched under {self.feature_set_}: " + " ".join(self.notes_)
                )
            exclude = int(hit[0])
            q = self.features_[exclude : exclude + 1]
        else:
            qt = query if isinstance(query, ProfileTable) else ProfileTable.from_profiles([query])
            if len(qt) == 1 and self._other_rig(qt):
                return self._query_across_rigs(qt, k)
            q = self.transform(qt)
        kk = k + (1 if exclude is not None else 0)
        idx, dist = nearest(self.features_, q, kk, sq_norms=self.sq_norms_)
        idx, dist = idx[0], dist[0]
        if exclude is not None:
            keep = idx != exclude
            idx, dist = idx[keep][:k], dist[keep][:k]
        meta = self.table_.meta.iloc[idx]
        cols = [c for c in ("name", "label", "path", "format", "skeleton") if c in meta.columns]
        out = meta[cols].reset_index(drop=True)
        out.insert(0, "rank", np.arange(1, len(out) + 1))
        out["distance"] = dist
        out["index"] = idx
        return out
