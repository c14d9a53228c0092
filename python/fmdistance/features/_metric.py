"""A learned metric: shrinkage linear discriminant analysis of the (normalised) features.

``metric="lda"`` fits :class:`sklearn.discriminant_analysis.LinearDiscriminantAnalysis` with
``solver="eigen"`` on a labelled library and searches in the space of its first ``C - 1``
discriminant directions (``C`` classes). Each direction is scaled so that the shrunk within-class
variance along it is 1, so the Euclidean distance there is the Mahalanobis distance of the
within-class scatter restricted to the discriminant subspace.

The shrinkage is chosen by cross-validation on the entries it is fitted on (``shrinkage="cv"``, the
default): each value of :data:`SHRINKAGE_GRID` is scored by the 1-NN accuracy of held-out entries
against the others in the space fitted without them (folds of whole groups when ``groups`` is given,
so a value is judged on new groups, as the search will use it; else 5 shuffled folds); the best wins,
a tie going to the smaller shrinkage (the least bias the data allow). The grid holds, first, sklearn's
Ledoit-Wolf shrinkage (``"auto"``), which standardises each class's columns and so shrinks towards
their own variances (a direction that varies little within classes keeps its small variance), beside
the fixed values that shrink towards one common variance; a tie goes to ``"auto"``. Evaluating such a metric
(``leave_one_out(metric="lda")``) is then nested: the outer held-out group is in neither the fit nor the
choice. ``shrinkage="auto"`` is
Ledoit-Wolf (sklearn's), a number fixes it.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from ..errors import FMDistanceError

__all__ = ["METRICS", "LinearMetric", "fit_lda", "check_metric", "choose_shrinkage", "SHRINKAGE_GRID"]

#: The metrics a search or an evaluation can use.
METRICS: tuple[str, ...] = ("euclidean", "lda")
#: The shrinkage values ``shrinkage="cv"`` chooses from ("auto": Ledoit-Wolf, scored by real fits).
SHRINKAGE_GRID: tuple[float | str, ...] = ("auto", 0.001, 0.01, 0.05, 0.1, 0.2, 0.4, 0.7, 1.0)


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
    #: The shrinkage used ("auto": Ledoit-Wolf; None: not known, a metric read from an older file).
    shrinkage: float | str | None = None

    def transform(self, z: np.ndarray) -> np.ndarray:
        z = np.asarray(z, dtype=np.float64)
        if z.shape[-1] != self.components.shape[0]:
            raise FMDistanceError(
                f"the metric was fitted on {self.components.shape[0]} features, got {z.shape[-1]}"
            )
        return (z - self.mean) @ self.components


def fit_lda(z: np.ndarray, y, *, shrinkage: float | str = "cv", groups=None, folds: int = 5) -> LinearMetric:
    """Shrinkage LDA fitted on rows ``z`` with labels ``y`` (module documentation).

    Parameters
    ----------
    z : ndarray of shape (n, d)
    y : sequence of labels
    shrinkage : "cv", "auto" or float
        ``"cv"``: chosen by :func:`choose_shrinkage` on these rows; ``"auto"``: Ledoit-Wolf; a number in
        [0, 1]: fixed.
    groups : sequence, optional
        One group per row (subject, style): the cross-validation holds out whole groups.
    folds : int
        At most this many folds for ``"cv"``.

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> z = np.vstack([rng.normal(0, 1, (20, 5)), rng.normal(0, 1, (20, 5)) + [3, 0, 0, 0, 0]])
    >>> m = fit_lda(z, ["a"] * 20 + ["b"] * 20)
    >>> m.components.shape, m.classes, m.shrinkage in SHRINKAGE_GRID
    ((5, 1), ('a', 'b'), True)
    """
    z = np.asarray(z, dtype=np.float64)
    y = np.asarray(y).astype(str)
    if isinstance(shrinkage, str) and shrinkage == "cv":
        _fit_fixed(z, y, "auto")  # the errors of too few entries or classes, before any fold
        shrinkage = choose_shrinkage(z, y, groups=groups, folds=folds)
    elif not (shrinkage == "auto" or isinstance(shrinkage, int | float) and 0.0 <= float(shrinkage) <= 1.0):
        raise FMDistanceError(f"shrinkage must be 'cv', 'auto' or a number in [0, 1], got {shrinkage!r}")
    return _fit_fixed(z, y, shrinkage)


def choose_shrinkage(z: np.ndarray, y, *, groups=None, folds: int = 5, grid=SHRINKAGE_GRID) -> float | str:
    """The shrinkage of ``grid`` whose LDA space gives held-out rows the best 1-NN accuracy (module documentation).

    Each held-out row's neighbour is searched among the rows of the other folds only. A fold whose fit fails
    (too few rows or classes left) scores nothing; a tie goes to the smaller value.

    >>> rng = np.random.default_rng(1)
    >>> z = np.vstack([rng.normal(0, 1, (15, 4)), rng.normal(0, 1, (15, 4)) + [2, 0, 0, 0]])
    >>> choose_shrinkage(z, ["a"] * 15 + ["b"] * 15) in SHRINKAGE_GRID
    True
    """
    z = np.asarray(z, dtype=np.float64)
    y = np.asarray(y).astype(str)
    n = len(y)
    if groups is not None and len(set(np.asarray(groups).tolist())) >= 2:
        g = np.asarray(groups)
        uniq = np.unique(g)
        k = min(int(folds), len(uniq))
        order = np.random.default_rng(0).permutation(len(uniq))
        fold_of = {uniq[o]: f % k for f, o in enumerate(order)}
        fold = np.array([fold_of[v] for v in g])
    else:
        k = max(2, min(int(folds), n))
        fold = np.empty(n, dtype=int)
        fold[np.random.default_rng(0).permutation(n)] = np.arange(n) % k
    fixed = [i for i, s in enumerate(grid) if not isinstance(s, str)]
    right = np.zeros(len(grid))
    for f in range(k):
        test, train = np.flatnonzero(fold == f), np.flatnonzero(fold != f)
        if len(set(y[train].tolist())) < 2 or len(test) == 0:
            continue
        right[fixed] += _fold_scores(z[train], y[train], z[test], y[test], [grid[i] for i in fixed])
        for i, s in enumerate(grid):
            if isinstance(s, str):  # "auto": a real fit (its shrinkage depends on the rows)
                right[i] += _fit_score(z[train], y[train], z[test], y[test], s)
    best = int(np.flatnonzero(right == right.max())[0])  # a tie: the earlier value ("auto", then the smaller)
    return grid[best] if isinstance(grid[best], str) else float(grid[best])


def _fit_score(zt: np.ndarray, yt: np.ndarray, zq: np.ndarray, yq: np.ndarray, shrinkage) -> float:
    """Held-out rows classified right (1-NN among the fitted rows) in the space of a real fit."""
    try:
        m = _fit_fixed(zt, yt, shrinkage)
    except (FMDistanceError, np.linalg.LinAlgError, ValueError):
        return 0.0
    a, b = m.transform(zq), m.transform(zt)
    d = (a * a).sum(1)[:, None] - 2 * a @ b.T + (b * b).sum(1)[None, :]
    return float((yt[np.argmin(d, axis=1)] == yq).sum())


def _fold_scores(zt: np.ndarray, yt: np.ndarray, zq: np.ndarray, yq: np.ndarray, grid) -> np.ndarray:
    """Held-out rows classified right (1-NN among the fitted rows) in the LDA space of each shrinkage.

    sklearn's eigen solver with shrinkage ``s`` uses the within-class covariance ``(1 - s) S + s tr(S) / d I``
    (``S``: the class covariances weighted by the class priors) and the between-class one
    ``(1 - s) B + s tr(B) / d I``: one eigendecomposition of ``S`` whitens for every value."""
    classes, inv = np.unique(yt, return_inverse=True)
    mean = zt.mean(axis=0)
    means = np.stack([zt[inv == c].mean(axis=0) for c in range(len(classes))])
    prior = np.bincount(inv) / len(yt)
    cov = np.zeros((zt.shape[1], zt.shape[1]))
    for c in range(len(classes)):
        part = zt[inv == c] - means[c]
        cov += prior[c] * (part.T @ part) / len(part)
    e, v = np.linalg.eigh(cov)
    e = np.maximum(e, 0.0)
    mu = float(e.sum()) / max(len(e), 1)
    mb = (means - mean) * np.sqrt(prior)[:, None]  # between-class scatter = mb.T @ mb
    total = zt - mean
    beta = (float((total * total).sum()) / len(zt) - float(e.sum())) / max(len(e), 1)
    out = np.zeros(len(grid))
    for i, s in enumerate(grid):
        lam = (1.0 - s) * e + s * mu
        if not np.all(lam > 1e-12 * max(mu, 1e-300)):
            continue
        w = v / np.sqrt(lam)  # whitening of the shrunk within-class covariance
        a = mb @ w
        # sklearn shrinks the total covariance too: the between-class part gains s * beta * I
        m = (1.0 - s) * (a.T @ a) + s * beta * np.diag(1.0 / lam)
        _, u = np.linalg.eigh(m)
        proj = w @ u[:, ::-1][:, : max(1, len(classes) - 1)]
        a, b = (zq - mean) @ proj, (zt - mean) @ proj
        d = (a * a).sum(1)[:, None] - 2 * a @ b.T + (b * b).sum(1)[None, :]
        out[i] = float((yt[np.argmin(d, axis=1)] == yq).sum())
    return out


def _fit_fixed(z: np.ndarray, y: np.ndarray, shrinkage) -> LinearMetric:
    """Shrinkage LDA with one shrinkage ("auto": Ledoit-Wolf, falling back to more where it leaves the scatter
    singular)."""
    from sklearn.discriminant_analysis import LinearDiscriminantAnalysis  # lazy: loads scipy, sklearn, rich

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
    tries = ("auto", 0.1, 0.5, 1.0) if shrinkage == "auto" else (float(shrinkage), 0.1, 0.5, 1.0)
    for shrinkage in tries:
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
    return LinearMetric(w, z.mean(axis=0), classes, shrinkage)
