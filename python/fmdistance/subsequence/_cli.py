"""``fmdistance find`` and ``fmdistance segment``, and the window options of ``fmdistance index``."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .._argtypes import (
    add_format_arg,
    add_rig_args,
    as_flags,
    non_negative_int,
    positive_float,
    positive_int,
    rig_options,
)
from .._output import print_frame
from .._selection import add_skeleton_arg
from ..errors import FMDistanceError
from ..library import Library
from ..library._windows import DEFAULT_HOP, check_lengths

__all__ = ["add_parsers", "add_window_options", "window_options"]

def _hop(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected seconds (a number >= 0), got {text!r}") from None
    if not v >= 0 or v == float("inf"):
        raise argparse.ArgumentTypeError(f"expected seconds >= 0, got {text!r}")
    return v


def _lengths(text: str) -> list[float]:
    try:
        out = check_lengths(text)
    except FMDistanceError as e:
        raise argparse.ArgumentTypeError(str(e)) from None
    assert out is not None
    return out


def add_window_options(p: argparse.ArgumentParser) -> None:
    """``--window-hop S`` and ``--windows 1,2,4,8`` of ``fmdistance index``."""
    p.add_argument("--window-hop", type=_hop, default=DEFAULT_HOP, metavar="S",
                   help=f"seconds between the window profiles stored beside the library for find and segment "
                   f"(default {DEFAULT_HOP:g}; 0: none)")  # fmt: skip
    p.add_argument(
        "--windows",
        type=_lengths,
        metavar="S,S,...",
        help="window lengths in seconds find and segment use by default (default 1,2,4,8)",
    )


def window_options(args: argparse.Namespace) -> dict:
    """The keyword arguments of :func:`~fmdistance.library.index_library` from those options."""
    return {"window_hop": getattr(args, "window_hop", DEFAULT_HOP), "windows": getattr(args, "windows", None)}


def add_parsers(sub) -> None:
    """Adds ``find`` and ``segment`` to an argparse sub-parser set."""
    p = sub.add_parser("find", help="where in the library's takes something like a query happens (subsequence search)")
    p.add_argument("query", help="a motion file, a library entry (e.g. 02_01), or a piece of one: ENTRY@START-END "
                   "in seconds (e.g. 02_01@3-5.5)")  # fmt: skip
    p.add_argument("--library", "-l", type=Path, required=True, help="library file made by fmdistance index")
    p.add_argument("-k", type=positive_int, default=10, help="how many hits (one per event)")
    p.add_argument(
        "--length",
        type=positive_float,
        metavar="S",
        help="window length in seconds (default: the query's own, or of the library's lengths the nearest it); "
        "takes shorter than it are compared over their whole length",
    )
    p.add_argument(
        "--windows",
        type=_lengths,
        metavar="S,S,...",
        help="window lengths to choose from, e.g. 1,2,4,8 (default: the library's --windows, else the query's own "
        "length)",
    )
    p.add_argument(
        "--keep-self",
        action="store_true",
        help="keep the windows of the query's own take that overlap it (default: left out, and counted)",
    )
    p.add_argument(
        "--overlap",
        type=_fraction,
        default=0.0,
        help="largest fraction of a window two hits in one take may share (default 0: none)",
    )
    p.add_argument(
        "--no-refine",
        dest="refine",
        action="store_false",
        help="report every hit as one window of the search length (default: each hit's start and end refined, "
        "block by block, to the extent of 1-2 query durations nearest the query)",
    )
    p.add_argument(
        "--feature-set",
        "-f",
        default="61-LOG-cons-nqua-norm",
        help="an energy feature set (such as 61-LOG-cons-nqua-norm or 31-LOG-cons-qua-norm)",
    )
    _query_reader_args(p)
    add_rig_args(p)
    add_skeleton_arg(p)
    add_format_arg(p)
    p.set_defaults(func=cmd_find)

    p = sub.add_parser("segment", help="cut a long take into segments of steady activity, labelled from a library")
    p.add_argument("file", type=Path, help="a motion file (.bvh, .amc, .npz, ...)")
    p.add_argument("--library", "-l", type=Path, help="label each segment by its nearest labelled entry")
    p.add_argument("--penalty", type=positive_float, metavar="P",
                   help="cost of a change point: larger gives fewer segments (default 1: about one per change of "
                   "activity)")  # fmt: skip
    p.add_argument(
        "--window",
        type=positive_float,
        default=1.0,
        metavar="S",
        help="seconds of the sliding window whose energies are compared (default 1)",
    )
    p.add_argument(
        "--hop",
        type=positive_float,
        default=DEFAULT_HOP,
        metavar="S",
        help=f"seconds between windows (default {DEFAULT_HOP:g})",
    )
    p.add_argument(
        "--min-length", type=positive_float, default=1.0, metavar="S", help="shortest segment in seconds (default 1)"
    )
    p.add_argument(
        "--feature-set",
        "-f",
        default="31-LOG-cons-qua-norm",
        help="feature set that labels segments against the library (default 31-LOG-cons-qua-norm)",
    )
    p.add_argument(
        "--unknown-above",
        type=_distance,
        metavar="D",
        help="label a segment 'unknown' when every labelled entry is farther than D (default: the 95%% quantile of "
        "the library's own nearest-neighbour distances, printed)",
    )
    p.add_argument("-o", "--figure", type=Path, metavar="FIG.png", help="also draw energy, segments and labels")
    _query_reader_args(p)
    add_rig_args(p)
    add_skeleton_arg(p)
    add_format_arg(p)
    p.set_defaults(func=cmd_segment)


def _distance(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a distance (a number >= 0), got {text!r}") from None
    if not 0 <= v < float("inf"):
        raise argparse.ArgumentTypeError(f"expected a distance >= 0, got {text!r}")
    return v


def _fraction(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a fraction in [0, 1), got {text!r}") from None
    if not 0 <= v < 1:
        raise argparse.ArgumentTypeError(f"expected a fraction in [0, 1), got {text!r}")
    return v


def _query_reader_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--fps", type=positive_float, help="frame rate of a query file (AMC files carry none: 120)")
    p.add_argument("--asf", type=Path, help="skeleton of an AMC query (default: SS.asf beside SS_TT.amc)")
    p.add_argument(
        "--skip-frames",
        type=non_negative_int,
        default=None,
        help="frames to drop from the query file's start (default: a bind pose, found on the take)",
    )
    p.add_argument("--keep-leading-frames", action="store_true", help="keep every frame of the query file")


def _read(args) -> dict:
    return {"fps": args.fps, "asf": args.asf, "skip_frames": args.skip_frames,
            "keep_leading_frames": args.keep_leading_frames}  # fmt: skip


def _notes(notes, fmt: str, out) -> None:
    for n in notes:
        print(f"note: {as_flags(n)}", file=out if fmt == "table" else sys.stderr)


def cmd_find(args, out) -> int:
    from ._find import WindowSearch  # lazy: loads pandas, pyarrow

    lib = Library.open(args.library)
    body_map, unmapped = rig_options(args, lib.settings)
    s = WindowSearch(feature_set=args.feature_set, lengths=args.windows, overlap=args.overlap, refine=args.refine,
                     body_map=body_map, unmapped=unmapped, skeleton=args.skeleton).fit(lib)  # fmt: skip
    res = s.find(args.query, k=args.k, length=args.length, keep_self=args.keep_self, **_read(args))
    _notes(res.attrs.get("notes", []), args.format, out)
    cols = ["rank", "name", "label", "start_s", "end_s", "start_frame", "end_frame", "length_s", "distance", "match",
            "grid_s", "search", "path"]  # fmt: skip
    res = res[[c for c in cols if c in res.columns]]
    if args.format == "table":
        a = res.attrs
        how = f"{a['window_s']:g} s windows"
        how = f"hits ({how}, extents refined)" if a.get("refined") else how
        span = a.get("query_span")
        piece = f", read as {span[0]:.2f}-{span[1]:.2f} s" if span else ""
        print(f"{len(res)} best {how} for {a['query']} ({a['query_duration_s']:.2f} s{piece}) under "
              f"{args.feature_set}, among {a['n_windows']} windows of {a['n_takes']} takes ({a['search']} search; "
              f"starts and lengths on a {a['grid_s']:g} s grid):", file=out)  # fmt: skip
        shown = res.copy()
        for c in ("start_s", "end_s", "length_s"):
            shown[c] = shown[c].round(2)
        shown["distance"] = shown["distance"].round(4)
        print_frame(shown, "table", out)
    else:
        print_frame(res, args.format, out)
    return 0


def cmd_segment(args, out) -> int:
    from ._segment import segment  # lazy: loads pandas, pyarrow

    body_map, unmapped = rig_options(args)
    seg = segment(args.file, library=args.library, penalty=args.penalty, window=args.window, hop=args.hop,
                  min_length=args.min_length, feature_set=args.feature_set, unknown_above=args.unknown_above,
                  body_map=body_map, unmapped=unmapped, skeleton=args.skeleton, **_read(args))  # fmt: skip
    _notes(seg.notes, args.format, out)
    table = seg.table()
    if args.format == "table":
        print(f"{len(table)} segment(s) of {args.file} ({seg.duration:.2f} s), penalty {seg.penalty:g}:", file=out)
        shown = table.copy()
        for c in ("start_s", "end_s", "length_s", "energy", "label_distance", "confidence"):
            if c in shown:
                shown[c] = shown[c].round(2)
        print_frame(shown, "table", out)
    else:
        print_frame(table, args.format, out)
    if args.figure is not None:
        seg.plot(args.figure)
        print(f"wrote {args.figure}", file=out if args.format == "table" else sys.stderr)
    return 0
