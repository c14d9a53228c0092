"""``segment``: cut a long take into segments of steady activity (change points of window energies).

The take is profiled once with running sums; every ``window`` seconds long window at each ``hop``
gives its per-channel energies, ``log(x + 1)`` and z-scaled over the take; PELT (:mod:`ruptures`,
an L2 cost) finds the change points, with a cost per change of ``penalty x dims x log(windows)``
(so that the default suits any rig and take length). A segment is labelled, when a library is
given, by its nearest labelled entry under a take feature set (its energies are exactly the
profile of its frames).
"""

from __future__ import annotations

import dataclasses
import math
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from ..errors import FMDistanceError
from ..profile import EnergyProfile, profile
from ._features import window_energies
from ._windows import DEFAULT_HOP, window_blocks_of

__all__ = ["Segmentation", "segment", "DEFAULT_PENALTY"]

#: Cost of one change point, in units of ``dims x log(windows)`` of the z-scaled signal.
DEFAULT_PENALTY = 1.0


@dataclass
class Segmentation:
    """The segments of one take.

    Attributes
    ----------
    segments : DataFrame
        ``segment, start_s, end_s, start_frame, end_frame, length_s, energy`` (``log(1 + E_total)`` of the
        segment) and, with a library, ``label, nearest, label_distance``.
    times : ndarray
        Centre (s) of each sliding window.
    energy : ndarray
        ``log(1 + E_total)`` of each sliding window.
    duration : float
    penalty : float
    notes : list of str
    """

    segments: pd.DataFrame
    times: np.ndarray
    energy: np.ndarray
    duration: float
    penalty: float
    path: str = ""
    notes: list[str] = field(default_factory=list)

    def table(self) -> pd.DataFrame:
        return self.segments

    def plot(self, path: str | os.PathLike | None = None):
        """Energy against time with the segments shaded and labelled; written to ``path`` (PNG, SVG, PDF)
        atomically when given. Returns the matplotlib figure."""
        import matplotlib

        if path is not None:
            matplotlib.use("Agg", force=False)
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(max(8.0, min(24.0, self.duration / 4)), 3.6), layout="constrained")
        ax.plot(self.times, self.energy, color="0.15", lw=1.2, label="window energy")
        colors = plt.get_cmap("tab10")
        top = float(np.max(self.energy)) if len(self.energy) else 1.0
        for i, r in self.segments.iterrows():
            ax.axvspan(r["start_s"], r["end_s"], color=colors(int(i) % 10), alpha=0.18, lw=0)
            if i:
                ax.axvline(r["start_s"], color="0.3", lw=0.8, ls="--")
            text = str(r["label"]) if "label" in r and isinstance(r["label"], str) else f"#{int(r['segment'])}"
            ax.text((r["start_s"] + r["end_s"]) / 2, top * 1.02, text, ha="center", va="bottom", fontsize=8,
                    rotation=90 if r["length_s"] < self.duration / 25 else 0)  # fmt: skip
        ax.set_ylim(top=top * 1.25 if top > 0 else 1.0)
        ax.set_xlim(0, self.duration)
        ax.set_xlabel("time (s)")
        ax.set_ylabel("log(1 + E_total)")
        ax.set_title(f"{Path(self.path).name or 'motion'}: {len(self.segments)} segments (penalty {self.penalty:g})",
                     fontsize=10)  # fmt: skip
        if path is not None:
            from ..io.writers import atomic_write

            fmt = Path(path).suffix.lstrip(".").lower() or "png"
            with atomic_write(path, "wb") as f:
                fig.savefig(f, format=fmt, dpi=120)
            plt.close(fig)
        return fig


def _signal(p: EnergyProfile, blocks, n: int) -> tuple[np.ndarray, np.ndarray]:
    """(windows, dims) z-scaled log energies of the rotation channels and the root, and log E_total."""
    w = window_energies([blocks], n)
    rot = np.array([c.kind == "rotation" for c in p.skeleton.channels], dtype=bool)
    e = w.quaternion[:, rot] if rot.any() else w.euler
    x = np.log1p(np.hstack([e, w.root]))
    x = x[:, x.std(axis=0) > 1e-9]
    z = (x - x.mean(axis=0)) / np.maximum(x.std(axis=0), 1e-9) if x.size else x
    return z, np.log1p(e.sum(axis=1))


def segment(
    source,
    *,
    library=None,
    penalty: float | None = None,
    window: float = 1.0,
    hop: float = DEFAULT_HOP,
    min_length: float = 1.0,
    feature_set: str = "31-LOG-cons-qua-norm",
    body_map=None,
    unmapped: str = "drop",
    **read,
) -> Segmentation:
    """Change points of the window energies of one take, each segment labelled from a library.

    Parameters
    ----------
    source : path-like or Motion
    library : path-like or Library, optional
        Its labelled entries name each segment (nearest neighbour under ``feature_set``).
    penalty : float, optional
        Cost of a change point (default :data:`DEFAULT_PENALTY`); larger gives fewer segments.
    window, hop, min_length : float
        Seconds: sliding window, step, shortest segment.
    feature_set : str
        Take feature set for the labels.
    **read
        ``fps``, ``asf``, ``skip_frames``, ``keep_leading_frames``, ``up_axis`` for reading the file.

    Returns
    -------
    Segmentation
    """
    try:
        import ruptures
    except ImportError:
        raise FMDistanceError("segment needs the ruptures package: pip install 'fmdistance[subsequence]'") from None

    pen = DEFAULT_PENALTY if penalty is None else float(penalty)
    if not (math.isfinite(pen) and pen > 0):
        raise FMDistanceError(f"penalty must be a number > 0, got {penalty!r}")
    for what, v in (("window", window), ("hop", hop), ("min_length", min_length)):
        if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
            raise FMDistanceError(f"{what} must be seconds > 0, got {v!r}")
    read = {k: v for k, v in read.items() if v is not None and v is not False}
    p = profile(source, window_hop=1, **read)
    blocks = window_blocks_of(p, hop)
    where = str(getattr(p, "path", None) or "motion")
    if blocks is None:
        raise FMDistanceError(f"{where}: this take has no running energies (a motion with gaps), so no segments")
    n = max(1, round(window / (blocks.hop_frames / blocks.fps)))
    hop_s = blocks.hop_frames / blocks.fps
    if blocks.n_blocks < n + 2:
        raise FMDistanceError(f"{where}: {p.duration:.2f} s is too short to segment with {window:g} s windows")
    z, energy = _signal(p, blocks, n)
    n_win = z.shape[0]
    min_size = max(2, round(min_length / hop_s))
    notes: list[str] = []
    if z.shape[1] == 0 or n_win < 2 * min_size:
        cps = [n_win]
    else:
        algo = ruptures.Pelt(model="l2", min_size=min_size, jump=1).fit(z)
        cps = algo.predict(pen=pen * z.shape[1] * math.log(n_win))
    # window index c -> the block at its centre
    bounds = [0] + [min(blocks.n_blocks, c + n // 2) for c in cps[:-1]] + [blocks.n_blocks]
    rows = []
    segs = []
    for i, (a, b) in enumerate(zip(bounds[:-1], bounds[1:], strict=True)):
        nv = (b - a) * blocks.hop_frames
        e = blocks.euler[a:b].astype(np.float64).sum(axis=0) / nv
        q = blocks.quaternion[a:b].astype(np.float64).sum(axis=0) / nv
        r = blocks.root[a:b].astype(np.float64).sum(axis=0) / nv
        seg = dataclasses.replace(p, euler=e, quaternion=q, root_energy=r, n_frames=nv + 5, window_euler=None,
                                  window_quaternion=None, window_root=None, window_hop=0)  # fmt: skip
        segs.append(seg)
        sf = blocks.start_frame + a * blocks.hop_frames
        ef = blocks.start_frame + b * blocks.hop_frames + 4
        energy_i = float(np.log1p(seg.total_energy()))
        rows.append({"segment": i + 1, "start_s": sf / blocks.fps, "end_s": ef / blocks.fps, "start_frame": sf,
                     "end_frame": ef, "length_s": nv / blocks.fps, "energy": energy_i})  # fmt: skip
    table = pd.DataFrame(rows)
    if library is not None:
        table, more = _label(table, segs, library, feature_set, body_map, unmapped)
        notes += more
    times = (blocks.start_frame + (np.arange(n_win) + n / 2) * blocks.hop_frames + 2.5) / blocks.fps
    return Segmentation(table, times, energy, p.duration, pen, where, notes)


def _label(table: pd.DataFrame, segs: list[EnergyProfile], library, feature_set, body_map, unmapped):
    from ..library import Library
    from ..search import MotionSearch
    from ..table import has_label

    lib = library if isinstance(library, Library) else Library.open(library)
    t = lib.table()
    keep = np.flatnonzero(has_label(t.meta["label"])) if "label" in t.meta else np.zeros(0, dtype=int)
    if not len(keep):
        return table, [f"{lib.path}: no labelled entries, so the segments are not labelled"]
    s = MotionSearch(feature_set=feature_set, body_map=body_map, unmapped=unmapped).fit(t.subset(keep))
    labels, names, dists = [], [], []
    for seg in segs:
        hit = s.query(seg, k=1)
        labels.append(hit["label"].iloc[0])
        names.append(hit["name"].iloc[0])
        dists.append(float(hit["distance"].iloc[0]))
    table = table.copy()
    table["label"], table["nearest"], table["label_distance"] = labels, names, dists
    return table, list(s.notes_)
