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
    up_axis: str = "y",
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
