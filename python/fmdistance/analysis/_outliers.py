"""Outlier takes in a library, and energy spikes within one take (section 4.2 and Figure 8 of the paper).

Scores of a take in a library (:func:`outlier_scores`)
------------------------------------------------------
``kth_distance``
    FMDistance from the take to its ``k``-th nearest other take, under a feature set (default the
    paper's best, 61-LOG-cons-nqua-norm, normalised on the whole library): large for a take that
    resembles nothing else.
``total_energy`` and ``log_energy``
    ``E_total``, the sum of the take's mean Euler energies over all its rotation channels, in
    (deg/s)^2 with constant weights, and ``log(E_total + 1)`` - the paper's ``e_all`` (equation 6)
    of 3-LOG-cons-nqua whenever the body map places every joint. Root translation is left out
    (other units). Noisy captures, where "the first derivatives skyrocket", have a large ``e_all``.
``distance_z``, ``energy_z``
    Robust z-scores over the library (median and 1.4826 MAD) of ``kth_distance`` and
    ``log_energy``.
``glitch_score``, ``glitch_frames``
    Capture errors rather than vigorous motion: ``log(1 + severity)`` of the take's frames whose pose
    jumps away and back, against the take's own scale (:mod:`fmdistance.glitch`), 0 for a take
    without glitches; stored by the library at index time (:func:`~fmdistance.analysis.glitch_scores`).
    It is not relative to the library: a leg flipping for a few frames is an error in any library.
    NaN where it is not known (a table of profiles made in memory).
``score`` and ``rank``
    ``score = max(distance_z, energy_z, glitch_score)`` (``max(distance_z, energy_z)`` for a take
    without glitches): a take is as unusual as its most unusual criterion; ``rank`` 1 is the highest
    score (ties: table order). ``reason`` names the criterion that gave it (``distance``, ``energy``
    or ``glitch``); ``distance_rank``, ``energy_rank`` and ``glitch_rank`` are the ranks by each
    criterion alone.

Spikes within a take (:func:`energy_spikes`)
--------------------------------------------
The per-frame total energy ``T_i`` is the sum over every channel of row ``i`` of the profile's
per-frame energies (``profile(path, curves=True).curves_euler``). A row is flagged when its robust
z-score over the rows of that take, ``(T_i - median T) / (1.4826 MAD T)``, exceeds ``threshold``
(and ``T_i / median T`` exceeds ``min_ratio``). Flagged rows no more than ``merge`` rows apart are one
event.

Spikes are read on per-frame energies of the paper's filter (``time_base="paper"``, as the
``energy`` command makes them); :func:`frame_numbers` also numbers rows of the seconds filter
(row ``i`` centred on frame ``skipped + i + M // 2 + 1``, M = ``filter_frames``).
Frame numbers are 1-based frames of the original file: the profile smooths with a 5-frame moving
average (smoothed frame ``s`` is the mean of frames ``s .. s + 4`` and centred on frame ``s + 2``)
and differentiates forwards, so energy row ``i`` (0-based) is the squared velocity from frame
``skipped + i + 3`` to frame ``skipped + i + 4``, and is reported as frame ``skipped + i + 3`` (the
frame the velocity starts from, as in equation 1), where ``skipped`` is the profile's
``skipped_frames``. An event's ``frame`` is the midpoint of its flagged rows in these half-frame
times (row ``i`` at ``skipped + i + 3.5``), rounded half up: a one-frame glitch at frame ``f`` (which
shows on the two edges of the smoothing window, frames ``f - 3`` and ``f + 2``), or a jump whose new
value first appears at frame ``f`` (frames ``f - 3`` to ``f + 1``), gives ``frame == f``.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from ..errors import FMDistanceError
from ..profile import EnergyProfile
from ..search import MotionSearch, nearest
from ..table import ProfileTable
from ._glitch import glitch_scores
from ._stats import robust_z

__all__ = ["outlier_scores", "outliers", "energy_spikes", "energy_curves", "top_channels", "frame_numbers"]


def _rank(score: np.ndarray) -> np.ndarray:
    """1 for the highest score; ties in table order."""
    order = np.lexsort((np.arange(len(score)), -score))
    rank = np.empty(len(score), dtype=int)
    rank[order] = np.arange(1, len(score) + 1)
    return rank


def outlier_scores(
    table: ProfileTable, feature_set: str = "61-LOG-cons-nqua-norm", k: int = 5, *, glitch=True, body_map=None,
    unmapped="drop",
) -> pd.DataFrame:
    """Per take: distance to its k-th nearest neighbour, robust z of its total energy, its glitch score,
    and a combined rank.

    The definitions are in the module documentation. Every entry counts, labelled or not.

    Parameters
    ----------
    table : ProfileTable
    feature_set : str
        The space of the neighbour distance (a per-channel set needs one skeleton signature).
    k : int
        Which neighbour (1 = the nearest); at most the number of entries - 1.
    body_map, unmapped
        As for :class:`~fmdistance.search.MotionSearch` (body-part and per-joint sets leave out rigs that
        are not humanoid: they are not scored).
    glitch : bool or array-like
        ``True``: the glitch scores of :func:`~fmdistance.analysis.glitch_scores`; ``False``: leave the
        criterion out; or one glitch score per entry (NaN: not known).

    Returns
    -------
    DataFrame
        In table order, one row per entry the feature set compares (body-part and per-joint sets
        leave out rigs that are not humanoid, said in ``attrs["notes"]``): ``name``, ``path`` (the
        source file: names repeat across sources), ``entry`` (the row of ``table``), ``label``,
        ``kth_distance``, ``distance_z``, ``total_energy``,
        ``log_energy``, ``energy_z``, ``glitch_score``, ``glitch_frames``, ``score``, ``rank``,
        ``distance_rank``, ``energy_rank`` and ``glitch_rank`` (the rank by each criterion alone),
        ``reason``.

    Examples
    --------
    >>> import fmdistance
    >>> from fmdistance.datasets import synthetic
    >>> from fmdistance.table import ProfileTable
    >>> kinds = [k for k in ("walk", "run", "wave") for _ in range(4)]
    >>> ps = [fmdistance.profile(synthetic.make_motion(k, seed=i)) for i, k in enumerate(kinds)]
    >>> s = outlier_scores(ProfileTable.from_profiles(ps, labels=kinds), k=3)
    >>> s.columns.tolist()[:4], sorted(s["rank"]) == list(range(1, 13))
    (['name', 'path', 'entry', 'label'], True)
    """
    if len(table) < 2:
        raise FMDistanceError("outlier scores need at least 2 entries")
    if isinstance(k, bool) or not isinstance(k, int | np.integer) or not 1 <= k <= len(table) - 1:
        raise FMDistanceError(f"k must be a whole number from 1 to {len(table) - 1} (entries - 1), got {k!r}")
    search = MotionSearch(feature_set=feature_set, body_map=body_map, unmapped=unmapped).fit(table)
    table = search.table_
    if not 1 <= k <= len(table) - 1:  # the set left some entries out (rigs that are not humanoid)
        raise FMDistanceError(
            f"k = {k} needs more than {k} entries that {feature_set} compares; it compares {len(table)}: "
            + " ".join(search.notes_)
        )
    _, dist = nearest(search.features_, search.features_, int(k), exclude_self=True, sq_norms=search.sq_norms_)
    kth = dist[:, -1]
    total = table.total_energy("euler")
    log_e = np.log1p(total)
    dz, ez = robust_z(kth), robust_z(log_e)
    gz, g_frames = _glitch_criterion(table, glitch, search.kept_)
    # a take without glitches (0) or not known (NaN) is ranked by the other two alone
    glitchy = np.where(gz > 0, gz, np.nan)
    score = np.fmax(np.maximum(dz, ez), glitchy)
    reason = np.where(glitchy > np.maximum(dz, ez), "glitch", np.where(dz >= ez, "distance", "energy"))
    meta = table.meta
    out = pd.DataFrame(
        {
            "name": meta["name"].to_numpy() if "name" in meta else np.arange(len(table)),
            "path": meta["path"].to_numpy() if "path" in meta else None,
            "entry": np.asarray(search.kept_, dtype=int),
            "label": meta["label"].to_numpy() if "label" in meta else None,
            "kth_distance": kth,
            "distance_z": dz,
            "total_energy": total,
            "log_energy": log_e,
            "energy_z": ez,
            "glitch_score": gz,
            "glitch_frames": g_frames,
            "score": score,
            "rank": _rank(score),
            "distance_rank": _rank(dz),
            "energy_rank": _rank(ez),
            "glitch_rank": _rank(np.nan_to_num(gz, nan=-np.inf)),
            "reason": reason,
        }
    )
    out.attrs["notes"] = list(search.notes_)  # e.g. takes a body-part set leaves out
    return out


def _glitch_criterion(table: ProfileTable, glitch, kept=None) -> tuple[np.ndarray, pd.Series]:
    """(glitch score, glitch frames) per entry, NaN / <NA> where not known or not wanted (``kept``: the
    rows of the input table that ``table`` holds, for scores given per input entry)."""
    n = len(table)
    if glitch is True:
        g = glitch_scores(table)
        return g["glitch_score"].to_numpy(dtype=float), g["glitch_frames"]
    frames = pd.Series(pd.array([None] * n, dtype="Int64"))
    if glitch is False or glitch is None:
        return np.full(n, np.nan), frames
    gz = np.asarray(glitch, dtype=float)
    if kept is not None and gz.ndim == 1 and len(gz) > n and len(gz) > int(np.max(kept, initial=0)):
        gz = gz[np.asarray(kept, dtype=int)]
    if gz.shape != (n,):
        raise FMDistanceError(f"glitch must be True, False or one score per entry ({n}), got shape {gz.shape}")
    return gz, frames


def outliers(
    table: ProfileTable,
    n: int = 10,
    *,
    feature_set: str = "61-LOG-cons-nqua-norm",
    k: int = 5,
    glitch=True,
    body_map=None,
    unmapped: str = "drop",
):
    """The ``n`` highest-ranked takes of :func:`outlier_scores`, most unusual first.

    Examples
    --------
    >>> import fmdistance
    >>> from fmdistance.datasets import synthetic
    >>> from fmdistance.table import ProfileTable
    >>> kinds = [k for k in ("walk", "run", "wave") for _ in range(4)]
    >>> ps = [fmdistance.profile(synthetic.make_motion(k, seed=i)) for i, k in enumerate(kinds)]
    >>> outliers(ProfileTable.from_profiles(ps, labels=kinds), n=3, k=2)["rank"].tolist()
    [1, 2, 3]
    """
    scores = outlier_scores(table, feature_set=feature_set, k=k, glitch=glitch, body_map=body_map, unmapped=unmapped)
    top = scores.sort_values("rank").head(int(n)).reset_index(drop=True)
    top.attrs["notes"] = list(scores.attrs.get("notes", []))
    top.attrs["n_scored"] = len(scores)  # the entries the set compares
    return top


def _curves(profile: EnergyProfile, variant: str) -> np.ndarray:
    if variant not in ("euler", "quaternion"):
        raise FMDistanceError(f"variant must be 'euler' or 'quaternion', got {variant!r}")
    c = profile.curves_euler if variant == "euler" else profile.curves_quaternion
    if c is None:
        raise FMDistanceError(
            "the profile has no per-frame energies: make it with fmdistance.profile(..., curves=True)"
        )
    return np.asarray(c, dtype=float)


def frame_numbers(profile: EnergyProfile, n_rows: int | None = None) -> np.ndarray:
    """1-based original frame number of each per-frame energy row (module documentation).

    >>> import fmdistance
    >>> from fmdistance.datasets import synthetic
    >>> p = fmdistance.profile(synthetic.make_motion("walk", seed=1), curves=True, skip_frames=10)
    >>> frame_numbers(p)[:3].tolist()  # row v is centred on frame v + M / 2 (M = 40 frames at 120 fps)
    [31, 32, 33]
    """
    m = int(profile.filter_frames) or 5  # 0: a profile made by hand (the paper's filter)
    n = len(profile.curves_euler) if n_rows is None and profile.curves_euler is not None else n_rows
    if n is None:
        n = max(profile.n_frames - m, 0)
    return np.arange(n) + int(profile.skipped_frames) + m // 2 + 1


def energy_curves(profile: EnergyProfile, variant: str = "euler") -> pd.DataFrame:
    """Per-frame energy of every channel (Figure 8): index ``frame`` (1-based original), one column per channel.

    Examples
    --------
    >>> import fmdistance
    >>> from fmdistance.datasets import synthetic
    >>> p = fmdistance.profile(synthetic.make_motion("walk", seed=1), curves=True)
    >>> c = energy_curves(p)
    >>> c.shape == (p.n_frames - p.filter_frames, 62), int(c.index[0]), c.columns[0]
    (True, 21, 'root.tx')
    """
    c = _curves(profile, variant)
    df = pd.DataFrame(c, columns=list(profile.channel_names), index=frame_numbers(profile, len(c)))
    df.index.name = "frame"
    return df


def top_channels(curves: pd.DataFrame, n: int = 8) -> list[str]:
    """The ``n`` channels with the highest peak per-frame energy, highest first.

    >>> top_channels(pd.DataFrame({"a": [1.0, 2.0], "b": [5.0, 0.0], "c": [0.0, 3.0]}), 2)
    ['b', 'c']
    """
    peaks = curves.max(axis=0)
    return peaks.sort_values(ascending=False, kind="stable").index[: int(n)].tolist()


def energy_spikes(
    profile: EnergyProfile,
    threshold: float = 10.0,
    *,
    min_ratio: float = 1.0,
    merge: int = 5,
    variant: str = "euler",
    channels: int = 3,
) -> pd.DataFrame:
    """Frames where the per-frame total energy of one take spikes (rule and frame numbers: module documentation).

    Parameters
    ----------
    profile : EnergyProfile
        Made with ``curves=True``.
    threshold : float
        Robust z-score (over the take's frames) a row's total energy must exceed.
    min_ratio : float
        It must also exceed ``min_ratio`` times the take's median total energy.
    merge : int
        Flagged rows at most this many rows apart form one event (5: one glitch shows on the two
        edges of the 5-frame smoothing window).
    variant : {"euler", "quaternion"}
    channels : int
        How many of the most energetic channels at an event's peak to name.

    Returns
    -------
    DataFrame
        One row per event, in time order: ``frame`` (the event's centre), ``first`` and ``last``
        (flagged frames), ``peak_frame``, ``energy`` (peak total, (deg/s)^2), ``z``, ``ratio``
        (peak / median), ``channels`` (comma-separated names).

    Examples
    --------
    >>> import fmdistance
    >>> from fmdistance.datasets import synthetic
    >>> m = synthetic.make_motion("walk", seed=1, glitches=False)
    >>> m.channels[199, m.skeleton.channel_names.index("lfoot.rx")] += 90.0  # a glitch at frame 200 (1-based)
    >>> s = energy_spikes(fmdistance.profile(m, curves=True, time_base="paper"))
    >>> s[["frame", "first", "last"]].values.tolist(), s["channels"].iloc[0].split(",")[0]
    ([[200, 197, 202]], 'lfoot.rx')
    """
    c = _curves(profile, variant)
    cols = ["frame", "first", "last", "peak_frame", "energy", "z", "ratio", "channels"]
    if len(c) == 0:
        return pd.DataFrame(columns=cols)
    total = c.sum(axis=1)
    z = robust_z(total)
    med = float(np.median(total))
    ratio = total / med if med > 0 else np.where(total > 0, np.inf, 0.0)
    flagged = np.flatnonzero((z > threshold) & (ratio > min_ratio))
    frames = frame_numbers(profile, len(c))
    names = list(profile.channel_names)
    rows = []
    if len(flagged):
        breaks = np.flatnonzero(np.diff(flagged) > int(merge)) + 1
        for group in np.split(flagged, breaks):
            w = total[group]
            centre = (frames[group[0]] + frames[group[-1]] + 1) / 2  # midpoint of the run, in half-frame times
            peak = int(group[np.argmax(w)])
            top = np.argsort(-c[peak], kind="stable")[: int(channels)]
            rows.append(
                {
                    "frame": int(np.floor(centre + 0.5)),  # round half up
                    "first": int(frames[group[0]]),
                    "last": int(frames[group[-1]]),
                    "peak_frame": int(frames[peak]),
                    "energy": float(total[peak]),
                    "z": float(z[peak]),
                    "ratio": float(ratio[peak]),
                    "channels": ",".join(names[j] for j in top),
                }
            )
    return pd.DataFrame(rows, columns=cols)
