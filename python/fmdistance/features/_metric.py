"""A learned metric: shrinkage linear discriminant analysis of the (normalised) features.

``metric="lda"`` fits :class:`sklearn.discriminant_analysis.LinearDiscriminantAnalysis` with
``solver="eigen", shrinkage="auto"`` (Ledoit-Wolf) on a labelled library and searches in the
space of its first ``C - 1`` discriminant directions (``C`` classes). Each direction is scaled so
that the shrunk within-class variance along it is 1, so the Euclidean distance there is the
Mahalanobis distance of the within-class scatter restricted to the discriminant subspace.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from ..errors import FMDistanceError

__all__ = ["METRICS", "LinearMetric", "fit_lda", "check_metric"]

#: The metrics a search or an evaluation can use.
METRICS: tuple[str, ...] = ("euclidean", "lda")


def check_metric(metric: str | None) -> str:
    """The metric's canonical name ("euclidean" for None)."""
    m = "euclidean" if metric is None else str(metric).lower()
    if m not in METRICS:
        raise FMDistanceError(
            f"unknown metric {metric!r}: use 'euclidean' or 'lda' (or, on the command line, a metric file "
            "written by fmdistance fit-metric)"
        )
    return m


@dataclass(frozen=True)
class LinearMetric:
    """A fitted linear map ``z -> (z - mean) @ components``: the learned metric's space.

    Attributes
    ----------
    components : ndarray of shape (n_features, n_components)
    mean : ndarray of shape (n_features,)
    classes : tuple of str
        The classes it was fitted on.
    """

    components: np.ndarray
    mean: np.ndarray
    classes: tuple[str, ...]

    def transform(self, z: np.ndarray) -> np.ndarray:
        z = np.asarray(z, dtype=np.float64)
        if z.shape[-1] != self.components.shape[0]:
            raise FMDistanceError(
                f"the metric was fitted on {self.components.shape[0]} features, got {z.shape[-1]}"
            )
        return (z - self.mean) @ self.components


def fit_lda(z: np.ndarray, y) -> LinearMetric:
    """Shrinkage LDA fitted on rows ``z`` with labels ``y`` (module documentation).

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> z = np.vstack([rng.normal(0, 1, (20, 5)), rng.normal(0, 1, (20, 5)) + [3, 0, 0, 0, 0]])
    >>> m = fit_lda(z, ["a"] * 20 + ["b"] * 20)
    >>> m.components.shape, m.classes
    ((5, 1), ('a', 'b'))
    """
    from sklearn.discriminant_analysis import LinearDiscriminantAnalysis

    z = np.asarray(z, dtype=np.float64)
    y = np.asarray(y).astype(str)
    classes = tuple(sorted(set(y.tolist())))
    if len(classes) < 2:
        raise FMDistanceError(f"metric='lda' needs labelled entries of at least 2 classes to fit; got {len(classes)}")
    if len(y) <= len(classes):
        raise FMDistanceError(f"metric='lda' needs more labelled entries ({len(y)}) than classes ({len(classes)})")
    # columns constant within every class make the within-class scatter singular: fit without them
    within = np.zeros(z.shape[1])
    for c in classes:
        part = z[y == c]
        within += ((part - part.mean(axis=0)) ** 2).sum(axis=0)
    scale = np.maximum(np.abs(z).max(axis=0, initial=0.0), 1.0)
    live = within > (1e-12 * scale) ** 2 * len(z)
    if not live.any():
        raise FMDistanceError("metric='lda': every feature is constant within each class; nothing to fit")
    lda = None
    # Ledoit-Wolf can shrink by 0 on classes of two or three takes, leaving a singular scatter: then more
    for shrinkage in ("auto", 0.1, 0.5, 1.0):
        try:
            with warnings.catch_warnings():  # a class of one take: sklearn says so, and it is fine here
                warnings.filterwarnings("ignore", message="Only one sample available", category=UserWarning)
                lda = LinearDiscriminantAnalysis(solver="eigen", shrinkage=shrinkage).fit(z[:, live], y)
            break
        except np.linalg.LinAlgError:
            continue
    if lda is None:
        raise FMDistanceError("metric='lda': the within-class scatter is singular even fully shrunk")
    k = min(len(classes) - 1, int(live.sum()))
    w_live = np.asarray(lda.scalings_[:, :k], dtype=np.float64)
    # unit (shrunk) within-class variance along each direction
    var = np.einsum("ik,ij,jk->k", w_live, lda.covariance_, w_live)
    w_live = w_live / np.sqrt(np.where(var > 0, var, 1.0))
    w = np.zeros((z.shape[1], k))
    w[live] = w_live
    return LinearMetric(w, z.mean(axis=0), classes)
