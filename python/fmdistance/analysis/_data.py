"""The numbers behind each figure (the plotting functions only lay them out).

=========================  ====================================================  ==============
figure                     data                                                  paper
=========================  ====================================================  ==============
ranking curve              :func:`ranking_data` (from a :class:`SweepResult`)    Figure 4
log vs linear              :func:`log_lin_data`                                  Figure 5
confusion matrix           :func:`confusion_data`                                Figure 6
PCA curve                  :func:`~fmdistance.analysis.pca_curve`                Figure 7
3-D map                    :func:`map_data`                                      Figure 1
energy against time        :func:`~fmdistance.analysis.energy_curves`            Figure 8
=========================  ====================================================  ==============
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np
import pandas as pd

from ..search import MotionSearch
from ..table import UNLABELLED, ProfileTable, has_label
from ._paper import PAPER_ERRORS
from ._sweep import SweepResult

__all__ = [
    "ranking_data",
    "log_lin_data",
    "confusion_data",
    "map_data",
    "axis_note",
    "short_name",
    "channel_peaks",
    "display_labels",
    "UNLABELLED",
]

#: What each coordinate of the body-part sets means (paper equation 6; logs of energies and ratios).
AXIS_NOTES = {
    "e_all": "e_all = log(E_total + 1): how much the whole body moves",
    "r_u/l": "r_u/l = log((E_upper + 1) / (E_lower + 1)): upper against lower body",
    "r_l/t": "r_l/t = log((E_limbs + 1) / (E_trunk + 1)): limbs against trunk",
    "r_r/l": "r_r/l = log((E_right + 1) / (E_left + 1)): right against left side",
}


def axis_note(axis: str, feature_set: str = "") -> str:
    """A short explanation of a map axis (a 3-LOG feature or a principal component).

    >>> axis_note("r_u/l")
    'r_u/l = log((E_upper + 1) / (E_lower + 1)): upper against lower body'
    >>> axis_note("PC1 (57.0%)", "61-LOG-cons-nqua-norm")
    'PC1 (57.0%): 1st principal component of 61-LOG-cons-nqua-norm (57.0% of the variance)'
    """
    if axis in AXIS_NOTES:
        return AXIS_NOTES[axis]
    if axis.startswith("PC"):
        k = axis[2:].split(" ", 1)[0]
        share = axis.split("(", 1)[1].rstrip(")") if "(" in axis else ""
        nth = {"1": "1st", "2": "2nd", "3": "3rd"}.get(k, f"{k}th")
        of = f" of {feature_set}" if feature_set else ""
        return f"{axis}: {nth} principal component{of}" + (f" ({share} of the variance)" if share else "")
    return axis


def short_name(name: str, width: int = 16) -> str:
    """A take's name cut to ``width`` characters for a figure label, keeping its start and its end
    (where take numbers usually are).

    >>> short_name("49_15"), short_name("Subject12_retarget_walk_turn_left_take03")
    ('49_15', 'Subject1…_take03')
    """
    name = str(name)
    if len(name) <= width:
        return name
    head = (width - 1) // 2 + (width - 1) % 2
    return name[:head] + "…" + name[len(name) - (width - 1 - head) :]


def display_labels(labels) -> np.ndarray:
    """Labels as shown to people: :data:`UNLABELLED` where an entry has none.

    >>> display_labels(["walk", None, float("nan"), ""]).tolist()
    ['walk', '(unlabelled)', '(unlabelled)', '(unlabelled)']
    """
    values = pd.Series(list(labels), dtype=object)
    return np.where(has_label(values), values.astype(str), UNLABELLED).astype(object)


def ranking_data(result: SweepResult, *, paper: bool = True) -> pd.DataFrame:
    """Figure 4: % error of the feature sets sorted ascending, against their rank.

    Returns
    -------
    DataFrame
        ``rank`` (1 ...), ``features``, ``% error`` (sorted ascending); with ``paper``, also the
        paper's own ranking of the same feature sets at the same rank: ``paper features``, ``paper %``.

    Examples
    --------
    >>> import fmdistance
    >>> from fmdistance.analysis import sweep
    >>> from fmdistance.datasets import synthetic
    >>> from fmdistance.table import ProfileTable
    >>> kinds = [k for k in ("walk", "run", "wave") for _ in range(3)]
    >>> ps = [fmdistance.profile(synthetic.make_motion(k, seed=i), time_base="paper") for i, k in enumerate(kinds)]
    >>> r = sweep(ProfileTable.from_profiles(ps, labels=kinds), ["3-LOG-cons-nqua-norm", "61-LOG-cons-nqua-norm"])
    >>> ranking_data(r)[["rank", "% error", "paper features", "paper %"]].values.tolist()
    [[1, 11.11, '61-LOG-cons-nqua-norm', 2.21], [2, 22.22, '3-LOG-cons-nqua-norm', 16.37]]
    """
    ours = result.ranking(paper=False)[["rank", "features", "% error"]].reset_index(drop=True)
    if not paper:
        return ours
    names = [n for n in ours["features"] if n in PAPER_ERRORS]
    theirs = pd.Series({n: PAPER_ERRORS[n] for n in names}, dtype=float).sort_values(kind="stable")
    ours["paper features"] = pd.Series(theirs.index, dtype=object)
    ours["paper %"] = pd.Series(theirs.to_numpy())
    return ours


def log_lin_data(result: SweepResult, *, paper: bool = True) -> pd.DataFrame:
    """Figure 5: for every variant that exists as LOG and LIN, the two errors side by side.

    Returns
    -------
    DataFrame
        One row per pair, in sweep order: ``variant`` (the name with ``***`` for LOG/LIN, as the paper
        writes it), ``LOG``, ``LIN`` (the two names), ``size``, ``normalized``, ``LOG %``, ``LIN %``;
        with ``paper``, ``paper LOG %`` and ``paper LIN %``.

    Examples
    --------
    >>> import fmdistance
    >>> from fmdistance.analysis import sweep
    >>> from fmdistance.datasets import synthetic
    >>> from fmdistance.table import ProfileTable
    >>> kinds = [k for k in ("walk", "run", "wave") for _ in range(3)]
    >>> ps = [fmdistance.profile(synthetic.make_motion(k, seed=i)) for i, k in enumerate(kinds)]
    >>> r = sweep(ProfileTable.from_profiles(ps, labels=kinds), ["29-LOG-est-qua-norm", "29-LIN-est-qua-norm"])
    >>> log_lin_data(r)[["variant", "paper LOG %", "paper LIN %"]].values.tolist()
    [['29-***-est-qua-norm', 5.31, 4.42]]
    """
    df = result.frame(paper=False)
    df = df[df["% error"].notna()]
    errors = dict(zip(df["features"], df["% error"], strict=True))
    rows = []
    for name, size, norm in zip(df["features"], df["size"], df["normalized"], strict=True):
        parts = name.split("-")
        if parts[1] != "LOG":
            continue
        lin = "-".join([parts[0], "LIN", *parts[2:]])
        if lin not in errors:
            continue
        row = {
            "variant": "-".join([parts[0], "***", *parts[2:]]),
            "LOG": name,
            "LIN": lin,
            "size": int(size),
            "normalized": norm,
            "LOG %": errors[name],
            "LIN %": errors[lin],
        }
        if paper:
            row["paper LOG %"] = PAPER_ERRORS.get(name, np.nan)
            row["paper LIN %"] = PAPER_ERRORS.get(lin, np.nan)
        rows.append(row)
    cols = ["variant", "LOG", "LIN", "size", "normalized", "LOG %", "LIN %"]
    return pd.DataFrame(rows, columns=cols + (["paper LOG %", "paper LIN %"] if paper else []))


def confusion_data(result: SweepResult, feature_set: str = "61-LOG-cons-nqua-norm") -> pd.DataFrame:
    """Figure 6: confusion counts of one feature set (rows: true label, columns: predicted label).

    The same frame as ``leave_one_out(table, feature_set).confusion``.

    Examples
    --------
    >>> import fmdistance
    >>> from fmdistance.analysis import sweep
    >>> from fmdistance.datasets import synthetic
    >>> from fmdistance.table import ProfileTable
    >>> kinds = [k for k in ("walk", "run") for _ in range(3)]
    >>> ps = [fmdistance.profile(synthetic.make_motion(k, seed=i)) for i, k in enumerate(kinds)]
    >>> r = sweep(ProfileTable.from_profiles(ps, labels=kinds), ["61-LOG-cons-nqua-norm"])
    >>> confusion_data(r, "61-LOG-cons-nqua-norm").to_numpy().tolist()
    [[3, 0], [0, 3]]
    """
    return result.confusion(feature_set)


def map_data(
    table: ProfileTable,
    feature_set: str = "3-LOG-est-nqua-norm",
    *,
    pca: bool = False,
    outliers: Iterable[str] = (),
    body_map=None,
    unmapped: str = "drop",
) -> pd.DataFrame:
    """Figure 1: three coordinates per take, coloured by label, with outliers marked.

    Parameters
    ----------
    table : ProfileTable
    feature_set : str
        Without ``pca`` a 3-feature set (3-LOG, 3-LIN): the coordinates are its feature vectors, as
        the distance sees them (z-normalised for ``-norm``). With ``pca``, the first three principal
        components of that set's features (the paper's 3-PCA of 61-LOG-cons-nqua-norm).
    pca : bool
    outliers : iterable of int or str
        The takes to mark, most unusual first: rows of ``table`` (ints, as the ``entry`` column of
        :func:`~fmdistance.analysis.outlier_scores`), or source paths or names (a name marks every
        entry of that name: names repeat across sources).

    Returns
    -------
    DataFrame
        ``name``, ``label`` (:data:`UNLABELLED` where missing), three coordinate columns named after
        the axes (feature names, or ``PC1 (xx.x%)`` with the explained variance), ``outlier``,
        ``outlier_rank`` (the position in ``outliers``, 1 first; 0 for the others), ``path`` (the file,
        where the table has it), ``entry`` (the row of ``table``). Only the entries the feature set
        compares have a row (body-part sets leave out rigs that are not humanoid).

    Examples
    --------
    >>> import fmdistance
    >>> from fmdistance.datasets import synthetic
    >>> from fmdistance.table import ProfileTable
    >>> kinds = [k for k in ("walk", "run", "wave") for _ in range(3)]
    >>> ps = [fmdistance.profile(synthetic.make_motion(k, seed=i)) for i, k in enumerate(kinds)]
    >>> t = ProfileTable.from_profiles(ps, labels=kinds, names=[f"t{i}" for i in range(9)])
    >>> m = map_data(t, outliers=["t4"])
    >>> m.columns.tolist(), int(m["outlier"].sum())
    (['name', 'label', 'e_all', 'r_u/l', 'r_l/t', 'outlier', 'outlier_rank', 'path', 'entry'], 1)
    """
    search = MotionSearch(feature_set=feature_set, pca=3 if pca else None, body_map=body_map, unmapped=unmapped)
    search.fit(table)
    table = search.table_
    X = search.features_
    if pca:
        ratios = search.pca_.explained_variance_ratio_
        axes = [f"PC{i + 1} ({100 * r:.1f}%)" for i, r in enumerate(ratios)]
    else:
        axes = [str(c) for c in search.transformer_.get_feature_names_out()]
    if X.shape[1] != 3:
        raise ValueError(f"a 3-D map needs 3 coordinates; {feature_set} has {X.shape[1]} (use pca=True)")
    meta = table.meta
    names = meta["name"].astype(str).to_numpy()
    labels = display_labels(meta["label"]) if "label" in meta else np.full(len(meta), UNLABELLED, dtype=object)
    entries = np.asarray(search.kept_, dtype=int)
    paths = meta["path"].astype(str).to_numpy() if "path" in meta else np.full(len(meta), "", dtype=object)
    order: dict = {}
    for o in outliers:
        key = int(o) if isinstance(o, int | np.integer) else str(o)
        order.setdefault(key, len(order) + 1)

    def rank_of(i: int) -> int:
        hits = [order[key] for key in (int(entries[i]), str(paths[i]), str(names[i])) if key in order]
        return min(hits) if hits else 0

    ranks = [rank_of(i) for i in range(len(meta))]
    df = pd.DataFrame({"name": names, "label": labels})
    for i, a in enumerate(axes):
        df[a] = X[:, i]
    df["outlier"] = [r > 0 for r in ranks]
    df["outlier_rank"] = ranks
    df["path"] = meta["path"].to_numpy() if "path" in meta else None
    df["entry"] = entries
    df.attrs["notes"] = list(search.notes_)  # e.g. takes a body-part set leaves out
    return df


def channel_peaks(curves: pd.DataFrame, n: int = 5, *, gap: int = 8) -> pd.DataFrame:
    """The ``n`` tallest single-channel energy peaks of a take (Figure 8), tallest first.

    Each frame's peak is its most energetic channel; frames are taken by that energy, highest first,
    leaving out those closer than ``gap`` frames to one already taken, so that each peak is one event
    (a one-frame glitch shows at both edges of the 5-frame smoothing window, 5 frames apart).

    Parameters
    ----------
    curves : DataFrame
        :func:`~fmdistance.analysis.energy_curves`: index ``frame``, one column per channel.
    n : int
    gap : int

    Returns
    -------
    DataFrame
        ``frame``, ``channel``, ``energy``, ``ratio`` (the peak over that channel's median energy).

    Examples
    --------
    >>> curves = pd.DataFrame({"a.rx": [0.0, 1.0, 9.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0],
    ...                        "b.ry": [1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 7.0],
    ...                        "c.rz": [0.0, 0.0, 8.0, 6.5, 0.0, 0.0, 0.0, 0.0, 0.0]},
    ...                       index=pd.Index(range(3, 12), name="frame"))
    >>> channel_peaks(curves, 3, gap=2)[["frame", "channel", "energy"]].values.tolist()
    [[5, 'a.rx', 9.0], [11, 'b.ry', 7.0], [3, 'b.ry', 1.0]]
    """
    cols = ["frame", "channel", "energy", "ratio"]
    if curves.empty:
        return pd.DataFrame(columns=cols)
    values = curves.to_numpy(dtype=float)
    frames = curves.index.to_numpy()
    best = np.argmax(values, axis=1)
    top = values[np.arange(len(values)), best]
    median = np.median(values, axis=0)
    taken: list[int] = []
    for i in np.argsort(-top, kind="stable"):
        if len(taken) >= int(n) or not top[i] > 0:
            break
        if all(abs(int(frames[i]) - int(frames[j])) >= gap for j in taken):
            taken.append(int(i))
    rows = [
        {
            "frame": int(frames[i]),
            "channel": str(curves.columns[best[i]]),
            "energy": float(top[i]),
            "ratio": float(top[i] / median[best[i]]) if median[best[i]] > 0 else float("inf"),
        }
        for i in taken
    ]
    return pd.DataFrame(rows, columns=cols)
