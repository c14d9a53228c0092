"""Measuring a confidence: expected calibration error, reliability bins, the coverage/accuracy table."""

from __future__ import annotations

import numpy as np
import pandas as pd

__all__ = ["expected_calibration_error", "reliability_bins", "coverage_table", "COVERAGE_LEVELS"]

#: The confidence levels of :func:`coverage_table`.
COVERAGE_LEVELS: tuple[float, ...] = (0.5, 0.6, 0.7, 0.8, 0.9, 0.95, 0.99)


def _check(confidence, correct) -> tuple[np.ndarray, np.ndarray]:
    c = np.asarray(confidence, dtype=float).ravel()
    ok = np.asarray(correct, dtype=bool).ravel()
    if c.shape != ok.shape:
        raise ValueError(f"confidence and correct differ in length: {c.size} and {ok.size}")
    if c.size and (not np.isfinite(c).all() or c.min() < 0 or c.max() > 1):
        raise ValueError("confidence must be finite numbers in [0, 1]")
    return c, ok


def reliability_bins(confidence, correct, *, n_bins: int = 10) -> pd.DataFrame:
    """Equal-width confidence bins: ``lo``, ``hi``, ``n``, mean ``confidence`` and ``accuracy`` per bin.

    A confidence of exactly 1 falls in the last bin; an empty bin has NaN means.

    >>> reliability_bins([0.05, 0.95, 0.97], [False, True, False], n_bins=2)[["n", "accuracy"]].values.tolist()
    [[1.0, 0.0], [2.0, 0.5]]
    """
    c, ok = _check(confidence, correct)
    edges = np.linspace(0.0, 1.0, n_bins + 1)
    which = np.clip(np.searchsorted(edges, c, side="right") - 1, 0, n_bins - 1)
    rows = []
    for b in range(n_bins):
        m = which == b
        n = int(m.sum())
        rows.append({"lo": edges[b], "hi": edges[b + 1], "n": n,
                     "confidence": float(c[m].mean()) if n else np.nan,
                     "accuracy": float(ok[m].mean()) if n else np.nan})  # fmt: skip
    return pd.DataFrame(rows)


def expected_calibration_error(confidence, correct, *, n_bins: int = 10) -> float:
    """The expected calibration error of top-label confidences: ``sum_b n_b / N |accuracy_b - confidence_b|``.

    Over ``n_bins`` equal-width bins of the confidence (the usual definition, Guo et al. 2017); NaN for
    no takes.

    >>> round(expected_calibration_error([0.9, 0.9, 0.9, 0.9, 0.9, 0.9, 0.9, 0.9, 0.9, 0.9], [True] * 9 + [False]), 6)
    0.0
    >>> expected_calibration_error([1.0, 1.0], [True, False])
    0.5
    """
    c, ok = _check(confidence, correct)
    if not c.size:
        return float("nan")
    bins = reliability_bins(c, ok, n_bins=n_bins)
    used = bins[bins["n"] > 0]
    return float((used["n"] / c.size * (used["accuracy"] - used["confidence"]).abs()).sum())


def coverage_table(confidence, correct, *, levels=COVERAGE_LEVELS) -> pd.DataFrame:
    """At each confidence level: the share of takes at or above it (``coverage``), how many, and how many of
    them are right (``accuracy``, NaN when none).

    >>> coverage_table([0.95, 0.85, 0.55], [True, True, False], levels=(0.5, 0.9)).values.tolist()
    [[0.5, 1.0, 3.0, 0.6666666666666666], [0.9, 0.3333333333333333, 1.0, 1.0]]
    """
    c, ok = _check(confidence, correct)
    rows = []
    for t in levels:
        m = c >= t
        n = int(m.sum())
        rows.append({"confidence_at_least": float(t), "coverage": n / c.size if c.size else np.nan, "n": n,
                     "accuracy": float(ok[m].mean()) if n else np.nan})  # fmt: skip
    return pd.DataFrame(rows)
