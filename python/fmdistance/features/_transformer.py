"""FMDistance as a scikit-learn transformer: energy profiles in, feature vectors out."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from sklearn.base import BaseEstimator, TransformerMixin
from sklearn.utils.validation import check_is_fitted, validate_data

from ..io.cmu import standard_skeleton
from ..motion import Skeleton
from ..profile import EnergyProfile
from ..table import ProfileTable, has_label
from ._bodymap import resolve_overrides
from ._compute import Layout, _check_unmapped, _compute, as_table, features_of, warn_notes
from ._families import fit_scaling
from ._metric import check_metric, fit_lda
from ._names import FeatureSetError, parse_feature_set

__all__ = ["FMDistance"]


def _is_profiles(X) -> bool:
    if isinstance(X, (ProfileTable, EnergyProfile)):
        return True
    return isinstance(X, Sequence) and not isinstance(X, str) and len(X) > 0 and isinstance(X[0], EnergyProfile)


def cross_rig_alternative(spec) -> str:
    """The body-part or per-joint set closest to a per-channel one (it works across rigs).

    >>> cross_rig_alternative(parse_feature_set("61-LOG-cons-nqua-norm"))
    '31-LOG-cons-nqua-norm'
    """
    if spec.cross_skeleton:
        return spec.name
    if spec.transform == "POS":
        return "31-LOG-cons-qua-norm"
    size = 31 if spec.size in (61, 62) else 29
    return "-".join([str(size), *spec.name.split("-")[1:]])


def _labels_of(X, y, n: int) -> list:
    """The labels of an lda fit: ``y``, else a table's (or profiles') own."""
    if y is not None:
        labels = list(y)
    elif isinstance(X, ProfileTable):
        labels = list(X.meta["label"]) if "label" in X.meta else [None] * n
    else:
        raise FeatureSetError("metric='lda' learns from labels: pass y to fit, or a ProfileTable with labels")
    if len(labels) != n:
        raise FeatureSetError(f"y has {len(labels)} labels for {n} entries")
    return labels


def _rig_mismatch(spec, fitted: str, n_fitted: int, got: str, n_got: int) -> str:
    return (
        f"the rigs differ: {spec.name} was fitted on takes of skeleton {fitted} ({n_fitted} features) and the "
        f"take given is of skeleton {got} ({n_got} features). A per-channel set (59, 61, 62, 62-POS) compares "
        "channel by channel, so it compares only takes of one rig; the body-part and per-joint sets (3, 4, 29, 31) "
        f"map joints by name and compare across rigs: use e.g. {cross_rig_alternative(spec)}"
    )


class FMDistance(TransformerMixin, BaseEstimator):
    """The features of a paper feature set, fitted (z-normalised) on a library.

    The Euclidean distance between two rows of :meth:`transform` is the paper's FMDistance
    for that feature set, so ``make_pipeline(FMDistance(), KNeighborsClassifier(1))`` is its
    1-NN classifier.

    Parameters
    ----------
    feature_set : str, default="61-LOG-cons-nqua-norm"
        One of :data:`~fmdistance.features.FEATURE_SETS` (the paper's best is the default).
    body_map : path or mapping, optional
        The user's mapping file or overrides (:func:`~fmdistance.features.load_body_map_overrides`).
    skeleton : Skeleton, optional
        The skeleton of packed-array input (default: the standard CMU skeleton).
    up_axis : {"y", "z", "x"}, default="y"
        The vertical axis of packed-array input (tables carry theirs per entry).
    unmapped : {"drop", "warn", "error"}, default="drop"
        Joints the map cannot place and canonical joints a rig lacks, in body-part and per-joint
        sets: leave them out with a note (:attr:`notes_`), also warn, or raise
        (:func:`~fmdistance.features.compute_features`).
    metric : {"euclidean", "lda"}, default="euclidean"
        ``lda``: after the normalisation, project onto the first ``C - 1`` directions of a shrinkage
        LDA fitted on the labelled entries (:func:`~fmdistance.features.fit_lda`; ``y``, or the
        table's labels when ``y`` is None), so the Euclidean distance of :meth:`transform` rows is
        the learned metric. Not in the paper.

    Attributes
    ----------
    spec_ : FeatureSpec
        The parsed feature set.
    mean_, scale_ : ndarray of shape (n_features_out,)
        The z-normalisation fitted on the library: ``(x - mean_) / scale_``; the population
        standard deviation, 1 for a constant feature; zeros and ones for ``unnorm`` sets.
    feature_names_out_ : ndarray of str
        The feature names (:meth:`get_feature_names_out`).
    skeleton_signature_ : str or None
        For per-channel sets, the one skeleton signature they were fitted on.
    layout_ : Layout
        What the features compare: one rig's channels (per-channel sets) or joints (body-part and
        per-joint sets on a library of one rig), or the canonical joints all rigs have.
    notes_ : list of str
        What was left out when fitting (joints no rig can place, canonical joints a rig lacks).
    columns_ : ndarray of str
        The feature set's own columns (before an ``lda`` projection).
    metric_ : LinearMetric or None
        The fitted ``lda`` projection (None for ``euclidean``).
    n_features_in_ : int
        Only after fitting on a packed array: its column count ``3 K``.

    Notes
    -----
    ``X`` is a :class:`~fmdistance.table.ProfileTable`, a list of
    :class:`~fmdistance.EnergyProfile`, or a 2-D float array of packed profiles whose rows are
    ``[euler | quaternion | mean_pose]`` (``3 K`` columns for a ``skeleton`` of ``K`` channels,
    186 for the CMU skeleton).

    Examples
    --------
    >>> import numpy as np, fmdistance
    >>> from fmdistance.datasets.synthetic import make_motion
    >>> from sklearn.pipeline import make_pipeline
    >>> from sklearn.neighbors import KNeighborsClassifier
    >>> kinds = ["walk", "run", "wave"] * 3
    >>> profiles = [fmdistance.profile(make_motion(k, seed=i)) for i, k in enumerate(kinds)]
    >>> clf = make_pipeline(FMDistance(feature_set="31-LOG-est-qua-norm"), KNeighborsClassifier(1))
    >>> _ = clf.fit(profiles[3:], kinds[3:])
    >>> clf.predict(profiles[:3]).tolist()
    ['walk', 'run', 'wave']
    >>> fm = FMDistance().fit(profiles)
    >>> fm.transform(profiles).shape, bool(np.allclose(fm.transform(profiles).mean(axis=0), 0))
    ((9, 61), True)
    """

    def __init__(
        self,
        *,
        feature_set: str = "61-LOG-cons-nqua-norm",
        body_map=None,
        skeleton: Skeleton | None = None,
        up_axis: str = "y",
        unmapped: str = "drop",
        metric: str = "euclidean",
    ) -> None:
        self.feature_set = feature_set
        self.body_map = body_map
        self.skeleton = skeleton
        self.up_axis = up_axis
        self.unmapped = unmapped
        self.metric = metric

    # ------------------------------------------------------------------------------------------------------------
    def _array_skeleton(self) -> Skeleton:
        skel = self.skeleton if self.skeleton is not None else standard_skeleton().skeleton
        skel = getattr(skel, "skeleton", skel)
        if not isinstance(skel, Skeleton):
            raise FeatureSetError(f"skeleton must be a fmdistance Skeleton, got {type(skel).__name__}")
        return skel

    def _overrides(self) -> tuple:
        return resolve_overrides(self.body_map)

    def _features(self, X, *, reset: bool):
        spec = parse_feature_set(self.feature_set)
        overrides = resolve_overrides(self.body_map)
        unmapped = _check_unmapped(self.unmapped)
        layout = None if reset else self.layout_
        if _is_profiles(X):
            x, cols, plans, layout, notes = _compute(as_table(X), spec, overrides, unmapped, layout)
            return spec, x, cols, list(plans), False, layout, notes
        skel = self._array_skeleton()
        k = len(skel.channels)
        X = validate_data(self, X, reset=reset, dtype=np.float64)
        if X.shape[1] != 3 * k:
            raise ValueError(
                f"packed profiles need 3 x {k} = {3 * k} columns [euler | quaternion | mean_pose] for skeleton "
                f"{skel.signature} ({k} channels); got {X.shape[1]} feature(s). Pass skeleton= for another "
                "layout, or give a ProfileTable or a list of EnergyProfile"
            )
        up = str(self.up_axis).lower()
        if up not in ("x", "y", "z"):
            raise FeatureSetError(f"up_axis must be 'x', 'y' or 'z', got {self.up_axis!r}")
        arrays = {"euler": X[:, :k], "quaternion": X[:, k : 2 * k], "mean_pose": X[:, 2 * k :]}
        if layout is None:
            layout = Layout("channels" if spec.kind == "per_channel" else "own", skel.signature)
        x, cols, plan = features_of(skel, spec, overrides, unmapped, arrays, [up] * X.shape[0], layout)
        if unmapped == "warn":
            warn_notes(plan.notes, stacklevel=3)
        return spec, x, cols, [skel.signature], True, layout, list(plan.notes)

    def fit(self, X, y=None):
        """Computes the features of the library ``X`` and fits the normalisation.

        Parameters
        ----------
        X : ProfileTable, list of EnergyProfile, or array of shape (n, 3 K)
        y : array-like of str, optional
            Labels, for ``metric="lda"`` (default: a table's own labels); unlabelled entries
            (None, empty) are left out of that fit. Ignored for ``euclidean``.

        Returns
        -------
        self
        """
        metric = check_metric(self.metric)
        spec, x, cols, sigs, array, layout, notes = self._features(X, reset=True)
        if not array and hasattr(self, "n_features_in_"):
            del self.n_features_in_
        mean, scale = fit_scaling(spec, x, cols)  # the family's (plus: blocks balanced), else z-scaling for norm
        self.spec_ = spec
        self.mean_ = mean
        self.scale_ = scale
        self.columns_ = np.asarray(cols, dtype=object)
        self.feature_names_out_ = self.columns_
        self.skeleton_signature_ = sigs[0] if not spec.cross_skeleton else None
        self.layout_ = layout
        self.notes_ = list(notes)
        self.metric_ = None
        if metric == "lda":
            labels = _labels_of(X, y, len(x))
            keep = has_label(labels)
            self.metric_ = fit_lda(((x - mean) / scale)[keep], np.asarray(labels, dtype=object)[keep])
            k = self.metric_.components.shape[1]
            self.feature_names_out_ = np.asarray([f"lda{i}" for i in range(k)], dtype=object)
        return self

    def transform(self, X):
        """The (normalised) features of ``X``, shape (n, n_features_out).

        Parameters
        ----------
        X : ProfileTable, list of EnergyProfile, or array of shape (n, 3 K)

        Returns
        -------
        ndarray of shape (n, n_features_out)
        """
        check_is_fitted(self, "mean_")
        spec, x, cols, sigs, *_ = self._features(X, reset=False)
        if spec != self.spec_:
            raise FeatureSetError(f"feature_set changed to {spec.name!r} after fitting {self.spec_.name!r}; fit again")
        if self.skeleton_signature_ is not None and sigs and sigs[0] != self.skeleton_signature_:
            raise FeatureSetError(_rig_mismatch(spec, self.skeleton_signature_, len(self.columns_),
                                                sigs[0], len(cols)))  # fmt: skip
        if len(cols) != len(self.columns_):
            raise FeatureSetError(f"got {len(cols)} features, fitted on {len(self.columns_)}")
        z = (x - self.mean_) / self.scale_
        return self.metric_.transform(z) if self.metric_ is not None else z

    def get_feature_names_out(self, input_features=None):
        """The feature names (paper symbols, CMU joint or channel names)."""
        check_is_fitted(self, "feature_names_out_")
        return self.feature_names_out_.copy()

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        # not positive_only: the mean-pose block of packed profiles may be negative (energies are checked >= 0)
        tags.requires_fit = True
        tags.transformer_tags.preserves_dtype = ["float64"]
        return tags
