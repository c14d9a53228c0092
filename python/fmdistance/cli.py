"""The ``fmdistance`` command line. Each command calls the Python API and prints;
no math lives here. Exit codes: 0 done, 1 bad input (a file, a value), 2 bad usage."""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import warnings
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from . import __version__
from ._argtypes import non_negative_int as _non_negative_int
from ._argtypes import positive_float as _positive_float
from ._argtypes import positive_int as _positive_int
from .errors import FMDistanceError
from .io import read
from .profile import EnergyProfile, profile

EXIT_OK, EXIT_INPUT, EXIT_USAGE = 0, 1, 2








def _reader_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--fps", type=_positive_float, help="frame rate (AMC files carry none: 120 is assumed)")
    p.add_argument("--asf", type=Path, help="skeleton of an AMC (default: SS.asf beside SS_TT.amc)")
    p.add_argument("--skip-frames", type=_non_negative_int, default=0, help="frames to drop from the start")


def profile_table(p: EnergyProfile, variant: str = "euler") -> list[dict]:
    """Rows (channel, energy, mean) of a profile, for printing or export."""
    e = p.energies(variant)
    return [
        {"channel": c.name, "kind": c.kind, "energy": float(e[i]), "mean": float(p.mean_pose[i])}
        for i, c in enumerate(p.channels)
    ]


def _summary(p: EnergyProfile) -> dict:
    return {
        "path": str(p.path) if p.path else None,
        "format": p.format,
        "frames": p.n_frames,
        "fps": p.fps,
        "fps_source": p.fps_source,
        "duration_s": p.duration,
        "channels": len(p.channels),
        "root_horizontal": p.root_horizontal,
        "root_vertical": p.root_vertical,
        "total_energy_euler": float(np.sum(p.euler)),
        "total_energy_quaternion": float(np.sum(p.quaternion)),
        "warnings": list(p.warnings),
    }


def _print_profile(p: EnergyProfile, variant: str, top: int | None, out) -> None:
    s = _summary(p)
    print(f"{s['path']}: {s['format']}, {s['frames']} frames at {s['fps']:g} fps ({s['fps_source']}), "
          f"{s['duration_s']:.2f} s, {s['channels']} channels", file=out)  # fmt: skip
    for w in s["warnings"]:
        print(f"  note: {w}", file=out)
    print(f"  root energy: horizontal {s['root_horizontal']:.4g}, vertical {s['root_vertical']:.4g}", file=out)
    rows = profile_table(p, variant)
    rows.sort(key=lambda r: -r["energy"])
    if top:
        rows = rows[:top]
    print(f"  {'channel':<22} {'energy (' + variant + ')':>18} {'log(E+1)':>9} {'mean':>10}", file=out)
    for r in rows:
        print(f"  {r['channel']:<22} {r['energy']:>18.6g} {np.log1p(r['energy']):>9.3f} {r['mean']:>10.4g}", file=out)


def cmd_profile(args, out) -> int:
    results = []
    for path in args.files:
        p = profile(path, fps=args.fps, asf=args.asf, skip_frames=args.skip_frames, up_axis=args.up_axis)
        results.append(p)
    if args.output == "json":
        data = [{**_summary(p), "energies": profile_table(p, args.variant)} for p in results]
        json.dump(data if len(data) > 1 else data[0], out, indent=2)
        out.write("\n")
    elif args.output == "csv":
        print("path,channel,kind,energy,mean", file=out)
        for p in results:
            for r in profile_table(p, args.variant):
                print(f"{p.path},{r['channel']},{r['kind']},{r['energy']!r},{r['mean']!r}", file=out)
    else:
        for p in results:
            _print_profile(p, args.variant, args.top, out)
    return EXIT_OK


def cmd_info(args, out) -> int:
    for path in args.files:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            m = read(path, fps=args.fps, asf=args.asf, skip_frames=args.skip_frames)
        sk = m.skeleton
        print(f"{m.path}: {m.format.upper()}, {m.n_frames} frames, {m.n_channels} channels, {len(sk.joints)} joints",
              file=out)  # fmt: skip
        raw = f", file says {m.frame_time_raw} s" if m.frame_time_raw else ""
        print(f"  frame rate: {m.fps:g} fps ({m.fps_source}{raw}), duration {m.duration:.3f} s", file=out)
        print(f"  units: angles {sk.angle_unit}, lengths {sk.length_unit}; skeleton signature {sk.signature}", file=out)
        for w in [*m.warnings, *(str(c.message) for c in caught)]:
            print(f"  note: {w}", file=out)
        print(f"  {'joint':<20} {'parent':<18} {'channels':<28} rotation order", file=out)
        for j in sk.joints:
            parent = sk.joints[j.parent].name if j.parent is not None else "-"
            chans = " ".join(sk.channels[c].name.split(".", 1)[1] for c in j.columns) or "-"
            print(f"  {j.name:<20} {parent:<18} {chans:<28} {j.rotation_order or '-'}", file=out)
    return EXIT_OK


def cmd_index(args, out) -> int:
    from .library import index_library

    report = index_library(
        args.dirs,
        args.output,
        jobs=args.jobs,
        labels=args.labels,
        label_pattern=args.label_pattern,
        label_from=args.label_from,
        fps=args.fps,
        fps_table=args.fps_table,
        skip_frames=args.skip_frames,
        up_axis=args.up_axis,
        retry_failed=args.retry_failed,
        rebuild=args.rebuild,
        progress=not args.no_progress and sys.stderr.isatty(),
    )
    print(report.summary(), file=out)
    return EXIT_OK


def _open_table(path):
    from .library import Library

    lib = Library.open(path)
    return lib, lib.table()


def _print_frame(df, fmt: str, out) -> None:
    if fmt == "json":
        out.write(df.to_json(orient="records", indent=2) + "\n")
    elif fmt == "csv":
        df.to_csv(out, index=False)
    else:
        out.write(df.to_string(index=False) + "\n")


def cmd_search(args, out) -> int:
    from .search import MotionSearch, resolve_query, restrict_for_query, select_skeleton

    _lib, table = _open_table(args.library)
    if args.skeleton:
        table = select_skeleton(table, args.skeleton)
    q = resolve_query(table, args.query, fps=args.fps, asf=args.asf, skip_frames=args.skip_frames)
    table, q, note = restrict_for_query(table, args.feature_set, q)
    if note and args.output == "table":
        print(f"note: {note}", file=out)
    search = MotionSearch(feature_set=args.feature_set, pca=args.pca).fit(table)
    res = search.query(q, k=args.k)
    cols = [c for c in ("rank", "name", "label", "distance", "format", "path") if c in res.columns]
    res = res[cols]
    if args.output == "table":
        what = table.meta["name"].iloc[q] if isinstance(q, int) else q.path
        print(f"{len(res)} nearest of {what} under {args.feature_set}"
              + (f" (PCA {args.pca})" if args.pca else "") + f", among {len(table)} entries:", file=out)  # fmt: skip
    _print_frame(res, args.output, out)
    return EXIT_OK


def cmd_evaluate(args, out) -> int:
    from .evaluation import leave_one_out
    from .search import select_skeleton

    _lib, table = _open_table(args.library)
    if args.skeleton:
        table = select_skeleton(table, args.skeleton)
    r = leave_one_out(table, args.feature_set, pca=args.pca)
    if args.output == "json":
        data = {
            "feature_set": r.feature_set, "pca": r.pca, "n": r.n, "errors": r.errors,
            "error_rate": r.error_rate, "accuracy": r.accuracy,
            "recall": {str(k): float(v) for k, v in r.recall.items()},
            "confusion": {str(k): {str(c): int(v) for c, v in row.items()} for k, row in r.confusion.iterrows()},
            "misclassified": r.predictions[r.predictions.label != r.predictions.predicted].to_dict("records"),
        }  # fmt: skip
        json.dump(data, out, indent=2, default=str)
        out.write("\n")
        return EXIT_OK
    print(r.summary(), file=out)
    print("\nPer-class recall:", file=out)
    for k, v in r.recall.items():
        n = int((r.predictions.label == k).sum())
        print(f"  {k:<24} {100 * v:6.1f}%  ({n} takes)", file=out)
    print("\nConfusion matrix (rows: true label, columns: predicted):", file=out)
    out.write(r.confusion.to_string() + "\n")
    wrong = r.predictions[r.predictions.label != r.predictions.predicted]
    if len(wrong):
        print("\nMisclassified:", file=out)
        out.write(wrong.to_string(index=False) + "\n")
    return EXIT_OK


def cmd_reproduce(args, out) -> int:
    from .analysis import reproduce

    print(f"Reproducing the FMDistance paper on {args.data} (trials: {args.trials}) ...", file=out)
    r = reproduce(
        args.data,
        args.output,
        trials=args.trials,
        mirror=args.mirror,
        download=not args.no_download,
        jobs=args.jobs,
        progress=not args.no_progress and sys.stderr.isatty(),
    )
    print(r.summary(), file=out)
    print("\n" + r.sweep.summary(), file=out)
    return EXIT_OK


def cmd_demo(args, out) -> int:
    """Generate a labelled library, index it, evaluate the paper's best feature set, search it."""
    import csv

    from .datasets import synthetic
    from .evaluation import leave_one_out
    from .library import Library, index_library
    from .search import MotionSearch

    folder = Path(args.out) if args.out else Path(tempfile.mkdtemp(prefix="fmdistance-demo-"))
    folder.mkdir(parents=True, exist_ok=True)
    n_classes = len(synthetic.CLASSES)
    print(f"1. Generating {args.per_class} takes of each of {n_classes} motions "
          f"({', '.join(synthetic.CLASSES)}) as ASF/AMC files in {folder / 'takes'}", file=out)  # fmt: skip
    takes = synthetic.write_demo_library(folder / "takes", per_class=args.per_class, formats=("amc",))
    labels = folder / "labels.csv"
    with open(labels, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["trial", "label"])
        w.writerows((p.stem, label) for p, label in takes)
    lib_path = folder / "library.fmd"
    print(f"2. Indexing them into {lib_path} (labels from {labels.name})", file=out)
    report = index_library([folder / "takes"], lib_path, labels=labels, fps=120, progress=False)
    print("   " + report.summary().replace("\n", "\n   "), file=out)
    table = Library.open(lib_path).table()
    print("3. Leave-one-out 1-NN classification (the paper's section 4.1):", file=out)
    results = {fs: leave_one_out(table, fs) for fs in ("61-LOG-cons-nqua-norm", "3-LOG-est-nqua-norm", "62-POS-norm")}
    for r in results.values():
        print(f"   {r.summary()}", file=out)
    best = results["61-LOG-cons-nqua-norm"]
    print("   Confusion matrix of 61-LOG-cons-nqua-norm (rows: true, columns: predicted):", file=out)
    out.write("   " + best.confusion.to_string().replace("\n", "\n   ") + "\n")
    query = synthetic.write_demo_take(folder / "query" / "99_01.amc", "run", seed=424242)
    print(f"4. Searching the library for a new take, {query} (a run):", file=out)
    res = MotionSearch(feature_set="61-LOG-cons-nqua-norm").fit(table).query(profile(query, fps=120), k=5)
    out.write("   " + res[["rank", "name", "label", "distance"]].to_string(index=False).replace("\n", "\n   ") + "\n")
    print(
        "\nEach take was reduced to one mean kinetic energy per channel (smoothed, differentiated,\n"
        "squared, averaged, log(x+1)), so takes of any length compare in a few microseconds; the\n"
        "same motions land next to each other. Try it on your own files:\n"
        f"  fmdistance index {folder / 'takes'} -o {lib_path} --labels {labels}\n"
        f"  fmdistance evaluate --library {lib_path} --feature-set 29-LOG-cons-qua-norm\n"
        f"  fmdistance search {query} --library {lib_path} -k 5",
        file=out,
    )
    return EXIT_OK


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="fmdistance", description="Fast similarity of motion-capture takes (FMDistance)."
    )
    parser.add_argument("--version", action="version", version=f"fmdistance {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("profile", help="print the energy profile of motion files")
    p.add_argument("files", nargs="+", type=Path)
    _reader_args(p)
    p.add_argument("--variant", choices=("euler", "quaternion"), default="euler")
    p.add_argument("--up-axis", choices=("x", "y", "z"), default="y")
    p.add_argument("--top", type=_non_negative_int, help="show only the N most energetic channels")
    p.add_argument("--output", "-O", choices=("table", "csv", "json"), default="table")
    p.set_defaults(func=cmd_profile)

    p = sub.add_parser("info", help="what the reader understood of a file")
    p.add_argument("files", nargs="+", type=Path)
    _reader_args(p)
    p.set_defaults(func=cmd_info)

    p = sub.add_parser("index", help="index folders of .amc/.bvh files into a library file")
    p.add_argument("dirs", nargs="+", type=Path, help="folders (walked recursively) or files")
    p.add_argument("-o", "--output", type=Path, required=True, help="the library file, e.g. library.fmd")
    p.add_argument("--jobs", "-j", type=_non_negative_int, help="files read at once (default: all cores)")
    p.add_argument("--labels", type=Path, help="CSV of labels (columns such as trial,label)")
    p.add_argument("--label-pattern", help="regex with a group named 'label', on the path below its folder")
    p.add_argument("--label-from", choices=("folder",), help="label each file by its folder name")
    p.add_argument("--fps", type=_positive_float, help="frame rate for AMC files the table does not list")
    p.add_argument("--fps-table", type=Path, help="CSV with trial and fps columns (e.g. CMU's index.csv)")
    p.add_argument("--skip-frames", type=_non_negative_int, default=0, help="frames to drop from each file's start")
    p.add_argument("--up-axis", choices=("x", "y", "z"), default="y")
    p.add_argument("--retry-failed", action="store_true", help="read again files that failed before")
    p.add_argument("--rebuild", action="store_true", help="read every file again")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_index)

    p = sub.add_parser("search", help="the nearest motions of a file or library entry")
    p.add_argument("query", help="a motion file, or the name of a library entry (e.g. 02_01)")
    p.add_argument("--library", "-l", type=Path, required=True)
    p.add_argument("-k", type=_positive_int, default=10, help="how many neighbours (default 10)")
    p.add_argument("--feature-set", "-f", default="61-LOG-cons-nqua-norm")
    p.add_argument("--pca", type=_positive_int, help="keep this many principal components")
    p.add_argument("--skeleton", help="only the entries of this skeleton signature (a prefix is enough)")
    _reader_args(p)
    p.add_argument("--output", "-O", choices=("table", "csv", "json"), default="table")
    p.set_defaults(func=cmd_search)

    p = sub.add_parser("evaluate", help="leave-one-out 1-NN accuracy of a feature set on a labelled library")
    p.add_argument("--library", "-l", type=Path, required=True)
    p.add_argument("--feature-set", "-f", default="61-LOG-cons-nqua-norm")
    p.add_argument("--pca", type=_positive_int, help="keep this many principal components")
    p.add_argument("--skeleton", help="only the entries of this skeleton signature (a prefix is enough)")
    p.add_argument("--output", "-O", choices=("table", "json"), default="table")
    p.set_defaults(func=cmd_evaluate)

    from .analysis._cli import add_parsers as add_analysis_parsers
    from .datasets._cli import add_datasets_parser

    add_analysis_parsers(sub)
    add_datasets_parser(sub)

    # fmdistance serve: the web app (fmdistance.web; fastapi and uvicorn load only when it runs)
    from .web._cli import add_serve_parser

    add_serve_parser(sub)

    p = sub.add_parser("reproduce", help="the paper in one command: download CMU trials, index, sweep, report")
    p.add_argument("--data", type=Path, required=True, help="folder for the CMU files (SS/SS.asf, SS/SS_TT.amc)")
    p.add_argument("-o", "--output", type=Path, help="report folder (default: DATA/report)")
    p.add_argument("--trials", default="paper226", help="paper226 (default), a subject or trial ids")
    p.add_argument("--mirror", help="base URL of a server with CMU's layout (default: mocap.cs.cmu.edu)")
    p.add_argument("--no-download", action="store_true", help="use only the files already in DATA")
    p.add_argument("--jobs", "-j", type=_positive_int, help="files read at once (default: all cores)")
    p.add_argument("--no-progress", action="store_true")
    p.set_defaults(func=cmd_reproduce)

    p = sub.add_parser("demo", help="generate a labelled library, index, evaluate and search it")
    p.add_argument("--out", type=Path, help="folder for the generated files (default: a new temporary folder)")
    p.add_argument("--per-class", type=_positive_int, default=8, help="takes per motion class (default 8)")
    p.set_defaults(func=cmd_demo)
    return parser


def main(argv: Sequence[str] | None = None, *, out=None) -> int:
    out = out or sys.stdout
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args, out)
    except FMDistanceError as e:
        print(f"fmdistance: error: {e}", file=sys.stderr)
        return EXIT_INPUT
    except KeyboardInterrupt:
        print("fmdistance: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
