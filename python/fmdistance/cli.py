"""The ``fmdistance`` command line: it builds the top parser, lets each subpackage register its own
commands (``add_parsers(sub)`` in the package's ``_cli.py``) and maps errors to exit codes. No command
lives here, and no math. Exit codes: 0 done, 1 bad input (a file, a value), 2 bad usage."""

from __future__ import annotations

import argparse
import importlib
import sys
import warnings
from collections.abc import Sequence

from ._argtypes import EXIT_INPUT, EXIT_OK, EXIT_USAGE, HelpFormatter, as_flags, use_help_formatter
from ._selection import check_library
from ._version import __version__
from .errors import FMDistanceError, FMDistanceWarning

__all__ = ["EXIT_INPUT", "EXIT_OK", "EXIT_USAGE", "build_parser", "main"]

#: Every package's command registrar (module below ``fmdistance``, function), in the order of
#: ``fmdistance --help``.
REGISTRARS: tuple[tuple[str, str], ...] = (
    ("io._cli", "add_parsers"),  # profile, info
    ("library._cli", "add_parsers"),  # index
    ("search._cli", "add_parsers"),  # search
    ("evaluation._cli", "add_parsers"),  # evaluate
    ("analysis._cli", "add_parsers"),  # sweep, outliers, report, energy
    ("datasets._cli", "add_datasets_parser"),  # datasets
    ("subsequence._cli", "add_parsers"),  # find, segment
    ("features._cli", "add_fit_metric_parser"),  # fit-metric
    ("labeling._cli", "add_parsers"),  # label
    ("duplicates._cli", "add_parsers"),  # duplicates
    ("web._cli", "add_serve_parser"),  # serve (fastapi and uvicorn load only when it runs)
    ("analysis._cli", "add_paper_parsers"),  # reproduce, demo
)

#: Commands whose package is light to import: running one of them registers only its package's
#: commands (the others import pandas, matplotlib...), so ``search`` on a warm cache starts fast.
_LIGHT = {"profile": 0, "info": 0, "index": 1, "search": 2, "evaluate": 3}


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """The parser of every command, or with ``command`` (one of the light ones) of its package's commands."""
    parser = argparse.ArgumentParser(
        prog="fmdistance", description="Fast similarity of motion-capture takes (FMDistance).",
        formatter_class=HelpFormatter,
    )  # fmt: skip
    parser.add_argument("--version", action="version", version=f"fmdistance {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    registrars = [REGISTRARS[_LIGHT[command]]] if command in _LIGHT else REGISTRARS
    for module, function in registrars:
        getattr(importlib.import_module(f".{module}", __package__), function)(sub)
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
        first = "profile"  # the version needs no other package's parsers (nor their imports)
    parser = build_parser(first)
    args = parser.parse_args(argv)
    check_library(args)  # -l LIBRARY, or the library as the first argument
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
