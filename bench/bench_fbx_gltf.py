"""Reading the shared FBX and GLB conversions: seconds per file and frames per second read, beside
the BVH of the same trials.

A benchmark, not a test: it prints figures. Wall time (``time.perf_counter``) of
:func:`fmdistance.read` per file, the FBX worker process's start included, the median of
``--repeat`` runs, and the CPU time of this process and its worker processes. With ``--memory``,
the peak resident memory of the FBX worker process per file (each read in a fresh interpreter,
``ru_maxrss`` of its children), against the file's frames and joints.

Run from the repository root::

    PYTHONPATH=python .venv/bin/python bench/bench_fbx_gltf.py [--data ../shared/data/cmu] [--repeat 3] [--memory]
"""

from __future__ import annotations

import argparse
import resource
import statistics
import subprocess
import sys
import time
from pathlib import Path

import fmdistance


def _cpu() -> float:
    """CPU seconds of this process and of its finished children (the FBX worker)."""
    kids = resource.getrusage(resource.RUSAGE_CHILDREN)
    return time.process_time() + kids.ru_utime + kids.ru_stime


_PEAK = (
    "import resource, sys, fmdistance; m = fmdistance.read(sys.argv[1]); "
    "print(m.n_frames, len(m.skeleton.joints), resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss)"
)


def _worker_peaks(paths: list[Path]) -> None:
    """Peak RSS of the ufbx worker reading each file (a fresh interpreter per file)."""
    rows = []
    for path in paths:
        out = subprocess.run([sys.executable, "-c", _PEAK, str(path)], capture_output=True, text=True, check=True)
        frames, joints, kib = (int(v) for v in out.stdout.split()[-3:])
        rows.append((path.name, frames, joints, kib / 1024))
    for name, frames, joints, mib in rows:
        print(f"  {name}: {frames} frames x {joints} joints, worker peak {mib:.0f} MiB")
    print(f"FBX worker peak RSS: {min(r[3] for r in rows):.0f} to {max(r[3] for r in rows):.0f} MiB over "
          f"{min(r[1] for r in rows)} to {max(r[1] for r in rows)} frames")  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=Path(__file__).resolve().parents[2] / "shared" / "data" / "cmu")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--memory", action="store_true", help="the FBX worker's peak memory per file")
    args = ap.parse_args()
    trials = sorted(p.relative_to(args.data / "fbx").with_suffix("") for p in (args.data / "fbx").glob("*/*.fbx"))
    print(f"{len(trials)} trials, median of {args.repeat} runs")
    for kind, folder, ext in (("BVH", "bvh", ".bvh"), ("FBX", "fbx", ".fbx"), ("GLB", "gltf", ".glb")):
        wall, cpu, frames, size = [], [], 0, 0
        for t in trials:
            path = args.data / folder / t.with_suffix(ext)
            runs, cpus = [], []
            for _ in range(args.repeat):
                c0, t0 = _cpu(), time.perf_counter()
                m = fmdistance.read(path)
                runs.append(time.perf_counter() - t0)
                cpus.append(_cpu() - c0)
            wall.append(statistics.median(runs))
            cpu.append(statistics.median(cpus))
            frames += m.n_frames
            size += path.stat().st_size
        total = sum(wall)
        print(f"{kind}: {total:.2f} s wall ({sum(cpu):.2f} s CPU, worker processes included) for {frames} frames, "
              f"{size / 1e6:.1f} MB: {frames / total:,.0f} frames/s, {total / len(trials):.3f} s per file "
              f"(max {max(wall):.2f} s)")  # fmt: skip
    if args.memory:
        _worker_peaks([args.data / "fbx" / t.with_suffix(".fbx") for t in trials])


if __name__ == "__main__":
    main()
