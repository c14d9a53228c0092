"""The reliability diagram: accuracy against confidence, bin by bin (matplotlib, Agg)."""

from __future__ import annotations

import io
import os
from pathlib import Path

import numpy as np

from ..io.writers import atomic_write
from ._calibration import expected_calibration_error, reliability_bins

__all__ = ["plot_reliability", "reliability_png", "save_reliability_png"]


def plot_reliability(confidence, correct, *, n_bins: int = 10, title: str | None = None):
    """A reliability diagram: per confidence bin, the share right (bars) against the diagonal, and how many
    takes fall in each bin (the numbers above the bars).

    >>> fig = plot_reliability([0.95, 0.95, 0.55], [True, True, False])
    >>> fig.axes[0].get_xlabel()
    'confidence'
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg  # lazy: loads matplotlib, PIL
    from matplotlib.figure import Figure  # lazy: loads matplotlib, PIL

    bins = reliability_bins(confidence, correct, n_bins=n_bins)
    ece = expected_calibration_error(confidence, correct, n_bins=n_bins)
    fig = Figure(figsize=(5.0, 4.5), layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    width = 1.0 / n_bins
    used = bins["n"] > 0
    ax.bar(bins["lo"][used], bins["accuracy"][used], width=width * 0.9, align="edge", color="#4c78a8",
           label="share right")  # fmt: skip
    ax.plot(bins["confidence"][used], bins["confidence"][used], "o", color="#f58518", label="mean confidence")
    ax.plot([0, 1], [0, 1], "--", color="grey", lw=1, label="perfectly calibrated")
    for r in bins[used].itertuples():
        ax.text(r.lo + width / 2, min(r.accuracy + 0.02, 1.02), str(r.n), ha="center", va="bottom", fontsize=8)
    ax.set_xlim(0, 1)
    ax.set_ylim(0, 1.08)
    ax.set_xlabel("confidence")
    ax.set_ylabel("share of suggestions right")
    n = int(bins["n"].sum())
    ece_text = "n/a" if not np.isfinite(ece) else f"{ece:.3f}"
    ax.set_title(title or f"reliability ({n} takes, ECE {ece_text})", fontsize=10)
    ax.legend(loc="upper left", fontsize=8)
    return fig


def reliability_png(confidence, correct, *, title: str | None = None, dpi: int = 120) -> bytes:
    """:func:`plot_reliability` as PNG bytes (no take names or labels are drawn: no math text to parse)."""
    buf = io.BytesIO()
    plot_reliability(confidence, correct, title=title).savefig(buf, format="png", dpi=dpi)
    return buf.getvalue()


def save_reliability_png(confidence, correct, path: str | os.PathLike, *, title: str | None = None) -> Path:
    """:func:`plot_reliability` written as a PNG, atomically."""
    data = reliability_png(confidence, correct, title=title)
    with atomic_write(path, "wb") as f:
        f.write(data)
    return Path(path)
