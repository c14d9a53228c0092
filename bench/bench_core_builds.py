"""Read+profile throughput of the compiled core built with different Cargo profiles (A/B), to weigh build
time against speed (issue 27). A benchmark, not a test: it prints figures.

Each build's ``lib_core.so`` is put into a copy of the package; each (round, build) runs
``fmdistance.profile`` over every BVH and AMC file of ``--data`` in a fresh process pinned to one CPU,
timing CPU time (less sensitive than the wall clock to a busy machine); the builds alternate order each
round. Build the variants first, each in a target folder of its own, e.g.::

    cargo build --release --lib --features extension-module --target-dir /tmp/t-fat
    cargo build --release --lib --features extension-module --target-dir /tmp/t-new \\
        --config 'profile.release.lto=false' --config 'profile.release.codegen-units=16'
    python bench/bench_core_builds.py fat=/tmp/t-fat/release/lib_core.so new=/tmp/t-new/release/lib_core.so

(``cargo build --timings`` writes each crate's compile time to ``TARGET/cargo-timings/``.)
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

DEFAULT_DATA = Path(__file__).resolve().parents[2] / "shared" / "data" / "cmu"
CHILD = r"""
import glob, json, os, sys, time
import fmdistance
data = sys.argv[1]
out = {}
for kind in ("bvh", "amc"):
    files = sorted(glob.glob(os.path.join(data, "**", "*." + kind), recursive=True))
    if not files:
        continue
    kw = {"fps": 120} if kind == "amc" else {}
    mb = sum(os.path.getsize(f) for f in files) / 1e6
    for f in files[:3]:
        fmdistance.profile(f, **kw)
    t = time.process_time()
    for f in files:
        fmdistance.profile(f, **kw)
    out[kind] = mb / (time.process_time() - t)
print(json.dumps(out))
"""


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("builds", nargs="+", metavar="NAME=LIB_CORE_SO", help="a name and the built library")
    ap.add_argument("--data", type=Path, default=DEFAULT_DATA, help="folder of .bvh and .amc files (recursive)")
    ap.add_argument("--rounds", type=int, default=6)
    ap.add_argument("--cpu", type=int, default=0, help="the CPU each run is pinned to")
    args = ap.parse_args(argv)
    package = Path(__file__).resolve().parents[1] / "python" / "fmdistance"
    tmp = Path(tempfile.mkdtemp(prefix="fmdistance-core-ab-"))
    builds = dict(b.split("=", 1) for b in args.builds)
    try:
        for name, so in builds.items():
            shutil.copytree(package, tmp / name / "fmdistance", ignore=shutil.ignore_patterns("*.so", "__pycache__"))
            shutil.copy(so, tmp / name / "fmdistance" / "_core.abi3.so")
        res: dict[str, dict[str, list[float]]] = {n: {} for n in builds}
        names = list(builds)
        for r in range(args.rounds):
            for name in names if r % 2 == 0 else names[::-1]:
                env = {**os.environ, "PYTHONPATH": str(tmp / name), "RAYON_NUM_THREADS": "1"}
                cmd = [sys.executable, "-W", "ignore", "-c", CHILD, str(args.data)]
                if shutil.which("taskset"):
                    cmd = ["taskset", "-c", str(args.cpu), *cmd]
                got = json.loads(subprocess.run(cmd, env=env, capture_output=True, text=True, check=True).stdout)
                for k, v in got.items():
                    res[name].setdefault(k, []).append(v)
                print(f"round {r + 1} {name}: " + ", ".join(f"{k} {v:.1f} MB/s" for k, v in got.items()), flush=True)
        for name in names:
            parts = [f"{k} median {statistics.median(v):.1f} MB/s (min {min(v):.1f}, max {max(v):.1f})"
                     for k, v in res[name].items()]  # fmt: skip
            print(f"{name}: " + "; ".join(parts))
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
