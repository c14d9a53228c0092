"""Glitches in the analyses: the glitch scores of a library's takes, and energy spikes told apart from glitches.

The rule itself is :func:`fmdistance.glitch.find_glitches` (it runs at index time; see the module
documentation there). Here:

* :func:`glitch_scores` - per entry of a :class:`~fmdistance.table.ProfileTable`, the glitch columns
  the library stored, or, for entries indexed before glitch scores existed, from their files;
* :func:`label_spikes` - an energy spike (:func:`~fmdistance.analysis.energy_spikes`) is a ``glitch``
  when glitch frames lie under it (the 5-frame smoothing spreads a glitch at frames ``a .. b`` over
  energy rows ``a - 3 .. b + 2``), else a ``burst`` of energetic motion.
"""

from __future__ import annotations

import warnings

import numpy as np
import pandas as pd

from ..errors import FMDistanceError, FMDistanceWarning
from ..glitch import GLITCH_COLUMNS, Glitches, find_glitches
from ..io import read
from ..table import ProfileTable

__all__ = ["glitch_scores", "label_spikes", "SPIKE_MARGIN"]

#: Energy rows a glitch frame reaches on either side (the 5-frame moving average; module documentation).
SPIKE_MARGIN = 3


def _value(v):
    return None if v is None or (isinstance(v, float) and np.isnan(v)) or v is pd.NA else v


def glitch_scores(table: ProfileTable) -> pd.DataFrame:
    """Per entry: ``glitch_frames``, ``glitch_events`` and ``glitch_score`` (:mod:`fmdistance.glitch`).

    A library stores them for every entry it profiles. Entries without them (indexed by an older
    fmdistance) are computed from their files with the frame rate and skipped frames of the entry;
    an entry whose file cannot be read, or that has none (a table made from profiles in memory),
    gets NaN, and a warning names the files that could not be read.

    Parameters
    ----------
    table : ProfileTable

    Returns
    -------
    DataFrame
        In table order; ``glitch_frames`` and ``glitch_events`` as nullable integers.

    Examples
    --------
    >>> import fmdistance
    >>> from fmdistance.datasets import synthetic
    >>> p = fmdistance.profile(synthetic.make_motion("walk", seed=1, glitches=False))
    >>> glitch_scores(ProfileTable.from_profiles([p, p]))["glitch_score"].isna().tolist()
    [True, True]
    """
    meta = table.meta
    n = len(table)
    cols = {c: [_value(v) for v in meta[c]] if c in meta else [None] * n for c in GLITCH_COLUMNS}
    unreadable: list[str] = []
    for i in range(n):
        if cols["glitch_score"][i] is not None:
            continue
        path = _value(meta["path"].iloc[i]) if "path" in meta else None
        if path is None:
            continue
        try:
            g = _from_file(meta.iloc[i])
        except (FMDistanceError, OSError) as e:
            unreadable.append(f"{path} ({str(e).splitlines()[0]})")
            continue
        for c, v in g.columns().items():
            cols[c][i] = v
    if unreadable:
        warnings.warn(
            f"no glitch score for {len(unreadable)} entr{'y' if len(unreadable) == 1 else 'ies'} indexed before "
            f"glitch scores, whose file{'' if len(unreadable) == 1 else 's'} cannot be read: "
            + "; ".join(unreadable[:3]) + ("; ..." if len(unreadable) > 3 else "")
            + ". Index the library again (fmdistance index --rebuild) where the files are.",
            FMDistanceWarning,
            stacklevel=3,
        )  # fmt: skip
    return pd.DataFrame(
        {
            "glitch_frames": pd.array(cols["glitch_frames"], dtype="Int64"),
            "glitch_events": pd.array(cols["glitch_events"], dtype="Int64"),
            "glitch_score": np.array([np.nan if v is None else float(v) for v in cols["glitch_score"]]),
        }
    )


def _from_file(row: pd.Series) -> Glitches:
    def get(key):
        return _value(row[key]) if key in row.index else None

    fps = get("fps")
    skip = get("skip_frames")
    with warnings.catch_warnings():  # what the reader assumed was said when the entry was indexed
        warnings.simplefilter("ignore", FMDistanceWarning)
        m = read(get("path"), fps=float(fps) if fps is not None else None, asf=get("asf"),
                 skip_frames=int(skip or 0), format=get("format"))  # fmt: skip
    return find_glitches(m)


def label_spikes(spikes: pd.DataFrame, glitches: Glitches) -> pd.DataFrame:
    """``spikes`` with a column ``kind``: ``"glitch"`` where glitch frames lie under a spike, else ``"burst"``.

    Parameters
    ----------
    spikes : DataFrame
        :func:`~fmdistance.analysis.energy_spikes` (``first`` and ``last`` frames).
    glitches : Glitches
        :func:`~fmdistance.glitch.find_glitches` of the same take.

    Examples
    --------
    >>> import fmdistance
    >>> from fmdistance.datasets import synthetic
    >>> from fmdistance.analysis import energy_spikes
    >>> from fmdistance.glitch import find_glitches
    >>> m = synthetic.make_motion("walk", seed=1, glitches=False)
    >>> m.channels[199:201, m.skeleton.channel_names.index("lfemur.rx")] += 90.0  # frames 200-201
    >>> s = label_spikes(energy_spikes(fmdistance.profile(m, curves=True, time_base="paper")), find_glitches(m))
    >>> s[["frame", "kind"]].values.tolist()
    [[201, 'glitch']]
    """
    out = spikes.copy()
    kinds = [
        "glitch" if glitches.covers(int(a), int(b), SPIKE_MARGIN) else "burst"
        for a, b in zip(spikes["first"], spikes["last"], strict=True)
    ]
    out["kind"] = pd.Series(kinds, index=out.index, dtype=object)
    return out
