from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import pandas as pd

from ..errors import FMDistanceError
from ..search import nearest
from ..table import ProfileTable
from ._protocol import Protocol, resolve_protocol


@dataclass(frozen=True)
class LooResult:
    """Leave-one-out 1-NN classification of a labelled library.

    Attributes
    ----------
    feature_set : str
    n : int
        Labelled entries evaluated.
    errors : int
    predictions : DataFrame
        name, label, predicted, neighbour, distance per entry.
    confusion : DataFrame
        Rows: true label, columns: predicted label (counts).
    recall : Series
        Per-class recall (correct / entries of that class).
    notes : tuple of str
        What the feature set left out (takes that are not humanoid, joints dropped).
    """

    feature_set: str
    n: int
    errors: int
    predictions: pd.DataFrame
    confusion: pd.DataFrame
    recall: pd.Series
    pca: int | None = None
    notes: tuple[str, ...] = ()
    protocol: str = "leave-one-out (neighbours: every other entry)"
    metric: str = "euclidean"
    #: Queries left out because no entry could be their neighbour under the protocol.
    no_candidates: int = 0

    @property
    def error_rate(self) -> float:
        return self.errors / self.n if self.n else float("nan")

    @property
    def accuracy(self) -> float:
        return 1.0 - self.error_rate

    @classmethod
    def from_neighbours(
        cls,
        feature_set: str,
        names,
        labels,
        neighbour: np.ndarray,
        distance: np.ndarray,
        pca: int | None = None,
        notes: tuple[str, ...] = (),
        *,
        protocol: str = "leave-one-out (neighbours: every other entry)",
        metric: str = "euclidean",
    ) -> LooResult:
        """The result of classifying each entry by the label of ``neighbour[i]`` (its nearest other
        entry, at ``distance[i]``): predictions, confusion counts and per-class recall.

        The one place a leave-one-out result is built (:func:`leave_one_out` and the sweep both use it).
        """
        y_all = np.asarray(labels).astype(str)
        names_all = np.asarray(names)
        idx = np.asarray(neighbour)
        ok = idx >= 0  # -1: the protocol left this query no candidate
        dropped = int((~ok).sum())
        if dropped:
            notes = (
                *notes,
                f"{dropped} quer{'y' if dropped == 1 else 'ies'} had no candidate neighbour under the protocol "
                "(every other entry shares its group, or too few are left to fit the metric) and are left out",
            )
        y, names, idx, distance = y_all[ok], names_all[ok], idx[ok], np.asarray(distance)[ok]
        pred = y_all[idx]
        predictions = pd.DataFrame(
            {"name": names, "label": y, "predicted": pred, "neighbour": names_all[idx], "distance": distance}
        )
        classes = sorted(set(y))
        confusion = pd.crosstab(
            pd.Categorical(y, categories=classes), pd.Categorical(pred, categories=classes), dropna=False
        )
        confusion.index.name, confusion.columns.name = "label", "predicted"
        recall = pd.Series(y == pred).groupby(y).mean().reindex(classes)
        recall.name = "recall"
        return cls(
            feature_set, len(y), int((y != pred).sum()), predictions, confusion, recall, pca, tuple(notes),
            protocol, metric, dropped,
        )  # fmt: skip

    def summary(self) -> str:
        pca = f" with PCA {self.pca}" if self.pca else ""
        metric = "" if self.metric == "euclidean" else f", {self.metric} metric"
        plain = self.protocol.startswith("leave-one-out")
        dedupe = "copies of the query left out" in self.protocol  # (Protocol.neighbours_text)
        said = "" if plain and self.metric == "euclidean" and not dedupe else f"; protocol: {self.protocol}"
        return (
            f"{self.feature_set}{pca}{metric}: {'leave-one-out 1-NN' if plain else '1-NN'} error "
            f"{100 * self.error_rate:.2f}% ({self.errors} of {self.n} misclassified), accuracy "
            f"{100 * self.accuracy:.2f}%{said}"
        )


def labelled_indices(labels) -> np.ndarray:
    """Indices of the entries that have a label (not missing, not empty): those leave-one-out evaluates.

    >>> labelled_indices(["walk", None, "", "run"]).tolist()
    [0, 3]
    """
    s = pd.Series(labels)
    has = s.notna() & (s.astype(str) != "")
    return np.flatnonzero(has.to_numpy())


def labelled_table(table: ProfileTable, what: str = "leave-one-out evaluation") -> ProfileTable:
    """The labelled entries of ``table`` (all of it when every entry has a label); at least two."""
    idx = labelled_indices(table.meta["label"])
    if len(idx) < 2:
        raise FMDistanceError(f"{what} needs at least 2 labelled entries (set labels when indexing the library)")
    return table if len(idx) == len(table) else table.subset(idx)


def leave_one_out(
    table: ProfileTable,
    feature_set: str = "61-LOG-cons-nqua-norm",
    *,
    pca: int | None = None,
    body_map=None,
    unmapped: str = "drop",
    exclude_same=None,
    groups=None,
    metric: str = "euclidean",
    folds: int = 10,
    copies=None,
) -> LooResult:
    """1-NN error of a feature set on the labelled entries of a table, under an honest protocol if asked.

    As in the paper, the normalisation (and PCA) is fitted once on all labelled entries (it sees
    no labels); each entry is then classified by the label of its nearest other entry (ties broken
    by table order). Unlabelled entries are left out, and so are, for body-part and per-joint sets,
    rigs that are not humanoid (:attr:`LooResult.notes` says which). ``body_map`` and ``unmapped``
    are those of :class:`~fmdistance.search.MotionSearch`.

    Parameters
    ----------
    exclude_same : str or sequence, optional
        A meta column (``"style"``, ``"subject"``) or one value per entry: a query's neighbours come
        only from entries whose value differs (:mod:`fmdistance.evaluation._protocol`).
    groups : str or sequence, optional
        Leave-one-group-out for a learned metric: the metric a query is classified with is fitted
        without the query's group (default: the ``exclude_same`` groups, else ``folds``-fold).
    metric : {"euclidean", "lda"}
        ``lda``: shrinkage LDA (:func:`fmdistance.features.fit_lda`), never fitted on the query.
    folds : int
        Folds of the k-fold fit of a learned metric when no group is named.
    copies : str or sequence, optional
        A meta column or one value per entry: each entry's group of copies (``evaluate --dedupe``);
        a query's copies are never its neighbours.

    Examples
    --------
    >>> import fmdistance
    >>> from fmdistance.datasets import synthetic
    >>> from fmdistance.table import ProfileTable
    >>> kinds = [k for k in ("walk", "run", "wave") for _ in range(4)]
    >>> ps = [fmdistance.profile(synthetic.make_motion(k, seed=i)) for i, k in enumerate(kinds)]
    >>> r = leave_one_out(ProfileTable.from_profiles(ps, labels=kinds), "61-LOG-cons-nqua-norm")
    >>> r.n, r.errors
    (12, 1)
    >>> r.predictions.query("label != predicted")[["label", "predicted"]].values.tolist()
    [['wave', 'run']]
    >>> t = ProfileTable.from_profiles(ps, labels=kinds, columns={"session": [i % 2 for i in range(12)]})
    >>> r = leave_one_out(t, "61-LOG-cons-nqua-norm", exclude_same="session", metric="lda")
    >>> print(r.protocol)
    neighbours only from entries of another session (exclude same session); metric fitted leave-one-session-out \
(the query's session never in the fit)
    """
    from ..features._metric import check_metric  # lazy: 11 more modules at import
    from ..search import MotionSearch  # lazy: 11 more modules at import

    metric = check_metric(metric)
    sub = labelled_table(table)
    search = MotionSearch(feature_set=feature_set, pca=pca, body_map=body_map, unmapped=unmapped).fit(sub)
    sub = search.table_
    X = search.features_
    if len(sub) < 2:
        raise FMDistanceError(f"leave-one-out evaluation needs at least 2 labelled entries {feature_set} can compare")
    proto = resolve_protocol(sub, exclude_same=exclude_same, groups=groups, folds=folds, copies=copies)
    y = sub.meta["label"].astype(str).to_numpy()
    if metric == "lda":
        idx, dist = learned_neighbours(X, y, proto)
    else:
        gr = proto.exclude if proto.excludes else None
        idx, dist = nearest(X, X, 1, exclude_self=True, sq_norms=search.sq_norms_, groups=gr)
        idx, dist = idx[:, 0], dist[:, 0]
    names = sub.meta["name"].to_numpy() if "name" in sub.meta else np.arange(len(sub))
    return LooResult.from_neighbours(
        feature_set, names, sub.meta["label"], idx, dist, pca, tuple(search.notes_),
        protocol=proto.describe(learned=metric != "euclidean"), metric=metric,
    )  # fmt: skip


def masked_nearest(Z: np.ndarray, queries: np.ndarray, exclude: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Nearest row of ``Z`` for each of the rows ``queries`` of ``Z``, leaving out the rows ``j`` with
    ``exclude[j] == exclude[query]`` (the query itself among them): (index, distance), -1 / inf where
    none is left. Ties go to the lower index."""
    from ..search._knn import pairwise_sq_distances  # lazy: 11 more modules at import

    idx = np.full(len(queries), -1, dtype=np.int64)
    dist = np.full(len(queries), np.inf)
    for s in range(0, len(queries), 1024):
        q = np.asarray(queries[s : s + 1024])
        d = pairwise_sq_distances(Z[q], Z)
        d[exclude[q][:, None] == exclude[None, :]] = np.inf
        d[np.arange(len(q)), q] = np.inf
        j = np.argmin(d, axis=1)
        best = d[np.arange(len(q)), j]
        fin = np.isfinite(best)
        idx[s : s + len(q)][fin] = j[fin]
        dist[s : s + len(q)][fin] = np.sqrt(best[fin])
    return idx, dist


def learned_neighbours(X: np.ndarray, y: np.ndarray, proto: Protocol) -> tuple[np.ndarray, np.ndarray]:
    """Each entry's nearest neighbour in an LDA space fitted without it: for each held-out set of the
    protocol (a group, or a fold) LDA is fitted on the other entries only, then the held-out entries
    are queried in that space against every entry the protocol allows. The shrinkage is chosen by
    cross-validation inside each fit (:func:`fmdistance.features.fit_lda`, by the protocol's groups where it
    has them): nested, so the held-out entries never choose it."""
    from ..features import _metric  # lazy: 13 more modules at import

    n = len(X)
    idx = np.full(n, -1, dtype=np.int64)
    dist = np.full(n, np.inf)
    for held in proto.fit_folds(n):
        train = np.setdiff1d(np.arange(n), held)
        try:
            fit_groups = proto.fit_groups[train] if proto.fit_groups is not None else None
            m = _metric.fit_lda(X[train], y[train], groups=fit_groups)  # shrinkage: nested CV on the fit's rows
        except FMDistanceError:
            continue  # too little to learn from without them: these queries are left out
        Z = m.transform(X)
        i, d = masked_nearest(Z, held, proto.exclude)
        idx[held], dist[held] = i, d
    return idx, dist


def query_ms(
    table: ProfileTable,
    feature_set: str = "61-LOG-cons-nqua-norm",
    *,
    metric: str = "euclidean",
    n_queries: int = 50,
    body_map=None,
    unmapped: str = "drop",
) -> float:
    """Milliseconds per query of a search of the labelled library: a fitted
    :class:`~fmdistance.search.MotionSearch` (``metric`` included) takes a stored profile, computes its
    features and finds its nearest entries, for up to ``n_queries`` entries (their profiles were made
    at index time, as a search's are). What ``evaluate`` prints beside the DTW baseline's time."""
    from ..search import MotionSearch  # lazy: 11 more modules at import

    sub = labelled_table(table)
    s = MotionSearch(feature_set=feature_set, body_map=body_map, unmapped=unmapped, metric=metric).fit(sub)
    picks = np.linspace(0, len(s.table_) - 1, min(n_queries, len(s.table_))).astype(int)
    queries = [s.table_.subset([int(i)]) for i in picks]
    t0 = time.perf_counter()
    for q in queries:
        s.query(q, k=1)
    return 1000.0 * (time.perf_counter() - t0) / len(queries)
