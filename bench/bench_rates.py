"""Rate invariance of the profile on the shared CMU BVH files: each take at 120, 60 and 30 fps.

The 60 and 30 fps copies keep every 2nd / 4th frame of the 120 fps take (after its T-pose frame,
cut to 4 m + 1 frames so all three span the same time). Prints, per time base and variant, the
largest |log(E + 1) difference| between any two rates over every channel, and over per-joint and
per-body-part sums (the 29/31 and 3/4 feature blocks), with the share of values within 0.05.

Run: ``python bench/bench_rates.py [--data ../shared/data/cmu/bvh] [--limit N]``
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import warnings
from pathlib import Path

import fmdistance
import numpy as np
from fmdistance.rig import canonical_class, map_rig

DEFAULT = Path(__file__).resolve().parents[1] / ".." / "shared" / "data" / "cmu" / "bvh"


def copies(m):
    """The take after its first (bind) frame at full rate, half and a quarter."""
    x = m.channels[1:]
    x = x[: (len(x) - 1) // 4 * 4 + 1]
    return [dataclasses.replace(m, channels=np.ascontiguousarray(x[::d]), fps=m.fps / d) for d in (1, 2, 4)]


def spreads(values: list[np.ndarray]) -> np.ndarray:
    """max |a - b| over the pairs of rates, per column."""
    v = np.stack(values)
    return v.max(axis=0) - v.min(axis=0)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=DEFAULT)
    ap.add_argument("--limit", type=int, default=0, help="only the first N files (0: all)")
    args = ap.parse_args(argv)
    files = sorted(args.data.glob("*/*.bvh"))
    if args.limit:
        files = files[: args.limit]
    if not files:
        print(f"no BVH files under {args.data}", file=sys.stderr)
        return 1
    out: dict[tuple[str, str, str], list[np.ndarray]] = {}
    warnings.simplefilter("ignore")
    for f in files:
        m = fmdistance.read(f)
        rot = np.array([c.kind == "rotation" for c in m.skeleton.channels])
        joints = [c.joint for c in m.skeleton.channels]
        canon = {jm.joint: jm.canonical for jm in map_rig(m.skeleton).joints}
        parts: dict[str, list[int]] = {}
        for i, c in enumerate(m.skeleton.channels):
            if rot[i] and canon.get(c.joint) is not None:
                parts.setdefault(canonical_class(canon[c.joint])[0], []).append(i)
        for tb in ("seconds", "paper"):
            ps = [fmdistance.profile(c, keep_leading_frames=True, time_base=tb) for c in copies(m)]
            for variant in ("euler", "quaternion"):
                es = [p.energies(variant) for p in ps]
                out.setdefault((tb, variant, "channel"), []).append(spreads([np.log1p(e[rot]) for e in es]))
                names = sorted({joints[i] for i in np.flatnonzero(rot)})
                per_joint = [np.log1p([e[[i for i in np.flatnonzero(rot) if joints[i] == j]].sum() for j in names])
                             for e in es]  # fmt: skip
                out.setdefault((tb, variant, "joint"), []).append(spreads(per_joint))
                if parts:
                    per_part = [np.log1p([e[ix].sum() for ix in parts.values()]) for e in es]
                    out.setdefault((tb, variant, "upper/lower"), []).append(spreads(per_part))
            root = spreads([np.log1p(p.root_energy) for p in ps])
            out.setdefault((tb, "root", "x/y/z"), []).append(root)
    print(f"{len(files)} CMU BVH takes at 120, 60 and 30 fps (every 2nd / 4th frame): max |d log(E+1)|")
    print(f"{'time base':<10} {'variant':<11} {'level':<12} {'max':>7} {'p99':>7} {'p90':>7} {'median':>7} "
          f"{'<= 0.05':>8} {'takes all <= 0.05':>18}")  # fmt: skip
    for (tb, variant, level), vals in out.items():
        a = np.concatenate(vals)
        takes = sum(bool(np.all(v <= 0.05)) for v in vals)
        print(f"{tb:<10} {variant:<11} {level:<12} {a.max():7.3f} {np.quantile(a, 0.99):7.3f} "
              f"{np.quantile(a, 0.9):7.3f} {np.median(a):7.3f} {100 * np.mean(a <= 0.05):7.1f}% "
              f"{takes:>8} of {len(vals)}")  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
