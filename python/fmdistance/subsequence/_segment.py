"""``segment``: cut a long take into segments of steady activity (change points of window energies).

The take is profiled once with running sums; every ``window`` seconds long window at each ``hop``
gives its per-channel energies, ``log(x + 1)`` and z-scaled over the take; PELT (:mod:`ruptures`,
an L2 cost) finds the change points, with a cost per change of ``penalty x dims x log(windows)``
(so that the default suits any rig and take length). The segments partition the take's frames:
each starts where the one before ends (``end_frame`` is its last frame; the first starts at frame
0, the last ends at the take's last frame), so none overlap and none leave a gap.

With a library, each segment is compared with its labelled entries under a take feature set (the
segment's energies are exactly the profile of its frames). It takes the nearest one's label when
that entry is no farther than a threshold, else ``"unknown"``: by default the 95th percentile
(:data:`UNKNOWN_QUANTILE`) of the library's own nearest-neighbour distances (each labelled entry
to the nearest other), so a stretch is unknown when it is farther from everything labelled than
nearly every library entry is from its nearest neighbour. ``confidence`` is the share of those
library distances that are at least the segment's: 1 closer than any entry is to its nearest
neighbour, 0 farther than all of them.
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
from ..io.writers import atomic_write
from ..library import Library
from ..library._windows import DEFAULT_HOP, window_blocks_of
from ..profile import EnergyProfile, profile
from ..search import select_skeleton
from ._features import window_energies

__all__ = ["Segmentation", "segment", "DEFAULT_PENALTY", "UNKNOWN", "UNKNOWN_QUANTILE"]

#: Cost of one change point, in units of ``dims x log(windows)`` of the z-scaled signal.
DEFAULT_PENALTY = 1.0
#: The default "unknown" threshold: this quantile of the library's own nearest-neighbour distances.
UNKNOWN_QUANTILE = 0.95
#: The label of a segment farther than the threshold from every labelled entry.
UNKNOWN = "unknown"


@dataclass
class Segmentation:
    """The segments of one take.

    Attributes
    ----------
    segments : DataFrame
        ``segment, start_s, end_s, start_frame, end_frame, length_s, energy`` (``log(1 + E_total)`` of the
        segment) and, with a library, ``label`` (``"unknown"`` beyond :attr:`threshold`), ``nearest``
        (the nearest labelled entry, whatever its distance), ``label_distance`` and ``confidence``.
        A partition: each segment's ``start_frame`` is the ``end_frame + 1`` of the one before.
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
    #: Distance beyond which a segment is "unknown" (None without a library).
    threshold: float | None = None

    def table(self) -> pd.DataFrame:
        return self.segments

    def plot(self, path: str | os.PathLike | None = None):
        """Energy against time with the segments shaded and labelled; written to ``path`` (PNG, SVG, PDF)
        atomically when given. Returns the matplotlib figure."""
        import matplotlib  # lazy: loads matplotlib, PIL

        if path is not None:
            matplotlib.use("Agg", force=False)
        import matplotlib.pyplot as plt  # lazy: loads matplotlib, PIL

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
    unknown_above: float | None = None,
    body_map=None,
    unmapped: str = "drop",
    skeleton: str | None = None,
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
    unknown_above : float, optional
        A segment farther than this from every labelled entry is labelled ``"unknown"`` (default: the
        :data:`UNKNOWN_QUANTILE` quantile of the library's own nearest-neighbour distances, given in
        the notes and :attr:`Segmentation.threshold`).
    skeleton : str, optional
        Label from the entries of this skeleton signature only (a unique prefix is enough).
    **read
        ``fps``, ``asf``, ``skip_frames``, ``keep_leading_frames``, ``up_axis`` for reading the file.

    Returns
    -------
    Segmentation
    """
    try:
        import ruptures  # lazy: optional (fmdistance[subsequence])
    except ImportError:
        raise FMDistanceError("segment needs the ruptures package: pip install 'fmdistance[subsequence]'") from None

    pen = DEFAULT_PENALTY if penalty is None else float(penalty)
    if not (math.isfinite(pen) and pen > 0):
        raise FMDistanceError(f"penalty must be a number > 0, got {penalty!r}")
    for what, v in (("window", window), ("hop", hop), ("min_length", min_length)):
        if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
            raise FMDistanceError(f"{what} must be seconds > 0, got {v!r}")
    if unknown_above is not None and not (isinstance(unknown_above, int | float) and unknown_above >= 0
                                          and math.isfinite(unknown_above)):  # fmt: skip
        raise FMDistanceError(f"unknown_above must be a distance >= 0, got {unknown_above!r}")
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
    last_frame = int(p.skipped_frames) + int(p.n_frames) - 1  # of the file
    # velocity v is of frames v .. v + M, centred on v + M/2: a boundary at velocity u is at frame u + M/2,
    # and a segment is labelled on its velocities that do not reach across a boundary into its neighbours
    half = blocks.filter_frames // 2
    for i, (a, b) in enumerate(zip(bounds[:-1], bounds[1:], strict=True)):
        e, q, r, nv = _segment_energies(p, blocks, a, b, half if a > 0 else 0, half if b < bounds[-1] else 0)
        seg = dataclasses.replace(p, euler=e, quaternion=q, root_energy=r, n_frames=nv + blocks.filter_frames,
                                  window_euler=None, window_quaternion=None, window_root=None,
                                  window_hop=0)  # fmt: skip
        segs.append(seg)
        # a partition of the file's frames: from the centre of the segment's first velocity (frame 0 for the
        # first) to the frame before the next segment's (the file's last frame for the last)
        sf = 0 if i == 0 else blocks.start_frame + a * blocks.hop_frames + half
        ef = last_frame if b == bounds[-1] else blocks.start_frame + b * blocks.hop_frames + half - 1
        energy_i = float(np.log1p(seg.total_energy()))
        rows.append({"segment": i + 1, "start_s": sf / blocks.fps, "end_s": (ef + 1) / blocks.fps, "start_frame": sf,
                     "end_frame": ef, "length_s": (ef + 1 - sf) / blocks.fps, "energy": energy_i})  # fmt: skip
    table = pd.DataFrame(rows)
    threshold = None
    if library is not None:
        table, more, threshold = _label(table, segs, library, feature_set, body_map, unmapped, unknown_above, skeleton)
        notes += more
    mid = (np.arange(n_win) + n / 2) * blocks.hop_frames + blocks.filter_frames / 2
    times = (blocks.start_frame + mid) / blocks.fps
    return Segmentation(table, times, energy, p.duration, pen, where, notes, threshold)


def _segment_energies(p: EnergyProfile, blocks, a: int, b: int, lo: int, hi: int):
    """Mean energies (euler, quaternion, root) and count of the velocities of blocks ``a .. b - 1`` less
    ``lo`` at the start and ``hi`` at the end, from the profile's running sums (one row per velocity); the
    blocks' own when the profile has no running sum at every velocity or the trimmed span is empty."""
    h = int(getattr(p, "window_hop", 0) or 0)
    r0 = int(p.window_offset)  # row of the blocks' first velocity (bind-pose velocities left out)
    i0, i1 = r0 + a * blocks.hop_frames + lo, r0 + b * blocks.hop_frames - hi
    if h == 1 and p.window_euler is not None and 0 <= i0 < i1 < len(p.window_euler):
        nv = i1 - i0

        def mean(w, k):
            if w is None:
                return np.zeros(k)
            w = np.asarray(w, dtype=np.float64)
            return (w[i1] - w[i0]) / nv

        k = blocks.euler.shape[1]
        return mean(p.window_euler, k), mean(p.window_quaternion, k), mean(p.window_root, 3), nv
    nv = (b - a) * blocks.hop_frames
    return (blocks.euler[a:b].astype(np.float64).sum(axis=0) / nv,
            blocks.quaternion[a:b].astype(np.float64).sum(axis=0) / nv,
            blocks.root[a:b].astype(np.float64).sum(axis=0) / nv, nv)  # fmt: skip


def _label(table: pd.DataFrame, segs: list[EnergyProfile], library, feature_set, body_map, unmapped,
           unknown_above: float | None = None,
           skeleton: str | None = None) -> tuple[pd.DataFrame, list[str], float | None]:  # fmt: skip
    from ..search import MotionSearch  # lazy: 4 more modules at import
    from ..table import has_label  # lazy: 4 more modules at import

    lib = library if isinstance(library, Library) else Library.open(library)
    t = lib.table()
    if skeleton:
        t = select_skeleton(t, skeleton)
    keep = np.flatnonzero(has_label(t.meta["label"])) if "label" in t.meta else np.zeros(0, dtype=int)
    if not len(keep):
        return table, [f"{lib.path}: no labelled entries, so the segments are not labelled"], None
    s = MotionSearch(feature_set=feature_set, body_map=body_map, unmapped=unmapped).fit(t.subset(keep))
    notes = list(s.notes_)
    # the library's own nearest-neighbour distances: how far a labelled entry usually is from the next one
    if len(s.features_) >= 2:
        own = s.index_.query(s.features_, 1, exclude_self=True)[1][:, 0]
    else:
        own = np.zeros(0)
    if unknown_above is not None:
        threshold = float(unknown_above)
        notes.append(f"segments farther than {threshold:.4g} from every labelled entry are {UNKNOWN} (as asked)")
    elif len(own):
        threshold = float(np.quantile(own, UNKNOWN_QUANTILE))
        notes.append(
            f"segments farther than {threshold:.4g} from every labelled entry are {UNKNOWN}: the "
            f"{UNKNOWN_QUANTILE:.0%} quantile of the {len(own)} labelled entries' distances to their nearest "
            "neighbour (--unknown-above sets it)"
        )
    else:
        threshold = math.inf
        notes.append(f"one labelled entry: no distances to set an {UNKNOWN} threshold from, every segment is labelled")
    labels, names, dists, confidence = [], [], [], []
    for seg in segs:
        hit = s.query(seg, k=1)
        d = float(hit["distance"].iloc[0])
        labels.append(hit["label"].iloc[0] if d <= threshold else UNKNOWN)
        names.append(hit["name"].iloc[0])
        dists.append(d)
        confidence.append(float(np.mean(own >= d)) if len(own) else float("nan"))
    table = table.copy()
    table["label"], table["nearest"], table["label_distance"] = labels, names, dists
    table["confidence"] = confidence
    return table, notes, threshold
