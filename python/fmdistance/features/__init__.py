"""The paper's feature sets (Figure 3, Tables 1-4) from stored energy profiles.

* :data:`FEATURE_SETS` - the 114 names, in the paper's table order; :func:`parse_feature_set`.
* :data:`PLUS_SETS` - beyond the paper: joint-angle energies, mean rotation matrices and the root's
  signed motion in the heading frame, each block balanced on the library (:mod:`._plus`).
* :data:`POSE_SETS` - the plus blocks and where the hands, feet and head are in the mean pose (:mod:`._pose`).
* :data:`MOVE_SETS` - the pose blocks and how far and how fast each body part moves (:mod:`._move`).
* :func:`fit_lda`, :class:`FMDistance` ``metric="lda"``, :func:`fit_metric` / :class:`SavedMetric` -
  the learned metric (beyond the paper), and a fitted one saved to a file.
* :func:`compute_features` - a library's features, unnormalised; :func:`select_entries` - the entries
  a feature set can compare (body-part and per-joint sets: humanoid rigs only).
  :func:`normalisation` - the ``norm`` z-scaling.
* :class:`FMDistance` - a scikit-learn transformer that also fits the ``norm`` z-normalisation.
* :func:`body_map` - upper/lower, limb/trunk, right/left and the CMU joint of every joint (from
  :func:`fmdistance.rig.map_rig`: names, then the tree); :func:`load_body_map_overrides` for a
  user's mapping file.
* :func:`joint_weights` - the ``est`` moments of inertia ``m_j``.

>>> from fmdistance import features
>>> len(features.FEATURE_SETS), features.FEATURE_SETS[0], features.FEATURE_SETS[-1]
(114, '3-LOG-cons-nqua-norm', '62-POS-unnorm')

:class:`FMDistance` (and with it scikit-learn) is imported when first used.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from ._bodymap import (
    CMU_JOINTS,
    CMU_ROTATING_JOINTS,
    BodyMap,
    JointPlacement,
    body_map,
    load_body_map_overrides,
    placement_for_names,
)
from ._compute import UNMAPPED, Layout, compute_features, feature_coverage, normalisation, select_entries
from ._default import DEFAULT_FEATURE_SET, MIXED_RIG_FEATURE_SET, default_feature_set, default_note
from ._families import set_names
from ._metric import METRICS, LinearMetric, fit_lda
from ._names import (
    FEATURE_SETS,
    MARKER_SETS,
    MOVE_SETS,
    PLUS_SETS,
    POSE_SETS,
    ROT_POS_SETS,
    SIZES,
    FeatureSetError,
    FeatureSpec,
    parse_feature_set,
)
from ._saved import SavedMetric, fit_metric
from ._weights import BODY_MASS, SEGMENTS, joint_weights

if TYPE_CHECKING:
    from ._transformer import FMDistance

__all__ = [
    "DEFAULT_FEATURE_SET",
    "MIXED_RIG_FEATURE_SET",
    "default_feature_set",
    "default_note",
    "FEATURE_SETS",
    "ROT_POS_SETS",
    "PLUS_SETS",
    "MOVE_SETS",
    "POSE_SETS",
    "METRICS",
    "LinearMetric",
    "fit_lda",
    "SavedMetric",
    "fit_metric",
    "MARKER_SETS",
    "SIZES",
    "FeatureSpec",
    "FeatureSetError",
    "parse_feature_set",
    "set_names",
    "compute_features",
    "normalisation",
    "feature_coverage",
    "select_entries",
    "Layout",
    "UNMAPPED",
    "FMDistance",
    "BodyMap",
    "JointPlacement",
    "body_map",
    "placement_for_names",
    "load_body_map_overrides",
    "CMU_JOINTS",
    "CMU_ROTATING_JOINTS",
    "joint_weights",
    "SEGMENTS",
    "BODY_MASS",
]


def __getattr__(name: str):
    if name == "FMDistance":  # scikit-learn takes a while to import: only when the transformer is used
        from ._transformer import FMDistance  # lazy: loads scipy, sklearn

        return FMDistance
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
