"""``fmdistance evaluate``: leave-one-out 1-NN accuracy of a feature set (registered by :mod:`fmdistance.cli`)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from .._argtypes import EXIT_OK, FEATURE_SET_HELP, add_format_arg, add_rig_args, rig_options
from .._argtypes import positive_int as _positive_int
from .._argtypes import print_notes as _print_notes
from .._argtypes import rerank_arg as _rerank_arg
from .._output import json_records
from .._selection import FEATURE_SET_DEFAULT_HELP, SKELETON_HELP, choose
from ..evaluation import leave_one_out, query_ms
from ..evaluation._dtw import dtw_leave_one_out, parse_rerank, rerank_leave_one_out
from ..table import UNLABELLED, has_label

__all__ = ["add_parsers", "cmd_evaluate"]


def _open_table(path):
    from ..library import Library  # lazy: loads pyarrow

    lib = Library.open(path)
    return lib, lib.table()


def _unlabelled_note(table, what: str, out) -> int:
    """Says how many unlabelled entries ``what`` leaves out; returns that number."""
    n = len(table) - table.n_labelled
    if n:
        print(f"note: {n} of {len(table)} entries are {UNLABELLED} and left out of {what}", file=out)
    return n


def _grouped_lines(table, r, column: str) -> tuple[str, dict]:
    """With ``--exclude-same``: the plain leave-one-out accuracy of the same set, and the accuracy on the queries
    whose label another ``column`` group also has (the others cannot be right)."""


    meta = table.meta[has_label(table.meta["label"])]
    groups = dict(zip(meta["name"].astype(str), meta[column].astype(str), strict=False))
    by_label: dict[str, set] = {}
    for name, label in zip(meta["name"].astype(str), meta["label"].astype(str), strict=False):
        by_label.setdefault(label, set()).add(groups[name])
    pred = r.predictions
    able = np.array([len(by_label.get(str(lab), set()) - {groups.get(str(n))}) > 0
                     for n, lab in zip(pred["name"], pred["label"], strict=True)], dtype=bool)  # fmt: skip
    acc = float((pred["label"] == pred["predicted"])[able].mean()) if able.any() else float("nan")
    return (
        f"on the {int(able.sum())} of {len(pred)} queries whose label another {column} also has: accuracy "
        f"{100 * acc:.2f}%", {"answerable": int(able.sum()), "answerable_accuracy": acc},
    )


def cmd_evaluate(args, out) -> int:
    from ..features import select_entries  # lazy: 13 more modules at import

    lib, table = _open_table(args.library)
    body_map, unmapped = rig_options(args, lib.settings)
    table, feature_set, chosen = choose(table, args, body_map=body_map)
    args.feature_set = feature_set
    _print_notes(chosen, args.format, out)
    compared = select_entries(table, feature_set, body_map=body_map)[0]  # what the note counts, as report does
    left_out = len(compared) - compared.n_labelled
    copies = None
    if getattr(args, "dedupe", False):  # fmdistance duplicates' groups: a query's copies are no neighbours
        from ..duplicates import find_duplicates, with_copy_groups  # lazy: 6 more modules at import

        found = find_duplicates(lib, body_map=body_map)
        table, copies = with_copy_groups(table, found), "copy_group"
        n_groups = found.groups["group"].nunique() if len(found.groups) else 0
        _print_notes([f"--dedupe: {found.n_copies} copies in {n_groups} groups left out of their takes' neighbours "
                      "(fmdistance duplicates)"], args.format, out)  # fmt: skip
    r = leave_one_out(
        table, args.feature_set, pca=args.pca, body_map=body_map, unmapped=unmapped,
        exclude_same=args.exclude_same, groups=args.group_by, metric=args.metric, folds=args.folds, copies=copies,
    )  # fmt: skip
    baseline, ms = None, None
    if args.baseline:
        ms = query_ms(table, args.feature_set, metric=args.metric, body_map=body_map, unmapped=unmapped)
        baseline = dtw_leave_one_out(table, exclude_same=args.exclude_same, groups=args.group_by, copies=copies)
    grouped, grouped_data, plain = None, {}, None
    if args.exclude_same:  # leave-one-group-out beside plain leave-one-out, so siblings are not taken for skill
        grouped, grouped_data = _grouped_lines(table, r, args.exclude_same)
        plain = leave_one_out(table, args.feature_set, pca=args.pca, body_map=body_map, unmapped=unmapped,
                              metric=args.metric, folds=args.folds, copies=copies)  # fmt: skip
        grouped_data["plain_loo_accuracy"] = plain.accuracy
    reranked = None
    if getattr(args, "rerank", None):
        reranked = rerank_leave_one_out(
            table, args.feature_set, shortlist=parse_rerank(args.rerank), exclude_same=args.exclude_same,
            groups=args.group_by, body_map=body_map, unmapped=unmapped, copies=copies,
        )  # fmt: skip
    if args.format == "json":
        wrong = r.predictions[r.predictions.label != r.predictions.predicted]
        data = {
            "feature_set": r.feature_set, "pca": r.pca, "n": r.n, "unlabelled_left_out": left_out,
            "errors": r.errors, "error_rate": r.error_rate, "accuracy": r.accuracy,
            "recall": {str(k): float(v) for k, v in r.recall.items()},
            "confusion": {str(k): {str(c): int(v) for c, v in row.items()} for k, row in r.confusion.iterrows()},
            "misclassified": json_records(wrong),
            "misclassified_pairs": [{"label": str(a), "predicted": str(b), "count": int(n)}
                                    for (a, b), n in _pairs(wrong).items()],  # fmt: skip
            "notes": list(r.notes),
            "protocol": r.protocol, "metric": r.metric,
        }  # fmt: skip
        if baseline is not None:
            data["ms_per_query"] = ms
            data["baseline"] = baseline.as_dict()
        if reranked is not None:
            data["rerank"] = reranked.as_dict()
        data.update(grouped_data)
        json.dump(data, out, indent=2, default=str)
        out.write("\n")
        return EXIT_OK
    _unlabelled_note(compared, "the evaluation", out)
    print(r.summary(), file=out)
    if grouped is not None:
        print(f"  {grouped}; plain leave-one-out (siblings allowed): accuracy {100 * plain.accuracy:.2f}%", file=out)
    _print_notes(r.notes, "table", out)
    if baseline is not None:
        print(baseline.summary(r, ms), file=out)
    if reranked is not None:
        print(reranked.summary(), file=out)
    print("\nPer-class recall:", file=out)
    for k, v in r.recall.items():
        n = int((r.predictions.label == k).sum())
        print(f"  {k:<24} {100 * v:6.1f}%  ({n} takes)", file=out)
    print("\nConfusion matrix (rows: true label, columns: predicted):", file=out)
    out.write(r.confusion.to_string() + "\n")
    wrong = r.predictions[r.predictions.label != r.predictions.predicted]
    if len(wrong):
        _print_misclassified(wrong, r.n, None if args.all else args.show, out)
    return EXIT_OK


def _pairs(wrong):
    """Misclassified takes counted by (true label, predicted label), most first."""
    return wrong.groupby(["label", "predicted"], sort=False).size().sort_values(ascending=False, kind="stable")


def _print_misclassified(wrong, n: int, show: int | None, out) -> None:
    """A summary of the errors by (label, predicted), then the ``show`` takes nearest a take of another
    label (the most confident errors), or every one (``show`` None)."""
    pairs = _pairs(wrong)
    head = ", ".join(f"{a} as {b} {c}" for (a, b), c in pairs.head(8).items())
    more = f", and {len(pairs) - 8} more pairs" if len(pairs) > 8 else ""
    print(f"\nMisclassified: {len(wrong)} of {n} ({head}{more})", file=out)
    ranked = wrong.sort_values("distance", kind="stable")
    if show is not None and len(ranked) > show:
        print(f"The {show} nearest a take of another label (--all lists all {len(wrong)}; -O json for tools):",
              file=out)  # fmt: skip
        ranked = ranked.head(show)
    out.write(ranked.to_string(index=False) + "\n")


def add_parsers(sub) -> None:
    """Adds ``evaluate`` to an argparse sub-parser set."""
    p = sub.add_parser("evaluate", help="leave-one-out 1-NN accuracy of a feature set on a labelled library")
    p.add_argument("--library", "-l", type=Path, required=True, help="library file made by fmdistance index")
    p.add_argument("--feature-set", "-f", help=FEATURE_SET_HELP + FEATURE_SET_DEFAULT_HELP)
    p.add_argument("--pca", type=_positive_int, help="keep this many principal components (at most the feature "
                   "or entry count: more is clipped, with a warning)")  # fmt: skip
    p.add_argument("--skeleton", metavar="SIG", help=SKELETON_HELP)
    p.add_argument("--exclude-same", metavar="COLUMN", help="neighbours only from entries whose COLUMN (a label-CSV "
                   "column such as style or subject) differs: content across styles, action across subjects")
    p.add_argument("--group-by", metavar="COLUMN", help="leave-one-group-out for a learned metric: fitted without "
                   "the query's COLUMN group (default with --exclude-same: its column)")
    p.add_argument("--dedupe", action="store_true", help="leave each query's copies (fmdistance duplicates: "
                   "exact, format, rate, rig, trim, mirror, near) out of its neighbours")
    p.add_argument("--metric", choices=("euclidean", "lda"), default="euclidean", help="euclidean (the paper) or "
                   "lda: shrinkage LDA, fitted honestly (leave-one-group-out, else --folds-fold; never on the query)")
    p.add_argument("--folds", type=_positive_int, default=10, help="folds of the learned metric's fit without a "
                   "group (default 10)")
    p.add_argument("--baseline", choices=("dtw",), help="also run DTW-1NN (dtaidistance; 15 fps, z-normalised "
                   "channels; re-reads the files) on the same protocol, and print both accuracies and ms/query")
    p.add_argument("--rerank", metavar="dtw[:K]", type=_rerank_arg, help="also evaluate the two-stage search: "
                   "the feature set's K nearest (default 50; those the protocol allows), re-ranked by exact DTW "
                   "(re-reads the files)")
    add_rig_args(p)
    add_format_arg(p, ("table", "json"), help="table for people, or json (every misclassified take, for tools)")
    p.add_argument("--show", type=_positive_int, default=10, metavar="N",
                   help="misclassified takes to list after the summary: the N nearest a take of another label")
    p.add_argument("--all", action="store_true", help="list every misclassified take")
    p.set_defaults(func=cmd_evaluate)
