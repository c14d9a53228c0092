"""What ``duplicates`` works with: the kinds of copy, the default thresholds and the report it gives."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import pandas as pd

#: Every kind of copy, most specific first.
KINDS = ("exact", "mirror", "trim", "rate", "format", "rig", "near")
#: The default thresholds (every one printed with the answer and settable).
DEFAULTS = {
    "candidate_ratio": 0.5,
    "copy_tolerance": 0.08,
    "near_tolerance": 0.22,
    "trim_fraction": 0.05,
    "k": 10,
}
#: A copy whose frame error re-timing (:func:`~fmdistance.duplicates._frames.warped_error`) brings under
#: this fraction of it was re-timed: a near duplicate (format, rate and rig copies keep their timing:
#: about 1.0 on the CMU trials, re-timed copies 0.2-0.6).
RETIMED = 0.75
#: Feature distance below this fraction of the typical neighbour distance counts as "near zero"
#: (the cheap count of :func:`count_copies`).
NEAR_ZERO = 0.05
#: Above this many entries the subsequence stage (one window search per entry, each over every window of
#: the library) is left out unless asked for with ``windows=True``: trimmed copies then come from the
#: nearest neighbours only (said in the notes).
WINDOW_LIMIT = 20_000
#: Groups up to this size have every pair checked (larger ones: their candidate pairs only).
MAX_CLOSURE = 40

Progress = Callable[[str, int, int | None], None]


@dataclass
class DuplicateReport:
    """What :func:`find_duplicates` found.

    Attributes
    ----------
    pairs : DataFrame
        One row per pair of copies: ``group, kind, a, b, name_a, name_b, path_a, path_b, distance``
        (feature distance), ``frame_error``, ``offset_s`` (where the shorter, ``b``, starts in ``a``),
        ``evidence`` (in words). ``a`` and ``b`` are rows of the library's table.
    groups : DataFrame
        One row per entry in a group: ``group, entry, name, path, kinds``.
    thresholds : dict
        Every threshold used, and the typical neighbour distance measured.
    checked : int
        Candidate pairs compared frame by frame.
    notes : list of str
    candidates : DataFrame
        Every pair compared frame by frame: ``a, b, source`` (``profile hash``, ``neighbours``, ``windows``
        or ``group``), ``distance``, ``frame_error`` (NaN: not read), ``kind`` (None: no copy).
    """

    pairs: pd.DataFrame
    groups: pd.DataFrame
    thresholds: dict[str, Any]
    checked: int = 0
    notes: list[str] = field(default_factory=list)
    candidates: pd.DataFrame | None = None

    @property
    def n_copies(self) -> int:
        """Entries that are a copy of another (every group member but one per group)."""
        return int(len(self.groups) - self.groups["group"].nunique()) if len(self.groups) else 0

    def summary(self) -> str:
        t = self.thresholds
        counts = self.pairs["kind"].value_counts().to_dict() if len(self.pairs) else {}
        kinds = ", ".join(f"{k} {counts[k]}" for k in KINDS if k in counts) or "none"
        return (
            f"{len(self.pairs)} pairs of copies in {self.groups['group'].nunique() if len(self.groups) else 0} "
            f"groups ({kinds}); {self.checked} candidate pairs checked frame by frame\n"
            f"thresholds: candidates under {t['candidate_ratio']:g} x the typical neighbour distance "
            f"{t['typical_distance']:.4g} ({t['feature_set']}, k={t['k']}); copy frame error <= "
            f"{t['copy_tolerance']:g}, near <= {t['near_tolerance']:g}; trimmed when the shorter covers less "
            f"than {1 - t['trim_fraction']:g} of the longer"
        )
