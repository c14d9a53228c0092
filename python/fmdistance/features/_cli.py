"""``fmdistance fit-metric``: fit a learned metric (shrinkage LDA) on a labelled library and save it.

``fmdistance.cli.build_parser`` registers it with :func:`add_fit_metric_parser`; nothing here computes.
"""

from __future__ import annotations

from pathlib import Path

from .._argtypes import add_rig_args, as_flags, rig_options
from .._selection import add_skeleton_arg, choose
from ._compute import select_entries
from ._saved import fit_metric

__all__ = ["add_fit_metric_parser", "cmd_fit_metric"]

EXIT_OK = 0


def add_fit_metric_parser(sub) -> None:
    """Adds ``fit-metric`` to an argparse sub-parser set."""
    p = sub.add_parser(
        "fit-metric", help="fit a learned metric (shrinkage LDA) on a labelled library; search --metric FILE uses it"
    )
    p.add_argument("--library", "-l", type=Path, required=True, help="library file made by fmdistance index")
    p.add_argument("-o", "--output", type=Path, required=True, metavar="FILE", help="the metric file (.fmm) to write")
    p.add_argument("--feature-set", "-f", default="plus-LOG-cons-nqua-norm",
                   help="the feature set it projects (default: plus-LOG-cons-nqua-norm, not in the paper; on a "
                   "library of several humanoid rigs it compares their canonical joints)")  # fmt: skip
    add_skeleton_arg(p)
    add_rig_args(p)
    p.set_defaults(func=cmd_fit_metric)


def cmd_fit_metric(args, out) -> int:
    from ..library import Library  # lazy: loads pyarrow

    lib = Library.open(args.library)
    body_map, unmapped = rig_options(args, lib.settings)
    table, feature_set, chosen = choose(lib.table(), args, body_map=body_map)
    fitted, _kept, left_out = select_entries(table, feature_set, body_map=body_map)
    m = fit_metric(table, feature_set, library=args.library, body_map=body_map, unmapped=unmapped)
    path = m.save(args.output)
    t = m.transformer
    print(
        f"wrote {path}: lda on {feature_set} ({len(t.columns_)} features -> {t.metric_.components.shape[1]} "
        f"components), fitted on {int(fitted.n_labelled)} labelled of {m.n_entries} entries "
        f"({len(t.metric_.classes)} classes); library {m.fingerprint}, layout {m.layout_fingerprint}",
        file=out,
    )
    for n in [*chosen, *left_out, *t.notes_]:
        print(f"note: {as_flags(n)}", file=out)
    return EXIT_OK
