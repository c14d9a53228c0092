"""Beyond the paper (issue 10): honest protocols, the plus sets, plus + LDA and DTW-1NN side by side.

Prints one table per data set, one row per protocol:

* ``best paper set``: the best of the paper's 114 sets *on that protocol* (chosen on the test itself, so
  generous to the paper), its accuracy;
* ``best plus``: the best of the 16 plus sets, chosen the same way; ``plus``: plus-LOG-cons-nqua-norm,
  fixed in advance;
* ``plus+LDA``: plus-LOG-cons-nqua-norm with the learned metric, fitted leave-one-group-out (the query's
  group never in the fit; k-fold for the plain protocol);
* ``DTW``: DTW-1NN (dtaidistance, 15 fps, z-normalised channels) on the same protocol;
* ``ms/query``: plus+LDA's search of one stored profile (features, projection, nearest entry) and DTW's
  time for one query's distances to the library.

Data: generated (fmdistance.datasets.styled: contents x styles x subjects with turning walks and raises
vs waves of one arm) and, when present, the shared CMU AMC files labelled by paper226.csv (subject as
group). The data used in this project was obtained from mocap.cs.cmu.edu. The database was created with
funding from NSF EIA-0196217.

Usage::

    python bench/beyond_paper.py [--subjects 4] [--seed 1] [--cmu PATH] [--no-dtw] [--markdown]
"""

from __future__ import annotations

import argparse
import csv
import tempfile
import time
from pathlib import Path

import fmdistance
import numpy as np
import pandas as pd
from fmdistance.analysis import sweep
from fmdistance.datasets.styled import make_styled_takes
from fmdistance.evaluation import leave_one_out, query_ms
from fmdistance.features import FEATURE_SETS, PLUS_SETS
from fmdistance.table import ProfileTable

PLUS = "plus-LOG-cons-nqua-norm"
CMU = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "cmu"


def relabel(table: ProfileTable, column: str) -> ProfileTable:
    t = ProfileTable(table.meta.copy(), table.euler, table.quaternion, table.mean_pose, table.skeletons, table.bodies)
    t.meta["label"] = t.meta[column]
    return t


def turn_recall(r) -> float | None:
    rec = r.recall
    keys = [k for k in ("turn-left", "turn-right") if k in rec.index]
    return float(rec[keys].mean()) if keys else None


def row(name: str, table: ProfileTable, exclude: str | None, dtw_series, *, dtw: bool) -> dict:
    from fmdistance.evaluation._dtw import dtw_leave_one_out

    paper = sweep(table, FEATURE_SETS, exclude_same=exclude)
    plus = sweep(table, PLUS_SETS, exclude_same=exclude)
    best_paper, best_plus = paper.best(), plus.best()
    fixed = leave_one_out(table, PLUS, exclude_same=exclude)
    lda = leave_one_out(table, PLUS, exclude_same=exclude, metric="lda")
    out = {
        "protocol": name,
        "n": lda.n,
        "best paper set": f"{1 - paper.error(best_paper) / 100:.3f} ({best_paper})",
        "best plus": f"{1 - plus.error(best_plus) / 100:.3f} ({best_plus})",
        "plus": f"{fixed.accuracy:.3f}",
        "plus+LDA": f"{lda.accuracy:.3f}",
        "DTW": "-",
        "ms/query paper": f"{query_ms(table, best_paper):.2f}",
        "ms/query plus+LDA": f"{query_ms(table, PLUS, metric='lda'):.2f}",
        "ms/query DTW": "-",
    }
    turn = {"paper": turn_recall(leave_one_out(table, best_paper, exclude_same=exclude)),
            "plus": turn_recall(fixed), "plus+LDA": turn_recall(lda)}  # fmt: skip
    if dtw:
        d = dtw_leave_one_out(table, exclude_same=exclude, series=dtw_series)
        out["DTW"] = f"{d.accuracy:.3f}"
        out["ms/query DTW"] = f"{d.ms_per_query:.1f}"
        if turn["plus"] is not None:
            y = d.labels
            ok = d.neighbour >= 0
            pred = np.where(ok, y[np.maximum(d.neighbour, 0)], "")
            mask = np.isin(y, ["turn-left", "turn-right"]) & ok
            turn["DTW"] = float(np.mean([np.mean(pred[mask & (y == c)] == c) for c in ("turn-left", "turn-right")]))
    out["_turn"] = turn
    out["_protocol_text"] = lda.protocol
    return out


def print_table(title: str, rows: list[dict], markdown: bool) -> None:
    cols = [c for c in rows[0] if not c.startswith("_")]
    df = pd.DataFrame([{c: r[c] for c in cols} for r in rows])
    print(f"\n## {title}\n")
    if markdown:
        print("| " + " | ".join(cols) + " |")
        print("| " + " | ".join("---" for _ in cols) + " |")
        for _, r in df.iterrows():
            print("| " + " | ".join(str(r[c]) for c in cols) + " |")
    else:
        print(df.to_string(index=False))
    for r in rows:
        t = {k: v for k, v in r["_turn"].items() if v is not None}
        if t:
            print(f"  turn-left/right recall, {r['protocol']}: " + ", ".join(f"{k} {v:.2f}" for k, v in t.items()))
    print("  protocols: " + "; ".join(f"{r['protocol']}: {r['_protocol_text']}" for r in rows))


def generated(args) -> None:
    from fmdistance.evaluation._dtw import dtw_series

    t0 = time.perf_counter()
    takes = make_styled_takes(subjects=args.subjects, seed=args.seed)
    t1 = time.perf_counter()
    profiles = [fmdistance.profile(tk.motion) for tk in takes]
    t2 = time.perf_counter()
    frames = sum(tk.motion.n_frames for tk in takes)
    print(f"generated {len(takes)} takes ({frames} frames) in {t1 - t0:.1f} s; profiled in {t2 - t1:.2f} s "
          f"({frames / (t2 - t1) / 1e3:.0f}k frames/s, the single pass with the heading numbers)")  # fmt: skip
    table = ProfileTable.from_profiles(
        profiles, names=[tk.name for tk in takes],
        columns={"content": [tk.content for tk in takes], "style": [tk.style for tk in takes],
                 "subject": [tk.subject for tk in takes]},
    )  # fmt: skip
    series = [dtw_series(tk.motion) for tk in takes] if not args.no_dtw else None
    rows = [
        row("content across styles", relabel(table, "content"), "style", series, dtw=not args.no_dtw),
        row("style across contents", relabel(table, "style"), "content", series, dtw=not args.no_dtw),
        row("content across subjects", relabel(table, "content"), "subject", series, dtw=not args.no_dtw),
        row("content, plain LOO (siblings allowed)", relabel(table, "content"), None, series, dtw=not args.no_dtw),
    ]
    print_table(f"Generated: {len(table)} takes, {table.meta['content'].nunique()} contents x "
                f"{table.meta['style'].nunique()} styles x {table.meta['subject'].nunique()} subjects", rows,
                args.markdown)  # fmt: skip


def cmu(args, fmt: str) -> None:
    """The shared CMU files of one format (``asfamc`` or ``bvh``) that paper226.csv labels; subject as group."""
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
        t0 = time.perf_counter()
        fmdistance.index_library([root / fmt], lib, labels=csv_path, fps=120 if ext == "amc" else None)
        secs = time.perf_counter() - t0
        table = fmdistance.open_library(lib).table().labelled()
        by = table.meta.groupby("label")["subject"].nunique()
        ceiling = float(table.meta["label"].isin(by.index[by > 1]).mean())
        print(f"\nindexed the CMU {ext} files in {secs:.1f} s; {len(table)} labelled by paper226.csv; actions "
              f"done by more than one subject: {', '.join(by.index[by > 1]) or 'none'} (the ceiling of "
              f"'across subjects': {ceiling:.3f})")  # fmt: skip
        series = None
        if not args.no_dtw:
            from fmdistance.evaluation._dtw import _read_all

            series = _read_all(table)
        rows = [
            row("action across subjects", table, "subject", series, dtw=not args.no_dtw),
            row("action, plain LOO (siblings allowed)", table, None, series, dtw=not args.no_dtw),
        ]
        counts = table.meta["label"].value_counts()
        print_table(f"CMU {ext}: {len(table)} takes of paper226.csv, {len(counts)} actions, "
                    f"{table.meta['subject'].nunique()} subjects", rows, args.markdown)  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--subjects", type=int, default=4, help="generated subjects (takes: 8 contents x 5 styles x N)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--cmu", default=str(CMU), help="the shared CMU folder (asfamc/, paper226.csv)")
    ap.add_argument("--no-dtw", action="store_true", help="leave the DTW baseline out")
    ap.add_argument("--markdown", action="store_true", help="markdown tables (for the README)")
    args = ap.parse_args()
    generated(args)
    if Path(args.cmu).is_dir():
        cmu(args, "asfamc")
        cmu(args, "bvh")
    else:
        print(f"\n(CMU data not found at {args.cmu}: skipped)")


if __name__ == "__main__":
    main()
