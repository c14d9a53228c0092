"""The ``fmdistance`` command line. Each command calls the Python API and prints;
no math lives here. Exit codes: 0 done, 1 bad input (a file, a value), 2 bad usage."""

from __future__ import annotations

import argparse
import json
import pickle
import sys
import warnings
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ._argtypes import HelpFormatter, add_rig_args, as_flags, rig_options, use_help_formatter
from ._argtypes import non_negative_int as _non_negative_int
from ._argtypes import positive_float as _positive_float
from ._argtypes import positive_int as _positive_int
from ._output import json_records, print_frame, print_records, short_path
from ._selection import FEATURE_SET_DEFAULT_HELP, SKELETON_HELP
from ._version import __version__
from .checks import KINDS as _FLAG_KINDS
from .checks import kind_of as _kind_of
from .errors import FMDistanceError, FMDistanceWarning
from .io import _formats, read
from .profile import EnergyProfile, profile

EXIT_OK, EXIT_INPUT, EXIT_USAGE = 0, 1, 2


def _reader_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--fps", type=_positive_float,
                   help="frame rate: overrides the file's (BVH Frame Time, .npz, C3D); AMC files carry none "
                   "(120 is assumed)")  # fmt: skip
    p.add_argument("--asf", type=Path, help="skeleton of an AMC (default: SS.asf beside SS_TT.amc)")
    p.add_argument("--skip-frames", type=_non_negative_int, default=None,
                   help="frames to drop from the start (default: leading bind-pose frames, found on the take)")
    p.add_argument("--keep-leading-frames", action="store_true",
                   help="keep every frame: no bind-pose detection (--skip-frames N still wins)")  # fmt: skip


def _time_base_arg(p: argparse.ArgumentParser) -> None:
    p.add_argument("--time-base", choices=("seconds", "paper"), default="seconds",
                   help="the profile's filter: in seconds, the same for any frame rate (default), or the paper's "
                   "5-frame filter at the file's rate (its tables' numbers)")  # fmt: skip


def _label(note: str) -> str:
    """``warning`` for what the checks flag (energies likely wrong), ``note`` for the rest."""
    return "warning" if _kind_of(note) in _FLAG_KINDS else "note"


def _jobs_arg(p: argparse.ArgumentParser) -> None:
    # checked here, once, for every command that reads files in parallel: 0 is a usage error (exit 2)
    p.add_argument("--jobs", "-j", type=_positive_int, help="files read at once (default: all cores)")

def profile_table(p: EnergyProfile, variant: str = "euler", top: int | None = None) -> list[dict]:
    """Rows (channel, kind, energy, mean) of a profile for printing or export: in channel order, or the
    ``top`` most energetic, highest first."""
    e = p.energies(variant)
    rows = [
        {"channel": c.name, "kind": c.kind, "energy": float(e[i]), "mean": float(p.mean_pose[i])}
        for i, c in enumerate(p.channels)
    ]
    if top:
        rows = sorted(rows, key=lambda r: -r["energy"])[:top]
    return rows


def _summary(p: EnergyProfile) -> dict:
    return {
        "path": str(p.path) if p.path else None,
        "format": p.format,
        "frames": p.n_frames,
        "fps": p.fps,
        "fps_source": p.fps_source,
        "fps_detail": p.fps_detail,
        "compression": p.compression,
        "up_axis": p.up_axis,
        "duration_s": p.duration,
        "channels": len(p.channels),
        "root_horizontal": p.root_horizontal,
        "root_vertical": p.root_vertical,
        "body_root": p.body_root,
        "root_chain": list(p.root_chain),
        "skipped_frames": p.skipped_frames,
        "bind_pose_frames": p.bind_pose.frames if p.bind_pose is not None else 0,
        "total_energy_euler": p.total_energy("euler"),
        "total_energy_quaternion": p.total_energy("quaternion"),
        "warnings": list(p.warnings),
        "warning_kinds": [_kind_of(w) for w in p.warnings],
    }


def _print_profile(p: EnergyProfile, variant: str, top: int | None, out) -> None:
    s = _summary(p)
    packed = f" ({s['compression']}-compressed)" if s["compression"] else ""
    src = s["fps_source"] + (f", {s['fps_detail']}" if s["fps_detail"] else "")
    # the file's frames and duration, as `info` and the web app give them; the profiled part apart
    n = s["frames"] + s["skipped_frames"]
    part = f" ({s['frames']} profiled)" if s["skipped_frames"] else ""
    print(f"{s['path']}: {s['format']}{packed}, {n} frames{part} at {s['fps']:g} fps ({src}), "
          f"{max(n - 1, 0) / s['fps']:.2f} s, {s['channels']} channels, up axis {s['up_axis']}", file=out)  # fmt: skip
    for w in p.warnings:
        print(f"  {_label(w)}: {w}", file=out)
    print(f"  root energy: horizontal {s['root_horizontal']:.4g}, vertical {s['root_vertical']:.4g} "
          f"(world position of {p.body_root})", file=out)  # fmt: skip
    if p.skipped_frames:
        why = "a bind pose found on the take" if p.bind_pose is not None and p.bind_pose.frames else "--skip-frames"
        print(f"  skipped frames: {p.skipped_frames} ({why})", file=out)
    rows = profile_table(p, variant, top or len(p.channels))
    print(f"  {'channel':<22} {'energy (' + variant + ')':>18} {'log(E+1)':>9} {'mean':>10}", file=out)
    for r in rows:
        print(f"  {r['channel']:<22} {r['energy']:>18.6g} {np.log1p(r['energy']):>9.3f} {r['mean']:>10.4g}", file=out)


def cmd_profile(args, out) -> int:
    results = []
    for path in args.files:
        p = profile(path, fps=args.fps, asf=args.asf, skip_frames=args.skip_frames, up_axis=args.up_axis,
                    keep_leading_frames=args.keep_leading_frames, time_base=args.time_base)  # fmt: skip
        results.append(p)
    if args.output == "json":  # always a list, one object per file
        data = [{**_summary(p), "energies": profile_table(p, args.variant, args.top)} for p in results]
        json.dump(data, out, indent=2)
        out.write("\n")
    elif args.output == "csv":
        print("path,channel,kind,energy,mean", file=out)
        for p in results:
            for r in profile_table(p, args.variant, args.top):
                print(f"{p.path},{r['channel']},{r['kind']},{r['energy']!r},{r['mean']!r}", file=out)
    else:
        for p in results:
            _print_profile(p, args.variant, args.top, out)
    return EXIT_OK


def cmd_info(args, out) -> int:
    for path in args.files:
        if Path(path).suffix == ".fmd":  # a library: its entries and how many copies it holds
            from .library import Library

            lib = Library.open(path)
            print(f"{path}: fmdistance library, {len(lib)} entries ({len(lib.ok)} read)", file=out)
            _print_copies(path, out)
            continue
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            m = read(path, fps=args.fps, asf=args.asf, skip_frames=args.skip_frames or 0)
            p = _info_profile(m, args)
        sk = m.skeleton
        kind = f" ({m.metadata['model']})" if "model" in m.metadata else ""
        packed = f", read through {m.compression} (compressed file)" if m.compression else ""
        print(f"{m.path}: {m.format.upper()}{kind}, {m.n_frames} frames, {m.n_channels} channels, "
              f"{len(sk.joints)} joints{packed}", file=out)  # fmt: skip
        raw = f", file says {m.frame_time_raw} s" if m.frame_time_raw else ""
        raw += f", from {m.fps_detail}" if m.fps_detail else ""
        print(f"  frame rate: {m.fps:g} fps ({m.fps_source}{raw}), duration {m.duration:.3f} s "
              "((frames - 1) / fps)", file=out)  # fmt: skip
        print(f"  up axis: {_up_text(m)}", file=out)
        print(f"  units: angles {sk.angle_unit}, lengths {sk.length_unit}; skeleton signature {sk.signature}", file=out)
        meta = _metadata_text(m.metadata)
        if meta:
            print(f"  file metadata: {meta}", file=out)
        if m.quaternions is not None and m.format in ("fbx", "gltf"):
            print("  rotations: evaluated world transforms of the node tree, relative to the rest pose: quaternion "
                  "energies from them, Euler channels derived in each joint's order", file=out)  # fmt: skip
        elif m.quaternions is not None:
            print("  rotations: stored per joint (axis-angle): quaternion energies from them, Euler channels "
                  f"derived in {sk.joints[0].rotation_order} order", file=out)  # fmt: skip
        for w in [*m.warnings, *(str(c.message) for c in caught)]:
            print(f"  {_label(w)}: {w}", file=out)
        _print_root(p, out)
        print(f"  {'joint':<20} {'parent':<18} {'channels':<28} rotation order", file=out)
        for j in sk.joints:
            parent = sk.joints[j.parent].name if j.parent is not None else "-"
            chans = " ".join(sk.channels[c].name.split(".", 1)[1] for c in j.columns) or "-"
            print(f"  {j.name:<20} {parent:<18} {chans:<28} {j.rotation_order or '-'}", file=out)
        _print_rig(sk, args.body_map, out)
    return EXIT_OK


def _up_text(m) -> str:
    if m.up_axis is None:
        return "y (the file does not say; --up-axis sets another)"
    why = {"npz": "AMASS world frame, z-up", "c3d": m.metadata.get("up_from", "assumed")}.get(m.format, "the file's")
    why = m.metadata["axes"] if m.format in ("fbx", "gltf") and "axes" in m.metadata else why
    return f"{m.up_axis} ({why})"


def _metadata_text(meta: dict) -> str:
    parts = []
    for key in ("gender", "subject", "unit", "surface_model_type", "take", "fbx_version", "fbx_encoding", "creator",
                "generator", "skeleton", "rest"):  # fmt: skip
        if meta.get(key) not in (None, ""):
            parts.append(f"{key} {meta[key]}")
    if "betas" in meta:
        b = meta["betas"]
        parts.append(f"{len(b)} betas [" + ", ".join(f"{v:.3g}" for v in b[:4]) + (", ...]" if len(b) > 4 else "]"))
    if len(meta.get("takes") or ()) > 1:
        parts.append(f"{len(meta['takes'])} takes ({', '.join(map(repr, meta['takes']))}: read one as FILE#TAKE)")
    if "missing_fraction" in meta:
        parts.append(f"{100 * meta['missing_fraction']:.1f}% of marker samples missing")
    if meta.get("analog_channels"):
        parts.append(f"{meta['analog_channels']} analog channels (not read)")
    return ", ".join(parts)


def _info_profile(m, args) -> EnergyProfile | None:
    """The take's profile for ``info`` (bind pose, body root), or None where it has too few frames."""
    from .errors import TooFewFramesError

    try:
        return profile(
            m, keep_leading_frames=args.keep_leading_frames or args.skip_frames is not None, time_base=args.time_base
        )
    except TooFewFramesError:
        return None


def _print_root(p: EnergyProfile | None, out) -> None:
    """Which joint carries the body, why, and the leading frames left out."""
    if p is None:
        return
    from .rig import root_chain

    print(f"  body root: {root_chain(p.skeleton).describe()}", file=out)
    print(f"  time base: {p.describe_time_base()}", file=out)
    print(f"  lengths: {p.describe_lengths()}", file=out)
    if p.heading_source:
        print(f"  heading: the lateral axis {p.heading_source}", file=out)
    b = p.bind_pose
    if b is not None and b.frames:
        print(f"  bind pose: {b.message()}", file=out)
    elif b is not None:
        print("  bind pose: none found at the start", file=out)


def _print_rig(skeleton, body_map, out) -> None:
    """The rig layer's joint map of a skeleton, joint by joint, and whether it is humanoid."""
    from .features import body_map as _body_map
    from .features import joint_weights
    from .rig import rest_pose

    bm = _body_map(skeleton, body_map)
    rig = bm.rig
    print(f"  rig: {rig.summary()}", file=out)
    if rig.topology:
        print(f"  tree: {rig.topology}", file=out)
    rp = rest_pose(skeleton, rig)
    for joint, canonical, length in rp.repaired:
        print(f"  note: {joint} ({canonical}) has a bone of length 0: est weights give it {length:.4g} "
              f"(the standard body's proportion to the bone next to it)", file=out)  # fmt: skip
    weights = joint_weights(skeleton, body_map=body_map)
    moving = {c.joint for c in skeleton.channels if c.kind == "rotation"}
    print(f"  {'joint':<24} {'canonical':<10} {'side':<6} {'body part':<12} {'est m_j':>8}  how", file=out)
    for m in rig.joints:
        p = bm.placements.get(m.joint)
        part = f"{p.upper_lower} {p.limb_trunk}" if p is not None else "-"
        w = f"{weights[m.joint]:.4g}" if m.joint in moving else "-"
        if m.placed:
            how = {"cmu": "CMU name", "name": "name", "root": "top node", "topology": "tree",
                   "override": "mapping file"}[m.source]  # fmt: skip
            how = f"{how}: {m.note}" if m.note and m.source in ("name", "topology") else how
        elif m.source == "override":
            how = "left out by the mapping file"
        else:
            how = f"not mapped: {m.note}" if m.note else "not mapped"
        side = m.side or ("-" if p is None else p.side)
        print(f"  {m.joint:<24} {m.canonical or '-':<10} {side:<6} {part:<12} {w:>8}  {how}", file=out)


def print_index_warnings(report, out, *, examples: int = 3) -> None:
    """Each kind of quiet problem of an indexing run once, with its count and a few examples."""
    for kind, items in report.warnings.items():
        shown = ", ".join(short_path(i) for i in items[:examples])
        shown = f"e.g. {shown}, ..." if len(items) > examples else shown
        print(f"warning: {kind}: {len(items)} ({shown})", file=out)


def cmd_index(args, out) -> int:
    from .library import index_library
    from .subsequence._cli import window_options

    report = index_library(
        args.dirs,
        args.output,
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
    print(report.summary(), file=out)
    print_index_warnings(report, out)
    _print_copies(args.output, out)
    if report.nothing_indexed:
        print(f"fmdistance: error: none of the {report.files} file(s) could be indexed (see the reasons above)",
              file=sys.stderr)  # fmt: skip
        return EXIT_INPUT
    return EXIT_OK


#: above this many entries ``index``/``info`` count only identical profiles (the 1-NN search takes
#: about 100 s at 10^5 entries on 2 cores)
COPY_SEARCH_MAX = 20_000


def _print_copies(library, out) -> None:
    """How many copies a library holds, the cheap count (stored profiles: identical ones, and neighbours at
    a near-zero distance); ``fmdistance duplicates`` finds and confirms every kind."""
    from .duplicates import count_copies
    from .library import Library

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


def _open_table(path):
    from .library import Library

    lib = Library.open(path)
    return lib, lib.table()


def _unlabelled_note(table, what: str, out) -> int:
    """Says how many unlabelled entries ``what`` leaves out; returns that number."""
    from .table import UNLABELLED

    n = len(table) - table.n_labelled
    if n:
        print(f"note: {n} of {len(table)} entries are {UNLABELLED} and left out of {what}", file=out)
    return n


def _rerank_arg(value: str) -> str:
    """``dtw`` or ``dtw:K`` (K >= 1), else a usage error."""
    method, _, k = value.strip().lower().partition(":")
    if method != "dtw" or (k and not (k.isdigit() and int(k) >= 1)):
        raise argparse.ArgumentTypeError(f"expected dtw or dtw:K, K a whole number >= 1 (e.g. dtw:50), got {value!r}")
    return value


def _grouped_lines(table, r, column: str) -> tuple[str, dict]:
    """With ``--exclude-same``: the plain leave-one-out accuracy of the same set, and the accuracy on the queries
    whose label another ``column`` group also has (the others cannot be right)."""

    from .table import has_label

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


def cmd_search(args, out) -> int:
    from .search._fast import COLUMNS, cached_query

    exact = True if args.exact else None
    profile_options = {"fps": args.fps, "asf": args.asf, "skip_frames": args.skip_frames,
                       "keep_leading_frames": args.keep_leading_frames}  # fmt: skip
    rerank = None
    if getattr(args, "rerank", None):
        from .evaluation._dtw import parse_rerank

        rerank = parse_rerank(args.rerank)
    fast_set = args.feature_set
    sigs: list = []
    if fast_set is None and not rerank and args.library.is_file():
        from ._feature_defaults import default_feature_set
        from .search._cache import FeatureCache

        meta = FeatureCache(args.library).meta()
        sigs = list((meta or {}).get("signatures") or [])
        fast_set = default_feature_set(sigs) if sigs else None
    if (fast_set and not rerank and not args.pca and not args.skeleton and args.metric == "euclidean"
            and args.library.is_file()):
        from ._feature_defaults import default_note

        # a warm feature cache answers without opening the library (no pandas, pyarrow, scikit-learn)
        hit = cached_query(args.library, args.query, feature_set=fast_set, k=args.k,
                           body_map=getattr(args, "body_map", None), unmapped=getattr(args, "unmapped", None),
                           exact=exact, profile_options=profile_options)  # fmt: skip
        if hit is not None:
            chosen = [default_note(sigs)] if args.feature_set is None and default_note(sigs) else []
            _print_notes(chosen + hit.notes, args.output, out)
            if args.output == "table":
                print(f"{len(hit.rows)} nearest of {hit.what} under {fast_set}, among {hit.n_searched} "
                      f"entries ({_search_words(hit.search)}):", file=out)  # fmt: skip
            rows = [r | {"search": hit.search} for r in hit.rows] if args.output != "table" else hit.rows
            print_records(rows, [*COLUMNS, "search"] if args.output != "table" else list(COLUMNS), args.output, out)
            return EXIT_OK
    from .search import MotionSearch, resolve_query, restrict_for_query, select_skeleton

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
        from .features import SavedMetric

        metric = SavedMetric.load(metric)
        feature_set, chosen = metric.feature_set, []
    table, q, note = restrict_for_query(table, feature_set, q, body_map=body_map)
    _print_notes(chosen, args.output, out)
    search = MotionSearch(feature_set=feature_set, pca=args.pca, body_map=body_map, unmapped=unmapped,
                          metric=metric, exact=exact)  # fmt: skip
    search.fit(table)
    other_rig = not isinstance(q, int) and q.skeleton.signature not in set(table.meta["skeleton"].astype(str))
    if not args.pca and not args.skeleton and args.metric == "euclidean" and len(table) <= n_before and not other_rig:
        from .search._fast import fill_cache

        signature = None if len(table) == n_before else str(table.meta["skeleton"].iloc[0])
        try:  # best effort: a search never fails for its cache
            fill_cache(args.library, lib, full, search, signature, note)
        except (OSError, TypeError, AttributeError, ValueError, pickle.PicklingError):
            pass
    _print_notes(([note] if note else []) + search.notes_, args.output, out)
    res = search.query(q, k=max(args.k, rerank) if rerank else args.k)
    if rerank:
        from .evaluation._dtw import _series_of_row, rerank_dtw

        shortlisted = len(res)
        if isinstance(q, int):
            q_series = _series_of_row(table.meta, q)
        else:  # a file: read with the options it was profiled with
            from .evaluation._dtw import dtw_series
            from .io import read

            q_series = dtw_series(read(args.query, fps=args.fps, asf=args.asf, skip_frames=q.skipped_frames), q.up_axis)
        res = rerank_dtw(res, search.table_, q_series, k=args.k)
        _print_notes([f"the {shortlisted} nearest under {feature_set} re-ranked by DTW (dtaidistance, 15 fps, "
                      f"channels z-normalised over the query and its shortlist) in {res.attrs['dtw_ms']:.0f} ms"],
                     args.output, out)  # fmt: skip
    kind = res.attrs.get("search", "exact")
    if res.attrs.get("note") and res.attrs["note"] not in (note,):
        _print_notes([res.attrs["note"]], args.output, out)
    cols = [c for c in COLUMNS if c in res.columns] + (["dtw"] if "dtw" in res.columns else [])
    res = res[cols]
    if args.output == "table":
        what = table.meta["name"].iloc[q] if isinstance(q, int) else q.path
        pca = f" (PCA {search.pca_.n_components_})" if search.pca_ is not None else ""
        how = "" if args.metric == "euclidean" else f", metric {args.metric}"
        print(f"{len(res)} nearest of {what} under {feature_set}{pca}{how}, among {len(search.table_)} entries "
              f"({_search_words(kind)}):", file=out)  # fmt: skip
    else:
        res = res.assign(search=kind)
    print_frame(res, args.output, out)
    return EXIT_OK


def _search_default(table, q, given: str | None, body_map) -> tuple[str, list[str]]:
    """The feature set of a search (``-f``, else the library's default) and a note on the default chosen.
    A query that is not humanoid, under the default for several rigs, is compared with its own rig's
    takes channel by channel."""
    from .features import DEFAULT_FEATURE_SET, default_feature_set, default_note
    from .features import body_map as _body_map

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


def _print_notes(notes, fmt: str, out) -> None:
    """Notes go with a table on standard output, and to standard error beside CSV or JSON."""
    for n in notes:
        print(f"note: {as_flags(n)}", file=out if fmt == "table" else sys.stderr)


def cmd_evaluate(args, out) -> int:
    from ._selection import choose
    from .evaluation import leave_one_out
    from .features import select_entries

    lib, table = _open_table(args.library)
    body_map, unmapped = rig_options(args, lib.settings)
    if args.json:
        args.output = "json"
    table, feature_set, chosen = choose(table, args, body_map=body_map)
    args.feature_set = feature_set
    _print_notes(chosen, args.output, out)
    compared = select_entries(table, feature_set, body_map=body_map)[0]  # what the note counts, as report does
    left_out = len(compared) - compared.n_labelled
    copies = None
    if getattr(args, "dedupe", False):  # fmdistance duplicates' groups: a query's copies are no neighbours
        from .duplicates import find_duplicates, with_copy_groups

        found = find_duplicates(lib, body_map=body_map)
        table, copies = with_copy_groups(table, found), "copy_group"
        n_groups = found.groups["group"].nunique() if len(found.groups) else 0
        _print_notes([f"--dedupe: {found.n_copies} copies in {n_groups} groups left out of their takes' neighbours "
                      "(fmdistance duplicates)"], args.output, out)  # fmt: skip
    r = leave_one_out(
        table, args.feature_set, pca=args.pca, body_map=body_map, unmapped=unmapped,
        exclude_same=args.exclude_same, groups=args.group_by, metric=args.metric, folds=args.folds, copies=copies,
    )  # fmt: skip
    baseline, ms = None, None
    if args.baseline:
        from .evaluation import query_ms
        from .evaluation._dtw import dtw_leave_one_out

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
        from .evaluation._dtw import parse_rerank, rerank_leave_one_out

        reranked = rerank_leave_one_out(
            table, args.feature_set, shortlist=parse_rerank(args.rerank), exclude_same=args.exclude_same,
            groups=args.group_by, body_map=body_map, unmapped=unmapped, copies=copies,
        )  # fmt: skip
    if args.output == "json":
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


def cmd_reproduce(args, out) -> int:
    from .analysis import reproduce
    from .analysis._reproduce import default_outputs, locate_cmu_data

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
    from .analysis import demo
    from .datasets.synthetic import CLASSES

    if args.out is not None:
        from ._outpath import output_folder

        output_folder(args.out, "demo folder")
    where = args.out or "a new temporary folder"
    print(f"Generating {args.per_class} takes of each of {len(CLASSES)} motions in {where}; indexing, evaluating "
          "and searching them ...", file=out)  # fmt: skip
    print(demo(args.out, per_class=args.per_class).report(), file=out)
    return EXIT_OK


FEATURE_SET_HELP = ("feature set name (the paper's 114, such as 31-LOG-cons-qua-norm, or beyond the paper "
                    "plus-LOG-cons-nqua-norm or pose-LOG-cons-nqua-unnorm; see the README)")
OUTPUT_HELP = "table for people, csv, or json (snake_case keys)"


#: The commands this module defines: running one of them builds only their parsers (the other
#: modules' parsers import their packages: pandas, matplotlib...), so ``search`` starts fast.
_OWN_COMMANDS = ("profile", "info", "index", "search", "evaluate", "reproduce", "demo")


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """The parser of every command, or with ``command`` (one of this module's) of the ones defined here."""
    parser = argparse.ArgumentParser(
        prog="fmdistance", description="Fast similarity of motion-capture takes (FMDistance).",
        formatter_class=HelpFormatter,
    )  # fmt: skip
    parser.add_argument("--version", action="version", version=f"fmdistance {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser("profile", help="print the energy profile of motion files")
    p.add_argument("files", nargs="+", type=Path, help=".bvh or .amc files")
    _reader_args(p)
    _time_base_arg(p)
    p.add_argument("--variant", choices=("euler", "quaternion"), default="euler", help="which energies to show")
    p.add_argument("--up-axis", choices=("x", "y", "z"),
                   help="the vertical axis of the root (default: the file's own, as AMASS z; else y)")  # fmt: skip
    p.add_argument("--top", type=_non_negative_int, help="only the N most energetic channels (every output format)")
    p.add_argument("--output", "-O", choices=("table", "csv", "json"), default="table", help=OUTPUT_HELP)
    p.set_defaults(func=cmd_profile)

    p = sub.add_parser("info", help="what the reader understood of a file, and how its joints map to a body")
    p.add_argument("files", nargs="+", type=Path, help=".bvh or .amc files")
    _reader_args(p)
    _time_base_arg(p)
    add_rig_args(p, unmapped=False)
    p.set_defaults(func=cmd_info)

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
    from .subsequence._cli import add_window_options  # --window-hop, --windows

    add_window_options(p)
    p.set_defaults(func=cmd_index)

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
    p.add_argument("--output", "-O", choices=("table", "csv", "json"), default="table", help=OUTPUT_HELP)
    p.set_defaults(func=cmd_search)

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
    p.add_argument("--output", "-O", choices=("table", "json"), default="table", help="table for people, or json")
    p.add_argument("--json", action="store_true", help="the same as -O json (every misclassified take, for tools)")
    p.add_argument("--show", type=_positive_int, default=10, metavar="N",
                   help="misclassified takes to list after the summary: the N nearest a take of another label")
    p.add_argument("--all", action="store_true", help="list every misclassified take")
    p.set_defaults(func=cmd_evaluate)

    if command not in _OWN_COMMANDS:
        from .analysis._cli import add_parsers as add_analysis_parsers
        from .datasets._cli import add_datasets_parser
        from .duplicates._cli import add_parsers as add_duplicates_parsers
        from .features._cli import add_fit_metric_parser
        from .subsequence._cli import add_parsers as add_subsequence_parsers

        add_analysis_parsers(sub)
        add_datasets_parser(sub)
        add_subsequence_parsers(sub)  # find, segment
        add_fit_metric_parser(sub)
        from .labeling._cli import add_parsers as add_label_parsers; add_label_parsers(sub)  # noqa: E702, I001
        add_duplicates_parsers(sub)  # duplicates

        # fmdistance serve: the web app (fmdistance.web; fastapi and uvicorn load only when it runs)
        from .web._cli import add_serve_parser

        add_serve_parser(sub)

    p = sub.add_parser("reproduce", help="the paper in one command: download CMU trials, index, sweep, report")
    p.add_argument("--data", type=Path, required=True,
                   help="folder of the CMU files (SS/SS.asf, SS/SS_TT.amc), or one holding it up to 3 levels down "
                   "(e.g. cmu/ of cmu/asfamc/SS/...)")  # fmt: skip
    p.add_argument("-o", "--output", type=Path, help="report folder (default: ./report, in the working directory)")
    p.add_argument("--trials", default="paper226", help="paper226 (the paper's 226 trials), a subject or trial ids")
    p.add_argument("--mirror", help="base URL of a server with CMU's layout (default: mocap.cs.cmu.edu)")
    p.add_argument("--no-download", action="store_true", help="use only the files already in DATA")
    p.add_argument("--library", type=Path, help="the library file (default: ./paper226.fmd)")
    p.add_argument("--strict", action="store_true", help="exit 1 when any requested trial is missing or unreadable")
    _jobs_arg(p)
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    p.set_defaults(func=cmd_reproduce)

    p = sub.add_parser("demo", help="generate a labelled library, index, evaluate and search it")
    p.add_argument("--out", type=Path, help="folder for the generated files (default: a new temporary folder)")
    p.add_argument("--per-class", type=_positive_int, default=8, help="takes per motion class")
    p.set_defaults(func=cmd_demo)
    use_help_formatter(parser)
    return parser


def _warning_printer(show):
    """fmdistance's own warnings as their text only (they are for the person at the terminal); the
    others as Python shows them."""

    def show_warning(message, category, filename, lineno, file=None, line=None) -> None:
        if issubclass(category, FMDistanceWarning):
            print(f"fmdistance: warning: {as_flags(str(message))}", file=file or sys.stderr)
        else:
            show(message, category, filename, lineno, file, line)

    return show_warning


def main(argv: Sequence[str] | None = None, *, out=None) -> int:
    out = out or sys.stdout
    argv = sys.argv[1:] if argv is None else list(argv)
    first = next((a for a in argv if not a.startswith("-")), None)
    if first is None and "--version" in argv:
        first = "profile"  # the version needs no other module's parsers (nor their imports)
    parser = build_parser(first if first in _OWN_COMMANDS else None)
    args = parser.parse_args(argv)
    with warnings.catch_warnings():
        warnings.simplefilter("default", FMDistanceWarning)  # each once
        warnings.showwarning = _warning_printer(warnings.showwarning)
        try:
            return args.func(args, out)
        except FMDistanceError as e:
            print(f"fmdistance: error: {as_flags(str(e))}", file=sys.stderr)  # skeleton= -> --skeleton
            return EXIT_INPUT
        except KeyboardInterrupt:
            print("fmdistance: interrupted", file=sys.stderr)
            return 130
        except BrokenPipeError:
            return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
