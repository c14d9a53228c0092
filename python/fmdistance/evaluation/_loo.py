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
    """

    feature_set: str
    n: int
    errors: int
    predictions: pd.DataFrame
    confusion: pd.DataFrame
    recall: pd.Series
    pca: int | None = None

    @property
    def error_rate(self) -> float:
        return self.errors / self.n if self.n else float("nan")

    @property
    def accuracy(self) -> float:
        return 1.0 - self.error_rate

    def summary(self) -> str:
        pca = f" with PCA {self.pca}" if self.pca else ""
        return (
            f"{self.feature_set}{pca}: leave-one-out 1-NN error {100 * self.error_rate:.2f}% "
            f"({self.errors} of {self.n} misclassified), accuracy {100 * self.accuracy:.2f}%"
        )


def leave_one_out(
    table: ProfileTable, feature_set: str = "61-LOG-cons-nqua-norm", *, pca: int | None = None, body_map=None
) -> LooResult:
    """Leave-one-out 1-NN error of a feature set on the labelled entries of a table.

    As in the paper, the normalisation (and PCA) is fitted once on all labelled
    entries; each entry is then classified by the label of its nearest other
    entry (ties broken by table order). Unlabelled entries are left out.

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

    labels = table.meta["label"]
    has = labels.notna() & (labels.astype(str) != "")
    if has.sum() < 2:
        raise FMDistanceError("leave-one-out evaluation needs at least 2 labelled entries")
    sub = table.subset(np.flatnonzero(has.to_numpy())) if not has.all() else table
    search = MotionSearch(feature_set=feature_set, pca=pca, body_map=body_map).fit(sub)
    X = search.features_
    idx, dist = nearest(X, X, 1, exclude_self=True)
    y = sub.meta["label"].astype(str).to_numpy()
    pred = y[idx[:, 0]]
    names = sub.meta["name"].to_numpy() if "name" in sub.meta else np.arange(len(sub))
    predictions = pd.DataFrame(
        {"name": names, "label": y, "predicted": pred, "neighbour": names[idx[:, 0]], "distance": dist[:, 0]}
    )
    classes = sorted(set(y))
    confusion = pd.crosstab(
        pd.Categorical(y, categories=classes), pd.Categorical(pred, categories=classes), dropna=False
    )
    confusion.index.name, confusion.columns.name = "label", "predicted"
    correct = pd.Series(y == pred).groupby(y).mean().reindex(classes)
    correct.name = "recall"
    return LooResult(feature_set, len(y), int((y != pred).sum()), predictions, confusion, correct, pca)
