from __future__ import annotations

import numpy as np
import pandas as pd

from ..errors import FMDistanceError
from ..table import ProfileTable

_CHUNK = 4096


def pairwise_sq_distances(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Squared Euclidean distances between the rows of ``a`` (m, d) and ``b`` (n, d), clipped at 0.

    >>> pairwise_sq_distances(np.array([[0.0, 0.0]]), np.array([[3.0, 4.0], [0.0, 1.0]]))
    array([[25.,  1.]])
    """
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    d = (a * a).sum(axis=1)[:, None] + (b * b).sum(axis=1)[None, :] - 2.0 * (a @ b.T)
    np.maximum(d, 0.0, out=d)
    return d


def nearest(
    X: np.ndarray, queries: np.ndarray, k: int, *, exclude_self: bool = False, sq_norms: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Exact k nearest rows of ``X`` for each query row: (indices, distances), nearest first.

    Ties are broken by the lower row index. With ``exclude_self``, query i must be row i of ``X``
    and is never its own neighbour (leave-one-out). ``sq_norms`` are the rows' squared norms,
    if already known (saves a pass over ``X`` per call).

    >>> X = np.array([[0.0], [1.0], [3.0]])
    >>> nearest(X, np.array([[0.9]]), 2)
    (array([[1, 0]]), array([[0.1, 0.9]]))
    """
    X = np.asarray(X, dtype=np.float64)
    queries = np.atleast_2d(np.asarray(queries, dtype=np.float64))
    n = X.shape[0]
    kk = min(k, n - 1 if exclude_self else n)
    if kk < 1:
        raise FMDistanceError(f"need at least {k + (1 if exclude_self else 0)} entries to search, have {n}")
    idx_out = np.empty((len(queries), kk), dtype=np.int64)
    d_out = np.empty((len(queries), kk))
    xx = (X * X).sum(axis=1) if sq_norms is None else sq_norms
    for s in range(0, len(queries), _CHUNK):
        q = queries[s : s + _CHUNK]
        d = xx[None, :] + (q * q).sum(axis=1)[:, None] - 2.0 * (q @ X.T)
        np.maximum(d, 0.0, out=d)
        if exclude_self:
            rows = np.arange(len(q))
            d[rows, s + rows] = np.inf
        if kk < n:
            part = np.argpartition(d, kk - 1, axis=1)[:, :kk]
        else:
            part = np.broadcast_to(np.arange(n), (len(q), n)).copy()
        pd_ = np.take_along_axis(d, part, axis=1)
        order = np.lexsort((part, pd_), axis=1)  # by distance, then index
        idx_out[s : s + len(q)] = np.take_along_axis(part, order, axis=1)
        d_out[s : s + len(q)] = np.sqrt(np.take_along_axis(pd_, order, axis=1))
    return idx_out, d_out


class MotionSearch:
    """Nearest motions of a library under one feature set (exact search).

    Parameters
    ----------
    feature_set : str
        A feature-set name such as ``"61-LOG-cons-nqua-norm"``.
    pca : int, optional
        Keep this many principal components of the (normalised) features.
    body_map : optional
        Passed to the feature transformer.

    Attributes
    ----------
    table_ : ProfileTable
        The library searched.
    features_ : ndarray of shape (n, d)
        Its feature vectors.

    Examples
    --------
    >>> import fmdistance
    >>> from fmdistance.datasets import synthetic
    >>> from fmdistance.table import ProfileTable
    >>> kinds = ["walk", "walk", "run", "run", "wave", "wave"]
    >>> profiles = [fmdistance.profile(synthetic.make_motion(k, seed=i)) for i, k in enumerate(kinds)]
    >>> table = ProfileTable.from_profiles(profiles, labels=kinds, names=[f"t{i}" for i in range(6)])
    >>> s = MotionSearch(feature_set="61-LOG-cons-nqua-norm").fit(table)
    >>> s.query(profiles[0], k=2)["label"].tolist()
    ['walk', 'walk']
    """

    def __init__(self, *, feature_set: str = "61-LOG-cons-nqua-norm", pca: int | None = None, body_map=None):
        self.feature_set = feature_set
        self.pca = pca
        self.body_map = body_map

    def fit(self, table: ProfileTable) -> MotionSearch:
        from ..features import FMDistance

        if len(table) == 0:
            raise FMDistanceError("the library has no entries to search")
        self.transformer_ = FMDistance(feature_set=self.feature_set, body_map=self.body_map).fit(table)
        X = self.transformer_.transform(table)
        self.pca_ = None
        if self.pca is not None:
            X = self._fit_pca(X)
        self.table_ = table
        self.features_ = np.ascontiguousarray(X, dtype=np.float64)
        self.sq_norms_ = (self.features_ * self.features_).sum(axis=1)
        return self

    def _fit_pca(self, X: np.ndarray) -> np.ndarray:
        from sklearn.decomposition import PCA

        n_max = min(X.shape)
        if not (isinstance(self.pca, int | np.integer) and 1 <= self.pca):
            raise FMDistanceError(f"pca must be a whole number >= 1, got {self.pca!r}")
        self.pca_ = PCA(n_components=min(int(self.pca), n_max), svd_solver="full").fit(X)
        return self.pca_.transform(X)

    def transform(self, queries) -> np.ndarray:
        """Feature vectors (after PCA, if any) of profiles or a ProfileTable."""
        X = self.transformer_.transform(queries)
        if self.pca_ is not None:
            X = self.pca_.transform(X)
        return X

    def query(self, query, k: int = 10, *, exclude: int | None = None) -> pd.DataFrame:
        """The ``k`` nearest library entries of one query (an EnergyProfile, a one-row ProfileTable,
        or an entry index of the library, which is then left out of its own results)."""
        n = len(self.features_)
        for what, i in (("query", query), ("exclude", exclude)):
            if isinstance(i, int | np.integer) and not isinstance(i, bool) and not 0 <= int(i) < n:
                raise FMDistanceError(
                    f"{what} entry index {int(i)} is out of range: the library has {n} entries (0 to {n - 1})"
                )
        if isinstance(query, int | np.integer):
            exclude = int(query)
            q = self.features_[exclude : exclude + 1]
        else:
            q = self.transform(query if isinstance(query, ProfileTable) else [query])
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
