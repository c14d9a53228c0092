"""Throughput of ``fmdistance index`` end to end, and of the core's profile pass alone.

A benchmark, not a test: it prints figures (``--json OUT`` also writes them). In one run, on the
shared CMU files (warm page cache, MB = 10**6 bytes of file on disk, median of ``--repeat`` runs):

* ``index``: ``fmdistance index ROOT -o FRESH.fmd --jobs J`` as a subprocess (wall time, Python
  start and imports included) and as :func:`fmdistance.library.index_library` in this process
  (the run's own ``IndexReport.seconds``: scan, hash, profile, glitches, rows, rig columns, write),
  and the same with the per-file path indexing took before the native batch (``_index._BATCH``);
  a fresh output every run;
* ``core``: the native profile pass alone on one core, file by file (``_core.profile_bvh_file``,
  ``_core.profile_amc``), and, where the core has it, the batch call that indexing uses
  (``_core.profile_files``: read once, SHA-256, parse, profile, glitch steps) on one thread;
* the one-thread passes also by their CPU time (``time.process_time``), which other load on a
  shared machine moves less than the wall time;
* ``numpy``: a NumPy ``loadtxt`` reader (BVH: ``np.loadtxt`` after ``Frame Time:``; AMC: lines split
  in Python, see ``bench_read_profile.py``), as the yardstick the figures are divided by.

* ``rerun``: ``index`` again on the library just written, nothing changed (a stat-only look at the
  library, nothing rewritten), in process (seconds and CPU seconds) and as a CLI subprocess (wall);
* ``startup``: ``python -c "import fmdistance.cli"`` and ``python -m fmdistance --version`` (wall);
* ``--generate N``: instead of the shared files as they are, N BVH files made in a temporary folder
  from the shared CMU BVH files (each a copy with a few leading frames dropped and 200-500 frames
  kept, so every file has its own content and hash), the size of a studio's take folder;
* ``--profile``: a cProfile of one in-process ``index`` run (CPU-time clock, the core called in the
  calling thread so that the profile sees it): the share of the run spent in the native core.

Run from the repository root::

    PYTHONPATH=python .venv/bin/python bench/bench_index.py [--data ../shared/data/cmu] [--jobs 2] [--repeat 3]
    PYTHONPATH=python .venv/bin/python bench/bench_index.py --generate 3000 --only bvh --profile
    PYTHONPATH=python .venv/bin/python bench/bench_index.py --generate 2000 --summary   # the issue's figures only
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_read_profile import numpy_read_amc, numpy_read_bvh  # noqa: E402

DEFAULT_DATA = Path(__file__).resolve().parents[2] / "shared" / "data" / "cmu"


def _files(root: Path, ext: str) -> list[Path]:
    return sorted(p for p in root.rglob(f"*{ext}") if p.is_file())


def _mb(files: list[Path]) -> float:
    return sum(p.stat().st_size for p in files) / 1e6


def index_cli(root: Path, jobs: int, repeat: int) -> list[float]:
    """Wall seconds of ``python -m fmdistance index`` runs, each to a fresh library."""
    out = []
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(repeat):
            lib = Path(tmp) / f"cli{i}.fmd"
            t0 = time.perf_counter()
            subprocess.run(
                [sys.executable, "-m", "fmdistance", "index", str(root), "-o", str(lib), "--jobs", str(jobs)],
                check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=os.environ.copy(),
            )  # fmt: skip
            out.append(time.perf_counter() - t0)
    return out


def index_api(root: Path, jobs: int, repeat: int, batch: bool = True) -> list[float]:
    """``IndexReport.seconds`` of in-process runs, each to a fresh library (``batch=False``: the
    per-file path that indexing took before the native batch, for a figure of the same run)."""
    from fmdistance.library import _index, index_library

    out = []
    old = _index._BATCH
    _index._BATCH = batch
    try:
        with tempfile.TemporaryDirectory() as tmp, warnings.catch_warnings():
            warnings.simplefilter("ignore")
            for i in range(repeat):
                rep = index_library([root], Path(tmp) / f"api{i}.fmd", jobs=jobs)
                out.append(rep.seconds)
    finally:
        _index._BATCH = old
    return out


def core_bvh(files: list[Path]) -> float:
    from fmdistance import _core

    t0 = time.perf_counter()
    for p in files:
        _core.profile_bvh_file(str(p))
    return time.perf_counter() - t0


def core_amc(files: list[Path]) -> float:
    from fmdistance import _core
    from fmdistance.io.amc import amc_skeleton
    from fmdistance.profile import profile_spec
    from fmdistance.rig import root_chain

    args = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for p in files:
            sk, _ = amc_skeleton(p)
            rot, scale, joints = profile_spec(sk.skeleton)
            args.append((str(p), list(sk.layout), rot, scale, joints, 1 / 120, 0, False,
                         root_chain(sk.skeleton).spec(sk.skeleton)))  # fmt: skip
    t0 = time.perf_counter()
    for a in args:
        _core.profile_amc(*a)
    return time.perf_counter() - t0


def core_batch(files: list[Path]) -> float | None:
    """The batch call indexing makes, on one thread (None where the core has none)."""
    try:
        from fmdistance.library._batch import bench_pass
    except ImportError:
        return None
    return bench_pass([str(p) for p in files], threads=1)


def numpy_pass(files: list[Path], reader) -> float:
    t0 = time.perf_counter()
    for p in files:
        reader(p)
    return time.perf_counter() - t0


def generate_bvh(src_root: Path, out: Path, n: int, seed: int = 0) -> Path:
    """``n`` BVH files under ``out`` made from the BVH files under ``src_root``: each a copy of one with
    0-5 leading frames dropped and 200-500 frames kept (its own content), 40 to a folder."""
    import random

    src = _files(src_root, ".bvh")
    if not src:
        raise SystemExit(f"no BVH files under {src_root} to generate from")
    texts = [p.read_text() for p in src]
    rnd = random.Random(seed)
    for i in range(n):
        head, _, motion = texts[i % len(texts)].partition("MOTION")
        lines = motion.split("\n")
        frames = [ln for ln in lines[3:] if ln.strip()]
        k = rnd.randint(0, 5)
        frames = frames[k : k + rnd.randint(200, 500)]
        d = out / f"s{i % 40:02d}"
        d.mkdir(parents=True, exist_ok=True)
        body = "\n".join([lines[0], f"Frames: {len(frames)}", lines[2], *frames])
        (d / f"take_{i:05d}.bvh").write_text(head + "MOTION" + body + "\n")
    return out


def rerun(root: Path, jobs: int, repeat: int, cli: bool) -> dict[str, list[float]]:
    """Seconds (and CPU seconds) of ``index`` runs with nothing changed, on a library written first."""
    from fmdistance.library import index_library

    out: dict[str, list[float]] = {"rerun_api_s": [], "rerun_api_cpu_s": [], "rerun_cli_s": []}
    with tempfile.TemporaryDirectory() as tmp, warnings.catch_warnings():
        warnings.simplefilter("ignore")
        lib = Path(tmp) / "lib.fmd"
        index_library([root], lib, jobs=jobs)
        time.sleep(RACY_WAIT)  # past the racy window of the write, as any later rerun is
        written = lib.stat().st_mtime_ns
        for _ in range(repeat):
            c0 = time.process_time()
            rep = index_library([root], lib, jobs=jobs)
            out["rerun_api_cpu_s"].append(time.process_time() - c0)
            out["rerun_api_s"].append(rep.seconds)
            if cli:
                t0 = time.perf_counter()
                cmd = [sys.executable, "-m", "fmdistance", "index", str(root), "-o", str(lib), "--jobs", str(jobs)]
                subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
                out["rerun_cli_s"].append(time.perf_counter() - t0)
        out["rewritten"] = [float(lib.stat().st_mtime_ns != written)]
    return out


#: Seconds a rerun waits after the first write (``_index.RACY_SECONDS`` and a margin).
RACY_WAIT = 2.5


def startup(repeat: int) -> dict[str, list[float]]:
    """Wall seconds of a Python start that imports the CLI, and of ``fmdistance --version``."""
    out: dict[str, list[float]] = {"import_cli_s": [], "version_s": [], "python_s": []}
    for _ in range(repeat):
        for key, args in (("python_s", ["-c", "pass"]), ("import_cli_s", ["-c", "import fmdistance.cli"]),
                          ("version_s", ["-m", "fmdistance", "--version"])):  # fmt: skip
            t0 = time.perf_counter()
            subprocess.run([sys.executable, *args], check=True, stdout=subprocess.DEVNULL)
            out[key].append(time.perf_counter() - t0)
    return out


def profile_split(root: Path, jobs: int) -> tuple[float, float, list[tuple[str, float]]]:
    """(total, core) CPU seconds of one ``index`` run under cProfile, and the core's calls by time.

    The clock is the process's CPU time and the core is called in the calling thread (``_batch._PREFETCH``
    off), so that the profile sees every core call; other load on the machine moves it little.
    """
    import cProfile
    import pstats

    import fmdistance.glitch  # noqa: F401 - imports are start-up (timed apart), not the run's work
    from fmdistance.library import _batch, index_library

    old = _batch._PREFETCH
    _batch._PREFETCH = False
    pr = cProfile.Profile(time.process_time)
    try:
        with tempfile.TemporaryDirectory() as tmp, warnings.catch_warnings():
            warnings.simplefilter("ignore")
            pr.enable()
            index_library([root], Path(tmp) / "lib.fmd", jobs=jobs)
            pr.disable()
    finally:
        _batch._PREFETCH = old
    st = pstats.Stats(pr)
    total = sum(v[2] for v in st.stats.values())  # type: ignore[attr-defined]
    core = [(k[2], v[2]) for k, v in st.stats.items() if "fmdistance._core" in k[2]]  # type: ignore[attr-defined]
    core.sort(key=lambda kv: -kv[1])
    return total, sum(v for _, v in core), core


def timed_split(root: Path, jobs: int) -> tuple[float, float]:
    """(total, core) CPU seconds of one ``index`` run without a profiler: the core's calls timed by the
    process's CPU clock around each (the core called in the calling thread, nothing else running then)."""
    import fmdistance.glitch  # noqa: F401 - imports are start-up, not the run's work
    from fmdistance import _core
    from fmdistance.library import _batch, index_library

    spent = [0.0]

    class Timed:
        def __getattr__(self, name):
            f = getattr(_core, name)
            if not callable(f) or name[0].isupper():
                return f

            def call(*args, **kwargs):
                c0 = time.process_time()
                try:
                    return f(*args, **kwargs)
                finally:
                    spent[0] += time.process_time() - c0

            return call

    old, old_core = _batch._PREFETCH, _batch._core
    _batch._PREFETCH, _batch._core = False, Timed()
    try:
        with tempfile.TemporaryDirectory() as tmp, warnings.catch_warnings():
            warnings.simplefilter("ignore")
            c0 = time.process_time()
            index_library([root], Path(tmp) / "lib.fmd", jobs=jobs)
            total = time.process_time() - c0
    finally:
        _batch._PREFETCH, _batch._core = old, old_core
    return total, spent[0]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=DEFAULT_DATA)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--no-cli", action="store_true", help="skip the subprocess runs")
    ap.add_argument("--only", choices=("bvh", "amc"), help="one format only")
    ap.add_argument("--json", type=Path)
    ap.add_argument("--generate", type=int, metavar="N", help="N generated BVH files instead of the shared ones")
    ap.add_argument("--profile", action="store_true", help="also a cProfile of one run: the core's share")
    ap.add_argument("--summary", action="store_true",
                    help="only the issue's figures: cold index, the numpy read, their ratio, the core's share "
                         "under cProfile, the rerun")  # fmt: skip
    a = ap.parse_args()
    if a.summary:
        summary(a)
        return
    results: dict = {"jobs": a.jobs, "repeat": a.repeat, "cores": os.cpu_count(), "load": os.getloadavg()}
    print(f"machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f} (other work on it counts)")
    sets = {"bvh": (a.data / "bvh", ".bvh", core_bvh, numpy_read_bvh),
            "amc": (a.data / "asfamc", ".amc", core_amc, numpy_read_amc)}  # fmt: skip
    gen_tmp = None
    if a.generate:
        gen_tmp = tempfile.TemporaryDirectory(prefix="fmd-bench-")
        root = generate_bvh(a.data / "bvh", Path(gen_tmp.name) / "takes", a.generate)
        sets = {"bvh": (root, ".bvh", core_bvh, numpy_read_bvh)}
    med = statistics.median
    for name, (root, ext, core, reader) in sets.items():
        if a.only and name != a.only:
            continue
        files = _files(root, ext)
        if not files:
            print(f"{name}: no files under {root}, skipped")
            continue
        mb = _mb(files)
        for f in files:  # warm the page cache
            f.read_bytes()
        r: dict = {"files": len(files), "mb": mb}
        r["index_api_s"] = index_api(root, a.jobs, a.repeat)
        r["index_per_file_s"] = index_api(root, a.jobs, a.repeat, batch=False)
        if not a.no_cli:
            r["index_cli_s"] = index_cli(root, a.jobs, a.repeat)
        cpu: dict[str, list[float]] = {}
        passes = [("core_s", core, (files,), a.repeat), ("batch_1thread_s", core_batch, (files,), a.repeat),
                  ("numpy_s", numpy_pass, (files, reader), max(1, a.repeat - 1))]  # fmt: skip
        for key, fn, args, n in passes:
            for _ in range(n):
                c0 = time.process_time()
                wall = fn(*args)
                if wall is not None:
                    r.setdefault(key, []).append(wall)
                    cpu.setdefault(key, []).append(time.process_time() - c0)
        r["cpu_s"] = cpu
        r.update(rerun(root, a.jobs, a.repeat, cli=not a.no_cli))
        np_rate = mb / med(r["numpy_s"])
        print(f"{name}: {len(files)} files, {mb:.1f} MB; jobs {a.jobs}; median of {a.repeat}")
        rows = [("index (in process, IndexReport.seconds)", "index_api_s"),
                ("index, per-file path as before the batch (same run)", "index_per_file_s"),
                ("index (CLI subprocess, wall)", "index_cli_s"),
                ("core profile pass, 1 core", "core_s"),
                ("batch pass (hash+parse+profile+glitch steps), 1 thread", "batch_1thread_s"),
                ("numpy loadtxt reader, 1 core", "numpy_s")]  # fmt: skip
        for label, key in rows:
            if key in r:
                rate = mb / med(r[key])
                r[key.replace("_s", "_mb_per_s")] = rate
                line = f"  {label:58s} {med(r[key]):7.3f} s  {rate:8.1f} MB/s  x{rate / np_rate:6.1f} numpy"
                if key in cpu:  # one thread: its CPU time, less moved by other load on the machine
                    c_rate, c_np = mb / med(cpu[key]), mb / med(cpu["numpy_s"])
                    r[key.replace("_s", "_cpu_mb_per_s")] = c_rate
                    line += f"   (CPU time: {c_rate:6.1f} MB/s, x{c_rate / c_np:4.1f} numpy)"
                print(line)
        np_s = med(r["numpy_s"])
        print(f"  {'index rerun, nothing changed (in process)':58s} {med(r['rerun_api_s']):7.3f} s  "
              f"(CPU {med(r['rerun_api_cpu_s']):.3f} s; numpy read of the files {np_s:.2f} s, "
              f"x{np_s / med(r['rerun_api_s']):.0f}; library rewritten: {bool(r['rewritten'][0])})")  # fmt: skip
        if r["rerun_cli_s"]:
            print(f"  {'index rerun, nothing changed (CLI subprocess, wall)':58s} {med(r['rerun_cli_s']):7.3f} s")
        if a.profile:
            total, core_s, calls = profile_split(root, a.jobs)
            r["profile"] = {"total_cpu_s": total, "core_cpu_s": core_s}
            print(f"  cProfile of index (CPU clock): {total:.2f} s, the native core {core_s:.2f} s = "
                  f"{100 * core_s / total:.0f}% ({', '.join(f'{n.split()[-1][:-1]} {v:.2f} s' for n, v in calls)})")
            total, core_s = timed_split(root, a.jobs)
            r["split"] = {"total_cpu_s": total, "core_cpu_s": core_s}
            print(f"  the same run without a profiler (CPU clock around the core's calls): {total:.2f} s, the core "
                  f"{core_s:.2f} s = {100 * core_s / total:.0f}%")
        results[name] = r
    st = startup(a.repeat)
    results["startup"] = st
    print(f"start-up (wall): python {med(st['python_s']):.3f} s, import fmdistance.cli "
          f"{med(st['import_cli_s']):.3f} s, fmdistance --version {med(st['version_s']):.3f} s")
    if gen_tmp is not None:
        gen_tmp.cleanup()
    if a.json:
        a.json.write_text(json.dumps(results, indent=2))


def summary(a) -> None:
    """The issue's figures for the BVH files (``--generate N`` or the shared ones), in one run: cold
    ``index`` (in process, and from the command line), the single-threaded NumPy read of the same
    files, their ratio, the core's share of a cold run under cProfile (and timed without it), the rerun."""
    med = statistics.median
    load0 = os.getloadavg()[0]
    gen_tmp = None
    root = a.data / "bvh"
    if a.generate:
        gen_tmp = tempfile.TemporaryDirectory(prefix="fmd-bench-")
        root = generate_bvh(a.data / "bvh", Path(gen_tmp.name) / "takes", a.generate)
    files = _files(root, ".bvh")
    mb = _mb(files)
    for f in files:  # warm the page cache
        f.read_bytes()
    r: dict = {"files": len(files), "mb": mb, "jobs": a.jobs, "cores": os.cpu_count()}
    r["index_api_s"], r["numpy_s"], r["index_cli_s"], r["index_cpu_s"], r["numpy_cpu_s"] = [], [], [], [], []
    for _ in range(a.repeat):  # interleaved, so that a change of load moves both
        c0 = time.process_time()
        r["index_api_s"] += index_api(root, a.jobs, 1)
        r["index_cpu_s"].append(time.process_time() - c0)
        c0 = time.process_time()
        r["numpy_s"].append(numpy_pass(files, numpy_read_bvh))
        r["numpy_cpu_s"].append(time.process_time() - c0)
    if not a.no_cli:
        r["index_cli_s"] = index_cli(root, a.jobs, a.repeat)
    total, core_s, _calls = profile_split(root, a.jobs)
    r["profile"] = {"total_cpu_s": total, "core_cpu_s": core_s}
    t_total, t_core = timed_split(root, a.jobs)
    r["split"] = {"total_cpu_s": t_total, "core_cpu_s": t_core}
    r.update(rerun(root, a.jobs, a.repeat, cli=not a.no_cli))
    r["load"] = [load0, os.getloadavg()[0]]
    np_s, api_s = med(r["numpy_s"]), med(r["index_api_s"])
    print(f"{len(files)} BVH files, {mb:.1f} MB; --jobs {a.jobs} on {os.cpu_count()} cores; load average "
          f"{load0:.1f} at the start, {os.getloadavg()[0]:.1f} at the end; medians of {a.repeat}")  # fmt: skip
    print(f"  index, cold (in process)              {api_s:7.2f} s   {mb / api_s:7.1f} MB/s")
    if r["index_cli_s"]:
        cli_s = med(r["index_cli_s"])
        print(f"  index, cold (command line, wall)      {cli_s:7.2f} s   {mb / cli_s:7.1f} MB/s")
    print(f"  numpy loadtxt read, one thread        {np_s:7.2f} s   {mb / np_s:7.1f} MB/s")
    line = f"  ratio numpy / index                   x{np_s / api_s:6.2f} (in process)"
    if r["index_cli_s"]:
        line += f", x{np_s / med(r['index_cli_s']):.2f} (command line)"
    print(line)
    cpu_i, cpu_n = med(r["index_cpu_s"]), med(r["numpy_cpu_s"])
    best = cpu_i / a.jobs  # every thread busy all the time: a bound, not a measurement
    print(f"  CPU seconds: index {cpu_i:.2f} (all threads), numpy read {cpu_n:.2f}: x{cpu_n / cpu_i:.2f}; on "
          f"{a.jobs} free cores the index takes at least {best:.2f} s (x{cpu_n / best:.1f} at best)")  # fmt: skip
    print(f"  core share under cProfile (CPU clock) {100 * core_s / total:6.1f}%  ({core_s:.2f} of {total:.2f} s)")
    print(f"  core share without a profiler         {100 * t_core / t_total:6.1f}%  ({t_core:.2f} of {t_total:.2f} s)")
    print(f"  index rerun, nothing changed          {med(r['rerun_api_s']):7.3f} s in process"
          + (f", {med(r['rerun_cli_s']):.3f} s command line" if r["rerun_cli_s"] else "")
          + f"; library rewritten: {bool(r['rewritten'][0])}")  # fmt: skip
    if gen_tmp is not None:
        gen_tmp.cleanup()
    if a.json:
        a.json.write_text(json.dumps(r, indent=2))


if __name__ == "__main__":
    main()
