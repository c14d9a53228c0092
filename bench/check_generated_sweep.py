"""How the 114 feature sets spread on a generated library (fmdistance.datasets.synthetic).

    python bench/check_generated_sweep.py [--per-class 10] [--seed 0]

Builds ``per_class`` takes of each of the six classes (60 by default), runs the leave-one-out
sweep over all 114 feature sets and prints how many are at 0% error, in how many LOG/LIN pairs
(same size, m_j, quaternion and normalisation) LOG has the lower error, and a few sets' errors.
Generated data that every set classifies perfectly cannot tell a working method from a broken
one; real libraries spread the sets out (the paper's Tables 1-4).
"""

from __future__ import annotations

import argparse
import time

import numpy as np


def generated_table(per_class: int, seed: int):
    import fmdistance
    from fmdistance.datasets import synthetic
    from fmdistance.table import ProfileTable

    kinds = [k for k in synthetic.CLASSES for _ in range(per_class)]
    seeds = [seed * 1000 + ci * 100 + i for ci in range(len(synthetic.CLASSES)) for i in range(per_class)]
    profiles = [fmdistance.profile(synthetic.make_motion(k, seed=s)) for k, s in zip(kinds, seeds, strict=True)]
    names = [f"{k}{s}" for k, s in zip(kinds, seeds, strict=True)]
    return ProfileTable.from_profiles(profiles, labels=kinds, names=names)


def log_lin_pairs(frame) -> tuple[int, int, int]:
    """(LOG better, tied, LIN better) over the LOG/LIN pairs of a sweep frame."""
    err = dict(zip(frame["features"], frame["% error"], strict=True))
    better = tied = worse = 0
    for name, e in err.items():
        if "-LOG-" in name:
            other = err[name.replace("-LOG-", "-LIN-")]
            better += e < other
            tied += e == other
            worse += e > other
    return better, tied, worse


def main() -> None:
    from fmdistance.analysis import sweep

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--per-class", type=int, default=10)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    t0 = time.perf_counter()
    table = generated_table(args.per_class, args.seed)
    t1 = time.perf_counter()
    r = sweep(table)
    frame = r.frame(paper=False)
    errors = frame["% error"].to_numpy()
    print(f"{len(table)} generated takes ({t1 - t0:.1f} s to make and profile), sweep {r.seconds:.1f} s")
    print(f"feature sets at 0% error: {int((errors == 0).sum())} of {len(errors)}")
    print(f"median error {np.median(errors):.1f}%, range {errors.min():.1f}% to {errors.max():.1f}%")
    b, t, w = log_lin_pairs(frame)
    print(f"LOG vs LIN pairs: LOG lower in {b}, equal in {t}, LIN lower in {w}")
    for name in ("61-LOG-cons-nqua-norm", "29-LOG-cons-qua-norm", "3-LOG-est-nqua-norm", "61-LIN-cons-nqua-norm",
                 "62-POS-norm"):  # fmt: skip
        print(f"  {name:<24} {r.error(name):6.2f}%")
    print("best:", ", ".join(f"{n} {e:.1f}%" for n, e in r.ranking(paper=False)[["features", "% error"]].values[:5]))


if __name__ == "__main__":
    main()
