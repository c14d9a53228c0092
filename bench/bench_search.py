"""Search and evaluation speed: exact k-NN query latency for libraries of 10^3 to 10^6 entries,
leave-one-out evaluation time, and indexing a folder cold and warm.

    python bench/bench_search.py [--sizes 1000,10000,100000,1000000] [--data ../shared/data/cmu]

Large libraries use synthetic 61-dimensional vectors (the size of 61-LOG-cons-nqua-norm).
Figures are medians of several runs; sklearn's brute-force NearestNeighbors is measured in the
same run as a baseline.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np


def median_time(fn, repeat: int) -> float:
    ts = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t)
    return statistics.median(ts)


def bench_queries(sizes: list[int], dim: int, k: int, n_queries: int) -> None:
    from fmdistance.search import nearest
    from sklearn.neighbors import NearestNeighbors

    rng = np.random.default_rng(0)
    print(f"Exact k-NN search, k={k}, {dim} features, median over {n_queries} single queries")
    print(f"  {'entries':>9} {'fmdistance ms/query':>20} {'sklearn brute ms/query':>23} {'ratio':>6}")
    for n in sizes:
        X = rng.normal(size=(n, dim))
        qs = rng.normal(size=(n_queries, dim))
        xx = (X * X).sum(axis=1)  # computed once when a library is opened (MotionSearch.fit)
        nearest(X, qs[:1], k, sq_norms=xx)  # warm up
        fm = [median_time(lambda q=q, X=X, xx=xx: nearest(X, q[None, :], k, sq_norms=xx), 1) for q in qs]
        nn = NearestNeighbors(n_neighbors=k, algorithm="brute").fit(X)
        sk = [median_time(lambda q=q, nn=nn: nn.kneighbors(q[None, :]), 1) for q in qs[: max(3, n_queries // 3)]]
        a, b = statistics.median(fm) * 1e3, statistics.median(sk) * 1e3
        print(f"  {n:>9} {a:>20.3f} {b:>23.3f} {b / a:>6.1f}")


def bench_loo(sizes: list[int], dim: int) -> None:
    from fmdistance.search import nearest

    rng = np.random.default_rng(1)
    print("\nLeave-one-out 1-NN over the whole library (all pairwise distances, chunked)")
    for n in sizes:
        X = rng.normal(size=(n, dim))
        t = median_time(lambda X=X: nearest(X, X, 1, exclude_self=True), 3 if n <= 10_000 else 1)
        print(f"  {n:>9} entries: {t:8.3f} s")


def bench_index(data: Path, repeat: int) -> None:
    from fmdistance.library import index_library

    if not data.is_dir():
        print(f"\n(no CMU data at {data}: indexing skipped)")
        return
    files = [p for p in data.rglob("*") if p.suffix.lower() in (".amc", ".bvh")]
    mb = sum(p.stat().st_size for p in files) / 1e6
    cold, warm = [], []
    for _ in range(repeat):
        with tempfile.TemporaryDirectory() as d:
            out = Path(d) / "lib.fmd"
            t = time.perf_counter()
            index_library([data], out, fps_table=data / "index.csv")
            cold.append(time.perf_counter() - t)
            t = time.perf_counter()
            index_library([data], out, fps_table=data / "index.csv")
            warm.append(time.perf_counter() - t)
    c, w = statistics.median(cold), statistics.median(warm)
    print(f"\nIndexing {len(files)} files ({mb:.1f} MB) of {data}, all cores, median of {repeat}:")
    print(f"  cold: {c:.2f} s ({len(files) / c:.0f} files/s, {mb / c:.0f} MB/s); nothing changed: {w:.3f} s")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="1000,10000,100000,1000000")
    ap.add_argument("--dim", type=int, default=61)
    ap.add_argument("-k", type=int, default=10)
    ap.add_argument("--queries", type=int, default=15)
    ap.add_argument("--loo-sizes", default="226,1000,10000")
    ap.add_argument("--data", type=Path, default=Path(__file__).resolve().parents[2] / "shared" / "data" / "cmu")
    ap.add_argument("--repeat", type=int, default=3)
    a = ap.parse_args()
    bench_queries([int(s) for s in a.sizes.split(",")], a.dim, a.k, a.queries)
    bench_loo([int(s) for s in a.loo_sizes.split(",")], a.dim)
    bench_index(a.data, a.repeat)


if __name__ == "__main__":
    main()
