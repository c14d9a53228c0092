"""Accuracy on honest grouped protocols (issue 25): every set beside DTW-1NN and the two-stage re-rank.

For each data set and protocol, one row per method: 1-NN accuracy, McNemar's exact p-value against
DTW-1NN on the same queries (two-sided binomial test of the discordant pairs), and ms per query.

Methods: the paper's default ``61-LOG-cons-nqua-norm``; ``plus-LOG-cons-nqua-norm`` and ``-unnorm``;
the pose sets ``pose-LOG-cons-nqua-norm`` and ``-unnorm`` (no labels); ``plus`` + LDA and ``pose`` + LDA
(labels; fitted without the query's group, shrinkage by nested cross-validation); DTW-1NN (dtaidistance,
15 fps, channels z-normalised over the library); and ``pose-LOG-cons-nqua-unnorm`` shortlist of K
re-ranked by DTW (``--rerank dtw:K``). ms/query: a search of one stored profile through ``MotionSearch``;
DTW: one query's distances to the library; re-rank: the search plus its K DTW distances.

Protocols. Generated (``fmdistance.datasets.styled``, 8 contents x 5 styles x N subjects): content
across styles, style across contents, content across subjects, content plain leave-one-out. CMU (the
shared AMC and BVH files that ``paper226.csv`` labels; subject as group): action across subjects, scored on
the queries whose action another subject also did (the others cannot be right), and plain
leave-one-out.

Usage::

    python bench/bench_accuracy.py [--subjects 4] [--seed 1] [--cmu PATH] [--shortlist 20] [--markdown]

The CMU data used here was obtained from mocap.cs.cmu.edu. The database was created with funding from NSF
EIA-0196217.
"""

from __future__ import annotations

import argparse
import csv
import tempfile
import time
import warnings
from pathlib import Path

import fmdistance
import numpy as np
from fmdistance.datasets.styled import make_styled_takes
from fmdistance.evaluation import leave_one_out, query_ms
from fmdistance.evaluation._dtw import _read_all, dtw_leave_one_out, dtw_series, rerank_leave_one_out
from fmdistance.table import ProfileTable

CMU = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "cmu"
POSE = "pose-LOG-cons-nqua-unnorm"
SETS = ("61-LOG-cons-nqua-norm", "plus-LOG-cons-nqua-norm", "plus-LOG-cons-nqua-unnorm", "pose-LOG-cons-nqua-norm",
        POSE)  # fmt: skip
LDA = ("plus-LOG-cons-nqua-norm", POSE)


def mcnemar(a: np.ndarray, b: np.ndarray) -> float:
    """Exact two-sided McNemar p-value of two paired right/wrong vectors."""
    from scipy.stats import binomtest

    n01, n10 = int(np.sum(a & ~b)), int(np.sum(~a & b))
    return 1.0 if n01 + n10 == 0 else float(binomtest(n01, n01 + n10, 0.5).pvalue)


def relabel(table: ProfileTable, column: str) -> ProfileTable:
    t = ProfileTable(table.meta.copy(), table.euler, table.quaternion, table.mean_pose, table.skeletons, table.bodies)
    t.meta["label"] = t.meta[column]
    return t


def answerable(table: ProfileTable, column: str | None) -> np.ndarray:
    """Queries whose label another ``column`` group also has (all of them for plain leave-one-out)."""
    if column is None:
        return np.ones(len(table), dtype=bool)
    y, g = table.meta["label"].astype(str).to_numpy(), table.meta[column].astype(str).to_numpy()
    return np.array([np.any((y == y[i]) & (g != g[i])) for i in range(len(y))], dtype=bool)


def protocol_rows(name: str, table: ProfileTable, exclude: str | None, series, shortlist: int) -> list[dict]:
    y = table.meta["label"].astype(str).to_numpy()
    mask = answerable(table, exclude)
    right: dict[str, np.ndarray] = {}
    ms: dict[str, float] = {}
    for fs in SETS:
        r = leave_one_out(table, fs, exclude_same=exclude)
        right[fs] = (r.predictions["label"] == r.predictions["predicted"]).to_numpy()
        ms[fs] = query_ms(table, fs)
    for fs in LDA:
        r = leave_one_out(table, fs, exclude_same=exclude, metric="lda")
        ok = dict(zip(r.predictions["name"], r.predictions["label"] == r.predictions["predicted"], strict=True))
        right[f"{fs} + LDA"] = np.array([bool(ok.get(n, False)) for n in table.meta["name"]])
        ms[f"{fs} + LDA"] = query_ms(table, fs, metric="lda")
    d = dtw_leave_one_out(table, exclude_same=exclude, series=series)
    right["DTW-1NN"] = (d.neighbour >= 0) & (y[np.maximum(d.neighbour, 0)] == y)
    ms["DTW-1NN"] = d.ms_per_query
    rr = rerank_leave_one_out(table, POSE, shortlist=shortlist, exclude_same=exclude, series=series)
    key = f"{POSE} -> DTW re-rank of {rr.shortlist}"
    right[key] = (rr.neighbour >= 0) & (y[np.maximum(rr.neighbour, 0)] == y)
    ms[key] = ms[POSE] + rr.ms_per_query
    base = right["DTW-1NN"][mask]
    return [
        {"protocol": name, "n": int(mask.sum()), "method": m, "accuracy": float(v[mask].mean()),
         "p vs DTW": "-" if m == "DTW-1NN" else f"{mcnemar(v[mask], base):.3g}", "ms/query": ms[m]}
        for m, v in right.items()
    ]  # fmt: skip


def print_rows(title: str, rows: list[dict], markdown: bool) -> None:
    print(f"\n## {title}\n")
    cols = ["protocol", "n", "method", "accuracy", "p vs DTW", "ms/query"]
    fmt = {"accuracy": "{:.3f}", "ms/query": "{:.2f}"}
    if markdown:
        print("| " + " | ".join(cols) + " |")
        print("| " + " | ".join("---" for _ in cols) + " |")
    for r in rows:
        vals = [fmt[c].format(r[c]) if c in fmt else str(r[c]) for c in cols]
        print(("| " + " | ".join(vals) + " |") if markdown else "  ".join(f"{v:<12}" for v in vals))


def generated(args) -> None:
    takes = make_styled_takes(subjects=args.subjects, seed=args.seed)
    profiles = [fmdistance.profile(tk.motion) for tk in takes]
    table = ProfileTable.from_profiles(
        profiles, names=[tk.name for tk in takes],
        columns={"content": [tk.content for tk in takes], "style": [tk.style for tk in takes],
                 "subject": [tk.subject for tk in takes]},
    )  # fmt: skip
    series = [dtw_series(tk.motion) for tk in takes]
    rows = []
    protocols = (
        ("content across styles", "content", "style"),
        ("style across contents", "style", "content"),
        ("content across subjects", "content", "subject"),
        ("content, plain LOO", "content", None),
    )
    for name, label, ex in protocols:
        rows += protocol_rows(name, relabel(table, label), ex, series, args.shortlist)
    print_rows(f"Generated: {len(table)} takes (fmdistance.datasets.styled, {args.subjects} subjects, "
               f"seed {args.seed})", rows, args.markdown)  # fmt: skip


def cmu(args, fmt: str) -> None:
    root = Path(args.cmu)
    labels = {r["trial"]: r["category_name"] for r in csv.DictReader(open(root / "paper226.csv", encoding="utf-8"))}
    ext = "amc" if fmt == "asfamc" else "bvh"
    found = sorted(p for p in (root / fmt).glob(f"*/*.{ext}") if p.stem in labels)
    if len(found) < 4:
        print(f"\n(CMU {ext}: only {len(found)} labelled files under {root}; skipped)")
        return
    with tempfile.TemporaryDirectory() as tmp:
        csv_path = Path(tmp) / "labels.csv"
        with open(csv_path, "w", newline="", encoding="utf-8") as f:
            w = csv.writer(f)
            w.writerow(["trial", "label", "subject"])
            for p in found:
                w.writerow([p.stem, labels[p.stem], p.stem.split("_")[0]])
        lib = Path(tmp) / "cmu.fmd"
        fmdistance.index_library([root / fmt], lib, labels=csv_path, fps=120 if ext == "amc" else None)
        table = fmdistance.open_library(lib).table().labelled()
        series = _read_all(table)
        rows = protocol_rows("action across subjects (answerable queries)", table, "subject", series, args.shortlist)
        rows += protocol_rows("action, plain LOO", table, None, series, args.shortlist)
    print_rows(f"CMU {ext}: {len(table)} takes of paper226.csv, {table.meta['label'].nunique()} actions, "
               f"{table.meta['subject'].nunique()} subjects", rows, args.markdown)  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--subjects", type=int, default=4, help="generated subjects (takes: 8 contents x 5 styles x N)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--cmu", default=str(CMU), help="the shared CMU folder (asfamc/, bvh/, paper226.csv)")
    ap.add_argument("--shortlist", type=int, default=20, help="K of the DTW re-rank")
    ap.add_argument("--markdown", action="store_true", help="markdown tables (for the README)")
    args = ap.parse_args()
    warnings.simplefilter("ignore")
    t0 = time.perf_counter()
    generated(args)
    if Path(args.cmu).is_dir():
        cmu(args, "asfamc")
        cmu(args, "bvh")
    else:
        print(f"\n(CMU data not found at {args.cmu}: skipped)")
    print(f"\n{time.perf_counter() - t0:.0f} s in all")


if __name__ == "__main__":
    main()
