"""Libraries of energy profiles: index folders of motion files into one Parquet file.

:func:`index_library` walks folders for ``.amc`` (with its subject's ``.asf``)
and ``.bvh`` files, profiles them in parallel and stores each file's energy
profile and metadata in a library file, written atomically; a rerun reads
only new and changed files. :class:`Library` reads the file back and hands
out a :class:`~fmdistance.table.ProfileTable`.

>>> import tempfile, pathlib
>>> from fmdistance.datasets import synthetic
>>> from fmdistance.library import index_library, Library
>>> d = pathlib.Path(tempfile.mkdtemp())
>>> _ = synthetic.write_demo_library(d / "takes", per_class=2)
>>> report = index_library([d / "takes"], d / "lib.fmd", jobs=2)
>>> report.indexed, report.unchanged, report.failed
(12, 0, [])
>>> index_library([d / "takes"], d / "lib.fmd").unchanged
12
>>> Library.open(d / "lib.fmd").table().meta[["name", "format", "fps_source"]].head(2).values.tolist()
[['01_01', 'amc', 'assumed'], ['02_01', 'amc', 'assumed']]
"""

from ._index import RACY_SECONDS, IndexProgress, IndexReport, RemovalRefusedError, index_library
from ._index_options import IndexOptions
from ._library import ENTRY_COLUMNS, Library, metadata_columns
from ._lock import LibraryBusyError, LibraryLock
from ._options import KEY_COLUMNS, read_fps_table, read_labels
from ._scan import MOTION_SUFFIXES, FoundFile, find_motion_files
from ._store import COLUMNS, FORMAT_NAME, FORMAT_VERSION

__all__ = [
    "index_library",
    "IndexOptions",
    "IndexReport",
    "IndexProgress",
    "Library",
    "LibraryLock",
    "LibraryBusyError",
    "RemovalRefusedError",
    "read_labels",
    "read_fps_table",
    "find_motion_files",
    "FoundFile",
    "COLUMNS",
    "ENTRY_COLUMNS",
    "metadata_columns",
    "KEY_COLUMNS",
    "MOTION_SUFFIXES",
    "FORMAT_NAME",
    "FORMAT_VERSION",
    "RACY_SECONDS",
]
