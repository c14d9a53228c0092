"""Command-line glue of ``fmdistance duplicates``.

``fmdistance.cli.build_parser`` registers it with::

    from .duplicates._cli import add_parsers as add_duplicates_parsers
    add_duplicates_parsers(sub)

Nothing here computes: :func:`~fmdistance.duplicates.find_duplicates` does.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .._argtypes import add_format_arg, add_rig_args, rig_options
from .._argtypes import positive_float as _positive_float
from .._argtypes import positive_int as _positive_int
from .._output import print_frame, short_path
from .._selection import add_library_arg
from ..errors import FMDistanceError
from ._find import DEFAULTS, KINDS, find_duplicates

__all__ = ["add_parsers", "cmd_duplicates"]

EXIT_OK = 0


def _kinds(text: str) -> tuple[str, ...]:
    kinds = tuple(k.strip() for k in text.split(",") if k.strip())
    bad = [k for k in kinds if k not in KINDS]
    if bad or not kinds:
        raise argparse.ArgumentTypeError(f"{text!r}: kinds are a comma-separated list of {','.join(KINDS)}")
    return kinds


def _fraction(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not 0.0 <= v < 1.0:
        raise argparse.ArgumentTypeError(f"{text!r}: a fraction in [0, 1) was expected")
    return v


def add_parsers(sub) -> None:
    """Adds ``duplicates`` to an argparse sub-parser set."""
    p = sub.add_parser("duplicates", help="the copies in a library: exact, format, rate, rig, trim, mirror, near")
    add_library_arg(p, positional=True)
    p.add_argument("-o", "--output", type=Path, metavar="CSV", help="also write every pair to this CSV file")
    p.add_argument("--kinds", type=_kinds, default=KINDS, metavar="K,K,...",
                   help=f"the kinds to report (default all: {','.join(KINDS)})")  # fmt: skip
    p.add_argument("--feature-set", "-f", help="feature set of the candidate search (default: the library's "
                   "default, as for search)")  # fmt: skip
    p.add_argument(
        "-k",
        type=_positive_int,
        default=DEFAULTS["k"],
        help="neighbours per entry in the candidate search, and the neighbour of the typical distance",
    )
    p.add_argument(
        "--candidate-ratio",
        type=_positive_float,
        default=DEFAULTS["candidate_ratio"],
        help="candidates are nearer than this times the library's typical neighbour distance",
    )
    p.add_argument(
        "--copy-tolerance",
        type=_positive_float,
        default=DEFAULTS["copy_tolerance"],
        help="largest frame error of a copy (0: the same motion, about 1.4: unrelated motions)",
    )
    p.add_argument(
        "--near-tolerance",
        type=_positive_float,
        default=DEFAULTS["near_tolerance"],
        help="largest frame error of a near duplicate",
    )
    p.add_argument(
        "--trim-fraction",
        type=_fraction,
        default=DEFAULTS["trim_fraction"],
        help="a copy is trimmed when the shorter take covers less than 1 - this of the longer",
    )
    p.add_argument(
        "--no-windows",
        dest="windows",
        action="store_false",
        default=None,
        help="no subsequence search for trimmed copies (candidates from the nearest neighbours only)",
    )
    p.add_argument(
        "--windows",
        dest="windows",
        action="store_true",
        help="the subsequence search for trimmed copies even above 20000 entries (one window search per entry: "
        "slow on very large libraries)",
    )
    add_format_arg(p, help="how to print the pairs: table for people, csv, or json", legacy_output=False)
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_rig_args(p, unmapped=False)
    p.set_defaults(func=cmd_duplicates)


def cmd_duplicates(args, out) -> int:
    from .._progress import StageProgress  # lazy: 1 more module at import
    from ..io.writers import atomic_write  # lazy: 1 more module at import
    from ..library import Library  # lazy: loads pyarrow

    if args.near_tolerance < args.copy_tolerance:
        raise FMDistanceError(f"--near-tolerance ({args.near_tolerance:g}) must be at least --copy-tolerance "
                              f"({args.copy_tolerance:g})")  # fmt: skip
    lib = Library.open(args.library)
    body_map, _ = rig_options(args, lib.settings)
    show = not args.no_progress and sys.stderr.isatty()
    with StageProgress(enabled=show) as say:
        rep = find_duplicates_cli(lib, args, body_map, say)
    cols = ["group", "kind", "take_a", "take_b", "frame_error", "offset_s", "evidence"]
    if args.format == "table":
        names = lib.table().meta["name"]
        unique = not names.duplicated().any()  # else the files tell the takes apart
        for side in ("a", "b"):
            rep.pairs[f"take_{side}"] = (rep.pairs[f"name_{side}"] if unique
                                         else rep.pairs[f"path_{side}"].map(short_path))  # fmt: skip
        print(rep.summary(), file=out)
        for n in rep.notes:
            print(f"note: {n}", file=out)
        if len(rep.pairs):
            print(file=out)
            print_frame(rep.pairs[cols].round({"frame_error": 4, "offset_s": 3}), "table", out)
    else:
        print_frame(rep.pairs.drop(columns=["a", "b"]), args.format, out)
    if args.output is not None:
        with atomic_write(args.output) as f:
            rep.pairs.to_csv(f, index=False)
        print(f"wrote {len(rep.pairs)} pairs to {args.output}", file=out if args.format == "table" else sys.stderr)
    return EXIT_OK


def find_duplicates_cli(lib, args, body_map, say):
    return find_duplicates(lib, kinds=args.kinds, feature_set=args.feature_set, k=args.k,
                           candidate_ratio=args.candidate_ratio, copy_tolerance=args.copy_tolerance,
                           near_tolerance=args.near_tolerance, trim_fraction=args.trim_fraction,
                           windows=args.windows, body_map=body_map, progress=say)  # fmt: skip
