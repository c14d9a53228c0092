"""Data sets: generated motions for demos and tests (``synthetic``), CMU trial labels and
frame rates (``cmu``), downloading CMU trials resumably with checksums (``download``), and the
state of requested CMU trials in a local folder (:func:`prepare_cmu`)."""

from ._download import (
    DEFAULT_MIRROR,
    DownloadReport,
    MirrorUnreachable,
    cmu_index,
    download_cmu,
    paper226,
    paper226_labels,
    trials_for,
)
from ._local import NO_ASF, TRIAL_STATUSES, CmuTrials, prepare_cmu

__all__ = [
    "DEFAULT_MIRROR",
    "DownloadReport",
    "MirrorUnreachable",
    "cmu_index",
    "download_cmu",
    "paper226",
    "paper226_labels",
    "trials_for",
    "prepare_cmu",
    "CmuTrials",
    "TRIAL_STATUSES",
    "NO_ASF",
]
