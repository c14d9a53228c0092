"""Command-line glue for the analyses: ``sweep``, ``outliers`` and ``report``.

``fmdistance.cli.build_parser`` registers them with::

    from .analysis._cli import add_parsers as add_analysis_parsers
    add_analysis_parsers(sub)

Each ``cmd_*`` takes the parsed arguments and an output stream, calls the analysis API, prints and
returns an exit code; :class:`~fmdistance.FMDistanceError` is left to ``fmdistance.cli.main`` to map.
Nothing here computes.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from .. import profile
from .._argtypes import EXIT_INPUT, add_format_arg, add_output_arg, add_rig_args, as_flags, rig_options
from .._argtypes import FEATURE_SET_HELP as FEATURE_SET_HELP  # the families, filled in by the help
from .._argtypes import jobs_arg as _jobs_arg
from .._argtypes import non_negative_int as _non_negative_int
from .._argtypes import positive_float as _positive_float
from .._argtypes import positive_int as _positive_int
from .._outpath import output_file, output_folder
from .._output import json_records, print_frame, short_path
from .._progress import StageProgress
from .._selection import FEATURE_SET_DEFAULT_HELP, add_skeleton_arg, choose
from ..analysis import demo, reproduce
from ..analysis._reproduce import default_outputs, locate_cmu_data
from ..features import FEATURE_SETS, PLUS_SETS, select_entries
from ..glitch import glitches_of
from . import (
    TABLE_CAPTIONS,
    build_report,
    channel_peaks,
    energy_curves,
    energy_spikes,
    label_spikes,
    outliers,
    plot_energy_curves,
    save_png,
    sweep,
    sweep_figures,
    top_channels,
)
from ._paper import paper_caveat

__all__ = ["add_parsers", "cmd_sweep", "cmd_outliers", "cmd_report", "cmd_energy"]

EXIT_OK = 0
LIBRARY_HELP = "library file made by fmdistance index"


def _notes(notes, fmt: str, out) -> None:
    import sys  # lazy: 0 more modules at import

    for n in notes:
        print(f"note: {as_flags(n)}", file=out if fmt == "table" else sys.stderr)


def _say(args):
    """The rich display of what is being computed (on a terminal, unless --no-progress)."""
    import sys  # lazy: 0 more modules at import

    return StageProgress(enabled=not getattr(args, "no_progress", False) and sys.stderr.isatty())


def _unlabelled_note(table, what: str, out, feature_set: str | None = None, body_map=None) -> None:
    """How many unlabelled entries ``what`` leaves out, counted among the entries the feature set
    compares (``evaluate`` counts the same way)."""
    from ..table import UNLABELLED  # lazy: loads pyarrow

    if feature_set is not None:
        table = select_entries(table, feature_set, body_map=body_map)[0]
    n = len(table) - table.n_labelled
    if n:
        print(f"note: {n} of {len(table)} entries are {UNLABELLED} and left out of {what}", file=out)


def _selected(args, out):
    """The library's table after ``--skeleton``, the feature set (``-f`` or the default), the rig options;
    prints what the default chose."""
    from ..library import Library  # lazy: loads pyarrow

    lib = Library.open(args.library)
    body_map, unmapped = rig_options(args, lib.settings)
    table, feature_set, notes = choose(lib.table(), args, body_map=body_map)
    fmt = getattr(args, "format", "table")  # report has no --format: its -o/--output is its folder
    _notes(notes, fmt, out)
    return table, feature_set, body_map, unmapped


def _deduped(args, table, body_map, fmt: str, out):
    """With ``--dedupe``: the table with each entry's group of copies (``fmdistance duplicates``) and the
    column's name, else (table, None); prints how many copies are left out."""
    if not getattr(args, "dedupe", False):
        return table, None
    from ..duplicates import find_duplicates, with_copy_groups  # lazy: 6 more modules at import

    found = find_duplicates(args.library, body_map=body_map)
    n_groups = found.groups["group"].nunique() if len(found.groups) else 0
    _notes([f"--dedupe: {found.n_copies} copies in {n_groups} groups left out of their takes' neighbours "
            "(fmdistance duplicates)"], fmt, out)  # fmt: skip
    return with_copy_groups(table, found), "copy_group"


def add_parsers(subparsers) -> None:
    """Adds the ``sweep``, ``outliers``, ``report`` and ``energy`` commands to an argparse sub-parser set."""
    p = subparsers.add_parser(
        "sweep", help="leave-one-out 1-NN error of all 114 feature sets (the paper's Tables 1-4) beside the paper's, "
        "and of the plus sets (not in the paper)"
    )
    p.add_argument("--library", "-l", type=Path, required=True, help=LIBRARY_HELP)
    add_format_arg(p)
    p.add_argument("--figures", type=Path, metavar="DIR", help="also write ranking.png and log_lin.png into DIR")
    p.add_argument("--feature-sets", nargs="+", metavar="NAME", default=[*FEATURE_SETS, *PLUS_SETS],
                   help="sweep only these feature sets (default: the paper's 114 and the 16 plus sets)")  # fmt: skip
    p.add_argument("--exclude-same", metavar="COLUMN", help="neighbours only from entries whose COLUMN (a label-CSV "
                   "column such as style or subject) differs")  # fmt: skip
    p.add_argument("--dedupe", action="store_true", help="leave each query's copies (fmdistance duplicates: "
                   "exact, format, rate, rig, trim, mirror, near) out of its neighbours")  # fmt: skip
    p.add_argument("--no-progress", action="store_true", help="no progress display")
    add_skeleton_arg(p)
    add_rig_args(p)
    p.set_defaults(func=cmd_sweep)

    p = subparsers.add_parser(
        "outliers", help="the most unusual takes of a library (neighbour distance, energy, glitches)"
    )
    p.add_argument("--library", "-l", type=Path, required=True, help=LIBRARY_HELP)
    p.add_argument("-n", type=_positive_int, default=10, help="how many to list")
    p.add_argument("--feature-set", "-f", help=FEATURE_SET_HELP + FEATURE_SET_DEFAULT_HELP)
    p.add_argument("-k", type=_positive_int, default=5, help="the neighbour of the distance score (1 = nearest)")
    p.add_argument("--no-glitch", dest="glitch", action="store_false",
                   help="leave out the glitch criterion (frames whose pose jumps away and back; by default "
                   "it is on: the glitch score is one of the three criteria)")  # fmt: skip
    add_format_arg(p)
    add_skeleton_arg(p)
    add_rig_args(p)
    p.set_defaults(func=cmd_outliers)

    p = subparsers.add_parser("report", help="an HTML + markdown report: sweep, confusion, PCA, 3-D map, outliers")
    p.add_argument("--library", "-l", type=Path, required=True, help=LIBRARY_HELP)
    p.add_argument("-o", "--output", type=Path, required=True, metavar="DIR", help="folder for the report")
    p.add_argument("--feature-set", "-f", help=FEATURE_SET_HELP + FEATURE_SET_DEFAULT_HELP)
    p.add_argument("--title", default=None, help="page title (default: from the library's file name)")
    p.add_argument("-n", type=_positive_int, default=10, help="outliers to list and mark")
    p.add_argument("--exclude-same", metavar="COLUMN", help="the sweep's neighbours only from entries whose COLUMN "
                   "differs (the report says which protocol produced each number)")  # fmt: skip
    p.add_argument("--dedupe", action="store_true", help="leave each query's copies (fmdistance duplicates: "
                   "exact, format, rate, rig, trim, mirror, near) out of its neighbours")  # fmt: skip
    p.add_argument("--plotly-js", choices=("dir", "inline", "cdn"), default="dir",
                   help="where map3d.html gets plotly.js: dir = one shared plotly.min.js beside it (offline), "
                   "inline = inside the page (4.5 MB more), cdn = plotly's CDN (needs the network)")  # fmt: skip
    p.add_argument("--no-progress", action="store_true", help="no progress display")
    add_skeleton_arg(p)
    add_rig_args(p)
    p.set_defaults(func=cmd_report)

    p = subparsers.add_parser(
        "energy", help="energy against time of every channel of one file, its spikes and glitches"
    )
    p.add_argument("file", type=Path, help="a .bvh or .amc file")
    p.add_argument("-o", "--output", type=Path, help="write the figure (PNG) here")
    p.add_argument("--threshold", type=_positive_float, default=10.0, help="robust z-score of a spike")
    p.add_argument("--peaks", type=_non_negative_int, default=5, help="tallest single-channel peaks to shade")
    p.add_argument("--variant", choices=("euler", "quaternion"), default="euler", help="which energies")
    p.add_argument("--fps", type=_positive_float, help="frame rate (AMC files carry none: 120 is assumed)")
    p.add_argument("--skip-frames", type=_non_negative_int, default=None,
                   help="frames to drop from the start (default: leading bind-pose frames, found on the take)")
    p.add_argument("--keep-leading-frames", action="store_true",
                   help="keep every frame: no bind-pose detection (--skip-frames N still wins)")  # fmt: skip
    p.add_argument("--log", action="store_true", help="logarithmic energy axis")
    p.set_defaults(func=cmd_energy)


def cmd_sweep(args, out) -> int:
    from ..library import Library  # lazy: loads pyarrow

    lib = Library.open(args.library)
    body_map, unmapped = rig_options(args, lib.settings)
    table = lib.table()
    if args.skeleton:
        from ..search import select_skeleton  # lazy: loads pyarrow

        table = select_skeleton(table, args.skeleton)
    if args.format == "table":
        _unlabelled_note(table, "the sweep", out)
        if table.meta["skeleton"].nunique() > 1:
            print(f"note: the library holds {table.meta['skeleton'].nunique()} rigs (skeleton signatures): per-channel "
                  "sets (59, 61, 62) compare one rig, so they are skipped; --skeleton SIG sweeps one rig",
                  file=out)  # fmt: skip
    table, copies = _deduped(args, table, body_map, args.format, out)
    with _say(args) as say:
        result = sweep(table, args.feature_sets, body_map=body_map, unmapped=unmapped,
                       progress=lambda d, t, _n: say("leave-one-out 1-NN of every feature set", d, t),
                       exclude_same=args.exclude_same, copies=copies)  # fmt: skip
    caveat = paper_caveat(result.n, len(result.classes))
    if args.format == "table":
        print(result.summary(), file=out)
        if caveat:
            print(f"note: the paper % and diff columns are {caveat}", file=out)
        for name, df in result.tables().items():
            print(f"\n{name}, {TABLE_CAPTIONS[name]}", file=out)
            out.write(df.to_string(index=False, na_rep="-", float_format=lambda v: f"{v:.2f}") + "\n")
        beyond = result.beyond_paper()
        if len(beyond):
            best = beyond.attrs.get("best_paper")
            vs = f"; vs best paper: minus {best[0]} ({best[1]:.2f}%)" if best else ""
            print(f"\nBeyond the paper: the plus sets (not in the paper{vs})", file=out)
            out.write(beyond.to_string(index=False, na_rep="-", float_format=lambda v: f"{v:.2f}") + "\n")
    elif args.format == "csv":
        _notes(result.notes, "csv", out)
        result.frame().to_csv(out, index=False)
    else:
        data = {
            "n": result.n,
            "classes": result.classes,
            "seconds": result.seconds,
            "skipped": result.skipped,
            "notes": list(result.notes),
            "protocol": result.protocol,
            "paper_caveat": caveat,
            "results": json_records(result.frame()),
        }
        json.dump(data, out, indent=2)
        out.write("\n")
    if args.figures is not None:
        for path in sweep_figures(result, args.figures):
            print(f"wrote {path}", file=out if args.format == "table" else _stderr())
    return EXIT_OK


def _stderr():
    import sys  # lazy: 0 more modules at import

    return sys.stderr


def cmd_outliers(args, out) -> int:
    table, feature_set, body_map, unmapped = _selected(args, out)
    top = outliers(table, args.n, feature_set=feature_set, k=args.k, glitch=args.glitch, body_map=body_map,
                   unmapped=unmapped)  # fmt: skip
    _notes(top.attrs.get("notes", []), args.format, out)
    n_scored = int(top.attrs.get("n_scored", len(table)))
    if args.format == "table":
        print(f"{len(top)} most unusual of {n_scored} takes ({feature_set}, k = {args.k}; score: the largest "
              "of the robust z of the k-th neighbour distance, the robust z of log total energy"
              + (" and the glitch score" if args.glitch else "") + "):", file=out)  # fmt: skip
    cols = ["rank", "name", "path", "label", "score", "reason", "kth_distance", "distance_z", "log_energy", "energy_z",
            "glitch_score", "glitch_frames", "distance_rank", "energy_rank", "glitch_rank"]  # fmt: skip
    if not args.glitch:
        cols = [c for c in cols if not c.startswith("glitch")]
    print_frame(top[[c for c in cols if c in top.columns]], args.format, out)
    return EXIT_OK


def cmd_report(args, out) -> int:
    output_folder(args.output, "report folder")  # before anything is read or locked
    table, feature_set, body_map, unmapped = _selected(args, out)
    title = args.title or f"FMDistance analysis of {Path(args.library).name}"
    _unlabelled_note(table, "the classification sections", out, feature_set, body_map)
    table, copies = _deduped(args, table, body_map, "table", out)
    with _say(args) as say:
        page = build_report(table, args.output, feature_set=feature_set, title=title, n_outliers=args.n,
                            body_map=body_map, unmapped=unmapped, progress=say,
                            exclude_same=args.exclude_same, copies=copies, plotly_js=args.plotly_js)  # fmt: skip
    js = ", plotly.min.js" if args.plotly_js == "dir" else ""
    print(f"wrote {page} (and report.md, map3d.html{js}, figures and CSV files beside it)", file=out)
    return EXIT_OK


def cmd_energy(args, out) -> int:
    if args.output:
        output_file(args.output, "figure", "energy.png")  # before the work, not after it
    # per-frame energies with the paper's 5-frame filter (Figure 8): its spike rule reads the filter's edges
    p = profile(args.file, fps=args.fps, skip_frames=args.skip_frames, curves=True,
                keep_leading_frames=args.keep_leading_frames, time_base="paper")  # fmt: skip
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
    curves = energy_curves(p, args.variant)
    peaks = channel_peaks(curves, args.peaks)
    if len(peaks):
        print(f"{name}: the {len(peaks)} tallest single-channel peaks:", file=out)
        out.write(peaks.to_string(index=False, float_format=lambda v: f"{v:.4g}") + "\n")
    if args.output:
        fig = plot_energy_curves(curves, highlight=top_channels(curves), spikes=spikes, peaks=peaks, glitches=events,
                                 title=f"{name}: energy of every channel", log=args.log)  # fmt: skip
        print(f"wrote {save_png(fig, args.output)}", file=out)
    return EXIT_OK


def cmd_reproduce(args, out) -> int:
    data = locate_cmu_data(args.data)
    if data != args.data:
        print(f"CMU subject folders found in {data} (below {args.data}): using them", file=out)
    report_dir, library = default_outputs(args.trials)
    report_dir, library = args.output or report_dir, args.library or library
    print(f"Reproducing the FMDistance paper on {data} (trials: {args.trials}); the report goes to "
          f"{short_path(report_dir)}, the library to {short_path(library)} ...", file=out)  # fmt: skip
    r = reproduce(
        data,
        report_dir,
        trials=args.trials,
        mirror=args.mirror,
        download=not args.no_download,
        library=library,
        jobs=args.jobs,
        progress=not args.no_progress and sys.stderr.isatty(),
    )
    print(r.summary(), file=out)
    print("\n" + r.sweep.summary(), file=out)
    if not r.complete:
        print(f"warning: {len(r.missing)} of the {r.requested} requested trials are missing or unreadable "
              f"(listed in {short_path(r.missing_csv)}); the numbers above are not the paper's experiment",
              file=out)  # fmt: skip
        if args.strict:
            print("fmdistance: error: --strict: not every requested trial was used", file=sys.stderr)
            return EXIT_INPUT
    return EXIT_OK


def cmd_demo(args, out) -> int:
    """Generate a labelled library, index it, evaluate the paper's best feature set, search it."""
    from ..datasets.synthetic import CLASSES  # lazy: loads email, http

    if args.out is not None:
        from .._outpath import output_folder  # lazy: 0 more modules at import

        output_folder(args.out, "demo folder")
    where = args.out or "a new temporary folder"
    print(f"Generating {args.per_class} takes of each of {len(CLASSES)} motions in {where}; indexing, evaluating "
          "and searching them ...", file=out)  # fmt: skip
    print(demo(args.out, per_class=args.per_class).report(), file=out)
    return EXIT_OK


def add_paper_parsers(sub) -> None:
    """Adds ``reproduce`` and ``demo`` to an argparse sub-parser set."""
    p = sub.add_parser("reproduce", help="the paper in one command: download CMU trials, index, sweep, report")
    p.add_argument("--data", type=Path, required=True,
                   help="folder of the CMU files (SS/SS.asf, SS/SS_TT.amc), or one holding it up to 3 levels down "
                   "(e.g. cmu/ of cmu/asfamc/SS/...)")  # fmt: skip
    p.add_argument("-o", "--output", type=Path, help="report folder (default: ./report, in the working directory)")
    p.add_argument("--trials", default="paper226", help="paper226 (the paper's 226 trials), a subject or trial ids")
    p.add_argument("--mirror", help="base URL of a server with CMU's layout (default: mocap.cs.cmu.edu)")
    p.add_argument("--no-download", action="store_true", help="use only the files already in DATA")
    p.add_argument("--library", "-l", type=Path, help="the library file (default: ./paper226.fmd)")
    p.add_argument("--strict", action="store_true", help="exit 1 when any requested trial is missing or unreadable")
    _jobs_arg(p)
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    p.set_defaults(func=cmd_reproduce)

    p = sub.add_parser("demo", help="generate a labelled library, index, evaluate and search it")
    add_output_arg(p, dest="out", metavar="DIR",
                   help="folder for the generated files (default: a new temporary folder)")  # fmt: skip
    p.add_argument("--out", type=Path, help=argparse.SUPPRESS)  # its old spelling
    p.add_argument("--per-class", type=_positive_int, default=8, help="takes per motion class")
    p.set_defaults(func=cmd_demo)
