"""``fmdistance index``: index folders of motion files into a library (registered by :mod:`fmdistance.cli`)."""

from __future__ import annotations

import sys
import warnings
from pathlib import Path

from .._argtypes import EXIT_INPUT, EXIT_OK, add_rig_args
from .._argtypes import jobs_arg as _jobs_arg
from .._argtypes import non_negative_int as _non_negative_int
from .._argtypes import positive_float as _positive_float
from .._argtypes import positive_int as _positive_int
from .._argtypes import time_base_arg as _time_base_arg
from .._output import short_path
from ..errors import FMDistanceError
from ..io import _formats
from ..library import Library, index_library
from ..subsequence._cli import add_window_options, window_options
from ._index_options import IndexOptions

__all__ = ["COPY_SEARCH_MAX", "add_parsers", "cmd_index", "index_options", "print_copies", "print_index_warnings"]


def print_index_warnings(report, out, *, examples: int = 3) -> None:
    """Each kind of quiet problem of an indexing run once, with its count and a few examples."""
    for kind, items in report.warnings.items():
        shown = ", ".join(short_path(i) for i in items[:examples])
        shown = f"e.g. {shown}, ..." if len(items) > examples else shown
        print(f"warning: {kind}: {len(items)} ({shown})", file=out)


def index_options(args) -> IndexOptions:
    """The :class:`~fmdistance.library.IndexOptions` of ``fmdistance index``, made once from its flags."""
    return IndexOptions(
        jobs=args.jobs,
        labels=args.labels,
        label_key_column=args.key_column,
        label_column=args.label_column,
        label_pattern=args.label_pattern,
        label_from=args.label_from,
        fps=args.fps,
        fps_table=args.fps_table,
        override_bvh_fps=args.override_bvh_fps,
        skip_frames=args.skip_frames,
        keep_leading_frames=args.keep_leading_frames,
        up_axis=args.up_axis,
        retry_failed=args.retry_failed,
        rebuild=args.rebuild,
        prune=args.prune,
        wait=not args.no_wait,
        on_wait=lambda msg: print(f"fmdistance: {msg} (Ctrl-C to stop, --no-wait to fail instead)", file=sys.stderr),
        progress=not args.no_progress and sys.stderr.isatty(),
        body_map=args.body_map,
        unmapped=args.unmapped or "drop",
        dask_scheduler=args.dask_scheduler,
        part_rows=args.part_rows,
        time_base=args.time_base,
        **window_options(args),
    )


def cmd_index(args, out) -> int:
    report = index_library(args.dirs, args.output, options=index_options(args))
    print(report.summary(), file=out)
    print_index_warnings(report, out)
    print_copies(args.output, out)
    if report.nothing_indexed:
        print(f"fmdistance: error: none of the {report.files} file(s) could be indexed (see the reasons above)",
              file=sys.stderr)  # fmt: skip
        return EXIT_INPUT
    return EXIT_OK


#: above this many entries ``index``/``info`` count only identical profiles (the 1-NN search takes
#: about 100 s at 10^5 entries on 2 cores)
COPY_SEARCH_MAX = 20_000


def print_copies(library, out) -> None:
    """How many copies a library holds, the cheap count (stored profiles: identical ones, and neighbours at
    a near-zero distance); ``fmdistance duplicates`` finds and confirms every kind."""
    from ..duplicates import count_copies  # lazy: loads pandas, pyarrow

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            table = Library.open(library).table()
            c = count_copies(table, max_search=COPY_SEARCH_MAX)
    except (FMDistanceError, OSError):
        return
    if c["near_zero"] is None:
        print(f"copies: {c['identical']} entries with an identical profile (neighbours not searched above "
              f"{COPY_SEARCH_MAX} entries; fmdistance duplicates {library} finds every kind)", file=out)
    elif c["identical"] or c["near_zero"]:
        print(f"copies: {c['identical']} entries with an identical profile, {c['near_zero']} with a neighbour at a "
              f"near-zero distance (fmdistance duplicates {library} finds and checks every kind)", file=out)
    else:
        print("copies: none with an identical profile or a neighbour at a near-zero distance", file=out)


def add_parsers(sub) -> None:
    """Adds ``index`` to an argparse sub-parser set."""
    exts = ", ".join(_formats.extensions())
    p = sub.add_parser("index", help=f"index folders of motion files ({exts}, compressed too)")
    p.add_argument("dirs", nargs="+", type=Path, help="folders (walked recursively) or files")
    p.add_argument("-o", "--output", type=Path, required=True, help="the library file, e.g. library.fmd")
    _jobs_arg(p)
    p.add_argument("--labels", type=Path, help="CSV of labels: a key column (trial, name, file or path) and a label")
    p.add_argument("--key-column", help="the column of --labels naming the file (default: trial, name, file, "
                   "path or the first column)")  # fmt: skip
    p.add_argument("--label-column", help="the column of --labels with the label (default: label, else the second "
                   "column), e.g. category_name for the paper's paper226.csv")  # fmt: skip
    p.add_argument("--label-pattern", help="regex with a group named 'label', on the path below its folder")
    p.add_argument("--label-from", choices=("folder",), help="label each file by its folder name")
    p.add_argument("--fps", type=_positive_float, help="frame rate of AMC files the --fps-table does not list "
                   "(default: 120, said as assumed)")  # fmt: skip
    p.add_argument("--fps-table", type=Path, help="CSV with trial and fps columns (e.g. CMU's index.csv)")
    p.add_argument("--override-bvh-fps", action="store_true",
                   help="apply --fps and --fps-table to BVH files too, instead of their Frame Time")  # fmt: skip
    p.add_argument("--skip-frames", type=_non_negative_int, default=None,
                   help="frames to drop from each file's start (default: leading bind-pose frames, found on each take)")
    p.add_argument("--keep-leading-frames", action="store_true",
                   help="keep every frame: no bind-pose detection (--skip-frames N still wins)")  # fmt: skip
    _time_base_arg(p)
    p.add_argument("--up-axis", choices=("x", "y", "z"), default="y",
                   help="the vertical axis of the root of BVH/AMC files (.npz and .c3d keep their own)")  # fmt: skip
    p.add_argument("--retry-failed", action="store_true", help="read again files that failed before")
    p.add_argument("--rebuild", action="store_true", help="read every file again")
    p.add_argument("--prune", action="store_true",
                   help="allow dropping more than half of the entries, or all entries of a folder (refused otherwise)")
    p.add_argument("--no-wait", action="store_true",
                   help="fail at once if another run is writing the library (default: wait for it)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--dask-scheduler", metavar="ADDRESS",
                   help="profile the files on a Dask cluster: a scheduler address (tcp://host:8786; the files "
                   "must be where the workers see them) or 'local' for a LocalCluster here; needs fmdistance[dask]")
    p.add_argument("--part-rows", type=_positive_int, metavar="N",
                   help="write the library as a folder of Parquet parts of N entries and a manifest (for very "
                   "large libraries; every command reads it)")
    add_rig_args(p)
    add_window_options(p)  # --window-hop, --windows
    p.set_defaults(func=cmd_index)
