"""Read+profile throughput and peak memory of fmdistance against other readers.

A benchmark, not a test: it prints figures (and with ``--json OUT`` writes them).

Throughput (single thread, warm page cache, median and min..max of ``--repeat`` runs, all in
one process, the runs of the readers interleaved so that noise on the machine falls on all alike):

* ``fmdistance.profile(path)``: streaming read + energy profile, frames never kept
* ``fmdistance.read(path)``: parse into a ``frames x K`` array only
* a NumPy baseline: for BVH, skip to the line after ``Frame Time:`` and ``np.loadtxt`` the rest;
  for AMC (loadtxt can't skip the bone names) lines are split in Python, bone names dropped and
  the numbers turned into an array by ``np.array(..., dtype=float64)``
* on a subset of the BVH files (``--python-readers-subset``), the PyPI readers ``bvhio``
  (``readAsBvh``, and ``readAsHierarchy`` which also builds the joint hierarchy) and ``bvh``
  (``Bvh(text)`` plus all frames as a float array), with fmdistance and NumPy on the same subset

Peak memory against file length: long BVH files made by repeating the frames of a real one
(1x, 4x, 16x, 64x by default), each measured in a fresh subprocess as the peak RSS during the
call minus the RSS after the imports (``VmHWM`` after a reset, see ``mem_child``).

Run from the repository root::

    .venv/bin/python bench/bench_read_profile.py [--data ../shared/data/cmu] [--repeat 5] [--json out.json]

MB are 10**6 bytes of file on disk.
"""

from __future__ import annotations

import argparse
import gc
import json
import os
import platform
import resource
import statistics
import subprocess
import sys
import tempfile
import time
import warnings
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

DEFAULT_DATA = Path(__file__).resolve().parents[2] / "shared" / "data" / "cmu"
AMC_FPS = 120.0


# --------------------------------------------------------------------------- baseline readers


def numpy_read_bvh(path: Path) -> np.ndarray:
    """BVH frames by ``np.loadtxt`` on everything after the ``Frame Time:`` line."""
    with open(path, encoding="ascii", errors="replace") as f:
        for line in f:
            if line.lstrip().startswith("Frame Time"):
                break
        else:
            raise ValueError(f"{path}: no 'Frame Time:' line")
        return np.loadtxt(f, dtype=np.float64, ndmin=2)


def numpy_read_amc(path: Path) -> np.ndarray:
    """AMC frames by splitting lines in Python, dropping bone names and frame numbers, then ``np.array``."""
    with open(path, encoding="ascii", errors="replace") as f:
        lines = f.read().splitlines()
    values: list[str] = []
    frames = 0
    started = False
    for line in lines:
        parts = line.split()
        if not parts or parts[0][0] in "#:":
            continue
        if len(parts) == 1 and parts[0].isdigit():
            frames += 1
            started = True
            continue
        if started:
            values.extend(parts[1:])
    return np.array(values, dtype=np.float64).reshape(frames, -1)


def bvhio_read(path: Path):
    import bvhio

    return bvhio.readAsBvh(str(path))


def bvhio_hierarchy(path: Path):
    import bvhio

    return bvhio.readAsHierarchy(str(path))


def bvh_read(path: Path) -> np.ndarray:
    import bvh

    with open(path) as f:
        mocap = bvh.Bvh(f.read())
    return np.array(mocap.frames, dtype=np.float64)


# --------------------------------------------------------------------------- timing


def time_pass(fn: Callable[[Path], object], files: Sequence[Path]) -> float:
    gc.collect()
    t0 = time.perf_counter()
    for p in files:
        fn(p)
    return time.perf_counter() - t0


def time_interleaved(
    readers: dict[str, Callable[[Path], object]], files: Sequence[Path], repeat: int
) -> dict[str, list[float]]:
    """``repeat`` passes over ``files`` for each reader, reader order rotated every pass."""
    names = list(readers)
    times: dict[str, list[float]] = {n: [] for n in names}
    for r in range(repeat):
        for n in names[r % len(names) :] + names[: r % len(names)]:
            times[n].append(time_pass(readers[n], files))
    return times


def summarise(times: list[float], nbytes: int, nfiles: int) -> dict:
    med = statistics.median(times)
    mb = nbytes / 1e6
    return {
        "runs_s": times,
        "median_s": med,
        "min_s": min(times),
        "max_s": max(times),
        "mb": mb,
        "files": nfiles,
        "mb_per_s": mb / med,
        "mb_per_s_min": mb / max(times),
        "mb_per_s_max": mb / min(times),
        "files_per_s": nfiles / med,
    }


def per_call(fn: Callable[[], object], n: int, repeat: int) -> float:
    """Median over ``repeat`` batches of the mean seconds of one call, ``n`` calls per batch."""
    out = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(n):
            fn()
        out.append((time.perf_counter() - t0) / n)
    return statistics.median(out)


# --------------------------------------------------------------------------- files


def find_files(data: Path) -> tuple[list[Path], list[Path]]:
    bvh = sorted(p for p in data.rglob("*") if p.suffix.lower() == ".bvh")
    amc = sorted(p for p in data.rglob("*") if p.suffix.lower() == ".amc")
    return bvh, amc


def total_bytes(files: Sequence[Path]) -> int:
    return sum(p.stat().st_size for p in files)


def spread_subset(files: Sequence[Path], n: int) -> list[Path]:
    """``n`` files evenly spaced over the sorted list (all of them when ``n`` is at least as many)."""
    if n >= len(files):
        return list(files)
    return [files[(i * len(files)) // n] for i in range(n)]


def split_bvh(text: str) -> tuple[list[str], list[str]]:
    """Header lines up to and including ``Frame Time:``, and the frame lines."""
    lines = text.splitlines()
    for i, line in enumerate(lines):
        if line.lstrip().startswith("Frame Time"):
            return lines[: i + 1], [ln for ln in lines[i + 1 :] if ln.strip()]
    raise ValueError("no 'Frame Time:' line")


def write_bvh(path: Path, header: list[str], frames: list[str], times: int = 1) -> int:
    n = len(frames) * times
    head = [f"Frames: {n}" if ln.lstrip().startswith("Frames:") else ln for ln in header]
    with open(path, "w", newline="\n") as f:
        f.write("\n".join(head) + "\n")
        block = "\n".join(frames) + "\n"
        for _ in range(times):
            f.write(block)
    return n


def write_tiny_amc(src_amc: Path, out_dir: Path, n_frames: int) -> Path:
    """The first ``n_frames`` frames of an AMC, with its ASF beside it under the same subject name."""
    import shutil

    subject = src_amc.stem.split("_")[0]
    asf = src_amc.parent / f"{subject}.asf"
    shutil.copy(asf, out_dir / asf.name)
    out = out_dir / f"{subject}_tiny.amc"
    kept: list[str] = []
    frame = 0
    for line in src_amc.read_text(errors="replace").splitlines():
        s = line.strip()
        if s.isdigit():
            frame += 1
            if frame > n_frames:
                break
        kept.append(line)
    out.write_text("\n".join(kept) + "\n")
    return out


# --------------------------------------------------------------------------- memory (subprocess)

MEM_MODES = ("profile", "read", "loadtxt")


def _proc_status_kib(*keys: str) -> dict[str, int]:
    out = {}
    with open("/proc/self/status") as f:
        for line in f:
            k, _, v = line.partition(":")
            if k in keys:
                out[k] = int(v.split()[0])
    return out


def mem_child(mode: str, path: str) -> None:
    """Runs in a fresh interpreter: prints peak-RSS figures of one call as JSON.

    ``ru_maxrss`` alone is no good here: Linux carries it over ``execve``, so a child started by a
    big parent begins at the parent's peak. The child's own peak is the kernel's ``VmHWM``, reset to
    the current RSS after the imports by writing 5 to ``/proc/self/clear_refs``; where that is
    impossible, ``ru_maxrss`` is used (and may read 0).
    """
    import fmdistance

    warnings.simplefilter("ignore")
    fn = {
        "profile": lambda: fmdistance.profile(path),
        "read": lambda: fmdistance.read(path).channels,
        "loadtxt": lambda: numpy_read_bvh(Path(path)),
    }[mode]
    gc.collect()
    ru_base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss  # KiB on Linux
    try:
        with open("/proc/self/clear_refs", "w") as f:
            f.write("5")
        base = _proc_status_kib("VmRSS", "VmHWM")
        source = "VmHWM" if base["VmHWM"] <= base["VmRSS"] + 64 else "ru_maxrss"
    except OSError:
        base, source = {}, "ru_maxrss"
    t0 = time.perf_counter()
    result = fn()
    dt = time.perf_counter() - t0
    ru_peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    if source == "VmHWM":
        b, pk = base["VmRSS"], _proc_status_kib("VmHWM")["VmHWM"]
    else:
        b, pk = ru_base, ru_peak
    del result
    print(
        json.dumps(
            {
                "mode": mode,
                "source": source,
                "base_kib": b,
                "peak_kib": pk,
                "delta_kib": pk - b,
                "ru_maxrss_base_kib": ru_base,
                "ru_maxrss_peak_kib": ru_peak,
                "s": dt,
            }
        )
    )


def run_mem_case(mode: str, path: Path) -> dict:
    cmd = [sys.executable, os.path.abspath(__file__), "--_mem-child", mode, str(path)]
    out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
    return json.loads(out.strip().splitlines()[-1])


# --------------------------------------------------------------------------- printing


def fmt_row(label: str, s: dict, base: dict | None) -> str:
    ratio = f"{s['mb_per_s'] / base['mb_per_s']:8.1f}x" if base and label[0] != "(" else f"{'':>9}"
    return (
        f"  {label:<40} {s['files']:>5} {s['mb']:>7.2f} {s['median_s']:>9.3f}  "
        f"{s['mb_per_s']:>8.1f} ({s['mb_per_s_min']:>7.1f} .. {s['mb_per_s_max']:>7.1f})  "
        f"{s['files_per_s']:>8.1f}  {ratio}"
    )


def print_table(title: str, rows: list[tuple[str, dict]], base_key: str | None) -> None:
    base = dict(rows).get(base_key) if base_key else None
    print(f"\n{title}")
    print(
        f"  {'reader':<40} {'files':>5} {'MB':>7} {'median s':>9}  {'MB/s':>8} ({'min':>7} .. {'max':>7})  "
        f"{'files/s':>8}  {'vs numpy':>9}"
    )
    for label, s in rows:
        print(fmt_row(label, s, base))


def machine_info() -> dict:
    model = ""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    try:
        affinity = sorted(os.sched_getaffinity(0))
    except AttributeError:
        affinity = []
    core = {}
    try:
        import hashlib

        from fmdistance import _core

        so = Path(_core.__file__)
        core = {
            "core_file": so.name,
            "core_mtime": time.strftime("%Y-%m-%d %H:%M:%S", time.localtime(so.stat().st_mtime)),
            "core_sha256": hashlib.sha256(so.read_bytes()).hexdigest()[:12],
        }
    except (ImportError, OSError):
        pass
    return {
        **core,
        "python": platform.python_version(),
        "numpy": np.__version__,
        "platform": platform.platform(),
        "cpu_model": model,
        "cpu_count": os.cpu_count(),
        "affinity": affinity,
        "openblas_coretype": os.environ.get("OPENBLAS_CORETYPE"),
    }


# --------------------------------------------------------------------------- main


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--data", type=Path, default=DEFAULT_DATA, help="folder with bvh/ and asfamc/ (default %(default)s)"
    )
    ap.add_argument("--repeat", type=int, default=5, help="runs per reader; medians are reported (default 5)")
    ap.add_argument(
        "--python-readers-subset", type=int, default=10, metavar="N",
        help="BVH files for the slow pure-Python readers, evenly spaced; 0 skips them (default 10)",
    )  # fmt: skip
    ap.add_argument("--memory-scales", default="1,4,16,64", help="frame repetitions for the memory part")
    ap.add_argument(
        "--memory-source", type=Path, default=None, help="BVH to repeat (default: the largest one)"
    )
    ap.add_argument("--no-memory", action="store_true", help="skip the peak-memory part")
    ap.add_argument("--cpu", type=int, default=None, help="pin the process (and subprocesses) to this CPU")
    ap.add_argument("--json", type=Path, default=None, metavar="OUT", help="also write the figures as JSON")
    ap.add_argument("--_mem-child", nargs=2, metavar=("MODE", "PATH"), help=argparse.SUPPRESS)
    args = ap.parse_args(argv)

    if args._mem_child:
        mem_child(*args._mem_child)
        return 0

    import fmdistance

    # fmdistance's notes (such as "Frame Time read as exactly 120 fps") are not what is timed
    warnings.simplefilter("ignore")
    if args.cpu is not None:
        os.sched_setaffinity(0, {args.cpu})

    data: Path = args.data
    bvh_files, amc_files = find_files(data)
    if not bvh_files and not amc_files:
        print(f"no .bvh or .amc files under {data}", file=sys.stderr)
        return 2
    info = machine_info()
    report: dict = {
        "machine": info,
        "data": str(data),
        "repeat": args.repeat,
        "fmdistance": fmdistance.__version__,
    }

    print("fmdistance read+profile benchmark")
    print(f"  data    {data}")
    print(f"  BVH     {len(bvh_files)} files, {total_bytes(bvh_files) / 1e6:.2f} MB")
    print(
        f"  AMC     {len(amc_files)} files, {total_bytes(amc_files) / 1e6:.2f} MB "
        f"(profiled at fps={AMC_FPS:g})"
    )
    print(
        f"  machine {info['cpu_model']}, {info['cpu_count']} CPUs, affinity {info['affinity']}, "
        f"python {info['python']}, numpy {info['numpy']}, fmdistance {fmdistance.__version__}, "
        f"OPENBLAS_CORETYPE={info['openblas_coretype']}"
    )
    if "core_sha256" in info:
        print(f"  core    {info['core_file']} built {info['core_mtime']}, sha256 {info['core_sha256']}")
    print(
        f"  method  single thread, warm page cache (all files read once first), {args.repeat} runs per "
        "reader interleaved; MB/s from the median run, (min .. max) over runs; 'vs numpy' = MB/s ratio "
        "to the NumPy baseline on the same files in this run"
    )

    # sanity: each reader gives the same frames (a wrong baseline would make a meaningless ratio)
    for p in bvh_files[:2]:
        ref = fmdistance.read(p).channels
        checks = [("loadtxt", numpy_read_bvh(p))]
        if args.python_readers_subset:
            checks.append(("bvh", bvh_read(p)))
        for name, arr in checks:
            if arr.shape != ref.shape or not np.allclose(arr, ref, rtol=1e-9, atol=1e-9):
                print(
                    f"  WARNING: {name} frames differ from fmdistance.read on {p.name}: "
                    f"{arr.shape}, {ref.shape}"
                )
    for p in amc_files[:2]:
        ref = fmdistance.read(p, fps=AMC_FPS).channels
        arr = numpy_read_amc(p)
        # fmdistance orders the columns by the ASF's bones, the AMC lines may not: compare sorted rows
        if arr.shape != ref.shape or not np.allclose(np.sort(arr, axis=1), np.sort(ref, axis=1), atol=1e-9):
            print(
                f"  WARNING: numpy AMC frames differ from fmdistance.read on {p.name}: "
                f"{arr.shape}, {ref.shape}"
            )

    for p in bvh_files + amc_files:  # warm the page cache
        p.read_bytes()

    results: dict = {}

    def fmd_profile_bvh(p):
        return fmdistance.profile(p)

    def fmd_read_bvh(p):
        return fmdistance.read(p)

    def fmd_profile_amc(p):
        return fmdistance.profile(p, fps=AMC_FPS)

    def fmd_read_amc(p):
        return fmdistance.read(p, fps=AMC_FPS)

    def read_bytes(p):
        return p.read_bytes()

    # ---- all BVH
    if bvh_files:
        nb, nf = total_bytes(bvh_files), len(bvh_files)
        t = time_interleaved(
            {
                "fmdistance.profile": fmd_profile_bvh,
                "fmdistance.read": fmd_read_bvh,
                "numpy loadtxt": numpy_read_bvh,
                "read_bytes": read_bytes,
            },
            bvh_files,
            args.repeat,
        )
        rows = [
            ("fmdistance.profile (read+profile, stream)", summarise(t["fmdistance.profile"], nb, nf)),
            ("fmdistance.read (parse to array)", summarise(t["fmdistance.read"], nb, nf)),
            ("numpy: skip header + np.loadtxt", summarise(t["numpy loadtxt"], nb, nf)),
            ("(Path.read_bytes only: I/O ceiling)", summarise(t["read_bytes"], nb, nf)),
        ]
        print_table(f"BVH, all {nf} files", rows, "numpy: skip header + np.loadtxt")
        results["bvh_all"] = dict(rows)

    # ---- all AMC
    if amc_files:
        nb, nf = total_bytes(amc_files), len(amc_files)
        t = time_interleaved(
            {
                "fmdistance.profile": fmd_profile_amc,
                "fmdistance.read": fmd_read_amc,
                "numpy amc": numpy_read_amc,
                "read_bytes": read_bytes,
            },
            amc_files,
            args.repeat,
        )
        rows = [
            ("fmdistance.profile (read+profile, stream)", summarise(t["fmdistance.profile"], nb, nf)),
            ("fmdistance.read (parse to array)", summarise(t["fmdistance.read"], nb, nf)),
            ("numpy: Python split + np.array", summarise(t["numpy amc"], nb, nf)),
            ("(Path.read_bytes only: I/O ceiling)", summarise(t["read_bytes"], nb, nf)),
        ]
        print_table(f"AMC, all {nf} files (ASF parsed per file, as fmdistance does)", rows,
                    "numpy: Python split + np.array")  # fmt: skip
        results["amc_all"] = dict(rows)

    # ---- BVH subset with the pure-Python readers
    if bvh_files and args.python_readers_subset > 0:
        sub = spread_subset(bvh_files, args.python_readers_subset)
        nb, nf = total_bytes(sub), len(sub)
        t = time_interleaved(
            {
                "fmdistance.profile": fmd_profile_bvh,
                "fmdistance.read": fmd_read_bvh,
                "numpy loadtxt": numpy_read_bvh,
                "bvhio.readAsBvh": bvhio_read,
                "bvhio.readAsHierarchy": bvhio_hierarchy,
                "bvh.Bvh": bvh_read,
            },
            sub,
            args.repeat,
        )
        from importlib.metadata import version

        rows = [
            ("fmdistance.profile (read+profile, stream)", summarise(t["fmdistance.profile"], nb, nf)),
            ("fmdistance.read (parse to array)", summarise(t["fmdistance.read"], nb, nf)),
            ("numpy: skip header + np.loadtxt", summarise(t["numpy loadtxt"], nb, nf)),
            (f"bvhio {version('bvhio')} readAsBvh", summarise(t["bvhio.readAsBvh"], nb, nf)),
            (f"bvhio {version('bvhio')} readAsHierarchy", summarise(t["bvhio.readAsHierarchy"], nb, nf)),
            (f"bvh {version('bvh')} Bvh(text) + frames as float", summarise(t["bvh.Bvh"], nb, nf)),
        ]
        print_table(
            f"BVH, subset of {nf} files for the pure-Python readers", rows, "numpy: skip header + np.loadtxt"
        )
        results["bvh_subset"] = dict(rows)
        results["bvh_subset_files"] = [p.name for p in sub]

    # ---- fixed cost per call (tiny files) and the throughput left once it is taken out
    with tempfile.TemporaryDirectory(prefix="fmd_bench_") as tmp:
        tmpd = Path(tmp)
        overhead: dict = {}
        if bvh_files:
            header, frames = split_bvh(bvh_files[0].read_text(errors="replace"))
            tiny = tmpd / "tiny.bvh"
            write_bvh(tiny, header, frames[:10])
            overhead["bvh_profile_s"] = per_call(lambda: fmdistance.profile(tiny), 200, args.repeat)
            overhead["bvh_read_s"] = per_call(lambda: fmdistance.read(tiny), 200, args.repeat)
            overhead["bvh_loadtxt_s"] = per_call(lambda: numpy_read_bvh(tiny), 200, args.repeat)
            overhead["bvh_tiny_bytes"] = tiny.stat().st_size
        if amc_files:
            tiny_amc = write_tiny_amc(amc_files[0], tmpd, 10)
            overhead["amc_profile_s"] = per_call(
                lambda: fmdistance.profile(tiny_amc, fps=AMC_FPS), 100, args.repeat
            )
            overhead["amc_read_s"] = per_call(
                lambda: fmdistance.read(tiny_amc, fps=AMC_FPS), 100, args.repeat
            )
            overhead["amc_tiny_bytes"] = tiny_amc.stat().st_size
        results["per_call_overhead"] = overhead
        print("\nFixed cost per call (10-frame files, median of per-call means)")
        for fmt_ in ("bvh", "amc"):
            if f"{fmt_}_profile_s" not in overhead:
                continue
            key = f"{fmt_}_all"
            s_prof = results[key]["fmdistance.profile (read+profile, stream)"]
            s_read = results[key]["fmdistance.read (parse to array)"]
            o_prof, o_read = overhead[f"{fmt_}_profile_s"], overhead[f"{fmt_}_read_s"]
            n = s_prof["files"]

            def net(s, o, n=n):
                rest = s["median_s"] - n * o
                return s["mb"] / rest if rest > 0 else float("nan")

            print(
                f"  {fmt_.upper()}: profile {o_prof * 1e3:.3f} ms, read {o_read * 1e3:.3f} ms per call "
                f"({overhead[f'{fmt_}_tiny_bytes']} B file); x {n} files = {n * o_prof:.3f} s of the profile "
                f"median {s_prof['median_s']:.3f} s ({100 * n * o_prof / s_prof['median_s']:.0f}%)"
            )
            print(
                f"       without it: profile {net(s_prof, o_prof):.1f} MB/s, "
                f"read {net(s_read, o_read):.1f} MB/s"
            )
            if fmt_ == "bvh":
                print(f"       (numpy loadtxt reader: {overhead['bvh_loadtxt_s'] * 1e3:.3f} ms per call)")

        # ---- peak memory against file length
        if not args.no_memory and bvh_files:
            src = args.memory_source or max(bvh_files, key=lambda p: p.stat().st_size)
            header, frames = split_bvh(src.read_text(errors="replace"))
            scales = [int(x) for x in args.memory_scales.split(",") if x.strip()]
            mem_rows = []
            for k in scales:
                path = tmpd / f"long_x{k}.bvh"
                n = write_bvh(path, header, frames, k)
                row = {"scale": k, "frames": n, "mb": path.stat().st_size / 1e6}
                for mode in MEM_MODES:
                    row[mode] = run_mem_case(mode, path)
                mem_rows.append(row)
                path.unlink()
            results["memory"] = {"source": str(src), "rows": mem_rows}
            print(
                f"\nPeak memory against file length (BVH frames of {src.name} repeated; fresh subprocess "
                "per cell; peak RSS during the call minus RSS after imports, MiB; time of the one call)"
            )
            print(
                f"  {'x':>4} {'frames':>9} {'file MB':>8}  {'profile MiB':>11} {'read MiB':>9} "
                f"{'loadtxt MiB':>11}  {'array MiB':>9}  {'profile s':>9} {'read s':>8} {'loadtxt s':>9}"
            )
            k_ch = fmdistance.read(src).channels.shape[1]
            for r in mem_rows:
                array_mib = r["frames"] * k_ch * 8 / 2**20
                print(
                    f"  {r['scale']:>4} {r['frames']:>9} {r['mb']:>8.1f}  "
                    f"{r['profile']['delta_kib'] / 1024:>11.1f} {r['read']['delta_kib'] / 1024:>9.1f} "
                    f"{r['loadtxt']['delta_kib'] / 1024:>11.1f}  {array_mib:>9.1f}  "
                    f"{r['profile']['s']:>9.3f} {r['read']['s']:>8.3f} {r['loadtxt']['s']:>9.3f}"
                )
            used = sorted({r[m]["source"] for r in mem_rows for m in MEM_MODES})
            print(
                f"  (array MiB = frames x {k_ch} channels x 8 bytes, the size of the float64 frames; "
                f"peak from {', '.join(used)})"
            )

    # ---- target
    print("\nTarget: >= 500 MB/s per core end to end (fmdistance.profile on all files)")
    for key, label in (("bvh_all", "BVH"), ("amc_all", "AMC")):
        if key in results:
            v = results[key]["fmdistance.profile (read+profile, stream)"]["mb_per_s"]
            print(f"  {label}: {v:.1f} MB/s  {'met' if v >= 500 else 'NOT met'}")

    if args.json:
        report["results"] = results
        args.json.write_text(json.dumps(report, indent=2))
        print(f"\nfigures written to {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
