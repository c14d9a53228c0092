"""Cross-pipeline search: is the same trial from another pipeline its nearest take?

A library is built from the shared CMU trials present both as ASF/AMC and as BVH, in three
pipelines: ``amc`` (the AMC files, at the rates of ``index.csv``), ``bvh`` (CMU's BVH conversions,
120 fps, a T-pose first frame) and ``bvh30m`` (each BVH resampled to 30 fps, rescaled to metres,
with one more bind frame in front: written in code to a temporary folder). For every ordered pair
of pipelines (A, B) and each take of A, the takes of B are ranked by distance under a feature set;
top-1 is the share of takes whose own trial is the nearest take of B, top-10 among the 10 nearest.

Run: ``python bench/bench_pipelines.py [--data ../shared/data/cmu] [--limit N] [--sets 31-LOG-cons-qua-norm ...]
[--time-base paper]``
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import tempfile
import time
import warnings
from pathlib import Path

import fmdistance
import numpy as np
from fmdistance.features import compute_features
from fmdistance.io.writers import write_bvh
from fmdistance.library import Library, index_library

DEFAULT = Path(__file__).resolve().parents[1] / ".." / "shared" / "data" / "cmu"
#: The sets compared; the first is the default for libraries of several rigs (``MIXED_RIG_FEATURE_SET``).
SETS = ("31-LOG-est-qua-norm", "31-LOG-cons-qua-norm", "29-LOG-cons-qua-norm", "4-LOG-est-qua-norm")
#: One CMU ASF length unit in metres (``:units length 0.45``: 1 / 0.45 inch).
CMU_UNIT_M = 0.0254 / 0.45


def shared_trials(data: Path) -> list[str]:
    """Trials present both as BVH and as AMC (with their subject's ASF)."""
    bvh = {p.stem for p in data.glob("bvh/*/*.bvh")}
    amc = {p.stem for p in data.glob("asfamc/*/*.amc") if (p.parent / f"{p.stem.split('_')[0]}.asf").is_file()}
    return sorted(bvh & amc)


def resampled_metres_bind(m: fmdistance.Motion, *, step: int = 4, unit: float = CMU_UNIT_M) -> fmdistance.Motion:
    """``m`` at 1/``step`` of its rate, lengths in metres, one bind frame (rotations 0) in front."""
    skel = m.skeleton
    joints = tuple(
        dataclasses.replace(
            j,
            offset=tuple(float(v) * unit for v in j.offset),
            end_sites=tuple(tuple(float(v) * unit for v in e) for e in j.end_sites),
        )
        for j in skel.joints
    )
    x = m.channels[::step].copy()
    trans = np.array([c.kind == "translation" for c in skel.channels])
    x[:, trans] *= unit
    bind = x[0].copy()
    bind[~trans] = 0.0
    x = np.vstack([bind[None, :], x])
    return dataclasses.replace(m, skeleton=dataclasses.replace(skel, joints=joints), channels=x, fps=m.fps / step)


def build(
    data: Path, trials: list[str], folder: Path, *, jobs: int | None = None, time_base: str = "seconds"
) -> Library:
    """The library of the three pipelines (the shared files read where they are, the copies in ``folder``)."""
    copy_root = folder / "bvh30m"
    amc_files, bvh_files = [], []
    for trial in trials:
        subject = trial.split("_")[0]
        amc_files.append(data / "asfamc" / subject / f"{trial}.amc")
        src = data / "bvh" / subject / f"{trial}.bvh"
        bvh_files.append(src)
        c = copy_root / subject
        c.mkdir(parents=True, exist_ok=True)
        write_bvh(c / f"{trial}.bvh", resampled_metres_bind(fmdistance.read(src)), precision=6)
    lib_path = folder / "pipelines.fmd"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        index_library([*amc_files, *bvh_files, copy_root], lib_path, fps_table=data / "index.csv", jobs=jobs,
                      time_base=time_base)  # fmt: skip
    return Library.open(lib_path)


def pipeline_of(path: str) -> str:
    parts = Path(path).parts
    if "bvh30m" in parts:
        return "bvh30m"
    return "amc" if str(path).lower().endswith(".amc") else "bvh"


def ranks(x: np.ndarray, trial: list[str], pipe: list[str], a: str, b: str) -> np.ndarray:
    """For each take of pipeline ``a``: the rank (0 = nearest) of its own trial among the takes of ``b``."""
    ia = [i for i, p in enumerate(pipe) if p == a]
    ib = [i for i, p in enumerate(pipe) if p == b]
    out = []
    for i in ia:
        d = np.linalg.norm(x[ib] - x[i], axis=1)
        order = [trial[ib[k]] for k in np.argsort(d, kind="stable")]
        out.append(order.index(trial[i]) if trial[i] in order else len(order))
    return np.array(out)


def table(lib: Library, feature_set: str) -> dict[tuple[str, str], tuple[float, float, int]]:
    """(A, B) -> (top-1, top-10, takes of A) under ``feature_set``."""
    t = lib.table()
    x, _ = compute_features(t, feature_set)
    trial = [str(n) for n in t.meta["name"]]
    pipe = [pipeline_of(str(p)) for p in t.meta["path"]]
    names = sorted(set(pipe))
    out = {}
    for a in names:
        for b in names:
            if a != b:
                r = ranks(x, trial, pipe, a, b)
                out[(a, b)] = (float(np.mean(r == 0)), float(np.mean(r < 10)), len(r))
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=DEFAULT)
    ap.add_argument("--limit", type=int, default=0, help="only the first N shared trials (0: all)")
    ap.add_argument("--sets", nargs="+", default=list(SETS))
    ap.add_argument("--jobs", type=int, default=None)
    ap.add_argument("--time-base", choices=("seconds", "paper"), default="seconds",
                    help="the profiles' filter (paper: the 5-frame filter at each file's rate, for comparison)")
    args = ap.parse_args(argv)
    trials = shared_trials(args.data)
    if args.limit:
        trials = trials[: args.limit]
    if not trials:
        print(f"no trials under {args.data} in both AMC and BVH", file=sys.stderr)
        return 1
    with tempfile.TemporaryDirectory(prefix="fmd-pipelines-") as tmp:
        t0 = time.perf_counter()
        lib = build(args.data, trials, Path(tmp), jobs=args.jobs, time_base=args.time_base)
        entries = lib.entries
        ok = entries[entries["status"] == "ok"]
        print(f"{len(trials)} trials x 3 pipelines: {len(ok)} of {len(entries)} entries ok, indexed in "
              f"{time.perf_counter() - t0:.1f} s; rates {sorted(set(ok['fps']))}; "
              f"time base {sorted(set(ok['time_base']))}")  # fmt: skip
        for fs in args.sets:
            res = table(lib, fs)
            print(f"\n{fs}" + ("  (the default for libraries of several rigs)" if fs == SETS[0] else ""))
            print(f"  {'query pipeline':<15} {'searched':<10} {'top-1':>7} {'top-10':>7} {'takes':>6}")
            for (a, b), (t1, t10, n) in res.items():
                print(f"  {a:<15} {b:<10} {100 * t1:6.1f}% {100 * t10:6.1f}% {n:6d}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
