"""DTW-1NN side by side with FMDistance (``evaluate --baseline dtw``), on the same protocol.

The baseline reads each take's frames again from the library's paths (a baseline may; the features
never do), and per take keeps:

* every rotation channel of the joints below the body root (angles unwrapped, in degrees) and the
  body root's height (its translation along the entry's up axis): the signals a DTW of poses
  compares, without the take's place and heading in the world;
* resampled to 15 frames per second (a moving average over the frames of one output frame, then
  one frame in ``fps / 15``);
* z-normalised per channel over the whole library (population std; a constant channel has scale 1),
  so that no channel wins by its unit.

The multivariate DTW distance (``dtaidistance.dtw_ndim``, squared Euclidean inner distance, no
window) of every pair is computed once; each query's neighbour is then the nearest entry the
protocol allows (:func:`~fmdistance.evaluation.resolve_protocol`). ``ms_per_query`` is the time of
one query's ``n - 1`` distances (twice the matrix time over ``n``: the matrix holds each pair once),
on the threads dtaidistance uses (OpenMP, all cores).

Needs the optional extra: ``pip install 'fmdistance[dtw]'``.
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass

import numpy as np

from ..errors import FMDistanceError
from ..table import ProfileTable
from ._loo import LooResult, labelled_table
from ._protocol import resolve_protocol

__all__ = ["DtwResult", "dtw_leave_one_out", "dtw_series", "DTW_FPS"]

#: The frame rate the baseline compares at.
DTW_FPS = 15.0


@dataclass(frozen=True)
class DtwResult:
    """DTW-1NN classification of a labelled library under one protocol.

    Attributes
    ----------
    n, errors : int
        Queries classified (those with a candidate under the protocol) and how many wrongly.
    protocol : str
    ms_per_query : float
        Milliseconds of DTW per query (its distances to every other entry).
    seconds_reading : float
        Time spent reading and resampling the files.
    neighbour : ndarray of int
        Each labelled entry's neighbour (-1: none under the protocol).
    names, labels : ndarray
    """

    n: int
    errors: int
    protocol: str
    ms_per_query: float
    seconds_reading: float
    neighbour: np.ndarray
    names: np.ndarray
    labels: np.ndarray

    @property
    def accuracy(self) -> float:
        return 1.0 - self.errors / self.n if self.n else float("nan")

    def summary(self, other: LooResult | None = None, other_ms: float | None = None) -> str:
        """DTW's line, and FMDistance's beside it when given."""
        lines = [
            f"DTW-1NN baseline ({DTW_FPS:g} fps, z-normalised channels): accuracy {100 * self.accuracy:.2f}% "
            f"({self.errors} of {self.n} misclassified), {self.ms_per_query:.1f} ms/query "
            f"(files re-read in {self.seconds_reading:.1f} s); protocol: {self.protocol}"
        ]
        if other is not None:
            ms = f", {other_ms:.2f} ms/query" if other_ms is not None else ""
            lines.append(
                f"{other.feature_set}{'' if other.metric == 'euclidean' else ' + ' + other.metric}: accuracy "
                f"{100 * other.accuracy:.2f}%{ms} against DTW's {100 * self.accuracy:.2f}%"
            )
        return "\n".join(lines)

    def as_dict(self) -> dict:
        return {
            "method": "dtw", "fps": DTW_FPS, "n": self.n, "errors": self.errors, "accuracy": self.accuracy,
            "ms_per_query": self.ms_per_query, "seconds_reading": self.seconds_reading, "protocol": self.protocol,
        }  # fmt: skip


def _moving_decimate(x: np.ndarray, step: float) -> np.ndarray:
    """Frames ``0, step, 2 step, ...`` of ``x`` (rows), each the mean of the frames it stands for."""
    w = max(1, int(round(step)))
    if w > 1:
        c = np.cumsum(np.vstack([np.zeros((1, x.shape[1])), x]), axis=0)
        lo = np.clip(np.arange(len(x)) - w // 2, 0, len(x))
        hi = np.clip(lo + w, 0, len(x))
        x = (c[hi] - c[lo]) / (hi - lo)[:, None]
    idx = np.round(np.arange(0, len(x) - 0.5, step)).astype(int)
    return x[np.minimum(idx, len(x) - 1)]


def dtw_series(motion, up_axis: str = "y", fps: float = DTW_FPS) -> np.ndarray:
    """The (frames, channels) series the baseline compares, before the library-wide z-normalisation."""
    from ..rig import root_chain

    skel = motion.skeleton
    chain = root_chain(skel)
    root = set(chain.names)
    data = np.asarray(motion.channels, dtype=float)
    cols, out = [], []
    for c, ch in enumerate(skel.channels):
        if ch.kind == "rotation" and ch.joint not in root:
            a = data[:, c]
            if skel.angle_unit == "rad":
                a = np.degrees(a)
            out.append(np.unwrap(a, period=360.0))
            cols.append(c)
    top = skel.joints[chain.joints[0]] if chain.joints else skel.joints[skel.root]
    for c in top.columns:
        ch = skel.channels[c]
        if ch.kind == "translation" and ch.axis == up_axis:
            out.append(data[:, c])
    x = np.column_stack(out) if out else np.zeros((len(data), 0))
    return np.ascontiguousarray(_moving_decimate(x, float(motion.fps) / fps), dtype=np.float64)


def _read_all(table: ProfileTable) -> list[np.ndarray]:
    from ..errors import AssumedValueWarning
    from ..io import read

    meta = table.meta
    out = []
    for i in range(len(table)):
        path = meta["path"].iloc[i] if "path" in meta else None
        if path is None or (isinstance(path, float) and np.isnan(path)):
            raise FMDistanceError(f"the DTW baseline re-reads the files; entry {meta['name'].iloc[i]!r} has no path")
        asf = meta["asf"].iloc[i] if "asf" in meta else None
        asf = asf if isinstance(asf, str) and asf else None
        skip = meta["skipped_frames"].iloc[i] if "skipped_frames" in meta else 0
        skip = int(skip) if skip is not None and not (isinstance(skip, float) and np.isnan(skip)) else 0
        up = str(meta["up_axis"].iloc[i]) if "up_axis" in meta else "y"
        try:
            with warnings.catch_warnings():  # what the reader assumes was said when the library was indexed
                warnings.simplefilter("ignore", AssumedValueWarning)
                m = read(path, fps=float(meta["fps"].iloc[i]), asf=asf, skip_frames=skip)
        except FileNotFoundError:
            raise FMDistanceError(f"the DTW baseline re-reads the files: {path} is gone") from None
        out.append(dtw_series(m, up))
    return out


def dtw_distance_matrix(series: list[np.ndarray]) -> np.ndarray:
    """All pairwise multivariate DTW distances (dtaidistance, C, parallel)."""
    try:
        from dtaidistance import dtw_ndim
    except ImportError:
        raise FMDistanceError(
            "the DTW baseline needs dtaidistance: pip install 'fmdistance[dtw]' (or pip install dtaidistance)"
        ) from None
    d = np.asarray(dtw_ndim.distance_matrix_fast(series, parallel=True), dtype=float)
    d = np.where(np.isfinite(d), d, 0.0)
    return np.maximum(d, d.T)  # dtaidistance fills the upper triangle


def dtw_leave_one_out(
    table: ProfileTable, *, exclude_same=None, groups=None, series: list[np.ndarray] | None = None
) -> DtwResult:
    """DTW-1NN accuracy of the labelled entries of a table on the protocol of
    :func:`~fmdistance.evaluation.leave_one_out` (module documentation). Nothing is learned, so
    ``groups`` only names the protocol. ``series``: the labelled entries' :func:`dtw_series`, already
    read (z-normalised here)."""
    sub = labelled_table(table, "the DTW baseline")
    if sub.meta["skeleton"].nunique() > 1:
        raise FMDistanceError(
            "the DTW baseline compares channel by channel, so all entries must share one skeleton; choose one with "
            "--skeleton"
        )
    proto = resolve_protocol(sub, exclude_same=exclude_same, groups=groups)
    t0 = time.perf_counter()
    raw = series if series is not None else _read_all(sub)
    if len(raw) != len(sub):
        raise FMDistanceError(f"{len(raw)} series for {len(sub)} labelled entries")
    allx = np.vstack(raw)
    mean, sd = allx.mean(axis=0), allx.std(axis=0)
    sd = np.where(sd > 1e-12 * np.maximum(np.abs(mean), 1.0), sd, 1.0)
    normed = [np.ascontiguousarray((x - mean) / sd) for x in raw]
    reading = time.perf_counter() - t0
    t1 = time.perf_counter()
    D = dtw_distance_matrix(normed)
    dtw_s = time.perf_counter() - t1
    n = len(sub)
    D = D.copy()
    D[proto.exclude[:, None] == proto.exclude[None, :]] = np.inf
    np.fill_diagonal(D, np.inf)
    j = np.argmin(D, axis=1)
    ok = np.isfinite(D[np.arange(n), j])
    nb = np.where(ok, j, -1)
    y = sub.meta["label"].astype(str).to_numpy()
    errors = int((y[nb[ok]] != y[ok]).sum())
    return DtwResult(
        int(ok.sum()), errors, proto.describe(), 2000.0 * dtw_s / max(n, 1), reading, nb,
        sub.meta["name"].to_numpy(), y,
    )  # fmt: skip
