"""A parsed feature-set name (:class:`FeatureSpec`) and the error of feature sets: what every family
module and the registry (:mod:`fmdistance.features._families`) share, below both."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from ..errors import FMDistanceError

__all__ = ["FeatureSetError", "FeatureSpec", "Kind"]

#: The kinds of columns the registered families have (a family may name its own).
Kind = Literal["body_part", "per_joint", "per_channel", "marker", "plus"]


class FeatureSetError(FMDistanceError, ValueError):
    """A feature-set name, a library or an input that a feature set cannot be computed from."""


@dataclass(frozen=True)
class FeatureSpec:
    """A parsed feature-set name.

    Attributes
    ----------
    name : str
        The canonical name, e.g. ``"61-LOG-cons-nqua-norm"``.
    size : int
        The CMU feature count (3, 4, 29, 31, 59, 61 or 62); on other skeletons the
        per-channel sets have as many features as the skeleton has rotation channels
        (plus 2 or 3 root features), see :func:`~fmdistance.features.compute_features`.
        0 for a marker set (two features per marker).
    transform : {"LOG", "LIN", "POS"}
        ``LOG`` applies ``log(x + 1)`` (equations 4 and 6), ``LIN`` keeps energies,
        ``POS`` is the mean pose (62-POS).
    weights : {"cons", "est"} or None
        Constant (all 1) or estimated moments of inertia ``m_j``; None for POS.
    quaternion : bool or None
        Whether angle channels use the quaternion energies (``qua``); None for POS.
    normalized : bool
        Whether :class:`~fmdistance.features.FMDistance` z-normalises the features.
    family : str
        The registered family that parsed the name and computes it (:mod:`fmdistance.features._families`):
        ``"paper"``, ``"rot-pos"``, ``"plus"``, ``"pose"``, ``"move"`` or ``"marker"``.
    kind : str
        ``"body_part"`` (3, 4), ``"per_joint"`` (29, 31), ``"per_channel"`` (59, 61, 62, 62-POS, ROT-POS),
        ``"marker"`` (M sets) or ``"plus"`` (the plus, pose and move sets).
    cross_skeleton : bool
        Whether entries of different skeletons can be compared (through the body map; the plus sets
        compare one rig's own channels, several humanoid rigs' canonical joints).

    Examples
    --------
    >>> from fmdistance.features import parse_feature_set
    >>> spec = parse_feature_set("61-LOG-cons-nqua-norm")
    >>> spec.size, spec.transform, spec.weights, spec.quaternion, spec.normalized, spec.kind
    (61, 'LOG', 'cons', False, True, 'per_channel')
    >>> parse_feature_set("62-POS-unnorm").kind
    'per_channel'
    """

    name: str
    size: int
    transform: str
    weights: Literal["cons", "est"] | None
    quaternion: bool | None
    normalized: bool
    family: str = "paper"
    kind: str = "per_channel"
    cross_skeleton: bool = False

    @property
    def in_paper(self) -> bool:
        """Whether the paper has this set (the 114 of :data:`~fmdistance.features.FEATURE_SETS`)."""
        return self.family == "paper"

    @property
    def log(self) -> bool:
        return self.transform == "LOG"

    @property
    def variant(self) -> Literal["euler", "quaternion"]:
        """The energy variant the angle channels use (``"euler"`` for nqua and POS)."""
        return "quaternion" if self.quaternion else "euler"
