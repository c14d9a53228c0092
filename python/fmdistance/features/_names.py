"""Feature-set names and their parsed form, as the registry of families has them
(:mod:`fmdistance.features._families`; each family's grammar is in its own module).

A paper name is ``<size>-<LOG|LIN>-<cons|est>-<qua|nqua>-<norm|unnorm>`` with size one
of 3, 4, 29, 31, 59, 61, 62 (112 names), or ``62-POS-<norm|unnorm>`` (2 more): :mod:`._paper`.

The ``plus`` sets (:data:`PLUS_SETS`, beyond the paper) are
``plus-<LOG|LIN>-<cons|est>-<qua|nqua>-<norm|unnorm>``: three blocks (joint-angle energies, mean
rotation matrices, the root's signed motion in the body's heading frame), see
:mod:`fmdistance.features._plus`. The ``pose`` sets (:data:`POSE_SETS`) add two blocks of where the
hands, feet and head are (:mod:`fmdistance.features._pose`), the ``move`` sets (:data:`MOVE_SETS`) two
of how far and how fast each body part moves (:mod:`fmdistance.features._move`): :mod:`._plus_family`.

Marker sets (:data:`MARKER_SETS`, for C3D takes, beyond the paper) are
``M-<LOG|LIN>-<norm|unnorm>``: the paper's method on points, per marker the energy of
its horizontal and of its vertical speed (:mod:`._marker`). ``ROT-POS-<norm|unnorm>``
(:data:`ROT_POS_SETS`): each joint's mean rotation matrix (:mod:`._rot_pos`).
"""

from __future__ import annotations

from ._families import parse_feature_set
from ._marker import MARKER_SETS
from ._paper import FEATURE_SETS, SIZES
from ._plus_family import MOVE_SETS, PLUS_SETS, POSE_SETS
from ._rot_pos import ROT_POS_SETS
from ._spec import FeatureSetError, FeatureSpec, Kind

__all__ = [
    "FEATURE_SETS", "PLUS_SETS", "POSE_SETS", "MOVE_SETS", "MARKER_SETS", "ROT_POS_SETS", "FeatureSpec",
    "FeatureSetError", "parse_feature_set", "SIZES", "Kind",
]  # fmt: skip
