"""Data sets: generated motions for demos and tests (``synthetic``), CMU trial labels and
frame rates (``cmu``), and downloading CMU trials resumably with checksums (``download``)."""

from ._download import DEFAULT_MIRROR, DownloadReport, cmu_index, download_cmu, paper226, paper226_labels, trials_for

__all__ = ["DEFAULT_MIRROR", "DownloadReport", "cmu_index", "download_cmu", "paper226", "paper226_labels", "trials_for"]
