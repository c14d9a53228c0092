from __future__ import annotations

import os
from pathlib import Path

from ..errors import FMDistanceError
from ..profile import EnergyProfile, profile
from ..table import ProfileTable


def resolve_query(
    table: ProfileTable,
    query: str | os.PathLike | int,
    *,
    fps: float | None = None,
    asf=None,
    skip_frames: int = 0,
    up_axis: str | None = None,
) -> EnergyProfile | int:
    """A query as the library entry it names (its index) or, for a file, its profile.

    A string is first looked up as an existing file, then as an entry name
    (file stem, e.g. ``02_01``) or path of the library.
    """
    if isinstance(query, int):
        if not 0 <= query < len(table):
            raise FMDistanceError(f"entry {query} is out of range: the library has {len(table)} entries")
        return query
    p = Path(query)
    if p.is_file():
        resolved = str(p.resolve())
        if "path" in table.meta:
            hits = [i for i, q in enumerate(table.meta["path"]) if q is not None and str(Path(q).resolve()) == resolved]
            if hits:
                return hits[0]
        return profile(p, fps=fps, asf=asf, skip_frames=skip_frames, up_axis=up_axis)
    names = table.meta["name"].astype(str)
    hits = list(names.index[names == str(query)])
    if not hits and "path" in table.meta:
        paths = table.meta["path"].astype(str)
        hits = list(paths.index[paths.str.endswith(str(query))])
    if len(hits) == 1:
        return int(hits[0])
    if len(hits) > 1:
        shown = ", ".join(str(table.meta["path"].iloc[i]) for i in hits[:5])
        raise FMDistanceError(f"query {query!r} names {len(hits)} library entries ({shown}): give a path")
    raise FMDistanceError(f"query {query!r} is neither a file nor an entry of the library")


def _groups_text(table: ProfileTable) -> str:
    counts = table.meta.groupby("skeleton", sort=False)["name"].agg(["count", "first"])
    return "; ".join(f"{sig} ({row['count']} entries, e.g. {row['first']})" for sig, row in counts.iterrows())


def select_skeleton(table: ProfileTable, signature: str) -> ProfileTable:
    """The entries of one skeleton signature (a unique prefix is enough)."""
    sigs = [s for s in table.meta["skeleton"].astype(str).unique() if s.startswith(signature)]
    if len(sigs) != 1:
        what = "no" if not sigs else "more than one"
        raise FMDistanceError(f"{what} skeleton group matches {signature!r}; the library has: {_groups_text(table)}")
    return table.subset([i for i, s in enumerate(table.meta["skeleton"]) if s == sigs[0]])


def restrict_for_query(
    table: ProfileTable, feature_set: str, query: EnergyProfile | int
) -> tuple[ProfileTable, EnergyProfile | int, str | None]:
    """For a per-channel feature set on a library of several skeletons, the entries of the query's
    skeleton only (with the query's index mapped into them) and a note saying so."""
    from ..features import parse_feature_set

    groups = table.meta["skeleton"].astype(str)
    if parse_feature_set(feature_set).cross_skeleton or groups.nunique() <= 1:
        return table, query, None
    sig = groups.iloc[query] if isinstance(query, int) else query.skeleton.signature
    keep = [i for i, s in enumerate(groups) if s == sig]
    if not keep:
        raise FMDistanceError(
            f"{feature_set} compares channels, and no library entry has the query's skeleton ({sig}); the library "
            f"has: {_groups_text(table)}. Use a body-part set (3, 4, 29 or 31), which works across skeletons."
        )
    mapped = keep.index(query) if isinstance(query, int) else query
    note = (
        f"{feature_set} compares channels: searching the {len(keep)} entries of the query's skeleton {sig} "
        f"(of {groups.nunique()} skeleton groups in the library)"
    )
    return table.subset(keep), mapped, note
