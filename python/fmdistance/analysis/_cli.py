"""Command-line glue for the analyses: ``sweep``, ``outliers`` and ``report``.

``fmdistance.cli.build_parser`` registers them with::

    from .analysis._cli import add_parsers as add_analysis_parsers
    add_analysis_parsers(sub)

Each ``cmd_*`` takes the parsed arguments and an output stream, calls the analysis API, prints and
returns an exit code; :class:`~fmdistance.FMDistanceError` is left to ``fmdistance.cli.main`` to map.
Nothing here computes.
"""

from __future__ import annotations

import json
from pathlib import Path

from .._argtypes import positive_int as _positive_int

__all__ = ["add_parsers", "cmd_sweep", "cmd_outliers", "cmd_report", "cmd_energy"]

EXIT_OK = 0




def _table(path):
    from ..library import Library

    return Library.open(path).table()


def _print_frame(df, fmt: str, out) -> None:
    if fmt == "json":
        out.write(df.to_json(orient="records", indent=2) + "\n")
    elif fmt == "csv":
        df.to_csv(out, index=False)
    else:
        out.write(df.to_string(index=False) + "\n")


def add_parsers(subparsers) -> None:
    """Adds the ``sweep``, ``outliers`` and ``report`` commands to an argparse sub-parser set."""
    from ..features import FEATURE_SETS

    p = subparsers.add_parser(
        "sweep", help="leave-one-out 1-NN error of all 114 feature sets (the paper's Tables 1-4) beside the paper's"
    )
    p.add_argument("--library", "-l", type=Path, required=True)
    p.add_argument("--output", "-O", choices=("table", "csv", "json"), default="table")
    p.add_argument("--figures", type=Path, metavar="DIR", help="also write ranking.png and log_lin.png into DIR")
    p.add_argument("--feature-sets", nargs="+", metavar="NAME", default=list(FEATURE_SETS),
                   help="sweep only these feature sets (default: all 114)")  # fmt: skip
    p.set_defaults(func=cmd_sweep)

    p = subparsers.add_parser(
        "outliers", help="the most unusual takes of a library (neighbour distance, energy, glitches)"
    )
    p.add_argument("--library", "-l", type=Path, required=True)
    p.add_argument("-n", type=_positive_int, default=10, help="how many to list (default 10)")
    p.add_argument("--feature-set", "-f", default="61-LOG-cons-nqua-norm")
    p.add_argument("-k", type=_positive_int, default=5, help="the neighbour of the distance score (default 5)")
    p.add_argument("--no-glitch", dest="glitch", action="store_false",
                   help="leave out the glitch criterion (frames whose pose jumps away and back)")  # fmt: skip
    p.add_argument("--output", "-O", choices=("table", "csv", "json"), default="table")
    p.set_defaults(func=cmd_outliers)

    p = subparsers.add_parser("report", help="an HTML + markdown report: sweep, confusion, PCA, 3-D map, outliers")
    p.add_argument("--library", "-l", type=Path, required=True)
    p.add_argument("-o", "--output", type=Path, required=True, metavar="DIR", help="folder for the report")
    p.add_argument("--feature-set", "-f", default="61-LOG-cons-nqua-norm")
    p.add_argument("--title", default=None, help="page title (default: from the library's file name)")
    p.add_argument("-n", type=_positive_int, default=10, help="outliers to list and mark (default 10)")
    p.set_defaults(func=cmd_report)

    p = subparsers.add_parser(
        "energy", help="energy against time of every channel of one file, its spikes and glitches"
    )
    p.add_argument("file", type=Path)
    p.add_argument("-o", "--output", type=Path, help="write the figure (PNG) here")
    p.add_argument("--threshold", type=float, default=10.0, help="robust z-score of a spike (default 10)")
    p.add_argument("--variant", choices=("euler", "quaternion"), default="euler")
    p.add_argument("--fps", type=float, help="frame rate (AMC files carry none: 120 is assumed)")
    p.add_argument("--skip-frames", type=int, default=0, help="frames to drop from the start")
    p.add_argument("--log", action="store_true", help="logarithmic energy axis")
    p.set_defaults(func=cmd_energy)


def cmd_sweep(args, out) -> int:
    from . import TABLE_CAPTIONS, sweep, sweep_figures

    table = _table(args.library)
    result = sweep(table, args.feature_sets)
    if args.output == "table":
        print(result.summary(), file=out)
        for name, df in result.tables().items():
            print(f"\n{name}, {TABLE_CAPTIONS[name]}", file=out)
            out.write(df.to_string(index=False, na_rep="-", float_format=lambda v: f"{v:.2f}") + "\n")
    elif args.output == "csv":
        result.frame().to_csv(out, index=False)
    else:
        data = {
            "n": result.n,
            "classes": result.classes,
            "seconds": result.seconds,
            "skipped": result.skipped,
            "results": json.loads(result.frame().to_json(orient="records")),
        }
        json.dump(data, out, indent=2)
        out.write("\n")
    if args.figures is not None:
        for path in sweep_figures(result, args.figures):
            print(f"wrote {path}", file=out if args.output == "table" else _stderr())
    return EXIT_OK


def _stderr():
    import sys

    return sys.stderr


def cmd_outliers(args, out) -> int:
    from . import outliers

    table = _table(args.library)
    top = outliers(table, args.n, feature_set=args.feature_set, k=args.k, glitch=args.glitch)
    if args.output == "table":
        print(f"{len(top)} most unusual of {len(table)} takes ({args.feature_set}, k = {args.k}; score: the largest "
              "of the robust z of the k-th neighbour distance, the robust z of log total energy"
              + (" and the glitch score" if args.glitch else "") + "):", file=out)  # fmt: skip
    cols = ["rank", "name", "label", "score", "reason", "kth_distance", "distance_z", "total_energy", "energy_z",
            "glitch_score", "glitch_frames", "distance_rank", "energy_rank", "glitch_rank"]  # fmt: skip
    if not args.glitch:
        cols = [c for c in cols if not c.startswith("glitch")]
    _print_frame(top[cols], args.output, out)
    return EXIT_OK


def cmd_report(args, out) -> int:
    from . import build_report

    table = _table(args.library)
    title = args.title or f"FMDistance analysis of {Path(args.library).name}"
    page = build_report(table, args.output, feature_set=args.feature_set, title=title, n_outliers=args.n)
    print(f"wrote {page} (and report.md, map3d.html, figures and CSV files beside it)", file=out)
    return EXIT_OK


def cmd_energy(args, out) -> int:
    from .. import profile
    from ..glitch import glitches_of
    from . import energy_curves, energy_spikes, label_spikes, plot_energy_curves, save_png, top_channels

    p = profile(args.file, fps=args.fps, skip_frames=args.skip_frames, curves=True)
    glitches = glitches_of(args.file, p)
    spikes = label_spikes(energy_spikes(p, args.threshold, variant=args.variant), glitches)
    name = Path(args.file).name
    events = glitches.events
    if len(events):
        print(f"{name}: {len(events)} glitch(es), {glitches.n_frames} frame(s) whose pose jumps away and back "
              f"(capture errors; glitch score {glitches.score:.2f}), by frame of the file:", file=out)  # fmt: skip
        cols = ["first", "last", "frames", "displacement", "angle", "joints"]
        out.write(events[cols].to_string(index=False, float_format=lambda v: f"{v:.3g}") + "\n")
    else:
        print(f"{name}: no glitches (no pose jumps away and back)", file=out)
    if len(spikes):
        n_glitch = int((spikes["kind"] == "glitch").sum())
        print(f"{name}: {len(spikes)} energy spike(s) (robust z > {args.threshold:g}): {len(spikes) - n_glitch} "
              f"burst(s) of motion, {n_glitch} from glitches; by frame of the file:", file=out)  # fmt: skip
        cols = [c for c in ("frame", "first", "last", "energy", "z", "kind", "channels") if c in spikes.columns]
        out.write(spikes[cols].to_string(index=False) + "\n")
    else:
        print(f"{name}: no energy spikes (robust z > {args.threshold:g})", file=out)
    if args.output:
        curves = energy_curves(p, args.variant)
        fig = plot_energy_curves(curves, highlight=top_channels(curves), spikes=spikes, glitches=events,
                                 title=f"{name}: energy of every channel", log=args.log)  # fmt: skip
        print(f"wrote {save_png(fig, args.output)}", file=out)
    return EXIT_OK
