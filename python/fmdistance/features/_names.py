"""Feature-set names of the paper (Figure 3, Tables 1-4) and their parsed form.

A name is ``<size>-<LOG|LIN>-<cons|est>-<qua|nqua>-<norm|unnorm>`` with size one
of 3, 4, 29, 31, 59, 61, 62 (112 names), or ``62-POS-<norm|unnorm>`` (2 more).

The ``plus`` sets (:data:`PLUS_SETS`, beyond the paper) are
``plus-<LOG|LIN>-<cons|est>-<qua|nqua>-<norm|unnorm>``: three blocks (joint-angle energies, mean
rotation matrices, the root's signed motion in the body's heading frame), see
:mod:`fmdistance.features._compute`. The ``pose`` sets (:data:`POSE_SETS`) add two blocks of where the
hands, feet and head are (:mod:`fmdistance.features._pose`).

Marker sets (:data:`MARKER_SETS`, for C3D takes, beyond the paper) are
``M-<LOG|LIN>-<norm|unnorm>``: the paper's method on points, per marker the energy of
its horizontal and of its vertical speed.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Literal

from ..errors import FMDistanceError

__all__ = [
    "FEATURE_SETS", "PLUS_SETS", "POSE_SETS", "MOVE_SETS", "MARKER_SETS", "FeatureSpec", "FeatureSetError",
    "parse_feature_set", "SIZES",
]  # fmt: skip

#: The feature-set sizes (the CMU counts) in the paper's table order.
SIZES: tuple[int, ...] = (3, 4, 29, 31, 59, 61, 62)

Kind = Literal["body_part", "per_joint", "per_channel", "marker", "plus"]


class FeatureSetError(FMDistanceError, ValueError):
    """A feature-set name, a library or an input that a feature set cannot be computed from."""


def _table_order() -> tuple[str, ...]:
    names = []
    for size in SIZES:
        for norm in ("norm", "unnorm"):
            for qua in ("nqua", "qua"):
                for transform, weights in (("LOG", "cons"), ("LOG", "est"), ("LIN", "cons"), ("LIN", "est")):
                    names.append(f"{size}-{transform}-{weights}-{qua}-{norm}")
    return (*names, "62-POS-norm", "62-POS-unnorm")


#: All 114 feature-set names, in the order of the paper's Tables 1-4.
FEATURE_SETS: tuple[str, ...] = _table_order()
#: The marker sets: per joint with translation channels (a C3D marker), the energies of its
#: horizontal and vertical speed (log(x + 1) for LOG); entries of one marker set only.
MARKER_SETS: tuple[str, ...] = ("M-LOG-norm", "M-LOG-unnorm", "M-LIN-norm", "M-LIN-unnorm")
_MARKER = re.compile(r"^M-(?P<transform>LOG|LIN)-(?P<norm>norm|unnorm)$")

#: The mean pose without wrap-around: each joint's mean rotation matrix (9 numbers per joint, from
#: the profile's ``mean_rotation``); not in the paper, so not in :data:`FEATURE_SETS` or the sweep.
ROT_POS_SETS: tuple[str, ...] = ("ROT-POS-norm", "ROT-POS-unnorm")

#: The ``plus`` family (not in the paper): E (non-root joint-angle energies), RPOS (mean rotation matrix of each
#: non-root joint) and ROOT (the root's signed motion in the heading frame), each block balanced on the library.
PLUS_SETS: tuple[str, ...] = tuple(
    f"plus-{t}-{w}-{q}-{n}"
    for n in ("norm", "unnorm")
    for q in ("nqua", "qua")
    for t, w in (("LOG", "cons"), ("LOG", "est"), ("LIN", "cons"), ("LIN", "est"))
)
#: The ``pose`` family (not in the paper): the plus blocks and PM, CT (where the hands, feet and head are in the
#: mean pose, in body heights, in the body root's frame), see :mod:`fmdistance.features._pose`.
POSE_SETS: tuple[str, ...] = tuple("pose" + name[len("plus") :] for name in PLUS_SETS)
#: The ``move`` family (not in the paper): the pose blocks and ROM, CAD (how the range of motion is shared over
#: the body, and each body part's angular frequency), see :mod:`fmdistance.features._move`.
MOVE_SETS: tuple[str, ...] = tuple("move" + name[len("plus") :] for name in PLUS_SETS)
_PLUS = re.compile(
    r"^(?P<family>plus|pose|move)-(?P<transform>LOG|LIN)-(?P<weights>cons|est)-(?P<qua>qua|nqua)-(?P<norm>norm|unnorm)$"
)

_PATTERN = re.compile(
    r"^(?P<size>\d+)-(?:(?P<transform>LOG|LIN)-(?P<weights>cons|est)-(?P<qua>qua|nqua)|(?P<pos>POS))-(?P<norm>norm|unnorm)$"
)

_FORMS = (
    "valid forms: '<3|4|29|31|59|61|62>-<LOG|LIN>-<cons|est>-<qua|nqua>-<norm|unnorm>' "
    "(e.g. '61-LOG-cons-nqua-norm'), '62-POS-<norm|unnorm>', beyond the paper "
    "'plus-<LOG|LIN>-<cons|est>-<qua|nqua>-<norm|unnorm>', 'pose-...' and 'move-...' (the same parts), or for markers "
    "'M-<LOG|LIN>-<norm|unnorm>'"
)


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

    Examples
    --------
    >>> spec = parse_feature_set("61-LOG-cons-nqua-norm")
    >>> spec.size, spec.transform, spec.weights, spec.quaternion, spec.normalized, spec.kind
    (61, 'LOG', 'cons', False, True, 'per_channel')
    >>> parse_feature_set("62-POS-unnorm").kind
    'per_channel'
    """

    name: str
    size: int
    transform: Literal["LOG", "LIN", "POS"]
    weights: Literal["cons", "est"] | None
    quaternion: bool | None
    normalized: bool
    #: ``"paper"``, ``"plus"`` for the :data:`PLUS_SETS`, ``"pose"`` for the :data:`POSE_SETS` or ``"move"`` for the
    #: :data:`MOVE_SETS` (not in the paper).
    family: str = "paper"

    @property
    def in_paper(self) -> bool:
        """Whether the paper has this set (the 114 of :data:`FEATURE_SETS`)."""
        return self.name in FEATURE_SETS

    @property
    def kind(self) -> Kind:
        """``"body_part"`` (3, 4), ``"per_joint"`` (29, 31), ``"per_channel"`` (59, 61, 62, 62-POS),
        ``"marker"`` (M sets) or ``"plus"``."""
        if self.family in ("plus", "pose", "move"):
            return "plus"
        if self.size == 0:
            return "marker"
        if self.size in (3, 4):
            return "body_part"
        if self.size in (29, 31):
            return "per_joint"
        return "per_channel"

    @property
    def cross_skeleton(self) -> bool:
        """Whether entries of different skeletons can be compared (through the body map; the plus sets
        compare one rig's own channels, several humanoid rigs' canonical joints)."""
        return self.kind not in ("per_channel", "marker")

    @property
    def log(self) -> bool:
        return self.transform == "LOG"

    @property
    def variant(self) -> Literal["euler", "quaternion"]:
        """The energy variant the angle channels use (``"euler"`` for nqua and POS)."""
        return "quaternion" if self.quaternion else "euler"


def parse_feature_set(name: str | FeatureSpec) -> FeatureSpec:
    """Parses a feature-set name of the paper into a :class:`FeatureSpec`.

    Parameters
    ----------
    name : str or FeatureSpec
        One of :data:`FEATURE_SETS` (case matters for the parts: ``LOG``, ``cons``...).

    Returns
    -------
    FeatureSpec

    Raises
    ------
    FeatureSetError
        For a name that is not one of the 114, with the valid forms in the message.

    Examples
    --------
    >>> parse_feature_set("3-LOG-est-nqua-norm").kind
    'body_part'
    >>> try:
    ...     parse_feature_set("61-LOG-cons-nqua")
    ... except FeatureSetError as e:
    ...     print(e)  # doctest: +ELLIPSIS
    unknown feature set '61-LOG-cons-nqua': valid forms: '<3|4|29|31|59|61|62>-<LOG|LIN>-...
    """
    if isinstance(name, FeatureSpec):
        return name
    if not isinstance(name, str):
        raise FeatureSetError(f"a feature set is named by a string, got {type(name).__name__} {name!r}; {_FORMS}")
    if name.strip() in ROT_POS_SETS:
        return FeatureSpec(name.strip(), 9, "RPOS", None, None, name.strip().endswith("-norm"))
    pl = _PLUS.match(name.strip())
    if pl is not None:
        return FeatureSpec(
            pl.group(0), 0, pl["transform"], pl["weights"], pl["qua"] == "qua", pl["norm"] == "norm", pl["family"]
        )  # type: ignore[arg-type]
    mk = _MARKER.match(name.strip())
    if mk is not None:
        return FeatureSpec(mk.group(0), 0, mk["transform"], None, None, mk["norm"] == "norm")
    m = _PATTERN.match(name.strip())
    if m is None:
        raise FeatureSetError(f"unknown feature set {name!r}: {_FORMS}")
    size = int(m["size"])
    if m["pos"]:
        if size != 62:
            raise FeatureSetError(f"unknown feature set {name!r}: POS exists only as 62-POS; {_FORMS}")
        return FeatureSpec(m.group(0), 62, "POS", None, None, m["norm"] == "norm")
    if size not in SIZES:
        raise FeatureSetError(f"unknown feature set {name!r}: size {size} is not one of {list(SIZES)}; {_FORMS}")
    return FeatureSpec(m.group(0), size, m["transform"], m["weights"], m["qua"] == "qua", m["norm"] == "norm")
