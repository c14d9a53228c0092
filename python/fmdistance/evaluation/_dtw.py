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

from ..errors import AssumedValueWarning, FMDistanceError
from ..io import read
from ..motion import Motion
from ..profile import EnergyProfile
from ..rig import root_chain
from ..search import MotionSearch, nearest
from ..table import ProfileTable
from ._loo import LooResult, labelled_table
from ._protocol import resolve_protocol

__all__ = [
    "DtwResult", "dtw_leave_one_out", "dtw_series", "DTW_FPS", "parse_rerank", "dtw_to", "rerank_dtw",
    "RerankResult", "rerank_leave_one_out", "DEFAULT_SHORTLIST",
]  # fmt: skip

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


def _series_of_row(meta, i: int) -> np.ndarray:
    """The :func:`dtw_series` of entry ``i`` of a library table, its file read again."""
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
    return dtw_series(m, up)


def _read_all(table: ProfileTable) -> list[np.ndarray]:
    return [_series_of_row(table.meta, i) for i in range(len(table))]


def dtw_distance_matrix(series: list[np.ndarray]) -> np.ndarray:
    """All pairwise multivariate DTW distances (dtaidistance, C, parallel)."""
    try:
        from dtaidistance import dtw_ndim  # lazy: optional (fmdistance[dtw])
    except ImportError:
        raise FMDistanceError(
            "the DTW baseline needs dtaidistance: pip install 'fmdistance[dtw]' (or pip install dtaidistance)"
        ) from None
    d = np.asarray(dtw_ndim.distance_matrix_fast(series, parallel=True), dtype=float)
    d = np.where(np.isfinite(d), d, 0.0)
    return np.maximum(d, d.T)  # dtaidistance fills the upper triangle


def dtw_leave_one_out(
    table: ProfileTable, *, exclude_same=None, groups=None, series: list[np.ndarray] | None = None, copies=None
) -> DtwResult:
    """DTW-1NN accuracy of the labelled entries of a table on the protocol of
    :func:`~fmdistance.evaluation.leave_one_out` (module documentation). Nothing is learned, so
    ``groups`` only names the protocol. ``series``: the labelled entries' :func:`dtw_series`, already
    read (z-normalised here). ``copies``: each entry's group of copies (``evaluate --dedupe``), never
    a query's neighbours."""
    sub = labelled_table(table, "the DTW baseline")
    if sub.meta["skeleton"].nunique() > 1:
        raise FMDistanceError(
            "the DTW baseline compares channel by channel, so all entries must share one skeleton; choose one with "
            "--skeleton"
        )
    proto = resolve_protocol(sub, exclude_same=exclude_same, groups=groups, copies=copies)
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


# ---------------------------------------------------------------- two-stage search: shortlist, then DTW

#: Entries the fmdistance stage shortlists for ``--rerank dtw`` (``dtw:K`` says otherwise).
DEFAULT_SHORTLIST = 50


def parse_rerank(spec: str | None) -> int | None:
    """The shortlist size of a ``--rerank`` value: ``dtw`` (:data:`DEFAULT_SHORTLIST`) or ``dtw:K``; None for None.

    >>> parse_rerank("dtw"), parse_rerank("dtw:20"), parse_rerank(None)
    (50, 20, None)
    """
    if spec is None:
        return None
    text = str(spec).strip().lower()
    method, _, k = text.partition(":")
    if method != "dtw":
        raise FMDistanceError(f"--rerank: unknown method {spec!r}; use 'dtw' or 'dtw:K' (K entries shortlisted)")
    if not k:
        return DEFAULT_SHORTLIST
    if not k.isdigit() or int(k) < 1:
        raise FMDistanceError(f"--rerank {spec!r}: K must be a whole number >= 1 (e.g. dtw:50)")
    return int(k)


def _normalised(series: list[np.ndarray]) -> list[np.ndarray]:
    """The series z-normalised per channel over all of them together (a constant channel: scale 1)."""
    allx = np.vstack(series)
    mean, sd = allx.mean(axis=0), allx.std(axis=0)
    sd = np.where(sd > 1e-12 * np.maximum(np.abs(mean), 1.0), sd, 1.0)
    return [np.ascontiguousarray((x - mean) / sd, dtype=np.float64) for x in series]


def dtw_to(query: np.ndarray, candidates: list[np.ndarray], *, normalise: bool = True) -> np.ndarray:
    """The multivariate DTW distance of one series to each of ``candidates`` (dtaidistance, squared Euclidean
    inner distance, no window), channels z-normalised over the query and the candidates together when
    ``normalise`` (the re-rank's rule: only the series compared are read)."""
    try:
        from dtaidistance import dtw_ndim  # lazy: optional (fmdistance[dtw])
    except ImportError:
        raise FMDistanceError(
            "the DTW re-rank needs dtaidistance: pip install 'fmdistance[dtw]' (or pip install dtaidistance)"
        ) from None
    if not candidates:
        return np.zeros(0)
    widths = {query.shape[1], *(c.shape[1] for c in candidates)}
    if len(widths) > 1:
        raise FMDistanceError(
            "the DTW re-rank compares channel by channel: the query and its shortlist must share one skeleton"
        )
    s = _normalised([query, *candidates]) if normalise else [np.ascontiguousarray(x) for x in (query, *candidates)]
    return np.array([float(dtw_ndim.distance_fast(s[0], c)) for c in s[1:]], dtype=float)


def rerank_dtw(result, table: ProfileTable, query, *, k: int | None = None):
    """Re-ranks a search's shortlist by exact DTW (the Python side of ``search --rerank dtw:K``).

    Parameters
    ----------
    result : DataFrame
        :meth:`MotionSearch.query`'s answer (its ``index`` column: rows of ``table``), the shortlist.
    table : ProfileTable
        The table the search was fitted on (``MotionSearch.table_``): the files are re-read from its paths.
    query : int, Motion, EnergyProfile or ndarray
        The query: an entry of ``table``, a :class:`~fmdistance.Motion`, a profile made from a file, or its
        :func:`dtw_series` already made.
    k : int, optional
        How many to keep (default: all of the shortlist).

    Returns
    -------
    DataFrame
        The shortlist sorted by ``dtw`` (its DTW distance, added as a column; ``rank`` renumbered), with
        ``attrs["dtw_ms"]``: the milliseconds the re-rank took (reading the files and the distances).
    """
    t0 = time.perf_counter()
    if isinstance(query, np.ndarray):
        q = np.asarray(query, dtype=float)
    elif isinstance(query, int | np.integer):
        q = _series_of_row(table.meta, int(query))
    elif isinstance(query, Motion):
        q = dtw_series(query, query.up_axis or "y")
    elif isinstance(query, EnergyProfile):
        if query.path is None:
            raise FMDistanceError("the DTW re-rank reads the query's frames: give the Motion, or a profile of a file")

        m = read(query.path, fps=query.fps, skip_frames=query.skipped_frames)
        q = dtw_series(m, query.up_axis)
    else:
        raise FMDistanceError(f"the DTW re-rank takes an entry index, a Motion or an EnergyProfile, got {query!r}")
    rows = [int(i) for i in result["index"]]
    cands = [_series_of_row(table.meta, i) for i in rows]
    d = dtw_to(q, cands)
    out = result.copy()
    out["dtw"] = d
    out = out.sort_values("dtw", kind="stable").reset_index(drop=True)
    if k is not None:
        out = out.head(int(k))
    if "rank" in out:
        out["rank"] = np.arange(1, len(out) + 1)
    out.attrs = dict(result.attrs)
    out.attrs["dtw_ms"] = 1000.0 * (time.perf_counter() - t0)
    return out


@dataclass(frozen=True)
class RerankResult:
    """1-NN accuracy of the two-stage search (an fmdistance shortlist of ``shortlist``, then DTW) under a protocol.

    Attributes
    ----------
    n, errors : int
    shortlist : int
    feature_set, protocol : str
    ms_per_query : float
        Milliseconds of DTW per query (its ``shortlist`` distances), the fmdistance stage not counted.
    neighbour : ndarray of int
        Each labelled entry's neighbour (-1: none under the protocol).
    recall_at_k : float
        How often the shortlist held the entry DTW alone would pick (its 1-NN under the protocol); NaN when
        DTW's own neighbours were not given.
    """

    n: int
    errors: int
    shortlist: int
    feature_set: str
    protocol: str
    ms_per_query: float
    neighbour: np.ndarray
    labels: np.ndarray
    recall_at_k: float = float("nan")

    @property
    def accuracy(self) -> float:
        return 1.0 - self.errors / self.n if self.n else float("nan")

    def summary(self) -> str:
        return (
            f"{self.feature_set} shortlist of {self.shortlist}, re-ranked by DTW: accuracy {100 * self.accuracy:.2f}% "
            f"({self.errors} of {self.n} misclassified), {self.ms_per_query:.1f} ms/query of DTW; protocol: "
            f"{self.protocol}"
        )

    def as_dict(self) -> dict:
        return {
            "method": f"{self.feature_set}+dtw:{self.shortlist}", "n": self.n, "errors": self.errors,
            "accuracy": self.accuracy, "ms_per_query": self.ms_per_query, "protocol": self.protocol,
        }  # fmt: skip


def rerank_leave_one_out(
    table: ProfileTable,
    feature_set: str = "pose-LOG-cons-nqua-unnorm",
    *,
    shortlist: int = DEFAULT_SHORTLIST,
    exclude_same=None,
    groups=None,
    series: list[np.ndarray] | None = None,
    body_map=None,
    unmapped: str = "drop",
    copies=None,
) -> RerankResult:
    """1-NN accuracy of the two-stage search on the labelled entries of ``table``: each query's ``shortlist``
    nearest entries under ``feature_set`` (those the protocol allows), then the nearest of them by DTW
    (:func:`dtw_to`: channels z-normalised over the query and its shortlist). ``series``: the labelled
    entries' :func:`dtw_series`, already read. ``copies``: each entry's group of copies (``evaluate
    --dedupe``), never in a query's shortlist."""
    sub = labelled_table(table, "the DTW re-rank")
    search = MotionSearch(feature_set=feature_set, body_map=body_map, unmapped=unmapped).fit(sub)
    if len(search.table_) != len(sub):
        raise FMDistanceError(f"{feature_set} leaves out some entries; the re-rank needs every labelled entry")
    proto = resolve_protocol(sub, exclude_same=exclude_same, groups=groups, copies=copies)
    raw = series if series is not None else _read_all(sub)
    X = search.features_
    gr = proto.exclude if proto.excludes else None
    kk = min(int(shortlist), len(sub) - 1)
    idx, _ = nearest(X, X, kk, exclude_self=True, sq_norms=search.sq_norms_, groups=gr)
    n = len(sub)
    nb = np.full(n, -1, dtype=np.int64)
    secs = 0.0
    for i in range(n):
        cand = [int(j) for j in idx[i] if j >= 0]
        if not cand:
            continue
        t0 = time.perf_counter()
        d = dtw_to(raw[i], [raw[j] for j in cand])
        secs += time.perf_counter() - t0
        nb[i] = cand[int(np.argmin(d))]
    ok = nb >= 0
    y = sub.meta["label"].astype(str).to_numpy()
    errors = int((y[nb[ok]] != y[ok]).sum())
    return RerankResult(int(ok.sum()), errors, kk, feature_set, proto.describe(), 1000.0 * secs / max(n, 1), nb, y)
