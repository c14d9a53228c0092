"""Whole-take search: :class:`MotionSearch` (feature set + index); the exact kernel is in :mod:`._exact`."""

from __future__ import annotations

import warnings
from typing import TYPE_CHECKING

import numpy as np

from ..errors import FMDistanceError, FMDistanceWarning
from ._exact import ExactIndex, _row_sq_norms, nearest, pairwise_sq_distances  # noqa: F401 (re-exported)

if TYPE_CHECKING:  # the kernel loads without pandas (the command line's cached search)
    import pandas as pd

    from ..table import ProfileTable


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
    exact : bool, optional
        ``True``: brute-force search; ``False``: approximate (faiss HNSW); default: exact up to
        :data:`~fmdistance.search.APPROXIMATE_ABOVE` entries, approximate above. Results say which
        (``attrs["search"]``). :meth:`find` (windows) is always exact.
    recall : float, optional
        The recall@10 the approximate index's efSearch is tuned to at build time (default
        :data:`~fmdistance.search._ann.TARGET_RECALL`, 0.99).

    Attributes
    ----------
    table_ : ProfileTable
        The library searched: the entries of the table given to :meth:`fit` that the feature set can
        compare (body-part and per-joint sets leave out rigs that are not humanoid).
    kept_ : ndarray of int
        Their indices in the table given to :meth:`fit`.
    features_ : ndarray of shape (n, d)
        Their feature vectors.
    index_ : ExactIndex
        The exact search over :attr:`features_` (its float32 screening copy is made once).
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
        exact: bool | None = None,
        recall: float | None = None,
    ):
        self.feature_set = feature_set
        self.pca = pca
        self.body_map = body_map
        self.unmapped = unmapped
        self.metric = metric
        self.exact = exact
        self.recall = recall

    def fit(self, table: ProfileTable) -> MotionSearch:
        from ..features import FMDistance, SavedMetric, select_entries  # lazy: loads pandas, pyarrow
        from ..features._metric import check_metric  # lazy: loads pandas, pyarrow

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
        return self._adopt(sub, kept, notes, len(table))

    def _adopt(self, sub: ProfileTable, kept: np.ndarray, notes: list[str], n_input: int) -> MotionSearch:
        """The library ``sub`` as searched under the fitted :attr:`transformer_` (PCA fitted on it)."""
        X = self.transformer_.transform(sub)
        self.pca_ = None
        if self.pca is not None:
            X = self._fit_pca(X)
        self.table_ = sub
        self.kept_ = kept
        self.n_input_ = n_input
        self.notes_ = list(notes) + list(self.transformer_.notes_)
        self.features_ = np.ascontiguousarray(X, dtype=np.float64)
        self.sq_norms_ = _row_sq_norms(self.features_)
        self._index = None
        self._across: dict[str, MotionSearch] = {}
        return self

    @property
    def index_(self):
        """The search index over :attr:`features_`, made at the first query: exact up to
        :data:`~fmdistance.search.APPROXIMATE_ABOVE` entries, faiss HNSW above (``exact`` decides)."""
        if getattr(self, "_index", None) is None:
            from ._ann import build  # lazy: loads pandas, pyarrow

            tune = {"target_recall": float(self.recall)} if self.recall is not None else {}
            self._index = build(self.features_, exact=self.exact, **tune)
            if isinstance(self._index, ExactIndex):
                self._index.xx = self.sq_norms_
        return self._index

    def _fit_pca(self, X: np.ndarray) -> np.ndarray:
        from sklearn.decomposition import PCA  # lazy: loads pandas, pyarrow, scipy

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
        from ..features import parse_feature_set  # lazy: loads pandas, pyarrow

        if not parse_feature_set(self.feature_set_).cross_skeleton:
            return False
        other = set(qt.meta["skeleton"].astype(str)) - set(self.table_.meta["skeleton"].astype(str))
        return bool(other - {getattr(self, "_query_rig", None)})

    def across_rigs(self, qt: ProfileTable) -> MotionSearch:
        """The search of this library for queries of the rig of ``qt`` (one the library lacks): its features
        on the canonical joints both rigs have, with the normalisation (and an ``lda`` metric, PCA) fitted
        on the library only, so that no query changes the library's distances. Made once per rig."""
        from ..features import FMDistance, SavedMetric  # lazy: loads pandas, pyarrow
        from ..features._bodymap import resolve_overrides  # lazy: loads pandas, pyarrow
        from ..features._compute import _check_unmapped, _compute, fit_scaling  # lazy: loads pandas, pyarrow
        from ..features._metric import check_metric, fit_lda  # lazy: loads pandas, pyarrow
        from ..table import has_label  # lazy: loads pandas, pyarrow

        sig = str(qt.meta["skeleton"].iloc[0])
        cache = self.__dict__.setdefault("_across", {})
        if sig in cache:
            return cache[sig]
        if isinstance(self.metric, SavedMetric):
            raise FMDistanceError(
                f"the saved metric was fitted on the library's rigs; the query's rig ({sig}) is not one of them"
            )
        metric = check_metric(self.metric)
        # the layout only: the canonical joints the library's rigs and the query's all have
        fm = FMDistance(feature_set=self.feature_set_, body_map=self.body_map, unmapped=self.unmapped)
        fm.fit(self.table_.concat(qt))
        spec = fm.spec_
        x, cols, *_ = _compute(self.table_, spec, resolve_overrides(self.body_map), _check_unmapped(self.unmapped),
                               fm.layout_)  # fmt: skip
        mean, scale = fit_scaling(spec, x, cols)
        fm.mean_, fm.scale_ = mean, scale
        if metric == "lda":
            labels = np.asarray(self.table_.meta["label"], dtype=object)
            keep = has_label(labels)
            fm.metric = "lda"
            fm.metric_ = fit_lda(((x - mean) / scale)[keep], labels[keep])
            fm.feature_names_out_ = np.asarray([f"lda{i}" for i in range(fm.metric_.components.shape[1])], dtype=object)
        both = MotionSearch(feature_set=self.feature_set_, pca=self.pca, body_map=self.body_map, unmapped=self.unmapped,
                            metric=self.metric, exact=self.exact, recall=getattr(self, "recall", None))  # fmt: skip
        both.transformer_ = fm
        both.feature_set_ = self.feature_set_
        both._adopt(self.table_, self.kept_, list(self.notes_), self.n_input_)
        both._query_rig = sig
        cache[sig] = both
        return both

    def _query_across_rigs(self, qt: ProfileTable, k: int) -> pd.DataFrame:
        """A query of a rig the library lacks: compared on the joints both rigs have (:meth:`across_rigs`)."""
        out = self.across_rigs(qt).query(qt, k)
        out.attrs["note"] = (
            f"the query's rig ({qt.meta['skeleton'].iloc[0]}) is not in the library: {self.feature_set_} compares "
            "it with the library on the canonical joints both have (normalised on the library)"
        )
        return out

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
            from ..table import ProfileTable  # lazy: loads pandas, pyarrow

            qt = query if isinstance(query, ProfileTable) else ProfileTable.from_profiles([query])
            if len(qt) == 1 and self._other_rig(qt):
                return self._query_across_rigs(qt, k)
            q = self.transform(qt)
        kk = k + (1 if exclude is not None else 0)
        idx, dist = self.index_.query(q, kk)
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
        out.attrs["search"] = self.index_.kind  # "exact", or the approximate method
        if self.index_.note:
            out.attrs["note"] = self.index_.note
        return out
