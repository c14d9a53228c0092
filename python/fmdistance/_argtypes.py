"""argparse value types shared by the command-line modules."""

from __future__ import annotations

import argparse
import math
import re
import sys
from pathlib import Path


def positive_float(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not (v > 0 and math.isfinite(v)):
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}")
    return v


def non_negative_int(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if v < 0:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 0, got {text!r}")
    return v


def positive_int(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 1, got {text!r}")
    return v


#: The choices of ``--unmapped`` (the same as :data:`fmdistance.features.UNMAPPED`).
UNMAPPED_CHOICES = ("drop", "warn", "error")


def add_rig_args(p: argparse.ArgumentParser, *, unmapped: bool = True) -> None:
    """``--body-map FILE`` and ``--unmapped {drop,warn,error}`` (default: the library's, else drop)."""
    p.add_argument(
        "--body-map",
        type=Path,
        metavar="FILE",
        help="joint mapping file (CSV joint,canonical or JSON {joint: canonical}) for rigs the names and the "
        "tree do not map; default: the one the library was indexed with",
    )
    if unmapped:
        p.add_argument(
            "--unmapped",
            choices=UNMAPPED_CHOICES,
            help="joints a rig cannot map and canonical joints a rig lacks: drop them with a note (default), "
            "warn, or stop with an error",
        )


def rig_options(args: argparse.Namespace, settings: dict | None = None) -> tuple[Path | str | None, str]:
    """(body_map, unmapped) from the command line, else from the library's settings, else (None, "drop")."""
    settings = settings or {}
    body_map = getattr(args, "body_map", None) or settings.get("body_map")
    unmapped = getattr(args, "unmapped", None) or settings.get("unmapped") or "drop"
    return body_map, unmapped


class HelpFormatter(argparse.HelpFormatter):
    """Help that shows each option's default, unless the help text already says it or there is none
    (``None``, ``False``)."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = families_help(action.help or "")
        default = action.default
        if (
            "default" in text.lower()
            or default is None
            or default is False
            or default is argparse.SUPPRESS
            or not action.option_strings
            or isinstance(action, argparse._StoreFalseAction)  # "(default: True)" of a --no-x flag says nothing
        ):
            return text
        shown = " ".join(map(str, default)) if isinstance(default, list | tuple) else default
        if isinstance(default, list | tuple) and len(default) > 8:
            shown = f"all {len(default)}"
        return f"{text} (default: {shown})"


def use_help_formatter(parser: argparse.ArgumentParser) -> None:
    """Gives ``parser`` and every sub-command parser under it the :class:`HelpFormatter`."""
    parser.formatter_class = HelpFormatter
    for action in parser._actions:
        if action.help and FAMILIES_HELP in action.help and "fmdistance.features._families" in sys.modules:
            action.help = families_help(action.help)  # loaded already: filled in now (sphinx-argparse reads it)
        if isinstance(action, argparse._SubParsersAction):
            for sub in action.choices.values():
                use_help_formatter(sub)


def options_without_help(parser: argparse.ArgumentParser, prefix: str = "") -> list[str]:
    """``"command --option"`` of every argument of ``parser`` and its sub-commands that has no help text."""
    out = []
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                out += options_without_help(sub, f"{prefix}{name} ")
        elif not isinstance(action, argparse._HelpAction | argparse._VersionAction) and not action.help:
            out.append(prefix + (action.option_strings[-1] if action.option_strings else action.dest))
    return out


#: The Python parameter that each command-line flag sets, where the names differ only in spelling:
#: errors below the CLI name the parameter (``skeleton=SIG``), :func:`as_flags` shows the flag.
PARAM_FLAGS: dict[str, str] = {
    "skeleton": "--skeleton",
    "body_map": "--body-map",
    "unmapped": "--unmapped",
    "rebuild": "--rebuild",
    "prune": "--prune",
    "dask_scheduler": "--dask-scheduler",
    "fps": "--fps",
    "keep_self": "--keep-self",
    "feature_set": "-f",
    "time_base": "--time-base",
    "keep_leading_frames": "--keep-leading-frames",
    "fps_table": "--fps-table",
    "key_column": "--key-column",
}
_PARAM = re.compile(
    r"(?<![\w.])(" + "|".join(PARAM_FLAGS) + r")=(?:(True)\b|'([^']*)'|\"([^\"]*)\"|([^\s,;:)'\"]+))?"
)


def as_flags(message: str) -> str:
    """A message of the library in the command line's words: ``name=value`` becomes ``--name value``.

    >>> as_flags("pick one rig (skeleton=SIG), or unmapped='drop'; index again with rebuild=True (fps=)")
    'pick one rig (--skeleton SIG), or --unmapped drop; index again with --rebuild (--fps)'
    """

    def flag(m: re.Match) -> str:
        value = next((v for v in m.groups()[2:] if v is not None), None)
        return PARAM_FLAGS[m[1]] + (f" {value}" if value else "")

    return _PARAM.sub(flag, message)


#: exit codes of every command: done, bad input (a file, a value), bad usage
EXIT_OK, EXIT_INPUT, EXIT_USAGE = 0, 1, 2


def reader_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--fps", type=positive_float,
                   help="frame rate: overrides the file's (BVH Frame Time, .npz, C3D); AMC files carry none "
                   "(120 is assumed)")  # fmt: skip
    p.add_argument("--asf", type=Path, help="skeleton of an AMC (default: SS.asf beside SS_TT.amc)")
    p.add_argument("--skip-frames", type=non_negative_int, default=None,
                   help="frames to drop from the start (default: leading bind-pose frames, found on the take)")
    p.add_argument("--keep-leading-frames", action="store_true",
                   help="keep every frame: no bind-pose detection (--skip-frames N still wins)")  # fmt: skip


def time_base_arg(p: argparse.ArgumentParser) -> None:
    p.add_argument("--time-base", choices=("seconds", "paper"), default="seconds",
                   help="the profile's filter: in seconds, the same for any frame rate (default), or the paper's "
                   "5-frame filter at the file's rate (its tables' numbers)")  # fmt: skip


def jobs_arg(p: argparse.ArgumentParser) -> None:
    # checked here, once, for every command that reads files in parallel: 0 is a usage error (exit 2)
    p.add_argument("--jobs", "-j", type=positive_int, help="files read at once (default: all cores)")


def rerank_arg(value: str) -> str:
    """``dtw`` or ``dtw:K`` (K >= 1), else a usage error."""
    method, _, k = value.strip().lower().partition(":")
    if method != "dtw" or (k and not (k.isdigit() and int(k) >= 1)):
        raise argparse.ArgumentTypeError(f"expected dtw or dtw:K, K a whole number >= 1 (e.g. dtw:50), got {value!r}")
    return value


def print_notes(notes, fmt: str, out) -> None:
    """Notes go with a table on standard output, and to standard error beside CSV or JSON."""
    for n in notes:
        print(f"note: {as_flags(n)}", file=out if fmt == "table" else sys.stderr)


#: Stands for the registered feature-set families in a help text (:func:`families_help` fills it in).
FAMILIES_HELP = "<the registered feature-set families>"
FEATURE_SET_HELP = FAMILIES_HELP


def families_help(text: str) -> str:
    """``text`` with :data:`FAMILIES_HELP` replaced by the registry's families (their counts, an example)."""
    if FAMILIES_HELP not in text:
        return text
    from .features._families import help_text  # lazy: loads numpy, pandas (only when help is shown)

    return text.replace(FAMILIES_HELP, help_text())


OUTPUT_HELP = "table for people, csv, or json (snake_case keys)"


#: The formats a command prints its table in (``--format``).
FORMATS = ("table", "csv", "json")


def add_format_arg(
    p: argparse.ArgumentParser, choices: tuple[str, ...] = FORMATS, *, help: str = OUTPUT_HELP,
    legacy_output: bool = True,
) -> None:  # fmt: skip
    """``--format/-O FORMAT`` (dest ``format``) and ``--json`` (the same as ``--format json``): how a
    command prints its table, under one name on every command. ``legacy_output`` keeps the old spelling
    ``--output FORMAT`` working, hidden, where the command has no ``-o/--output`` path."""
    p.add_argument("--format", "-O", dest="format", choices=choices, default="table", help=help)
    if "json" in choices:
        p.add_argument("--json", dest="format", action="store_const", const="json", default=argparse.SUPPRESS,
                       help="the same as --format json")  # fmt: skip
    if legacy_output:
        p.add_argument("--output", dest="format", choices=choices, default=argparse.SUPPRESS, help=argparse.SUPPRESS)


class _PathOrOldFormat(argparse.Action):
    """``-o/--output PATH``; a format name (``table``, ``csv``, ``json``) is the old spelling of ``--format``."""

    def __call__(self, parser, namespace, values, option_string=None) -> None:
        if values in FORMATS:
            namespace.format = values
        else:
            setattr(namespace, self.dest, Path(values))


def add_output_arg(p: argparse.ArgumentParser, *, help: str, dest: str = "output", metavar: str = "PATH",
                   old_format: bool = False, required: bool = False) -> None:  # fmt: skip
    """``-o/--output PATH``: what a command writes, a path on every command. ``old_format``: the command's
    ``--output`` was once its format, so ``--output json`` still sets ``--format``."""
    if old_format:
        p.add_argument("-o", "--output", dest=dest, action=_PathOrOldFormat, metavar=metavar, required=required,
                       help=help)  # fmt: skip
    else:
        p.add_argument("-o", "--output", dest=dest, type=Path, metavar=metavar, required=required, help=help)
