"""Search and evaluation at scale: leave-one-out 1-NN, the 114-set sweep, ``fmdistance search`` from
the command line, and approximate (faiss) search, on generated data shaped like real profiles.

    python bench/bench_scale.py [--only loo,sweep,cli,ann] [--loo-sizes 10000,100000]
                                [--loo-mmap] [--loo-queries 10000] [--loo-before 3ff6b42]
                                [--sweep-takes 3000] [--cli-sizes 3000,1000000]
                                [--ann-sizes 1000000,10000000] [--dim 62] [--queries 1000]

* ``loo``: ``nearest(X, X, 1, exclude_self=True)`` on clustered 62-dimensional vectors (the size of
  62-LOG sets, z-normalised), 30% of them exact copies of others (``--loo-copies``), wall and CPU
  time, peak traced memory (numpy reports its buffers to ``tracemalloc``) and the process's peak
  resident memory, beside a plain NumPy leave-one-out (float64 blocks and argmin) of the same library
  in the same run; ``--loo-mmap``: the library a memory-mapped float32 ``.npy`` (the NumPy run on its
  first rows only, 4,096 at 10^5 and 400 at 10^6, against all, its time scaled to the whole library).
  ``--loo-queries M``: for sizes above M, M random rows are queried against all (exact answers, each
  leaving itself out) and the time of every row is EXTRAPOLATED (x distinct rows / M), and printed
  as such. Peak resident memory is the kernel's (reset before it, ``/proc/self/clear_refs``).
  ``--loo-before REV``: the kernel of ``search/_exact.py`` at git revision REV is timed first on the
  same library in the same process (before/after), and the answers compared.
* ``sweep``: :func:`fmdistance.analysis.sweep` over the 114 feature sets on a table of generated takes
  (profiles of :mod:`fmdistance.datasets.synthetic` motions, jittered per take and channel).
* ``cli``: wall time of ``python -m fmdistance search ENTRY -l LIB`` in a fresh process, median of
  runs after one warm-up run (which fills the feature cache); the library file is written column by
  column, so 10^6 entries take seconds to make.
* ``ann``: :mod:`fmdistance.search._ann` (faiss) recall@10 against exact search and ms per query
  (single queries and batches), with build time and index memory.

Figures are printed; nothing is asserted.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
import tracemalloc
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]


def clustered(n: int, dim: int, seed: int = 0, clusters: int = 200, dtype=np.float64) -> np.ndarray:
    """z-normalised-looking vectors: ``clusters`` centres, spread per dimension like log energies."""
    rng = np.random.default_rng(seed)
    centres = rng.normal(size=(clusters, dim)).astype(dtype)
    spread = rng.uniform(0.1, 0.5, size=dim).astype(dtype)
    X = np.empty((n, dim), dtype=dtype)
    step = 1_000_000
    for s in range(0, n, step):
        m = min(step, n - s)
        c = rng.integers(0, clusters, size=m)
        X[s : s + m] = centres[c] + rng.standard_normal(size=(m, dim), dtype=np.float32).astype(dtype) * spread
    return X


def peak_rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


# ------------------------------------------------------------------------------------------ loo
def with_copies(X: np.ndarray, fraction: float, seed: int = 0) -> np.ndarray:
    """``X`` with ``fraction`` of its rows replaced by exact copies of others (a take indexed twice, a
    re-export), the copies spread through the library."""
    if fraction <= 0:
        return X
    rng = np.random.default_rng(seed)
    n = len(X)
    dst = rng.choice(n, size=int(fraction * n), replace=False)
    keep = np.setdiff1d(np.arange(n), dst)
    X[dst] = X[rng.choice(keep, size=len(dst))]
    return X


def numpy_loo(X: np.ndarray, block: int = 1024) -> np.ndarray:
    """The yardstick: leave-one-out 1-NN in plain NumPy (float64 distances of a block of rows to all, argmin)."""
    return numpy_loo_rows(X, len(X), block)


def numpy_loo_rows(X: np.ndarray, m: int, block: int = 1024) -> np.ndarray:
    """:func:`numpy_loo` for the first ``m`` rows only (each against the whole of ``X``); blocks of at
    most 2^27 distances (1 GB), so 10^6 rows fit."""
    block = max(1, min(block, (1 << 27) // len(X)))
    xx = np.einsum("ij,ij->i", X, X)
    out = np.empty(m, dtype=np.int64)
    for s in range(0, m, block):
        q = X[s : min(s + block, m)]
        d = xx[None, :] + np.einsum("ij,ij->i", q, q)[:, None] - 2.0 * (q @ X.T)
        d[np.arange(len(q)), np.arange(s, s + len(q))] = np.inf
        out[s : s + len(q)] = d.argmin(axis=1)
    return out


def reset_peak_rss() -> None:
    """Starts the process's peak resident memory afresh (Linux: ``/proc/self/clear_refs``), so that the
    figure is the kernel's, not the making of the library's."""
    try:
        Path("/proc/self/clear_refs").write_text("5")
    except OSError:
        pass


def peak_rss_since_reset_mb() -> float:
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024
    except OSError:
        pass
    return peak_rss_mb()


def loo_library(n: int, dim: int, copies: float, mmap_dir: Path | None) -> np.ndarray:
    X = with_copies(clustered(n, dim, seed=1), copies)
    if mmap_dir is None:
        return X
    # the library memory-mapped, as a library of parts too large to load is
    mm = np.lib.format.open_memmap(mmap_dir / f"loo{n}.npy", mode="w+", dtype=np.float32, shape=X.shape)
    mm[:] = X
    mm.flush()
    del X, mm
    return np.load(mmap_dir / f"loo{n}.npy", mmap_mode="r")


def kernel_at(rev: str, folder: Path):
    """The ``nearest`` of ``search/_exact.py`` at git revision ``rev``, loaded beside the current one."""
    import importlib.util

    src = subprocess.run(["git", "-C", str(REPO), "show", f"{rev}:python/fmdistance/search/_exact.py"],
                         capture_output=True, text=True, check=True).stdout  # fmt: skip
    path = folder / "_exact_before.py"
    path.write_text(src)
    spec = importlib.util.spec_from_file_location("fmdistance.search._exact_before", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod.nearest


def bench_loo(sizes: list[int], dim: int, copies: float = 0.3, baseline_max: int = 100_000,
              mmap_dir: Path | None = None, n_queries: int = 0, seed: int = 0, before: str = "") -> None:  # fmt: skip
    from fmdistance.search import nearest

    print(f"Leave-one-out 1-NN: nearest(X, X, 1, exclude_self=True), {dim} features, clustered, "
          f"{100 * copies:.0f}% of the rows exact copies of others"
          f"{', memory-mapped float32' if mmap_dir is not None else ''}; {os.cpu_count()} CPUs; load average "
          f"{os.getloadavg()[0]:.1f}")  # fmt: skip
    if n_queries:
        print(f"  (sizes above {n_queries} entries: {n_queries} random rows queried against all, each leaving "
              "itself out (nearest(X, X[rows], 1, groups=...), each sampled row a group of its own, the others "
              "one group, whose copies the kernel merges): exact answers for those rows, and the time of all "
              "rows EXTRAPOLATED, x distinct rows / queries, since the kernel searches each group of identical "
              "rows once)")  # fmt: skip
    print(f"  {'entries':>9} {'seconds':>9} {'CPU s':>8} {'peak traced MB':>15} {'peak RSS MB':>12} "
          f"{'numpy s':>9} {'x numpy':>8}")  # fmt: skip
    for n in sizes:
        X = loo_library(n, dim, copies, mmap_dir)
        sampled = 0 < n_queries < n
        if before and not sampled:  # the kernel at another revision, same library, same process, just before
            with tempfile.TemporaryDirectory() as tmp:
                old = kernel_at(before, Path(tmp))
            reset_peak_rss()
            t, c = time.perf_counter(), time.process_time()
            ref_before = old(X, X, 1, exclude_self=True)
            dt, cpu = time.perf_counter() - t, time.process_time() - c
            rss = peak_rss_since_reset_mb()
            print(f"  {n:>9} {dt:>9.2f} {cpu:>8.2f} {'':>15} {rss:>12.0f}   the kernel at {before}", flush=True)
        sel = np.sort(np.random.default_rng(seed).choice(n, n_queries, replace=False)) if sampled else None
        reset_peak_rss()
        tracemalloc.start()
        t, c = time.perf_counter(), time.process_time()
        if sampled:  # each sampled row its own group, all others one: it leaves itself out, the rest merge copies
            gx = np.full(n, -1)
            gx[sel] = sel
            got, _ = nearest(X, X[sel], 1, groups=gx, query_groups=sel)
        else:
            got, got_d = nearest(X, X, 1, exclude_self=True)
        dt, cpu = time.perf_counter() - t, time.process_time() - c
        _, peak = tracemalloc.get_traced_memory()
        tracemalloc.stop()
        rss = peak_rss_since_reset_mb()  # before the NumPy run, which holds a block of float64 distances
        mem = f"{peak / 2**20:>15.0f} {rss:>12.0f}"
        if sampled:
            print(f"  {n:>9} {dt:>9.2f} {cpu:>8.2f} {mem}   measured: {n_queries} queries", flush=True)
            f = (n - int(copies * n)) / n_queries  # distinct rows (with_copies: each copy a twin of a non-copy)
            dt, cpu, mem = dt * f, cpu * f, f"{'':>15} {'':>12}"
        base = ratio = ""
        if mmap_dir is not None or sampled:
            # the yardstick on the first rows only (queries against the whole library), scaled to n: the
            # NumPy run of every row would be as long as the kernel's again and more
            m = min(n, 4096, max(256, 4 * 10**8 // n))
            Xd = np.asarray(X, dtype=np.float64)
            t = time.perf_counter()
            numpy_loo_rows(Xd, m)
            nb = (time.perf_counter() - t) * n / m
            base, ratio = f"{nb:9.2f}", f"{nb / dt:8.1f}  (NumPy on {m} rows, scaled to {n})"
            del Xd
        elif n <= baseline_max:
            t = time.perf_counter()
            ref = numpy_loo(np.asarray(X, dtype=np.float64))
            nb = time.perf_counter() - t
            base, ratio = f"{nb:9.2f}", f"{nb / dt:8.1f}"
            # the yardstick's float64 expansion may pick another of two near-equal neighbours
            same = float(np.mean(ref == got[:, 0]))
            ratio += f"  (same neighbour {100 * same:.2f}%)"
        extra = "   EXTRAPOLATED to all rows" if sampled else ""
        if before and not sampled:
            same = np.array_equal(ref_before[0], got) and np.array_equal(ref_before[1], got_d)
            extra += f"   (identical to the kernel at {before}: {same})"
        print(f"  {n:>9} {dt:>9.2f} {cpu:>8.2f} {mem} {base:>9} {ratio}{extra}", flush=True)
        del X


# ------------------------------------------------------------------------------------------ tables
def base_profiles(per_class: int = 20, seed: int = 0):
    import fmdistance
    from fmdistance.datasets import synthetic

    kinds = [k for k in synthetic.CLASSES for _ in range(per_class)]
    return [fmdistance.profile(synthetic.make_motion(k, seed=seed + i)) for i, k in enumerate(kinds)], kinds


def jittered_rows(n: int, seed: int = 0):
    """Library rows of ``n`` takes: the generated profiles, each copied with its energies jittered
    (log-normal, per take and channel), so the classes overlap as real ones do."""
    from fmdistance.library._library import Library

    profiles, kinds = base_profiles()
    lib = Library.from_profiles(profiles, labels=kinds, names=[f"b{i}" for i in range(len(profiles))])
    base = lib.records()
    rng = np.random.default_rng(seed)
    rows = []
    for i in range(n):
        b = base[i % len(base)]
        r = dict(b)
        k = len(b["euler"])
        g = np.exp(0.35 * rng.standard_normal(k))
        r["euler"] = b["euler"] * g
        r["quaternion"] = b["quaternion"] * g
        r["mean_pose"] = b["mean_pose"] + 0.01 * rng.standard_normal(k)
        r["name"] = f"take{i:07d}"
        r["path"] = f"/takes/take{i:07d}.bvh"
        rows.append(r)
    return rows, lib._skeletons


def generated_table(n: int, seed: int = 0):
    from fmdistance.library._library import Library

    rows, skeletons = jittered_rows(n, seed)
    return Library(rows, skeletons).table()


def write_big_library(path: Path, n: int, seed: int = 0) -> None:
    """A library file of ``n`` jittered takes written column by column (no per-row Python)."""
    import pyarrow as pa
    import pyarrow.parquet as pq
    from fmdistance.library import _store
    from fmdistance.library._library import Library

    rows, skeletons = jittered_rows(120, seed)
    small = Library(rows, skeletons).to_arrow(path)
    rng = np.random.default_rng(seed)
    pick = pa.array(np.arange(n) % len(rows))
    cols = {}
    for name in small.column_names:
        col = small.column(name).combine_chunks()
        if name == _store.SKELETON_COLUMN:
            defs = [None] * n
            for i, d in enumerate(col.to_pylist()):
                if d is not None:
                    defs[i] = d
            cols[name] = pa.array(defs, type=pa.string())
        elif name in ("name", "path"):
            fmt = "take{:07d}" if name == "name" else "takes/take{:07d}.bvh"
            cols[name] = pa.array([fmt.format(i) for i in range(n)], type=pa.string())
        elif name in _store.ARRAY_COLUMNS:
            base = np.stack(col.to_numpy(zero_copy_only=False))
            k = base.shape[1]
            vals = base[np.arange(n) % len(rows)]
            if name == "mean_pose":
                vals = vals + 0.01 * rng.standard_normal(vals.shape)
            else:
                vals = vals * np.exp(0.35 * rng.standard_normal(vals.shape))
            offsets = pa.array(np.arange(n + 1, dtype=np.int64) * k)
            cols[name] = pa.LargeListArray.from_arrays(offsets, pa.array(vals.ravel())).cast(pa.list_(pa.float64()))
        else:
            cols[name] = col.take(pick)
    table = pa.table(cols, schema=small.schema)
    pq.write_table(table, path, compression="zstd")


def prefill_cache(path: Path, feature_set: str = "61-LOG-cons-nqua-norm") -> None:
    """Fills the search cache of a big generated library as its first search would (features of all
    entries, normalisation fitted on all), from the packed arrays: opening 10^6 entries as a Library
    (one Python dict per row) would take minutes."""
    import pyarrow.parquet as pq
    from fmdistance.features import FMDistance
    from fmdistance.library import _store
    from fmdistance.search._cache import FeatureCache
    from fmdistance.search._fast import fill_cache

    t = pq.read_table(path, columns=["name", "label", "path", "format", "skeleton", *_store.ARRAY_COLUMNS])
    base = Path(path).parent
    meta = t.select(["name", "label", "path", "format", "skeleton"]).to_pandas()
    meta["path"] = [str(base / p) for p in meta["path"]]
    packed = np.hstack([np.stack(t.column(c).to_numpy()) for c in _store.ARRAY_COLUMNS])
    rows, skeletons = jittered_rows(1)
    skel = next(iter(skeletons.values()))
    fm = FMDistance(feature_set=feature_set, skeleton=skel).fit(packed)

    class Fitted:  # what fill_cache reads of a fitted MotionSearch
        pass

    s = Fitted()
    s.feature_set, s.body_map, s.unmapped = feature_set, None, "drop"
    s.features_ = fm.transform(packed)
    s.kept_ = np.arange(len(meta))
    s.notes_, s.transformer_ = [], fm

    class Lib:
        settings: dict = {}

    class Table:
        def __init__(self, meta):
            self.meta = meta

        def __len__(self) -> int:
            return len(self.meta)

    tab = Table(meta)
    FeatureCache(path).store_meta(Lib(), tab)
    fill_cache(path, Lib(), tab, s, None, None)


# ------------------------------------------------------------------------------------------ sweep
def bench_sweep(n: int) -> None:
    from fmdistance.analysis import sweep

    table = generated_table(n)
    sweep(table.subset(list(range(60))))  # imports and first-call costs out of the figure
    times, cpu = [], []
    for _ in range(2):
        t, c = time.perf_counter(), time.process_time()
        r = sweep(table)
        times.append(time.perf_counter() - t)
        cpu.append(time.process_time() - c)
    best = r.best()
    print(f"\nSweep of {len(r.results)} feature sets on {n} generated takes: {statistics.median(times):.2f} s "
          f"(runs {', '.join(f'{x:.2f}' for x in times)}; CPU {', '.join(f'{x:.2f}' for x in cpu)} s); "
          f"best {best} at {r.error(best):.2f}% error")  # fmt: skip


# ------------------------------------------------------------------------------------------ cli
def cli_time(lib: Path, query: str, extra: list[str], repeat: int) -> tuple[float, str]:
    env = dict(os.environ, PYTHONPATH=str(REPO / "python"))
    cmd = [sys.executable, "-m", "fmdistance", "search", query, "-l", str(lib), "-k", "10", *extra]
    out = subprocess.run(cmd, env=env, capture_output=True, text=True, check=True).stdout  # warm-up, fills the cache
    ts = []
    for _ in range(repeat):
        t = time.perf_counter()
        subprocess.run(cmd, env=env, capture_output=True, text=True, check=True)
        ts.append(time.perf_counter() - t)
    return statistics.median(ts), out


def bench_cli(sizes: list[int], repeat: int) -> None:
    env = dict(os.environ, PYTHONPATH=str(REPO / "python"))
    t = time.perf_counter()
    subprocess.run([sys.executable, "-c", "pass"], env=env, check=True)
    bare = time.perf_counter() - t
    print(f"\nfmdistance search from the command line (a bare `python -c pass` takes {bare:.3f} s)")
    with tempfile.TemporaryDirectory() as d:
        for n in sizes:
            lib = Path(d) / f"lib{n}.fmd"
            t = time.perf_counter()
            write_big_library(lib, n)
            made = time.perf_counter() - t
            mb = lib.stat().st_size / 2**20
            if n > 20_000:
                t = time.perf_counter()
                prefill_cache(lib)
                print(f"  {'':>9} (cache filled from the packed arrays in {time.perf_counter() - t:.1f} s)")
            wall, out = cli_time(lib, "take0000003", [], repeat)
            line = next((x for x in out.splitlines() if "nearest" in x), "")
            print(f"  {n:>9} entries ({mb:.0f} MB, written in {made:.1f} s): {wall:.3f} s wall, median of {repeat}",
                  flush=True)  # fmt: skip
            print(f"  {'':>9} {line.strip()}")
            for extra in (["--exact"], ["-O", "json"]):
                try:
                    w, _ = cli_time(lib, "take0000003", extra, repeat)
                    print(f"  {'':>9} with {' '.join(extra)}: {w:.3f} s")
                except subprocess.CalledProcessError:
                    pass


# ------------------------------------------------------------------------------------------ ann
def bench_ann(sizes: list[int], dim: int, n_queries: int, k: int = 10) -> None:
    from fmdistance.search import _ann, nearest

    print(f"\nApproximate search (faiss), {dim} features float32, k={k}, {n_queries} queries held out")
    for n in sizes:
        X = clustered(n + n_queries, dim, seed=2, clusters=max(200, n // 5000), dtype=np.float32)
        Q, X = X[:n_queries].copy(), X[n_queries:]
        t = time.perf_counter()
        truth, _ = nearest(X, Q, k)
        exact_s = time.perf_counter() - t
        t = time.perf_counter()
        index = _ann.build(X)
        build = time.perf_counter() - t
        idx, _ = index.query(Q[:50], k)  # warm-up
        t = time.perf_counter()
        idx, _ = index.query(Q, k)
        batch_ms = (time.perf_counter() - t) / n_queries * 1e3
        singles = []
        for q in Q[:200]:
            t = time.perf_counter()
            index.query(q[None, :], k)
            singles.append(time.perf_counter() - t)
        recall = np.mean([len(set(a) & set(b)) / k for a, b in zip(idx, truth, strict=True)])
        tuned = getattr(index, "recall_estimate_", None)
        print(f"  {n:>9} vectors: {index.kind} efSearch {getattr(index, 'ef_search', '-')} "
              f"(tuned: recall {tuned} on rows held out of the graph)")  # fmt: skip
        print(f"  {n:>9} vectors: {index.kind}; recall@{k} {recall:.4f}; {batch_ms:.3f} ms/query in a batch, "
              f"{statistics.median(singles) * 1e3:.3f} ms single; build {build:.1f} s; index "
              f"{index.nbytes / 2**20:.0f} MB; exact {exact_s / n_queries * 1e3:.2f} ms/query", flush=True)  # fmt: skip
        del X, index


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", default="loo,sweep,cli,ann")
    ap.add_argument("--loo-sizes", default="10000,100000")
    ap.add_argument("--sweep-takes", type=int, default=3000)
    ap.add_argument("--cli-sizes", default="3000,1000000")
    ap.add_argument("--cli-repeat", type=int, default=5)
    ap.add_argument("--ann-sizes", default="1000000,10000000")
    ap.add_argument("--dim", type=int, default=62)
    ap.add_argument("--queries", type=int, default=1000)
    ap.add_argument("--loo-copies", type=float, default=0.3, help="fraction of exact copies in the LOO library")
    ap.add_argument("--loo-baseline-max", type=int, default=100_000, help="largest LOO size given the NumPy run")
    ap.add_argument("--loo-mmap", action="store_true", help="the LOO library memory-mapped (float32 .npy)")
    ap.add_argument("--loo-queries", type=int, default=0,
                    help="above this many entries: this many random rows as queries, time extrapolated")  # fmt: skip
    ap.add_argument("--loo-before", default="", help="also time the LOO kernel of this git revision, just before")
    args = ap.parse_args()
    only = set(args.only.split(","))
    ints = lambda s: [int(float(x)) for x in s.split(",") if x]  # noqa: E731
    print(json.dumps({"cpus": os.cpu_count(), "python": sys.version.split()[0]}))
    if "loo" in only:
        with tempfile.TemporaryDirectory() as tmp:
            bench_loo(ints(args.loo_sizes), args.dim, args.loo_copies, args.loo_baseline_max,
                      Path(tmp) if args.loo_mmap else None, args.loo_queries,
                      before=args.loo_before)  # fmt: skip
    if "sweep" in only:
        bench_sweep(args.sweep_takes)
    if "cli" in only:
        bench_cli(ints(args.cli_sizes), args.cli_repeat)
    if "ann" in only:
        bench_ann(ints(args.ann_sizes), args.dim, args.queries)


if __name__ == "__main__":
    main()
