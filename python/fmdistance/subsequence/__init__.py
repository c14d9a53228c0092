"""Subsequence search: where in a library of long takes something like a query happens.

The mean energy of any window of a take is a difference of two prefix sums of its per-velocity
energies, so every window of every take is cheap. At index time each take's energies are summed
over blocks of about 0.25 s (:mod:`~fmdistance.library._windows`, stored beside the library in
``LIB.fmd.windows.parquet``); on load, windows as long as the query (or of any length) at every
block are turned into the paper's features exactly as whole takes are.

* :class:`WindowSearch` - the ``k`` best-matching windows of a query (a file, an entry, or a part of
  an entry: ``"02_01@3.5-6"``), one hit per event (non-maximum suppression); takes shorter than the
  window compared whole, trivial matches of the query's own take left out, positions on the grid.
* :func:`segment` - change points of a long take's window energies: a partition of its frames, each
  segment labelled by its nearest labelled library entry, or "unknown" beyond a threshold.
* :func:`window_blocks_of`, :func:`read_windows` - the stored blocks.
* :func:`join_motions`, :func:`write_demo_session` - long takes made of short ones (cross-faded).

>>> from fmdistance.subsequence import windows_path
>>> windows_path("lib.fmd").name
'lib.fmd.windows.parquet'
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from ..library._windows import DEFAULT_HOP, DEFAULT_LENGTHS, WindowBlocks, read_windows, window_blocks_of, windows_path

if TYPE_CHECKING:
    from ._find import WindowSearch, find, parse_query
    from ._join import join_motions, write_demo_session
    from ._segment import Segmentation, segment

__all__ = [
    "DEFAULT_HOP",
    "DEFAULT_LENGTHS",
    "WindowBlocks",
    "WindowSearch",
    "find",
    "Segmentation",
    "parse_query",
    "read_windows",
    "segment",
    "window_blocks_of",
    "windows_path",
    "join_motions",
    "write_demo_session",
]


def __getattr__(name: str) -> Any:  # the search and segmentation load the library code: only when used
    if name in ("WindowSearch", "find", "parse_query"):
        from . import _find  # lazy: loads pandas, pyarrow

        return getattr(_find, name)
    if name in ("join_motions", "write_demo_session"):
        from . import _join  # lazy: 1 more module at import

        return getattr(_join, name)
    if name in ("segment", "Segmentation"):
        from . import _segment  # lazy: loads pandas, pyarrow

        return getattr(_segment, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
