"""Label suggestions for unlabelled takes, with a confidence calibrated by (grouped) cross-validation.

* :class:`LabelClassifier` - a scikit-learn classifier (k-NN under FMDistance, or its LDA metric) whose
  ``predict_proba`` is calibrated out of fold; usable in ``cross_val_score`` and ``GridSearchCV``.
* :func:`suggest_labels` - a suggestion, confidence, runner-up and supporting takes for every unlabelled
  take of a library -> :class:`LabelResult`; :func:`next_to_label` - which takes to label next.
* :func:`expected_calibration_error`, :func:`coverage_table`, :func:`reliability_bins`,
  :func:`plot_reliability` - measuring a confidence.
* :func:`save_labels` - accepted labels written into a labels CSV (locked, atomic, with a backup).
"""

from ._calibration import COVERAGE_LEVELS, coverage_table, expected_calibration_error, reliability_bins
from ._classifier import DEFAULT_THRESHOLD, TEMPERATURES, UNKNOWN, LabelClassifier
from ._figure import plot_reliability, save_reliability_png
from ._labels_file import apply_labels, backup_path, save_labels
from ._suggest import SUGGESTION_COLUMNS, LabelResult, next_to_label, suggest_labels

__all__ = [
    "COVERAGE_LEVELS",
    "DEFAULT_THRESHOLD",
    "SUGGESTION_COLUMNS",
    "TEMPERATURES",
    "UNKNOWN",
    "LabelClassifier",
    "LabelResult",
    "apply_labels",
    "backup_path",
    "coverage_table",
    "expected_calibration_error",
    "next_to_label",
    "plot_reliability",
    "reliability_bins",
    "save_labels",
    "save_reliability_png",
    "suggest_labels",
]
