"""Reading the shared FBX and GLB conversions: seconds per file and frames per second read, beside
the BVH of the same trials.

A benchmark, not a test: it prints figures. Wall time (``time.perf_counter``) of
:func:`fmdistance.read` per file, the FBX worker process's start included, the median of
``--repeat`` runs, and the CPU time of this process and its worker processes.

Run from the repository root::

    PYTHONPATH=python .venv/bin/python bench/bench_fbx_gltf.py [--data ../shared/data/cmu] [--repeat 3]
"""

from __future__ import annotations

import argparse
import resource
import statistics
import time
from pathlib import Path

import fmdistance


def _cpu() -> float:
    """CPU seconds of this process and of its finished children (the FBX worker)."""
    kids = resource.getrusage(resource.RUSAGE_CHILDREN)
    return time.process_time() + kids.ru_utime + kids.ru_stime


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=Path(__file__).resolve().parents[2] / "shared" / "data" / "cmu")
    ap.add_argument("--repeat", type=int, default=3)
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


if __name__ == "__main__":
    main()
