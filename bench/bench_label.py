"""How far the confidence of ``fmdistance label`` can be trusted, on the shared CMU files of ``paper226.csv``.

Two protocols, each on the AMC and the BVH takes (indexed into a temporary folder, subject = the trial's
first number):

* **half labelled**: for each of ``--seeds`` seeds, half of each class's takes (rounded up) keep their
  label, the rest are suggested; calibration by stratified cross-validation (no groups).
* **by subject**: for each subject, the takes of every other subject keep their labels and this
  subject's takes are suggested; only the classes that occur in several subjects; calibration by
  cross-validation grouped by subject (what a user adding a new actor sees).

Printed per protocol: the takes suggested, accuracy of the best label, ECE (10 bins) of the pooled
confidences, and the coverage/accuracy table (the default threshold marked)::

    python bench/bench_label.py [--cmu PATH] [--feature-set F] [--metric lda] [--seeds 5]

The CMU data used here was obtained from mocap.cs.cmu.edu. The database was created with funding from NSF
EIA-0196217.
"""

from __future__ import annotations

import argparse
import csv
import tempfile
from pathlib import Path

import fmdistance
import numpy as np
from fmdistance.labeling import (
    COVERAGE_LEVELS,
    DEFAULT_THRESHOLD,
    LabelClassifier,
    coverage_table,
    expected_calibration_error,
)

CMU = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "cmu"


def _table(root: Path, fmt: str, tmp: Path):
    labels = {r["trial"]: r["category_name"] for r in csv.DictReader(open(root / "paper226.csv", encoding="utf-8"))}
    ext = "amc" if fmt == "asfamc" else "bvh"
    found = sorted(p for p in (root / fmt).glob(f"*/*.{ext}") if p.stem in labels)
    if len(found) < 8:
        return None
    csv_path = tmp / f"{ext}.csv"
    with open(csv_path, "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(["trial", "label", "subject"])
        for p in found:
            w.writerow([p.stem, labels[p.stem], p.stem.split("_")[0]])
    lib = tmp / f"{ext}.fmd"
    fmdistance.index_library(found, lib, labels=csv_path, fps=120 if ext == "amc" else None, window_hop=0)
    return fmdistance.open_library(lib).table().labelled()


def _report(title: str, conf: np.ndarray, right: np.ndarray, threshold: float) -> None:
    print(f"\n{title}: {len(conf)} suggestions, best label right {right.mean():.1%}, "
          f"ECE {expected_calibration_error(conf, right):.3f}")  # fmt: skip
    levels = sorted({*COVERAGE_LEVELS, threshold})
    for r in coverage_table(conf, right, levels=levels).itertuples():
        acc = "   -" if np.isnan(r.accuracy) else f"{r.accuracy:6.1%} right"
        mark = "  <- default threshold" if abs(r.confidence_at_least - threshold) < 1e-12 else ""
        print(f"  confidence >= {r.confidence_at_least:4.2f}: {r.coverage:6.1%} of takes ({r.n:3d}), {acc}{mark}")


def half_labelled(t, args) -> tuple[np.ndarray, np.ndarray]:
    y = t.labels.astype(str)
    conf, right = [], []
    for seed in range(args.seeds):
        rng = np.random.default_rng(seed)
        lab = np.zeros(len(t), dtype=bool)
        for c in np.unique(y):
            idx = np.flatnonzero(y == c)
            rng.shuffle(idx)
            lab[idx[: (len(idx) + 1) // 2]] = True
        clf = LabelClassifier(feature_set=args.feature_set, metric=args.metric).fit(t.subset(np.flatnonzero(lab)))
        p = clf.predict_proba(t.subset(np.flatnonzero(~lab)))
        conf.append(p.max(axis=1))
        right.append(clf.classes_[p.argmax(axis=1)] == y[~lab])
    return np.concatenate(conf), np.concatenate(right)


def by_subject(t, args) -> tuple[np.ndarray, np.ndarray, list[str]]:
    y = t.labels.astype(str)
    subj = t.meta["subject"].astype(str).to_numpy()
    shared = [c for c in np.unique(y) if len(np.unique(subj[y == c])) > 1]
    keep = np.isin(y, shared)
    conf, right = [], []
    for s in np.unique(subj[keep]):
        lab = keep & (subj != s)
        query = keep & (subj == s)
        if len(np.unique(subj[lab])) < 2 or len(np.unique(y[lab])) < 2:
            continue
        clf = LabelClassifier(feature_set=args.feature_set, metric=args.metric, group_column="subject")
        clf.fit(t.subset(np.flatnonzero(lab)))
        p = clf.predict_proba(t.subset(np.flatnonzero(query)))
        conf.append(p.max(axis=1))
        right.append(clf.classes_[p.argmax(axis=1)] == y[query])
    return np.concatenate(conf), np.concatenate(right), shared


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--cmu", default=str(CMU), help="the shared CMU folder (asfamc/, bvh/, paper226.csv)")
    ap.add_argument("--feature-set", default="61-LOG-cons-nqua-norm")
    ap.add_argument("--metric", default="euclidean", choices=("euclidean", "lda"))
    ap.add_argument("--seeds", type=int, default=5, help="random half splits (default 5)")
    ap.add_argument("--threshold", type=float, default=DEFAULT_THRESHOLD)
    args = ap.parse_args()
    root = Path(args.cmu)
    if not (root / "paper226.csv").is_file():
        print(f"(CMU data not found at {root}: nothing measured)")
        return
    print(f"feature set {args.feature_set}, metric {args.metric}, default threshold {args.threshold:g}")
    with tempfile.TemporaryDirectory() as tmp:
        pooled: dict[str, list] = {"half": [[], []], "subject": [[], []]}
        for fmt in ("asfamc", "bvh"):
            t = _table(root, fmt, Path(tmp))
            if t is None:
                print(f"\n(CMU {fmt}: too few labelled files; skipped)")
                continue
            name = f"CMU {'AMC' if fmt == 'asfamc' else 'BVH'} ({len(t)} takes, {t.meta['label'].nunique()} actions, "
            name += f"{t.meta['subject'].nunique()} subjects)"
            c, r = half_labelled(t, args)
            _report(f"{name}, half of each class labelled, {args.seeds} seeds", c, r, args.threshold)
            pooled["half"][0].append(c)
            pooled["half"][1].append(r)
            c, r, shared = by_subject(t, args)
            _report(f"{name}, by subject (each subject suggested from the others; {len(shared)} actions "
                    f"done by several subjects: {', '.join(shared)})", c, r, args.threshold)  # fmt: skip
            pooled["subject"][0].append(c)
            pooled["subject"][1].append(r)
        for key, title in (("half", "AMC + BVH, half labelled"), ("subject", "AMC + BVH, by subject")):
            if pooled[key][0]:
                _report(title, np.concatenate(pooled[key][0]), np.concatenate(pooled[key][1]), args.threshold)


if __name__ == "__main__":
    main()
