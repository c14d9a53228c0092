"""Copies in a library: exact, another format, rate or rig, trimmed, mirrored, or nearly the same.

:func:`find_duplicates` finds candidates with the energy features (identical stored profiles, the
nearest-neighbour search, mirrored features, the subsequence search for pieces) and confirms each
frame by frame on the decoded motions (:func:`align` of two :class:`PoseTrack`); every pair gets a
kind (:data:`KINDS`) and its evidence. :func:`count_copies` is the cheap count from the stored
profiles alone (``index`` prints it).

>>> from fmdistance.duplicates import KINDS
>>> KINDS
('exact', 'mirror', 'trim', 'rate', 'format', 'rig', 'near')
"""

from ._find import (
    DEFAULTS,
    KINDS,
    NEAR_ZERO,
    DuplicateReport,
    candidate_pairs,
    count_copies,
    find_duplicates,
    mirror_table,
    profile_hashes,
    with_copy_groups,
)
from ._frames import RATE, Alignment, PoseTrack, align, motion_hash, pose_track

__all__ = [
    "find_duplicates",
    "DuplicateReport",
    "count_copies",
    "candidate_pairs",
    "mirror_table",
    "profile_hashes",
    "with_copy_groups",
    "KINDS",
    "DEFAULTS",
    "NEAR_ZERO",
    "RATE",
    "PoseTrack",
    "Alignment",
    "pose_track",
    "align",
    "motion_hash",
]
