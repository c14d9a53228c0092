"""``fmdistance search``: the nearest motions of a file or library entry (registered by :mod:`fmdistance.cli`).
Only the argument parsing is imported up front, so a search answered by the feature cache starts fast."""

from __future__ import annotations

import pickle
from pathlib import Path

from .._argtypes import EXIT_OK, FEATURE_SET_HELP, add_format_arg, add_rig_args, rig_options
from .._argtypes import positive_int as _positive_int
from .._argtypes import print_notes as _print_notes
from .._argtypes import reader_args as _reader_args
from .._argtypes import rerank_arg as _rerank_arg
from .._output import print_frame, print_records
from .._selection import FEATURE_SET_DEFAULT_HELP, SKELETON_HELP
from ..io import read

__all__ = ["add_parsers", "cmd_search"]


def _open_table(path):
    from ..library import Library  # lazy: loads pyarrow

    lib = Library.open(path)
    return lib, lib.table()


def cmd_search(args, out) -> int:
    from ..search._fast import COLUMNS, cached_query  # lazy: 2 more modules at import

    exact = True if args.exact else None
    profile_options = {"fps": args.fps, "asf": args.asf, "skip_frames": args.skip_frames,
                       "keep_leading_frames": args.keep_leading_frames}  # fmt: skip
    rerank = None
    if getattr(args, "rerank", None):
        from ..evaluation._dtw import parse_rerank  # lazy: loads pandas, pyarrow

        rerank = parse_rerank(args.rerank)
    fast_set = args.feature_set
    sigs: list = []
    if fast_set is None and not rerank and args.library.is_file():
        from .._feature_defaults import default_feature_set  # lazy: 1 more module at import
        from ..search._cache import FeatureCache  # lazy: 1 more module at import

        meta = FeatureCache(args.library).meta()
        sigs = list((meta or {}).get("signatures") or [])
        fast_set = default_feature_set(sigs) if sigs else None
    if (fast_set and not rerank and not args.pca and not args.skeleton and args.metric == "euclidean"
            and args.library.is_file()):
        from .._feature_defaults import default_note  # lazy: 1 more module at import

        # a warm feature cache answers without opening the library (no pandas, pyarrow, scikit-learn)
        hit = cached_query(args.library, args.query, feature_set=fast_set, k=args.k,
                           body_map=getattr(args, "body_map", None), unmapped=getattr(args, "unmapped", None),
                           exact=exact, profile_options=profile_options)  # fmt: skip
        if hit is not None:
            chosen = [default_note(sigs)] if args.feature_set is None and default_note(sigs) else []
            _print_notes(chosen + hit.notes, args.format, out)
            if args.format == "table":
                print(f"{len(hit.rows)} nearest of {hit.what} under {fast_set}, among {hit.n_searched} "
                      f"entries ({_search_words(hit.search)}):", file=out)  # fmt: skip
            rows = [r | {"search": hit.search} for r in hit.rows] if args.format != "table" else hit.rows
            print_records(rows, [*COLUMNS, "search"] if args.format != "table" else list(COLUMNS), args.format, out)
            return EXIT_OK
    from ..search import MotionSearch, resolve_query, restrict_for_query, select_skeleton  # lazy: loads pandas, pyarrow

    lib, table = _open_table(args.library)
    full = table
    body_map, unmapped = rig_options(args, lib.settings)
    if args.skeleton:
        table = select_skeleton(table, args.skeleton)
    q = resolve_query(table, args.query, **profile_options)
    n_before = len(table)
    metric = args.metric
    feature_set, chosen = _search_default(table, q, args.feature_set, body_map)
    if metric.lower() not in ("euclidean", "lda"):
        from ..features import SavedMetric  # lazy: loads pandas, pyarrow

        metric = SavedMetric.load(metric)
        feature_set, chosen = metric.feature_set, []
    table, q, note = restrict_for_query(table, feature_set, q, body_map=body_map)
    _print_notes(chosen, args.format, out)
    search = MotionSearch(feature_set=feature_set, pca=args.pca, body_map=body_map, unmapped=unmapped,
                          metric=metric, exact=exact)  # fmt: skip
    search.fit(table)
    other_rig = not isinstance(q, int) and q.skeleton.signature not in set(table.meta["skeleton"].astype(str))
    if not args.pca and not args.skeleton and args.metric == "euclidean" and len(table) <= n_before and not other_rig:
        from ..search._fast import fill_cache  # lazy: 2 more modules at import

        signature = None if len(table) == n_before else str(table.meta["skeleton"].iloc[0])
        try:  # best effort: a search never fails for its cache
            fill_cache(args.library, lib, full, search, signature, note)
        except (OSError, TypeError, AttributeError, ValueError, pickle.PicklingError):
            pass
    _print_notes(([note] if note else []) + search.notes_, args.format, out)
    res = search.query(q, k=max(args.k, rerank) if rerank else args.k)
    if rerank:
        from ..evaluation._dtw import _series_of_row, rerank_dtw  # lazy: loads pandas, pyarrow

        shortlisted = len(res)
        if isinstance(q, int):
            q_series = _series_of_row(table.meta, q)
        else:  # a file: read with the options it was profiled with
            from ..evaluation._dtw import dtw_series  # lazy: loads pandas, pyarrow

            q_series = dtw_series(read(args.query, fps=args.fps, asf=args.asf, skip_frames=q.skipped_frames), q.up_axis)
        res = rerank_dtw(res, search.table_, q_series, k=args.k)
        _print_notes([f"the {shortlisted} nearest under {feature_set} re-ranked by DTW (dtaidistance, 15 fps, "
                      f"channels z-normalised over the query and its shortlist) in {res.attrs['dtw_ms']:.0f} ms"],
                     args.format, out)  # fmt: skip
    kind = res.attrs.get("search", "exact")
    if res.attrs.get("note") and res.attrs["note"] not in (note,):
        _print_notes([res.attrs["note"]], args.format, out)
    cols = [c for c in COLUMNS if c in res.columns] + (["dtw"] if "dtw" in res.columns else [])
    res = res[cols]
    if args.format == "table":
        what = table.meta["name"].iloc[q] if isinstance(q, int) else q.path
        pca = f" (PCA {search.pca_.n_components_})" if search.pca_ is not None else ""
        how = "" if args.metric == "euclidean" else f", metric {args.metric}"
        print(f"{len(res)} nearest of {what} under {feature_set}{pca}{how}, among {len(search.table_)} entries "
              f"({_search_words(kind)}):", file=out)  # fmt: skip
    else:
        res = res.assign(search=kind)
    print_frame(res, args.format, out)
    return EXIT_OK


def _search_default(table, q, given: str | None, body_map) -> tuple[str, list[str]]:
    """The feature set of a search (``-f``, else the library's default) and a note on the default chosen.
    A query that is not humanoid, under the default for several rigs, is compared with its own rig's
    takes channel by channel."""
    from ..features import DEFAULT_FEATURE_SET, default_feature_set, default_note  # lazy: loads pandas, pyarrow
    from ..features import body_map as _body_map  # lazy: loads pandas, pyarrow

    if given:
        return given, []
    feature_set = default_feature_set(table)
    if feature_set == DEFAULT_FEATURE_SET:
        return feature_set, []
    skel = table.skeletons.get(str(table.meta["skeleton"].iloc[q])) if isinstance(q, int) else q.skeleton
    if skel is not None and not _body_map(skel, body_map).humanoid:
        return DEFAULT_FEATURE_SET, [
            f"the query's rig ({skel.signature}) is not humanoid: it is compared channel by channel with the takes "
            f"of its own rig under {DEFAULT_FEATURE_SET} (the default for several rigs compares humans)"
        ]
    return feature_set, [n for n in [default_note(table)] if n]


def _search_words(kind: str) -> str:
    return "exact search" if kind == "exact" else f"approximate search, {kind.replace('-', ' ')}"


def add_parsers(sub) -> None:
    """Adds ``search`` to an argparse sub-parser set."""
    p = sub.add_parser("search", help="the nearest motions of a file or library entry")
    p.add_argument("query", help="a motion file, or the name of a library entry (e.g. 02_01)")
    p.add_argument("--library", "-l", type=Path, required=True, help="library file made by fmdistance index")
    p.add_argument("-k", type=_positive_int, default=10, help="how many neighbours")
    p.add_argument("--feature-set", "-f", help=FEATURE_SET_HELP + FEATURE_SET_DEFAULT_HELP)
    p.add_argument("--pca", type=_positive_int, help="keep this many principal components (at most the feature "
                   "or entry count: more is clipped, with a warning)")  # fmt: skip
    p.add_argument("--skeleton", metavar="SIG", help=SKELETON_HELP)
    p.add_argument("--metric", default="euclidean", metavar="METRIC", help="euclidean (the paper), lda (fitted on "
                   "the library's labels), or a metric file written by fmdistance fit-metric (it brings its own "
                   "feature set)")  # fmt: skip
    p.add_argument("--exact", action="store_true",
                   help="brute-force search (default: exact up to 100000 entries, faiss HNSW above)")  # fmt: skip
    p.add_argument("--rerank", metavar="dtw[:K]", type=_rerank_arg, help="two-stage search: shortlist the K "
                   "nearest (default 50), re-read their files and re-rank them by exact DTW (needs fmdistance[dtw]); "
                   "prints the cost")
    _reader_args(p)
    add_rig_args(p)
    add_format_arg(p)
    p.set_defaults(func=cmd_search)
