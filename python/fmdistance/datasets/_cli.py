"""``fmdistance datasets cmu``: list or download CMU trials (wired into :mod:`fmdistance.cli`)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .._argtypes import non_negative_int as _non_negative_int
from .._argtypes import positive_float as _positive_float
from ..errors import FMDistanceError
from ._download import DEFAULT_MIRROR, _index_map, _paper_map, download_cmu, trials_for

__all__ = ["add_datasets_parser", "cmd_datasets"]

EXIT_OK, EXIT_INPUT, EXIT_USAGE = 0, 1, 2


def _non_negative_float(text: str) -> float:
    v = _positive_float(text) if text.strip() not in ("0", "0.0") else 0.0
    return v






def add_datasets_parser(subparsers) -> argparse.ArgumentParser:
    """Adds ``datasets`` (with its sub-command ``cmu``) to the ``fmdistance`` sub-commands."""
    p = subparsers.add_parser("datasets", help="list or download public motion-capture data (CMU); alone, what "
                              "it can fetch")  # fmt: skip
    p.set_defaults(func=cmd_datasets_overview)
    sub = p.add_subparsers(dest="dataset", metavar="DATASET")
    c = sub.add_parser(
        "cmu",
        help="CMU Graphics Lab trials (ASF + AMC) from mocap.cs.cmu.edu or a mirror",
        description=(
            "Download CMU trials resumably into DEST/SS/SS.asf and DEST/SS/SS_TT.amc, with MANIFEST.csv "
            "(sha256 of each file), frame_rates.csv and labels.csv. A rerun skips complete files. "
            "The data is from mocap.cs.cmu.edu (created with funding from NSF EIA-0196217)."
        ),
    )
    c.add_argument(
        "--trials",
        default="paper226",
        help="paper226 (default: the paper's 226 trials), all, a subject (05), trial ids (05_02,05_03) or a file",
    )
    c.add_argument("--dest", type=Path, help="folder to download into (needed unless --list)")
    c.add_argument("--mirror", default=DEFAULT_MIRROR, help=f"base URL with CMU's layout (default {DEFAULT_MIRROR})")
    c.add_argument("--retries", type=_non_negative_int, default=3, help="retries of a failing file (default 3)")
    c.add_argument("--timeout", type=_positive_float, default=30.0, help="seconds to wait for the server (default 30)")
    c.add_argument("--min-rate", type=_non_negative_float, default=1024,
                   help="slowest transfer accepted, bytes/s over any --timeout seconds (default 1024)")
    c.add_argument("--no-progress", action="store_true", help="no progress bar")
    c.add_argument("--list", action="store_true", help="print the trials and their categories; download nothing")
    c.set_defaults(func=cmd_datasets)
    return p


def _print_list(trials: list[str], out) -> None:
    index, paper = _index_map(), _paper_map()
    print("trial\tcategory_code\tcategory_name\tconfidence\tfps\tdescription", file=out)
    counts: dict[tuple[str, str], int] = {}
    for t in trials:
        r, i = paper.get(t, {}), index.get(t, {})
        code, name = r.get("category_code", ""), r.get("category_name", "")
        if code:
            counts[(code, name)] = counts.get((code, name), 0) + 1
        fps = f"{float(i['fps']):g}" if i.get("fps") else ""
        desc = r.get("description") or i.get("description", "")
        print(f"{t}\t{code}\t{name}\t{r.get('confidence', '')}\t{fps}\t{desc}", file=out)
    subjects = len({t.split("_")[0] for t in trials})
    print(f"# {len(trials)} trials of {subjects} subjects, {len(counts)} of the paper's categories", file=out)
    for (code, name), n in sorted(counts.items()):
        print(f"# {code} {name}: {n}", file=out)


def cmd_datasets_overview(args, out) -> int:
    """Bare ``fmdistance datasets``: what it can fetch, and the commands that list and download it."""
    index = _index_map()
    subjects = len({t.split("_")[0] for t in index})
    print("Data sets fmdistance can fetch:", file=out)
    print(f"  cmu  CMU Graphics Lab motion capture (ASF + AMC, mocap.cs.cmu.edu): {len(index)} trials of {subjects} "
          f"subjects; 'paper226' is the paper's {len(_paper_map())} labelled trials", file=out)  # fmt: skip
    print("List trials:  fmdistance datasets cmu --list [--trials paper226|all|05|05_02,05_03]", file=out)
    print("Download:     fmdistance datasets cmu --dest DIR [--trials paper226]", file=out)
    return EXIT_OK


def cmd_datasets(args, out) -> int:
    """Runs ``fmdistance datasets cmu``; 0 when every file is complete, 1 when some failed."""
    if getattr(args, "dataset", "cmu") != "cmu":  # pragma: no cover - argparse allows only cmu
        raise FMDistanceError(f"unknown data set {args.dataset!r}")
    trials = trials_for(args.trials)
    if args.list:
        _print_list(trials, out)
        return EXIT_OK
    if args.dest is None:
        print("fmdistance datasets cmu: error: --dest is needed to download (or give --list)", file=sys.stderr)
        return EXIT_USAGE
    report = download_cmu(
        trials,
        args.dest,
        mirror=args.mirror,
        progress=not args.no_progress and sys.stderr.isatty(),
        retries=args.retries,
        timeout=args.timeout,
        min_rate=args.min_rate,
    )
    print(report.summary(), file=out)
    d = report.dest
    print(
        f"index with: fmdistance index {d} -o {d / 'cmu.fmd'} --labels {d / 'labels.csv'} "
        f"--fps-table {d / 'frame_rates.csv'}",
        file=out,
    )
    if not report.ok:
        print("rerun the same command to retry the failed files (complete ones are skipped)", file=out)
        return EXIT_INPUT
    return EXIT_OK
