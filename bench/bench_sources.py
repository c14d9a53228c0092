"""Profile throughput and memory of the newer sources: AMASS / SMPL ``.npz``, compressed BVH, C3D.

A benchmark, not a test: it prints figures. All inputs are generated here.

* ``.npz`` (SMPL-H, 52 joints): ``fmdistance.profile(path)`` (block conversion of axis-angle into
  Euler channels and quaternions, one Rust pass with quaternion input), frames per second, and the
  peak of Python/NumPy allocations during the call (``tracemalloc``) next to the size of the file's
  own ``poses`` array, for takes of growing length: the extra memory stays at the block size.
* BVH: the same synthetic take plain and as ``.gz`` / ``.bz2`` / ``.xz`` (streamed into the parser).
* C3D (when ezc3d is installed): read and profile of a marker take with gaps.

Run from the repository root::

    .venv/bin/python bench/bench_sources.py [--frames 20000] [--repeat 3]
"""

from __future__ import annotations

import argparse
import bz2
import gzip
import lzma
import statistics
import tempfile
import time
import tracemalloc
from pathlib import Path

import fmdistance
import numpy as np
from fmdistance.datasets.synthetic import write_demo_take


def timed(fn, repeat: int) -> float:
    runs = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        runs.append(time.perf_counter() - t)
    return statistics.median(runs)


def smplh(path: Path, n: int) -> Path:
    rng = np.random.default_rng(0)
    t = np.arange(n)[:, None] / 120.0
    poses = 0.5 * np.sin(2 * np.pi * rng.uniform(0.2, 2, (1, 156)) * t + rng.uniform(0, 6, (1, 156)))
    trans = np.c_[t, 0.1 * np.sin(t), 0.9 + 0.02 * np.cos(3 * t)]
    np.savez(path, poses=poses, trans=trans, mocap_framerate=120.0, betas=np.zeros(16), gender="male")
    return path


def bench_npz(d: Path, frames: int, repeat: int) -> None:
    print("AMASS SMPL-H .npz -> profile (52 joints, 159 channels)")
    print(f"  {'frames':>8} {'s':>8} {'frames/s':>10} {'poses MB':>9} {'peak MB':>8}")
    for n in (frames // 4, frames, 4 * frames):
        path = smplh(d / f"take{n}.npz", n)
        fmdistance.profile(path)  # warm
        s = timed(lambda path=path: fmdistance.profile(path), repeat)
        tracemalloc.start()
        fmdistance.profile(path)
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        print(f"  {n:>8} {s:>8.3f} {n / s:>10,.0f} {n * 156 * 8 / 1e6:>9.1f} {peak / 1e6:>8.1f}")


def bench_bvh(d: Path, repeat: int) -> None:
    src = write_demo_take(d / "walk.bvh", "walk", seed=0)
    data = src.read_bytes() * 1
    print(f"BVH profile, plain and compressed ({len(data) / 1e6:.2f} MB of text)")
    paths = {"plain": src}
    for name, fn in (("gz", gzip.compress), ("bz2", bz2.compress), ("xz", lzma.compress)):
        p = d / f"walk.bvh.{name}"
        p.write_bytes(fn(data))
        paths[name] = p
    base = None
    for name, p in paths.items():
        s = timed(lambda p=p: fmdistance.profile(p), repeat)
        base = base or s
        print(f"  {name:>6}: {s * 1e3:8.2f} ms  ({len(data) / 1e6 / s:6.1f} MB/s of text, x{s / base:.2f})")


def bench_c3d(d: Path, repeat: int) -> None:
    from fmdistance.io.c3d import have_ezc3d

    if not have_ezc3d():
        print("C3D: ezc3d not installed (pip install 'fmdistance[c3d]'), skipped")
        return
    import ezc3d

    n, k = 6000, 50
    rng = np.random.default_rng(1)
    pts = np.ones((4, k, n))
    pts[:3] = rng.normal(0, 1, (3, k, n)).cumsum(axis=2)
    for m in range(0, k, 3):  # a third of the markers with a few gaps
        a = int(rng.integers(0, n - 50))
        pts[:3, m, a : a + int(rng.integers(1, 40))] = np.nan
    c = ezc3d.c3d()
    c["parameters"]["POINT"]["RATE"]["value"] = [100]
    c["parameters"]["POINT"]["LABELS"]["value"] = tuple(f"M{i:02d}" for i in range(k))
    c.add_parameter("POINT", "UNITS", "mm")
    c["data"]["points"] = pts
    path = d / "markers.c3d"
    c.write(str(path))
    fmdistance.read(path)  # starts the reader's child process server
    r = timed(lambda: fmdistance.read(path), repeat)
    p = timed(lambda: fmdistance.profile(path), repeat)
    print(f"C3D, {k} markers x {n} frames with gaps: read {r * 1e3:.1f} ms, read + profile {p * 1e3:.1f} ms")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=20000)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp)
        bench_npz(d, args.frames, args.repeat)
        bench_bvh(d, args.repeat)
        bench_c3d(d, args.repeat)


if __name__ == "__main__":
    main()
