"""Reading time of flat BVH skeletons of 10,000 to 200,000 joints: linear in the joints (issue 8, item 9).

Run: PYTHONPATH=python python bench/bench_wide_skeleton.py [max_joints]
Prints joints, file MB, seconds for read() and profile(), and microseconds per joint.
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

import fmdistance


def wide_bvh(path: Path, n: int, frames: int = 8) -> Path:
    with open(path, "w") as f:
        f.write("HIERARCHY\nROOT r\n{\nOFFSET 0 0 0\n")
        f.write("CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n")
        for i in range(n):
            f.write(f"JOINT j{i}\n{{\nOFFSET 0 1 0\nCHANNELS 1 Xrotation\nEnd Site\n{{\nOFFSET 0 1 0\n}}\n}}\n")
        f.write(f"}}\nMOTION\nFrames: {frames}\nFrame Time: 0.01\n")
        row = " ".join(["0.5"] * (n + 6)) + "\n"
        f.write(row * frames)
    return path


def main() -> None:
    top = int(sys.argv[1]) if len(sys.argv) > 1 else 200_000
    sizes = [n for n in (10_000, 25_000, 50_000, 100_000, 200_000) if n <= top]
    print(f"{'joints':>8} {'MB':>6} {'read s':>8} {'profile s':>10} {'read us/joint':>14}")
    with tempfile.TemporaryDirectory() as d:
        for n in sizes:
            p = wide_bvh(Path(d) / f"wide{n}.bvh", n)
            t = time.perf_counter()
            fmdistance.read(p)
            t_read = time.perf_counter() - t
            t = time.perf_counter()
            fmdistance.profile(p)
            t_prof = time.perf_counter() - t
            mb = p.stat().st_size / 1e6
            print(f"{n:>8} {mb:>6.1f} {t_read:>8.2f} {t_prof:>10.2f} {1e6 * t_read / n:>14.1f}")


if __name__ == "__main__":
    main()
