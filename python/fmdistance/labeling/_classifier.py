"""A k-NN classifier of takes under FMDistance whose confidence is calibrated by (grouped) cross-validation.

How a confidence is made (:class:`LabelClassifier`)
----------------------------------------------------
1. **Raw vote.** The take's ``n_neighbors`` nearest labelled takes (exact search,
   :func:`fmdistance.search.nearest`, in the space of the feature set, or of its LDA projection)
   vote with weights ``exp(-(d_j - d_1) / (T s))``, ``d_1`` the nearest distance and ``s`` the median
   distance of a labelled take to its nearest other labelled take (so ``T`` has no unit). ``T`` is
   chosen from :data:`TEMPERATURES` by the log-loss of the out-of-fold votes (step 2).
2. **Out-of-fold predictions.** The labelled takes are split into ``cv`` folds: whole groups
   (:class:`~sklearn.model_selection.GroupKFold`) when groups are given (``groups=`` or
   ``group_column``: actor, session, style), else stratified folds. Each fold's takes are classified
   by a classifier fitted on the other folds only (an LDA metric refitted there too; a fold whose
   other folds hold one class only is compared without it), so a take is never its own support,
   nor, with groups, is any take of its group.
3. **Calibration.** Only a take whose class had labelled takes in its fold's fit could be right
   ("known"; grouped folds miss a class when one group alone did it). A logistic regression, fitted
   on the known out-of-fold predictions, maps two numbers of a prediction, the logit of its top
   vote and ``log(d_1 / s)`` (how far the take is from every labelled take), to the probability
   that it is right; with only right (or only wrong) ones it is the constant ``(k + 0.5) / (n + 1)``
   (Jeffreys). When some were not known, a decreasing (isotonic) map of ``d_1 / s``, fitted on all of
   them and shrunk the same way, gives the probability that a take's class was labelled at all; the
   confidence is the product. So the guesses of a fold that lacked a class never teach the map that
   the vote of a take whose class is labelled is wrong (they turned every new-actor suggestion to the
   other class); they teach that takes as far as they were may be of no labelled class.
4. **Beyond the calibration's reach.** A take farther from its nearest labelled take than any
   out-of-fold take was (``d_1 / s > reach_``) is outside what the calibration saw: its confidence is
   multiplied by ``reach_ / (d_1 / s)``, so a take of a class with no labelled example, far from
   all of them, is not forced into a class.

The calibrated confidence is the top class's probability; the rest, ``1 - confidence``, is shared by
the other classes in proportion to their votes. The discount of step 4 applies to every class, so
the row of a take beyond the reach sums to less than 1: what is missing is the probability that
the take belongs to none of the labelled classes. :meth:`LabelClassifier.suggest` turns confidences
below ``threshold`` into :data:`UNKNOWN`.

The confidences the fitted classifier reports about itself (``oof_confidence_``, hence
``ece_`` and :meth:`LabelClassifier.coverage`) are cross-fitted: the calibration map used for a fold's
takes is fitted on the other folds' out-of-fold predictions only.
"""

from __future__ import annotations

import warnings

import numpy as np
from sklearn.base import BaseEstimator, ClassifierMixin
from sklearn.isotonic import IsotonicRegression
from sklearn.linear_model import LogisticRegression
from sklearn.model_selection import GroupKFold, StratifiedKFold
from sklearn.utils.validation import check_is_fitted

from ..errors import FMDistanceError
from ..evaluation import group_codes
from ..search import nearest
from ..table import ProfileTable, has_label
from ._calibration import coverage_table, expected_calibration_error

__all__ = ["LabelClassifier", "UNKNOWN", "DEFAULT_THRESHOLD", "TEMPERATURES"]

#: The label of a take whose best confidence is below the threshold.
UNKNOWN = "unknown"
#: The confidence a suggestion needs by default.
DEFAULT_THRESHOLD = 0.9
#: The vote temperatures the out-of-fold log-loss chooses from.
TEMPERATURES: tuple[float, ...] = (0.02, 0.05, 0.1, 0.2, 0.5, 1.0, 2.0, 5.0)
_EPS = 1e-3  # a class's vote floor, so no class is impossible


def _rows(X, idx: np.ndarray):
    """Rows ``idx`` of a table, a list of profiles or an array."""
    if isinstance(X, ProfileTable):
        return X.subset(idx)
    if isinstance(X, np.ndarray):
        return X[idx]
    return [X[int(i)] for i in idx]


def _n(X) -> int:
    return len(X) if not isinstance(X, np.ndarray) else X.shape[0]


def _labels(X, y, n: int) -> np.ndarray:
    if y is None:
        if not isinstance(X, ProfileTable):
            raise FMDistanceError("give the labels y (only a ProfileTable carries its own)")
        y = X.labels
    y = np.asarray(list(y), dtype=object)
    if y.shape[0] != n:
        raise FMDistanceError(f"{n} takes but {y.shape[0]} labels")
    return y


def _scale(Z: np.ndarray) -> float:
    """Median distance of a row to its nearest other row (1 when it is 0 or undefined)."""
    if Z.shape[0] < 2:
        return 1.0
    _, d = nearest(Z, Z, 1, exclude_self=True)
    s = float(np.median(d[:, 0]))
    return s if np.isfinite(s) and s > 0 else 1.0


class _Neighbours:
    """The k nearest labelled rows of queries, and their votes at a temperature."""

    def __init__(self, Ztr: np.ndarray, ytr: np.ndarray, Zq: np.ndarray, k: int, n_classes: int,
                 s: float | None = None) -> None:  # fmt: skip
        self.s = _scale(Ztr) if s is None else s
        kk = min(k, Ztr.shape[0])
        self.idx, self.d = nearest(Ztr, Zq, kk)
        self.support = self.idx[:, 0]
        self.y = ytr[self.idx]
        self.n_classes = n_classes

    def votes(self, t: float) -> np.ndarray:
        rel = (self.d - self.d[:, :1]) / (t * self.s)
        w = np.exp(-rel)
        p = np.full((self.d.shape[0], self.n_classes), _EPS)
        np.add.at(p, (np.repeat(np.arange(self.d.shape[0]), self.d.shape[1]), self.y.ravel()), w.ravel())
        return p / p.sum(axis=1, keepdims=True)

    def far(self) -> np.ndarray:
        """``d_1 / s``: the nearest labelled take's distance, in units of the labelled takes' own spacing."""
        return self.d[:, 0] / self.s


def _calib_inputs(p_top: np.ndarray, far: np.ndarray) -> np.ndarray:
    p = np.clip(p_top, 1e-6, 1 - 1e-6)
    return np.column_stack([np.log(p / (1 - p)), np.log(np.maximum(far, 1e-6))])


class _Calibration:
    """P(right | top vote, distance) and P(the take's class is labelled | distance), from out-of-fold predictions.

    ``known``: whether each prediction's true class had labelled takes in its fold's fit. Only those
    predictions could be right: the map of "right" is fitted on them, and "known" gets its own map of
    the distance, fitted only when some class was missing from a fold's fit (grouped folds: a group
    that did an action no other group did), else it is 1.
    """

    def __init__(self, p_top: np.ndarray, far: np.ndarray, right: np.ndarray, known: np.ndarray | None = None) -> None:
        right = np.asarray(right, dtype=bool)
        known = np.ones(right.size, dtype=bool) if known is None else np.asarray(known, dtype=bool)
        if not known.any():  # no fold ever held its class: "right" is learned from every prediction
            known = np.ones(right.size, dtype=bool)
        self.right = _Logistic(_calib_inputs(p_top[known], far[known]), right[known])
        self.known = None
        if not known.all():  # the farther a take, the less likely its class was labelled: a decreasing map
            self.known = IsotonicRegression(increasing=False, y_min=0.0, y_max=1.0, out_of_bounds="clip")
            self.known.fit(far, known.astype(float))
            self.n = known.size

    def parts(self, p_top: np.ndarray, far: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``P(right | known)`` and ``P(known)`` of each take."""
        p_right = self.right(_calib_inputs(p_top, far))
        if self.known is None:
            return p_right, np.ones(len(p_top))
        return p_right, (self.known.predict(far) * self.n + 0.5) / (self.n + 1.0)  # Jeffreys-shrunk

    def __call__(self, p_top: np.ndarray, far: np.ndarray) -> np.ndarray:
        p_right, p_known = self.parts(p_top, far)
        return p_right * p_known


class _Logistic:
    """P(outcome | inputs): a logistic regression, or the constant ``(k + 0.5) / (n + 1)`` (Jeffreys) when
    one outcome only was seen."""

    def __init__(self, Z: np.ndarray, outcome: np.ndarray) -> None:
        self.model = None
        self.const = (outcome.sum() + 0.5) / (outcome.size + 1.0)
        if 0 < outcome.sum() < outcome.size:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                self.model = LogisticRegression(C=1.0).fit(Z, outcome)

    def __call__(self, Z: np.ndarray) -> np.ndarray:
        if self.model is None:
            return np.full(Z.shape[0], self.const)
        return self.model.predict_proba(Z)[:, 1]


def _discount(conf: np.ndarray, far: np.ndarray, reach: float) -> np.ndarray:
    return conf * np.minimum(1.0, reach / np.maximum(far, 1e-12))


class LabelClassifier(ClassifierMixin, BaseEstimator):
    """Suggests labels of takes with a calibrated confidence (k-NN under FMDistance).

    A scikit-learn classifier: ``fit``, ``predict``, ``predict_proba``, ``score``; it can be cloned,
    cross-validated (``cross_val_score``) and grid-searched. See the module text for how the
    confidence is made and measured.

    Parameters
    ----------
    feature_set : str or None, default="61-LOG-cons-nqua-norm"
        The feature set (:class:`~fmdistance.FMDistance`) the takes are compared in. None: ``X`` is
        already an array of feature vectors, compared as they are.
    metric : {"euclidean", "lda"}, default="euclidean"
        ``lda``: the learned metric (:func:`~fmdistance.features.fit_lda`), refitted in every fold.
    n_neighbors : int, default=5
        How many nearest labelled takes vote.
    group_column : str, optional
        The table column whose groups the calibration's folds keep whole (``groups=`` of :meth:`fit`
        wins).
    cv : int, default=5
        Folds of the calibration (fewer when there are fewer groups or takes of a class).
    threshold : float, default=DEFAULT_THRESHOLD
        The confidence a suggestion needs (:meth:`suggest`); below it, :data:`UNKNOWN`.
    random_state : int, default=0
        Seed of the stratified folds.

    Attributes
    ----------
    classes_ : ndarray of str
        The labels seen in fit, sorted.
    transformer_ : FMDistance or None
        The fitted features (None for ``feature_set=None``).
    X_fit_ : ndarray of shape (n_labelled, n_features)
        The labelled takes' feature vectors.
    y_fit_ : ndarray of int
        Their class indices into ``classes_``.
    fit_index_ : ndarray of int
        Their positions in the ``X`` given to fit (unlabelled entries of ``X`` only fit the
        normalisation).
    temperature_ : float
        The vote temperature chosen.
    scale_ : float
        ``s``, the labelled takes' median nearest-neighbour distance.
    reach_ : float
        The largest ``d_1 / s`` of the out-of-fold predictions.
    folds_ : ndarray of int
        Each labelled take's calibration fold.
    oof_pred_ : ndarray of int
        Out-of-fold predicted class index of each labelled take.
    oof_support_ : ndarray of int
        Its nearest labelled take in that fold's fit (a position in ``X_fit_``).
    oof_confidence_ : ndarray
        Its cross-fitted calibrated confidence.
    oof_right_ : ndarray of bool
        Whether its out-of-fold prediction was right.
    oof_known_ : ndarray of bool
        Whether its class had labelled takes in its fold's fit (else it could not be right).
    ece_ : float
        Expected calibration error of ``oof_confidence_``.
    n_features_in_ : int
        Only for array input.

    Examples
    --------
    >>> import numpy as np
    >>> rng = np.random.default_rng(0)
    >>> X = np.r_[rng.normal(0, 1, (30, 2)), rng.normal(6, 1, (30, 2))]
    >>> y = np.array(["a"] * 30 + ["b"] * 30)
    >>> clf = LabelClassifier(feature_set=None).fit(X, y)
    >>> clf.predict(np.array([[0.0, 0.0], [6.0, 6.0]])).tolist()
    ['a', 'b']
    >>> bool(clf.predict_proba(np.array([[0.0, 0.0]]))[0, 0] > 0.9)
    True
    """

    def __init__(
        self,
        *,
        feature_set: str | None = "61-LOG-cons-nqua-norm",
        metric: str = "euclidean",
        n_neighbors: int = 5,
        group_column: str | None = None,
        cv: int = 5,
        threshold: float = DEFAULT_THRESHOLD,
        random_state: int = 0,
    ) -> None:
        self.feature_set = feature_set
        self.metric = metric
        self.n_neighbors = n_neighbors
        self.group_column = group_column
        self.cv = cv
        self.threshold = threshold
        self.random_state = random_state

    # ------------------------------------------------------------------------------------------------------------
    def _transformer(self):
        from ..features import FMDistance  # lazy: 14 more modules at import

        return FMDistance(feature_set=self.feature_set, metric=self.metric)

    def _z(self, X, *, fit: bool, y=None) -> np.ndarray:
        """Feature vectors of ``X`` (fitting the transformer first when ``fit``)."""
        if self.feature_set is None:
            Z = np.asarray(X, dtype=float)
            if Z.ndim != 2:
                raise FMDistanceError(f"feature_set=None needs a 2-D array of feature vectors, got shape {Z.shape}")
            if fit:
                self.n_features_in_ = Z.shape[1]
            elif Z.shape[1] != self.n_features_in_:
                raise FMDistanceError(f"got {Z.shape[1]} features, fitted on {self.n_features_in_}")
            if not np.isfinite(Z).all():
                raise FMDistanceError("the feature vectors hold NaN or infinite values")
            return Z
        if fit:
            self.transformer_ = self._transformer().fit(X, y)
        return self.transformer_.transform(X)

    def _groups(self, X, groups, keep: np.ndarray) -> np.ndarray | None:
        if groups is None and self.group_column is not None:
            if not isinstance(X, ProfileTable):
                raise FMDistanceError("group_column needs a ProfileTable; give groups= for other input")
            if self.group_column not in X.meta.columns:
                extra = ", ".join(c for c in X.meta.columns if c not in ("name", "label", "path"))
                raise FMDistanceError(f"no column {self.group_column!r} in the library (columns: {extra})")
            groups = X.meta[self.group_column].to_numpy()
        if groups is None:
            return None

        g = np.asarray(list(groups), dtype=object)
        if g.shape[0] != len(keep):
            raise FMDistanceError(f"{len(keep)} takes but {g.shape[0]} groups")
        return group_codes(g[keep])

    def _split(self, y: np.ndarray, g: np.ndarray | None) -> np.ndarray:
        folds = np.zeros(len(y), dtype=int)
        if g is not None:
            n = min(int(self.cv), len(np.unique(g)))
            if n < 2:
                raise FMDistanceError("grouped calibration needs labelled takes of at least 2 groups")
            parts = GroupKFold(n_splits=n).split(y, y, g)
        else:
            n = min(int(self.cv), int(np.bincount(y).max()))  # a smaller class is split as far as it goes
            if len(y) < 2 * n or n < 2:
                raise FMDistanceError("calibration needs at least 4 labelled takes")
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # a class with fewer takes than folds: sklearn warns
                parts = list(StratifiedKFold(n_splits=n, shuffle=True, random_state=self.random_state).split(y, y))
        for f, (_, test) in enumerate(parts):
            folds[test] = f
        return folds

    def fit(self, X, y=None, groups=None):
        """Fits the search on the labelled takes and calibrates its confidence by cross-validation.

        Parameters
        ----------
        X : ProfileTable, list of EnergyProfile, or array
            The takes (an array of feature vectors when ``feature_set`` is None).
        y : array-like of str, optional
            Their labels (default: a table's own); unlabelled entries (None, empty) fit only the
            normalisation of the features.
        groups : array-like, optional
            One group per take (actor, session, style): the calibration's folds keep groups whole.

        Returns
        -------
        self
        """
        if not 0 <= float(self.threshold) <= 1:
            raise FMDistanceError(f"threshold must be in [0, 1], got {self.threshold}")
        if int(self.n_neighbors) < 1:
            raise FMDistanceError(f"n_neighbors must be at least 1, got {self.n_neighbors}")
        n = _n(X)
        labels = _labels(X, y, n)
        keep = has_label(labels)
        if keep.sum() < 4:
            raise FMDistanceError(f"need at least 4 labelled takes to fit and calibrate, got {int(keep.sum())}")
        self.classes_, y_idx = np.unique(labels[keep].astype(str), return_inverse=True)
        if len(self.classes_) < 2:
            raise FMDistanceError(f"need at least 2 labels, got only {self.classes_[0]!r}")
        g = self._groups(X, groups, keep)
        self.fit_index_ = np.flatnonzero(keep)
        lda = self.feature_set is not None and self.metric == "lda"
        Z = self._z(X, fit=True, y=labels)
        self.X_fit_ = Z[self.fit_index_]
        self.y_fit_ = y_idx
        self.folds_ = self._split(y_idx, g)
        self._calibrate(X, Z, lda)
        return self

    def _calibrate(self, X, Z: np.ndarray, lda: bool) -> None:
        y, C = self.y_fit_, len(self.classes_)
        m = len(y)
        neigh: list[tuple[np.ndarray, _Neighbours]] = []
        for f in np.unique(self.folds_):
            test = np.flatnonzero(self.folds_ == f)
            train = np.flatnonzero(self.folds_ != f)
            if lda:  # the learned metric sees only the fold's training takes
                Xl = _rows(X, self.fit_index_)
                tr = self._transformer()
                if len(np.unique(y[train])) < 2:  # an LDA needs 2 classes: this fold compares without it
                    tr.set_params(metric="euclidean")
                tr.fit(_rows(Xl, train), self.classes_[y[train]])
                Ztr, Zq = tr.transform(_rows(Xl, train)), tr.transform(_rows(Xl, test))
            else:
                Ztr, Zq = self.X_fit_[train], self.X_fit_[test]
            nb = _Neighbours(Ztr, y[train], Zq, int(self.n_neighbors), C)
            nb.support = train[nb.idx[:, 0]]
            nb.known = np.isin(y[test], y[train])  # could this fold's takes be right at all?
            neigh.append((test, nb))
        # the temperature: the best log-loss of the out-of-fold votes
        losses = []
        for t in TEMPERATURES:
            loss = 0.0
            for test, nb in neigh:
                loss -= np.log(nb.votes(t)[np.arange(len(test)), y[test]]).sum()
            losses.append(loss)
        self.temperature_ = float(TEMPERATURES[int(np.argmin(losses))])
        p_top, far = np.zeros(m), np.zeros(m)
        self.oof_pred_ = np.zeros(m, dtype=int)
        self.oof_support_ = np.zeros(m, dtype=int)
        known = np.zeros(m, dtype=bool)
        for test, nb in neigh:
            v = nb.votes(self.temperature_)
            self.oof_pred_[test] = v.argmax(axis=1)
            p_top[test] = v.max(axis=1)
            far[test] = nb.far()
            self.oof_support_[test] = nb.support
            known[test] = nb.known
        right = self.oof_pred_ == y
        self.reach_ = float(far.max())
        self._calibration = _Calibration(p_top, far, right, known)
        # cross-fitted confidences: each fold's map fitted on the other folds' predictions only
        self.oof_confidence_ = np.zeros(m)
        for f in np.unique(self.folds_):
            t, o = self.folds_ == f, self.folds_ != f
            cal = _Calibration(p_top[o], far[o], right[o], known[o])
            reach = float(far[o].max()) if o.any() else self.reach_
            self.oof_confidence_[t] = _discount(cal(p_top[t], far[t]), far[t], reach)
        self.oof_right_ = right
        self.oof_known_ = known
        self.ece_ = expected_calibration_error(self.oof_confidence_, right)
        self.scale_ = _scale(self.X_fit_)

    # ------------------------------------------------------------------------------------------------------------
    def _query(self, X) -> tuple[np.ndarray, _Neighbours]:
        check_is_fitted(self, "X_fit_")
        Z = self._z(X, fit=False)
        nb = _Neighbours(self.X_fit_, self.y_fit_, Z, int(self.n_neighbors), len(self.classes_), self.scale_)
        v = nb.votes(self.temperature_)
        top = v.argmax(axis=1)
        p_top = v[np.arange(len(v)), top]
        p_right, p_known = self._calibration.parts(p_top, nb.far())
        rest = v.copy()
        rest[np.arange(len(v)), top] = 0.0
        total = rest.sum(axis=1, keepdims=True)
        proba = rest / np.where(total > 0, total, 1.0) * ((1.0 - p_right) * p_known)[:, None]
        proba[np.arange(len(v)), top] = p_right * p_known  # the rest, 1 - p_known: none of the classes
        # beyond the calibration's reach every class loses the same share: the rest is "none of them"
        return _discount(proba, nb.far()[:, None], self.reach_), nb

    def predict_proba(self, X) -> np.ndarray:
        """Calibrated class probabilities, shape (n, n_classes), columns in ``classes_`` order.

        A row sums to 1, except for a take farther from every labelled take than the calibration
        reached (``reach_``): there the rest is the probability of none of the classes.
        """
        return self._query(X)[0]

    def predict(self, X) -> np.ndarray:
        """The most probable label of each take (never :data:`UNKNOWN`; see :meth:`suggest`)."""
        return self.classes_[self.predict_proba(X).argmax(axis=1)]

    def suggest(self, X, *, n_support: int = 3) -> list[dict]:
        """One suggestion per take: ``suggestion`` (:data:`UNKNOWN` below ``threshold``), ``best``,
        ``confidence``, ``runner_up``, ``runner_up_confidence``, ``distance`` (to the nearest labelled
        take), ``support`` (positions in ``X_fit_`` of the nearest labelled takes of ``best``) and
        ``support_distance``.
        """
        proba, nb = self._query(X)
        order = np.argsort(-proba, axis=1, kind="stable")
        out = []
        for i in range(len(proba)):
            b, r = order[i, 0], order[i, 1] if proba.shape[1] > 1 else order[i, 0]
            sup = [int(j) for j, c in zip(nb.idx[i], nb.y[i], strict=True) if c == b][:n_support]
            sd = [float(x) for x, c in zip(nb.d[i], nb.y[i], strict=True) if c == b][:n_support]
            conf = float(proba[i, b])
            out.append({
                "suggestion": str(self.classes_[b]) if conf >= float(self.threshold) else UNKNOWN,
                "best": str(self.classes_[b]),
                "confidence": conf,
                "runner_up": str(self.classes_[r]),
                "runner_up_confidence": float(proba[i, r]),
                "distance": float(nb.d[i, 0]),
                "support": sup,
                "support_distance": sd,
                "far": float(nb.far()[i]),
            })  # fmt: skip
        return out

    def coverage(self, levels=None):
        """The coverage/accuracy table of the cross-fitted out-of-fold confidences
        (:func:`~fmdistance.labeling.coverage_table`)."""
        check_is_fitted(self, "oof_confidence_")
        kw = {} if levels is None else {"levels": levels}
        return coverage_table(self.oof_confidence_, self.oof_right_, **kw)

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.requires_fit = True
        return tags
