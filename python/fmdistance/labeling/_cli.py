"""``fmdistance label``: suggested labels for the unlabelled takes of a library, with a calibrated confidence.

``fmdistance.cli.build_parser`` registers it with one line (``add_parsers(sub)``). Nothing here computes.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from .._argtypes import add_format_arg, add_output_arg, positive_int
from .._output import json_records, print_frame
from .._selection import FEATURE_SET_DEFAULT_HELP, add_library_arg, add_skeleton_arg, choose
from ._classifier import DEFAULT_THRESHOLD
from ._figure import save_reliability_png
from ._labels_file import apply_labels
from ._suggest import next_to_label, suggest_labels

__all__ = ["add_parsers", "cmd_label"]


def _fraction(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a confidence between 0 and 1, got {text!r}") from None
    if not 0 <= v <= 1:
        raise argparse.ArgumentTypeError(f"expected a confidence between 0 and 1, got {text!r}")
    return v


def add_parsers(sub) -> None:
    """Adds ``label`` to an argparse sub-parser set."""
    p = sub.add_parser("label", help="suggest labels for the unlabelled takes, with a calibrated confidence")
    add_library_arg(p, positional=True)
    p.add_argument("--labels", type=Path, metavar="CSV",
                   help="labels CSV (a key column such as trial, and a label); default: the labels stored in the "
                   "library")  # fmt: skip
    p.add_argument("--key-column", help="the column of --labels naming the take (default: trial, name, file, path "
                   "or the first column)")  # fmt: skip
    p.add_argument("--label-column", help="the column of --labels with the label (default: label, else the second)")
    p.add_argument("--group-column", metavar="G",
                   help="calibrate by cross-validation keeping these groups whole (actor, session, style: a column "
                   "of --labels or of the library), so the confidence is what a new group would get")  # fmt: skip
    p.add_argument("--threshold", type=_fraction, default=DEFAULT_THRESHOLD,
                   help=f"confidence a suggestion needs; below it the take is suggested as unknown "
                   f"(default {DEFAULT_THRESHOLD:g})")  # fmt: skip
    p.add_argument("--feature-set", "-f", help="feature set the takes are compared in" + FEATURE_SET_DEFAULT_HELP)
    add_skeleton_arg(p)
    p.add_argument("--metric", choices=("euclidean", "lda"), default="euclidean",
                   help="lda: the learned metric, refitted in every calibration fold (default euclidean)")  # fmt: skip
    p.add_argument("-k", "--neighbors", type=positive_int, default=5, help="nearest labelled takes that vote (5)")
    p.add_argument("--support", type=positive_int, default=3, metavar="N",
                   help="supporting labelled takes named per suggestion (3)")  # fmt: skip
    p.add_argument("--folds", type=positive_int, default=5, help="calibration folds (5)")
    p.add_argument("--next", type=positive_int, metavar="N", dest="next_n",
                   help="list the N unlabelled takes whose labels would help most, in the order to label "
                   "them")  # fmt: skip
    add_output_arg(p, dest="out", metavar="CSV", old_format=True, help="write every suggestion to this CSV")
    p.add_argument("--out", type=Path, help=argparse.SUPPRESS)  # its old spelling
    p.add_argument("--reliability", type=Path, metavar="PNG", help="write the reliability diagram as a PNG")
    p.add_argument("--show", type=positive_int, default=20, metavar="N",
                   help="suggestions printed in the table output (default 20; -o or -O csv for all)")  # fmt: skip
    add_format_arg(p, legacy_output=False)
    p.set_defaults(func=cmd_label)


def cmd_label(args, out) -> int:
    from .._outpath import output_file  # lazy: 1 more module at import
    from ..io.writers import atomic_write  # lazy: 1 more module at import
    from ..library import Library  # lazy: loads pyarrow

    if args.out is not None:
        output_file(args.out, "suggestions file", "suggestions.csv")
    if args.reliability is not None:
        output_file(args.reliability, "reliability diagram", "reliability.png")
    table, feature_set, notes = choose(Library.open(args.library).table(), args)
    if args.labels is not None:
        table = apply_labels(table, args.labels, key_column=args.key_column, label_column=args.label_column)
    res = suggest_labels(table, feature_set=feature_set, metric=args.metric, group_column=args.group_column,
                         threshold=args.threshold, n_neighbors=args.neighbors, n_support=args.support,
                         cv=args.folds)  # fmt: skip
    info = out if args.format == "table" else sys.stderr
    for n in notes:
        print(f"note: {n}", file=info)
    lda = " + LDA" if args.metric == "lda" else ""
    print(f"{len(res.suggestions)} unlabelled of {len(table)} takes; {feature_set}{lda}, k = {args.neighbors}; "
          f"threshold {args.threshold:g}", file=info)  # fmt: skip
    print(res.summary(), file=info)
    if args.out is not None:
        with atomic_write(args.out, newline="") as f:
            res.suggestions.to_csv(f, index=False, lineterminator="\n")
        print(f"wrote {args.out} ({len(res.suggestions)} suggestions)", file=info)
    if args.reliability is not None:
        clf = res.classifier
        save_reliability_png(clf.oof_confidence_, clf.oof_right_, args.reliability)
        print(f"wrote {args.reliability}", file=info)
    if args.next_n is not None:
        df = next_to_label(res, table.subset(range(len(table))), args.next_n)
        if args.format == "table":
            print(f"\nlabel these next ({len(df)}; uncertainty + distance from every labelled take):", file=out)
    else:
        df = res.suggestions
        if args.format == "table":
            print(f"\nsuggestions, most confident first ({min(args.show, len(df))} of {len(df)}):", file=out)
            df = df.head(args.show)
    if args.format == "json":
        print(json.dumps({"ece": res.ece, "threshold": res.threshold, "protocol": res.protocol,
                          "coverage": json_records(res.coverage()), "rows": json_records(df)}, indent=1),
              file=out)  # fmt: skip
    else:
        print_frame(df, args.format, out)
    return 0
