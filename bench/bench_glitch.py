"""Throughput of the glitch rule (``fmdistance.glitch.find_glitches``) and what it adds to indexing.

A benchmark, not a test: it prints figures.

* ``find_glitches(motion)`` on motions already in memory, frames per second (median of ``--repeat``
  runs over all files), beside ``fmdistance.read(path)`` and ``fmdistance.profile(path)`` of the same
  files, so the cost can be read against the parse and the energy pass;
* ``index_library`` of the folder with one job, with the glitch columns and with them switched off
  (``glitch_columns`` replaced by a stub), runs interleaved.

Run from the repository root::

    .venv/bin/python bench/bench_glitch.py [--data ../shared/data/cmu/asfamc] [--repeat 3]

Without the CMU data it uses generated takes (written as AMC files to a temporary folder).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
import warnings
from pathlib import Path

DEFAULT_DATA = Path(__file__).resolve().parents[2] / "shared" / "data" / "cmu" / "asfamc"


def _timed(fn) -> float:
    t = time.perf_counter()
    fn()
    return time.perf_counter() - t


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=DEFAULT_DATA, help="a folder of .amc/.bvh files")
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args(argv)

    import fmdistance
    from fmdistance.datasets import synthetic
    from fmdistance.glitch import find_glitches
    from fmdistance.library import _index, index_library

    tmp = Path(tempfile.mkdtemp(prefix="bench-glitch-"))
    folder = args.data
    if not folder.is_dir():
        print(f"{folder} not found: generated takes instead")
        folder = tmp / "takes"
        synthetic.write_demo_library(folder, per_class=20, formats=("amc",))
    files = sorted(p for p in folder.rglob("*") if p.suffix.lower() in (".amc", ".bvh"))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        motions = [fmdistance.read(p) for p in files]
    frames = sum(m.n_frames for m in motions)
    mb = sum(p.stat().st_size for p in files) / 1e6
    print(f"{len(files)} files, {frames} frames, {mb:.1f} MB from {folder}")

    def all_glitches():
        for m in motions:
            find_glitches(m)

    def all_reads():
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            for p in files:
                fmdistance.read(p)

    def all_profiles():
        for p in files:
            fmdistance.profile(p)

    times: dict[str, list[float]] = {"find_glitches": [], "read": [], "profile": []}
    for _ in range(args.repeat):  # interleaved, so that noise on the machine falls on all alike
        times["find_glitches"].append(_timed(all_glitches))
        times["read"].append(_timed(all_reads))
        times["profile"].append(_timed(all_profiles))
    for name, ts in times.items():
        med = statistics.median(ts)
        print(f"  {name:14s} {med:7.3f} s  {frames / med / 1e3:8.0f} k frames/s  ({min(ts):.3f}..{max(ts):.3f} s)")

    real = _index.glitch_columns
    runs: dict[str, list[float]] = {"index with glitch columns": [], "index without them": []}
    for _ in range(args.repeat):
        for name, stub in (("index with glitch columns", None), ("index without them", True)):
            _index.glitch_columns = real if stub is None else (lambda *a, **k: {})
            try:
                runs[name].append(_timed(lambda: index_library([folder], tmp / "lib.fmd", jobs=1, rebuild=True)))
            finally:
                _index.glitch_columns = real
    for name, ts in runs.items():
        med = statistics.median(ts)
        print(f"  {name:26s} {med:7.3f} s  {len(files) / med:6.0f} files/s  ({min(ts):.3f}..{max(ts):.3f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
