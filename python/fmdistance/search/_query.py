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
    skip_frames: int | None = None,
    up_axis: str | None = None,
    keep_leading_frames: bool = False,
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
        from ..features._compute import check_time_bases  # lazy: 11 more modules at import

        # profiled with the library's filter (an older library's entries used the paper's)
        return profile(
            p, fps=fps, asf=asf, skip_frames=skip_frames, up_axis=up_axis, keep_leading_frames=keep_leading_frames,
            time_base=check_time_bases(table) if len(table) else "seconds",
        )  # fmt: skip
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
    table: ProfileTable, feature_set: str, query: EnergyProfile | int, *, body_map=None
) -> tuple[ProfileTable, EnergyProfile | int, str | None]:
    """The entries to search for one query, the query as an index into them if it is one, and a note.

    * A per-channel feature set on a library of several skeletons: the entries of the query's
      skeleton only.
    * A body-part or per-joint set and a query file whose rig no entry has: the library and the
      query as they are, with a note; :meth:`MotionSearch.query` compares them on the canonical
      joints both have, normalised on the library only (:meth:`MotionSearch.across_rigs`), so the
      query never changes the library's distances. A query that is not humanoid is refused: those
      sets compare humans only.
    """
    from ..features import body_map as _body_map  # lazy: 11 more modules at import
    from ..features import parse_feature_set  # lazy: 11 more modules at import

    groups = table.meta["skeleton"].astype(str)
    spec = parse_feature_set(feature_set)
    if spec.cross_skeleton:
        if isinstance(query, int):
            return table, query, None
        bm = _body_map(query.skeleton, body_map)
        if not bm.humanoid:
            raise FMDistanceError(
                f"the query {query.path or ''} is {bm.rig.summary() if bm.rig else 'not humanoid'}; "
                f"{feature_set} compares humans only: use a per-channel set (59, 61, 62) against takes of its rig"
            )
        sig = query.skeleton.signature
        if sig in set(groups):
            return table, query, None
        note = (
            f"the query's rig ({sig}) is not in the library: {feature_set} compares it with the library on the "
            "canonical joints both have (normalised on the library)"
        )
        return table, query, note
    if groups.nunique() <= 1:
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
