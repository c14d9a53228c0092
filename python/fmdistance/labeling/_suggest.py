"""Suggestions for the unlabelled takes of a library, and which takes to label next."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from ..errors import FMDistanceError
from ..search import nearest, pairwise_sq_distances
from ..table import ProfileTable, has_label
from ._calibration import COVERAGE_LEVELS
from ._classifier import DEFAULT_THRESHOLD, UNKNOWN, LabelClassifier

__all__ = ["LabelResult", "suggest_labels", "next_to_label", "SUGGESTION_COLUMNS"]

#: The columns of :attr:`LabelResult.suggestions`.
SUGGESTION_COLUMNS = ("name", "suggestion", "confidence", "best", "runner_up", "runner_up_confidence",
                      "support", "support_distance", "distance", "path")  # fmt: skip


@dataclass
class LabelResult:
    """What :func:`suggest_labels` found.

    Attributes
    ----------
    suggestions : DataFrame
        One row per unlabelled take, most confident first (:data:`SUGGESTION_COLUMNS`): ``suggestion``
        is :data:`~fmdistance.labeling.UNKNOWN` below the threshold, ``best`` the most probable
        label whatever its confidence; ``support`` the nearest labelled takes of ``best``
        (``;``-separated names) and ``support_distance`` their distances.
    classifier : LabelClassifier
        The fitted, calibrated classifier.
    threshold : float
    protocol : str
        How the confidence was calibrated (the folds).
    positions : ndarray of int
        The suggestions' rows in the table.
    """

    suggestions: pd.DataFrame
    classifier: LabelClassifier
    threshold: float
    protocol: str
    positions: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))

    @property
    def ece(self) -> float:
        """Expected calibration error of the cross-fitted out-of-fold confidences of the labelled takes."""
        return float(self.classifier.ece_)

    def coverage(self) -> pd.DataFrame:
        """Coverage/accuracy table of the labelled takes' out-of-fold confidences (the threshold included)."""
        levels = sorted({*COVERAGE_LEVELS, float(self.threshold)})
        return self.classifier.coverage(levels)

    def summary(self) -> str:
        """A few lines for people: the calibration, the table, how many were suggested."""
        clf = self.classifier
        n = len(self.suggestions)
        known = int((self.suggestions["suggestion"] != UNKNOWN).sum()) if n else 0
        lines = [
            f"calibration: {self.protocol}; {len(clf.y_fit_)} labelled takes in {len(clf.classes_)} classes, "
            f"out-of-fold accuracy {clf.oof_right_.mean():.3f}",
        ]
        missing = int((~clf.oof_known_).sum())
        if missing:  # grouped folds: an action one group alone did
            lines.append(f"{missing} of {len(clf.y_fit_)} labelled takes are of an action no other group did "
                         "(their fold could not get them right): takes as far from the labelled ones get a low "
                         "confidence")  # fmt: skip
        lines += [
            f"expected calibration error (out-of-fold, 10 bins): {self.ece:.3f}",
            "coverage/accuracy of the labelled takes, out-of-fold:",
        ]
        for r in self.coverage().itertuples():
            acc = "-" if np.isnan(r.accuracy) else f"{r.accuracy:.0%} correct"
            mark = "  <- threshold" if abs(r.confidence_at_least - self.threshold) < 1e-12 else ""
            lines.append(f"  at confidence >= {r.confidence_at_least:g}: {r.coverage:.0%} of takes ({r.n}), "
                         f"{acc}{mark}")  # fmt: skip
        lines.append(f"suggested {known} of {n} unlabelled takes at confidence >= {self.threshold:g} "
                     f"(the others: {UNKNOWN}; --threshold sets it)")  # fmt: skip
        return "\n".join(lines)


def _protocol(clf: LabelClassifier, group_column: str | None) -> str:
    n = len(np.unique(clf.folds_))
    if group_column:
        return f"{n}-fold cross-validation keeping {group_column} groups whole (a fold never sees its own group)"
    return f"{n}-fold stratified cross-validation (no --group-column: one actor's takes may support each other)"


def suggest_labels(
    table: ProfileTable,
    *,
    feature_set: str = "61-LOG-cons-nqua-norm",
    metric: str = "euclidean",
    group_column: str | None = None,
    threshold: float = DEFAULT_THRESHOLD,
    n_neighbors: int = 5,
    n_support: int = 3,
    cv: int = 5,
) -> LabelResult:
    """Suggests a label for every unlabelled take of ``table`` from its labelled takes.

    Parameters
    ----------
    table : ProfileTable
        The library's takes; the labelled ones train and calibrate (:class:`LabelClassifier`).
    feature_set, metric, group_column, threshold, n_neighbors, cv
        As in :class:`LabelClassifier`.
    n_support : int, default=3
        How many supporting labelled takes each suggestion names.

    Returns
    -------
    LabelResult

    Examples
    --------
    >>> import fmdistance
    >>> from fmdistance.datasets.synthetic import make_motion
    >>> kinds = ["walk", "run", "wave"] * 4
    >>> ps = [fmdistance.profile(make_motion(k, seed=i)) for i, k in enumerate(kinds)]
    >>> names = [f"take{i:02d}" for i in range(12)]
    >>> t = fmdistance.ProfileTable.from_profiles(ps, labels=kinds[:9] + [None] * 3, names=names)
    >>> r = suggest_labels(t, feature_set="31-LOG-est-qua-norm")
    >>> sorted(zip(r.suggestions["name"], r.suggestions["suggestion"]))  # take11 (a wave) is not sure enough
    [('take09', 'walk'), ('take10', 'run'), ('take11', 'unknown')]
    """
    if not isinstance(table, ProfileTable):
        raise FMDistanceError(f"suggest_labels needs a ProfileTable, got {type(table).__name__}")
    clf = LabelClassifier(feature_set=feature_set, metric=metric, n_neighbors=n_neighbors,
                          group_column=group_column, cv=cv, threshold=threshold)  # fmt: skip
    clf.fit(table)
    labelled = has_label(table.labels)
    pos = np.flatnonzero(~labelled)
    names = table.meta["name"].astype(str).to_numpy()
    lab_names = names[clf.fit_index_]
    rows = []
    if len(pos):
        for p, s in zip(pos, clf.suggest(table.subset(pos), n_support=n_support), strict=True):
            rows.append({"name": names[p], "suggestion": s["suggestion"], "confidence": s["confidence"],
                         "best": s["best"], "runner_up": s["runner_up"],
                         "runner_up_confidence": s["runner_up_confidence"],
                         "support": ";".join(lab_names[j] for j in s["support"]),
                         "support_distance": ";".join(f"{d:.4g}" for d in s["support_distance"]),
                         "distance": s["distance"],
                         "path": str(table.meta["path"].iloc[p]) if "path" in table.meta else "",
                         "_pos": int(p)})  # fmt: skip
    df = pd.DataFrame(rows, columns=[*SUGGESTION_COLUMNS, "_pos"])
    df = df.sort_values(["confidence", "name"], ascending=[False, True], kind="stable").reset_index(drop=True)
    positions = df.pop("_pos").to_numpy(dtype=int)
    return LabelResult(df, clf, float(threshold), _protocol(clf, group_column), positions)


def next_to_label(result: LabelResult, table: ProfileTable, n: int) -> pd.DataFrame:
    """The ``n`` unlabelled takes whose labels would help most, in the order to label them.

    Greedy: each step takes the unlabelled take with the largest ``uncertainty + coverage``, where
    ``uncertainty`` is ``1 - confidence`` and ``coverage`` its distance to the nearest labelled *or
    already chosen* take divided by the largest such distance at the start (so takes far from every
    labelled take come first, and the next choice is not a sibling of the last).

    Returns
    -------
    DataFrame
        ``order``, ``name``, ``best``, ``confidence``, ``uncertainty``, ``coverage``, ``score``, ``path``.
    """
    if n < 1:
        raise FMDistanceError(f"--next needs a count of at least 1, got {n}")
    sug = result.suggestions
    if sug.empty:
        return pd.DataFrame(columns=["order", "name", "best", "confidence", "uncertainty", "coverage", "score", "path"])
    clf = result.classifier
    Zq = clf._z(table.subset(result.positions), fit=False)
    _, d = nearest(clf.X_fit_, Zq, 1)
    dmin = d[:, 0].copy()
    top = float(dmin.max()) or 1.0
    unc = 1.0 - sug["confidence"].to_numpy(dtype=float)
    chosen: list[int] = []
    rows = []
    for order in range(1, min(n, len(sug)) + 1):
        score = unc + dmin / top
        score[chosen] = -np.inf
        i = int(np.argmax(score))
        rows.append({"order": order, "name": sug["name"].iloc[i], "best": sug["best"].iloc[i],
                     "confidence": float(sug["confidence"].iloc[i]), "uncertainty": float(unc[i]),
                     "coverage": float(dmin[i] / top), "score": float(score[i]),
                     "path": sug["path"].iloc[i]})  # fmt: skip
        chosen.append(i)
        dmin = np.minimum(dmin, np.sqrt(pairwise_sq_distances(Zq, Zq[i : i + 1])[:, 0]))
    return pd.DataFrame(rows)
