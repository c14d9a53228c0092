"""Which entries and which feature set a command works on: one ``--skeleton`` option and one default
for every command that reads a library (``search``, ``evaluate``, ``outliers``, ``report``, ``sweep``,
``fit-metric``), with errors that name command-line options."""

from __future__ import annotations

import argparse
from pathlib import Path

from ._output import short_path
from .errors import FMDistanceError

__all__ = ["LIBRARY_HELP", "SKELETON_HELP", "add_library_arg", "add_skeleton_arg", "choose", "rig_groups_text"]

SKELETON_HELP = ("only the entries of this skeleton signature (a unique prefix is enough; fmdistance info FILE "
                 "prints a file's)")  # fmt: skip
FEATURE_SET_DEFAULT_HELP = (" (default: 61-LOG-cons-nqua-norm on a library of one rig; 31-LOG-est-qua-norm, which "
                            "compares the joints of humanoid rigs, on a library of several)")  # fmt: skip


LIBRARY_HELP = "library file made by fmdistance index"


def add_library_arg(
    p: argparse.ArgumentParser, *, required: bool = True, positional: bool = False, help: str = LIBRARY_HELP
) -> None:
    """``-l/--library FILE``: the same option on every command that reads a library. ``positional``: the
    library may also be the first argument (the command's old spelling)."""
    if positional:  # either spelling; the command checks that one was given (check_library)
        # no type=: argparse would convert the SUPPRESS default to a path (check_library makes it one)
        p.add_argument("library_arg", nargs="?", metavar="LIBRARY", default=argparse.SUPPRESS,
                       help=f"{help} (or -l LIBRARY)")  # fmt: skip
        p.add_argument("--library", "-l", type=Path, help=help)
        p.set_defaults(library_parser=p)
    else:
        p.add_argument("--library", "-l", type=Path, required=required, help=help)


def check_library(args: argparse.Namespace) -> None:
    """The library of a command that takes it as ``-l`` or as its first argument; a usage error (exit 2)
    when neither is given, or both."""
    parser = getattr(args, "library_parser", None)
    if parser is None:
        return
    given = [v for v in (getattr(args, "library_arg", None), args.library) if v is not None]
    if len(given) != 1:
        parser.error("give the library once: -l LIBRARY (or LIBRARY as the first argument)")

    args.library = Path(given[0])


def add_skeleton_arg(p: argparse.ArgumentParser) -> None:
    """``--skeleton SIG``: the same selection on every command that reads a library."""
    p.add_argument("--skeleton", metavar="SIG", help=SKELETON_HELP)


def rig_groups_text(table, *, limit: int = 8) -> str:
    """One line per skeleton signature: its entries and an example file."""
    meta = table.meta
    lines = []
    counts = meta["skeleton"].astype(str).value_counts(sort=True)
    for sig, n in counts.head(limit).items():
        rows = meta[meta["skeleton"].astype(str) == sig]
        where = rows["path"].iloc[0] if "path" in rows and rows["path"].iloc[0] is not None else rows["name"].iloc[0]
        hum = ""
        if "humanoid" in rows:
            hum = ", humanoid" if bool(rows["humanoid"].iloc[0]) else ", not humanoid"
        lines.append(f"  --skeleton {sig}: {n} entr{'y' if n == 1 else 'ies'}{hum}, e.g. {short_path(where)}")
    if len(counts) > limit:
        lines.append(f"  ... and {len(counts) - limit} more")
    return "\n".join(lines)


def choose(table, args, *, body_map=None) -> tuple[object, str, list[str]]:
    """The entries (after ``--skeleton``), the feature set (``-f``, else the library's default) and
    notes to print (the default chosen for several rigs).

    Raises :class:`~fmdistance.FMDistanceError` in the words of the command line where the set
    cannot compare the entries: a per-channel set on several rigs, or a set that compares humans on
    a library without one."""
    from .features import (  # lazy: loads pandas, pyarrow
        FeatureSetError,
        default_feature_set,
        default_note,
        parse_feature_set,
        select_entries,
    )
    from .search import select_skeleton  # lazy: loads pandas, pyarrow

    skeleton = getattr(args, "skeleton", None)
    if skeleton:
        table = select_skeleton(table, skeleton)
    given = getattr(args, "feature_set", None)
    feature_set = given or default_feature_set(table)
    notes = [] if given else [n for n in [default_note(table)] if n]
    spec = parse_feature_set(feature_set)
    n_rigs = table.meta["skeleton"].nunique() if len(table) else 0
    if not spec.cross_skeleton and n_rigs > 1:
        raise FMDistanceError(
            f"{feature_set} compares channel by channel, so it compares takes of one rig, and this library holds "
            f"{n_rigs} rigs:\n{rig_groups_text(table)}\nPick one with --skeleton SIG, or compare across rigs with "
            "a set that maps joints to the body: leave -f out (31-LOG-est-qua-norm, the default for several "
            "rigs), or -f 3, 4, 29 or 31 sets such as -f 29-LOG-cons-qua-norm"
        )
    if spec.cross_skeleton and len(table):
        try:
            select_entries(table, spec, body_map=body_map)
        except FeatureSetError:
            raise FMDistanceError(
                f"{feature_set} compares humans (body parts and joints), and no rig of this library is humanoid:\n"
                f"{rig_groups_text(table)}\nCompare one rig channel by channel: --skeleton SIG "
                "-f 61-LOG-cons-nqua-norm (or a mapping file for its joints: --body-map FILE)"
            ) from None
    return table, feature_set, notes
