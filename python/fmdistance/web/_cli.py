"""``fmdistance serve``: argument parsing and the command (no web framework imported until it runs)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .._argtypes import non_negative_int, positive_float
from . import DEFAULT_HOST, DEFAULT_PORT

__all__ = ["add_serve_parser", "cmd_serve"]

_LOCAL = ("127.0.0.1", "localhost", "::1")


def add_serve_parser(subparsers) -> None:
    """Adds ``serve`` to an argparse sub-parser set."""
    p = subparsers.add_parser("serve", help="a local web app to explore a library (map, playback, search)")
    p.add_argument("--library", "-l", type=Path, required=True, help="the library file (fmdistance index -o)")
    p.add_argument("--port", "-p", type=_port, default=DEFAULT_PORT, help=f"port (default {DEFAULT_PORT}; 0: any)")
    p.add_argument("--host", default=DEFAULT_HOST,
                   help=f"address to listen on (default {DEFAULT_HOST}: this machine only)")  # fmt: skip
    p.add_argument("--open", action="store_true", help="open the app in the default web browser")
    p.add_argument("--report", type=Path, metavar="DIR", help="serve this report (fmdistance report -o DIR)")
    p.add_argument("--max-upload-mb", type=positive_float, default=64.0,
                   help="largest file the Search page takes (default 64)")  # fmt: skip
    p.add_argument("--allow-host", action="append", default=[], metavar="NAME",
                   help="also answer requests made to this host name (default: this machine's own names and "
                   "--host; others are refused, so a web page cannot rebind its name to this server)")  # fmt: skip
    p.add_argument("--labels", type=Path, metavar="CSV",
                   help="labels CSV of the Label page: accepted suggestions are saved into it (a backup "
                   "kept)")  # fmt: skip
    p.set_defaults(func=cmd_serve)


def _port(text: str) -> int:
    v = non_negative_int(text)
    if v > 65535:
        raise argparse.ArgumentTypeError(f"a port is at most 65535, got {text}")
    return v


def cmd_serve(args, out) -> int:
    from . import serve  # lazy: fmdistance.web.serve as it is when the command runs (a test replaces it)

    if args.host not in _LOCAL:
        print(f"fmdistance: warning: listening on {args.host}: other machines can reach this library's "
              "files and pages (there is no login)", file=sys.stderr)  # fmt: skip

    def ready(url: str) -> None:
        print(f"fmdistance serve: {args.library} at {url} (Ctrl+C stops)", file=out, flush=True)

    serve(
        args.library,
        host=args.host,
        port=args.port,
        open_browser=args.open,
        report_dir=args.report,
        max_upload_bytes=int(args.max_upload_mb * 2**20),
        ready=ready,
        allow_hosts=args.allow_host,
        labels=args.labels,
    )
    return 0
