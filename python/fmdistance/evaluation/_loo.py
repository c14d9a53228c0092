from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from ..errors import FMDistanceError
from ..search import nearest
from ..table import ProfileTable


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
    ) -> LooResult:
        """The result of classifying each entry by the label of ``neighbour[i]`` (its nearest other
        entry, at ``distance[i]``): predictions, confusion counts and per-class recall.

        The one place a leave-one-out result is built (:func:`leave_one_out` and the sweep both use it).
        """
        y = np.asarray(labels).astype(str)
        names = np.asarray(names)
        idx = np.asarray(neighbour)
        pred = y[idx]
        predictions = pd.DataFrame(
            {"name": names, "label": y, "predicted": pred, "neighbour": names[idx], "distance": np.asarray(distance)}
        )
        classes = sorted(set(y))
        confusion = pd.crosstab(
            pd.Categorical(y, categories=classes), pd.Categorical(pred, categories=classes), dropna=False
        )
        confusion.index.name, confusion.columns.name = "label", "predicted"
        recall = pd.Series(y == pred).groupby(y).mean().reindex(classes)
        recall.name = "recall"
        return cls(feature_set, len(y), int((y != pred).sum()), predictions, confusion, recall, pca, tuple(notes))

    def summary(self) -> str:
        pca = f" with PCA {self.pca}" if self.pca else ""
        return (
            f"{self.feature_set}{pca}: leave-one-out 1-NN error {100 * self.error_rate:.2f}% "
            f"({self.errors} of {self.n} misclassified), accuracy {100 * self.accuracy:.2f}%"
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
) -> LooResult:
    """Leave-one-out 1-NN error of a feature set on the labelled entries of a table.

    As in the paper, the normalisation (and PCA) is fitted once on all labelled
    entries; each entry is then classified by the label of its nearest other
    entry (ties broken by table order). Unlabelled entries are left out, and so are, for
    body-part and per-joint sets, rigs that are not humanoid (:attr:`LooResult.notes` says which).
    ``body_map`` and ``unmapped`` are those of :class:`~fmdistance.search.MotionSearch`.

    Examples
    --------
    >>> import fmdistance
    >>> from fmdistance.datasets import synthetic
    >>> from fmdistance.table import ProfileTable
    >>> kinds = [k for k in ("walk", "run", "wave") for _ in range(4)]
    >>> ps = [fmdistance.profile(synthetic.make_motion(k, seed=i)) for i, k in enumerate(kinds)]
    >>> r = leave_one_out(ProfileTable.from_profiles(ps, labels=kinds), "61-LOG-cons-nqua-norm")
    >>> r.n, r.errors
    (12, 2)
    >>> r.predictions.query("label != predicted")[["label", "predicted"]].values.tolist()
    [['run', 'walk'], ['wave', 'walk']]
    """
    from ..search import MotionSearch

    sub = labelled_table(table)
    search = MotionSearch(feature_set=feature_set, pca=pca, body_map=body_map, unmapped=unmapped).fit(sub)
    sub = search.table_
    X = search.features_
    if len(sub) < 2:
        raise FMDistanceError(f"leave-one-out evaluation needs at least 2 labelled entries {feature_set} can compare")
    idx, dist = nearest(X, X, 1, exclude_self=True, sq_norms=search.sq_norms_)
    names = sub.meta["name"].to_numpy() if "name" in sub.meta else np.arange(len(sub))
    return LooResult.from_neighbours(
        feature_set, names, sub.meta["label"], idx[:, 0], dist[:, 0], pca, tuple(search.notes_)
    )
