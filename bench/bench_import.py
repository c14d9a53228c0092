"""Time of ``import fmdistance`` and of the imports a command needs, each in a fresh interpreter.

Prints the median (and min, max) wall time of ``python -c "import fmdistance"`` over ``--runs``
fresh processes, and the same for a few deeper imports and for ``fmdistance --version``, less the
bare interpreter's start-up, and how many modules each leaves loaded.
Function-level imports that defer a heavy library are justified by these figures.

Usage::

    python bench/bench_import.py [--runs 15]
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import time

STATEMENTS = {
    "python (no import)": "pass",
    "import fmdistance": "import fmdistance",
    "import fmdistance.cli": "import fmdistance.cli",
    "import fmdistance.io": "import fmdistance.io",
    "import fmdistance.search": "import fmdistance.search",
    "import fmdistance.features": "import fmdistance.features",
    "import fmdistance.library": "import fmdistance.library",
    # what the console script runs (fmdistance.cli:main), with the flag that loads the fewest modules
    "fmdistance --version": "import sys; from fmdistance.cli import main; sys.argv[1:] = ['--version']; main()",
}


def wall(statement: str, runs: int) -> list[float]:
    """Seconds of ``python -c statement`` in ``runs`` fresh processes."""
    out = []
    for _ in range(runs):
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-c", statement], check=True, stdout=subprocess.DEVNULL)
        out.append(time.perf_counter() - t0)
    return out


def modules(statement: str) -> int:
    """How many modules ``statement`` leaves loaded (a figure that does not vary with the machine's load)."""
    code = f"try:\n    exec({statement!r})\nexcept SystemExit:\n    pass\nimport sys\nprint(len(sys.modules))"
    out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True).stdout
    return int(out.split()[-1])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=15, help="fresh processes per statement (default 15)")
    args = ap.parse_args(argv)
    base = statistics.median(wall("pass", args.runs))
    print(f"{'statement':28s} {'median ms':>10s} {'min':>8s} {'max':>8s} {'less start-up':>14s} {'modules':>8s}")
    for name, stmt in STATEMENTS.items():
        t = wall(stmt, args.runs)
        med = statistics.median(t)
        print(f"{name:28s} {1e3 * med:10.1f} {1e3 * min(t):8.1f} {1e3 * max(t):8.1f} {1e3 * (med - base):14.1f} "
              f"{modules(stmt):8d}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
