"""A library entry's file read again, with the options it was indexed with."""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import Any

import pandas as pd

from ..errors import FMDistanceError
from ..io import read
from ..io.fbx import split_take
from ..motion import Motion

__all__ = ["read_entry"]


def read_entry(row: pd.Series, *, profiled_frames: bool = False) -> Motion:
    """Reads the file of a library entry again with the options it was indexed with (fps, ASF).

    Parameters
    ----------
    row : pandas.Series
        The entry's row of ``Library.entries`` (or a table's ``meta``).
    profiled_frames : bool, default False
        Drop the leading frames the profile left out (a bind pose), so the frames are the profiled
        ones; else the whole file, as a player shows it.

    Raises
    ------
    FMDistanceError
        When the file is gone or cannot be read.
    """
    path = row.get("path")
    if not isinstance(path, str) or not Path(split_take(path)[0]).is_file():  # a take: walk.fbx#Run
        raise FMDistanceError(f"the file of {row.get('name')!r} is no longer at {path!r}: index the library again")
    kwargs: dict[str, Any] = {}
    if row.get("fps_source") not in (None, "file") and pd.notna(row.get("fps")):
        kwargs["fps"] = float(row["fps"])
    asf = row.get("asf")
    if isinstance(asf, str) and Path(asf).is_file():
        kwargs["asf"] = asf
    skip = row.get("skipped_frames")
    if profiled_frames and skip is not None and pd.notna(skip):
        kwargs["skip_frames"] = int(skip)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return read(path, **kwargs)
