"""Cross-format nearest neighbours: for every CMU trial present as AMC and as BVH, is the
AMC of the same trial the nearest AMC of its BVH? Prints the count per feature set.

Usage: python bench/cross_format_nn.py [--keep-leading-frames] [--data ../shared/data/cmu]
"""

from __future__ import annotations

import argparse
import csv
import warnings
from pathlib import Path

import fmdistance
import numpy as np
from fmdistance.features import FMDistance
from fmdistance.table import ProfileTable

SETS = [
    "29-LOG-cons-qua-norm", "29-LOG-cons-qua-unnorm", "31-LOG-cons-qua-norm", "31-LOG-cons-qua-unnorm",
    "4-LOG-cons-qua-norm", "4-LOG-cons-qua-unnorm", "31-LOG-est-qua-norm",
]  # fmt: skip


def fps_table(data: Path) -> dict[str, float]:
    out = {}
    with open(data / "index.csv", newline="") as f:
        for row in csv.DictReader(f):
            out[row.get("trial") or row.get("id") or ""] = float(row.get("fps") or 120)
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--data", type=Path, default=Path(__file__).resolve().parents[2] / "shared" / "data" / "cmu")
    ap.add_argument("--keep-leading-frames", action="store_true")
    args = ap.parse_args()
    rates = fps_table(args.data)
    amc = {p.stem: p for p in sorted((args.data / "asfamc").glob("*/*.amc"))}
    bvh = {p.stem: p for p in sorted((args.data / "bvh").glob("*/*.bvh"))}
    both = sorted(set(amc) & set(bvh))
    profiles, names, kinds = [], [], []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for stem, path in amc.items():
            try:
                p = fmdistance.profile(path, fps=rates.get(stem, 120.0), keep_leading_frames=args.keep_leading_frames)
            except fmdistance.errors.FMDistanceError:
                continue
            profiles.append(p), names.append(stem), kinds.append("amc")
        for stem in both:
            profiles.append(fmdistance.profile(bvh[stem], keep_leading_frames=args.keep_leading_frames))
            names.append(stem), kinds.append("bvh")
    table = ProfileTable.from_profiles(profiles)
    names, kinds = np.array(names), np.array(kinds)
    amc_rows = np.flatnonzero(kinds == "amc")
    print(f"{len(both)} trials in both formats, {len(amc_rows)} AMC takes; "
          f"leading frames {'kept' if args.keep_leading_frames else 'dropped where a bind pose is found'}")  # fmt: skip
    for fs in SETS:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            x = np.asarray(FMDistance(feature_set=fs).fit_transform(table), dtype=float)
        hits = 0
        for i in np.flatnonzero(kinds == "bvh"):
            d = np.linalg.norm(x[amc_rows] - x[i], axis=1)
            hits += names[amc_rows[np.argmin(d)]] == names[i]
        print(f"  {fs:24s} {hits} of {len(both)}")


if __name__ == "__main__":
    main()
