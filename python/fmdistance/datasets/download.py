"""Downloading CMU Graphics Lab trials (ASF + AMC), resumably and with checksums.

See :mod:`fmdistance.datasets._download` for how partial files, the manifest
and reruns work.
"""

from ._download import (
    DEFAULT_MIRROR,
    DownloadReport,
    cmu_index,
    download_cmu,
    normalize_trial,
    paper226,
    trials_for,
)

__all__ = ["DEFAULT_MIRROR", "DownloadReport", "cmu_index", "download_cmu", "normalize_trial", "paper226", "trials_for"]
