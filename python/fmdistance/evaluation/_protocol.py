"""Honest evaluation protocols: which entries may be a query's neighbour, and what a learned metric may see.

Plain leave-one-out lets a query's nearest neighbour be a sibling take (the same subject, session
or style a few seconds later); on libraries with such near-duplicates every method scores 98-100%.
Two switches make the protocol honest:

``exclude_same=COLUMN``
    Each query's neighbours come only from entries whose COLUMN differs (content across styles,
    action across subjects). Anything learned (``metric="lda"``) is fitted without the query's
    COLUMN group too, unless ``groups`` names another column.
``groups=COLUMN``
    Leave-one-group-out for everything that learns: the metric used for a query is fitted on the
    entries of the other groups only. Neighbours may still come from the query's group (a library
    that already holds other takes of the subject) unless ``exclude_same`` says otherwise.

``copies=COLUMN``
    (``evaluate --dedupe``) A query's copies - entries of its group of ``COLUMN``, as
    :func:`~fmdistance.duplicates.find_duplicates` groups them - are never its neighbours (a take's
    copy is its nearest neighbour, and says nothing of skill). With ``exclude_same`` both rules hold
    (the groups are joined).

Without either, a learned metric is fitted k-fold (``folds``, default 10): never on the query.
The unsupervised z-normalisation of the feature sets is fitted on the whole library as in the
paper (it sees no labels). An entry whose column value is missing is its own group.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd

from ..errors import FMDistanceError
from ..table import ProfileTable

__all__ = ["Protocol", "resolve_protocol", "group_codes"]


def group_codes(values) -> np.ndarray:
    """Int codes of a column's values; each missing or empty value gets a code of its own.

    >>> group_codes(["a", "b", None, "a", ""]).tolist()
    [0, 1, 2, 0, 3]
    """
    s = pd.Series(list(values), dtype=object)
    missing = (s.isna() | (s.astype(str) == "")).to_numpy()
    codes, _ = pd.factorize(s.astype(str).where(~missing, None), use_na_sentinel=True)
    codes = codes.astype(np.int64)
    top = int(codes.max(initial=-1)) + 1
    codes[missing] = top + np.arange(int(missing.sum()))
    return codes


def _column(table: ProfileTable, spec, what: str) -> tuple[np.ndarray | None, str | None]:
    """(codes, column name) of a protocol argument: a meta column name or one value per entry."""
    if spec is None:
        return None, None
    if isinstance(spec, str):
        if spec not in table.meta.columns:
            extra = [c for c in table.meta.columns if c not in _BUILTIN]
            have = f"the library's metadata columns are: {', '.join(extra)}" if extra else (
                "the library has no metadata columns: index it with --labels CSV whose other columns (style, "
                "subject, ...) become entry metadata"
            )
            raise FMDistanceError(f"{what}: no column {spec!r}; {have}")
        return group_codes(table.meta[spec]), spec
    values = list(spec) if not isinstance(spec, np.ndarray) else spec
    if len(values) != len(table):
        raise FMDistanceError(f"{what}: {len(values)} values for {len(table)} entries")
    return group_codes(values), "groups given"


# meta columns every library has (not the user's metadata)
_BUILTIN = {
    "name", "path", "format", "label", "skeleton", "skeleton_key", "up_axis", "fps", "fps_source", "n_frames",
    "duration", "mean_rotation", "heading", "root", "status", "error", "error_kind", "size", "mtime_ns", "sha256",
    "asf", "asf_size", "asf_mtime_ns", "asf_sha256", "skip_frames", "skipped_frames", "bind_pose_frames",
    "body_root", "root_energy_x", "root_energy_y", "root_energy_z", "warnings", "humanoid", "rig", "glitch_frames",
    "glitch_events", "glitch_score", "n_channels", "metadata",
}  # fmt: skip


@dataclass(frozen=True)
class Protocol:
    """How one evaluation is run (:func:`resolve_protocol`).

    Attributes
    ----------
    exclude : ndarray of int
        Per entry, a code: candidate j is no neighbour of query i when ``exclude[i] == exclude[j]``
        (unique codes: only the query itself is left out).
    fit_groups : ndarray of int or None
        Per entry, its leave-one-group-out group for anything learned; None: k-fold.
    exclude_column, group_column : str or None
        The columns named (for the report).
    folds : int
        Folds of the k-fold fit (used when ``fit_groups`` is None).
    """

    exclude: np.ndarray
    fit_groups: np.ndarray | None
    exclude_column: str | None
    group_column: str | None
    folds: int = 10
    #: Whether copies of the query are left out of its neighbours too (``copies=``).
    copies: bool = False

    @property
    def excludes(self) -> bool:
        """Whether any entry besides the query itself is left out of its neighbours."""
        return self.exclude_column is not None or self.copies

    @property
    def neighbours_text(self) -> str:
        dedupe = "; copies of the query left out" if self.copies else ""
        if self.exclude_column is None:
            return "leave-one-out (neighbours: every other entry)" + dedupe
        return (f"neighbours only from entries of another {self.exclude_column} (exclude same {self.exclude_column})"
                + dedupe)  # fmt: skip

    def fit_text(self) -> str:
        """How anything learned is fitted."""
        if self.fit_groups is not None:
            col = self.group_column or self.exclude_column
            return f"metric fitted leave-one-{col}-out (the query's {col} never in the fit)"
        return f"metric fitted {self.folds}-fold (the query never in the fit)"

    def describe(self, learned: bool = False) -> str:
        """One line for reports: the neighbour rule, and for a learned metric how it is fitted."""
        return self.neighbours_text + (f"; {self.fit_text()}" if learned else "")

    @property
    def short(self) -> str:
        """A short protocol name: ``loo``, ``exclude-same:COL``, plus ``group-by:COL``."""
        parts = ["loo" if self.exclude_column is None else f"exclude-same:{self.exclude_column}"]
        if self.group_column is not None:
            parts.append(f"group-by:{self.group_column}")
        if self.copies:
            parts.append("dedupe")
        return ",".join(parts)

    def fit_folds(self, n: int, seed: int = 0) -> list[np.ndarray]:
        """The held-out index sets: each is fitted without, then its entries are queried."""
        if self.fit_groups is not None:
            return [np.flatnonzero(self.fit_groups == g) for g in np.unique(self.fit_groups)]
        k = max(2, min(int(self.folds), n))
        order = np.random.default_rng(seed).permutation(n)
        return [np.sort(part) for part in np.array_split(order, k)]

    def subset(self, idx: Sequence[int] | np.ndarray) -> Protocol:
        idx = np.asarray(idx, dtype=int)
        fg = None if self.fit_groups is None else self.fit_groups[idx]
        return Protocol(self.exclude[idx], fg, self.exclude_column, self.group_column, self.folds, self.copies)


def _joined(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Codes of the groups of "same code in ``a`` or in ``b``" (connected, so transitive)."""
    parent = np.arange(len(a))

    def find(x: int) -> int:
        while parent[x] != x:
            parent[x] = parent[parent[x]]
            x = parent[x]
        return x

    for codes in (a, b):
        first: dict[int, int] = {}
        for i, c in enumerate(codes.tolist()):
            if c in first:
                ra, rb = find(first[c]), find(i)
                parent[max(ra, rb)] = min(ra, rb)
            else:
                first[c] = i
    return np.array([find(i) for i in range(len(a))], dtype=np.int64)


def resolve_protocol(table: ProfileTable, *, exclude_same=None, groups=None, folds: int = 10,
                     copies=None) -> Protocol:  # fmt: skip
    """The :class:`Protocol` of ``table`` for the given switches (module documentation).

    Parameters
    ----------
    table : ProfileTable
    exclude_same : str or sequence, optional
        A meta column (e.g. ``"style"``, ``"subject"``) or one value per entry.
    groups : str or sequence, optional
        A meta column or one value per entry: leave-one-group-out for anything learned.
    folds : int
        Folds of the k-fold fit when neither names a group.
    copies : str or sequence, optional
        A meta column or one value per entry: the entry's group of copies (missing: none); a query's
        copies are never its neighbours.

    Examples
    --------
    >>> import fmdistance
    >>> from fmdistance.datasets.synthetic import make_motion
    >>> ps = [fmdistance.profile(make_motion(k, seed=i)) for i, k in enumerate(["walk", "run", "walk", "run"])]
    >>> t = ProfileTable.from_profiles(ps, labels=["walk", "run"] * 2, columns={"style": ["a", "a", "b", "b"]})
    >>> p = resolve_protocol(t, exclude_same="style")
    >>> p.exclude.tolist(), p.fit_groups.tolist(), p.short
    ([0, 0, 1, 1], [0, 0, 1, 1], 'exclude-same:style')
    """
    if not (isinstance(folds, int | np.integer) and folds >= 2):
        raise FMDistanceError(f"folds must be a whole number >= 2, got {folds!r}")
    ex, ex_col = _column(table, exclude_same, "exclude_same")
    fg, g_col = _column(table, groups, "groups")
    if ex is None:
        ex = np.arange(len(table), dtype=np.int64)
    if fg is None and ex_col is not None:
        fg = ex
    if copies is not None:
        cp, _ = _column(table, copies, "copies")
        ex = _joined(ex, cp)
    return Protocol(ex, fg, ex_col, g_col, int(folds), copies is not None)
