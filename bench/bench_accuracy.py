"""Accuracy on honest grouped protocols (issue 25): every set beside DTW-1NN and the two-stage re-rank.

For each data set and protocol, one row per method: 1-NN accuracy, McNemar's exact p-value against
DTW-1NN on the same queries (two-sided binomial test of the discordant pairs), and ms per query.

Methods: the paper's default ``61-LOG-cons-nqua-norm``; ``plus-LOG-cons-nqua-norm`` and ``-unnorm``;
the pose sets ``pose-LOG-cons-nqua-norm`` and ``-unnorm`` and the move sets ``move-LOG-cons-nqua-norm`` and
``-unnorm`` (no labels); ``plus`` + LDA and ``pose`` + LDA
(labels; fitted without the query's group, shrinkage by nested cross-validation); DTW-1NN (dtaidistance,
15 fps, channels z-normalised over the library); and ``pose-LOG-cons-nqua-unnorm`` shortlist of K
re-ranked by DTW (``--rerank dtw:K``). ms/query: a search of one stored profile through ``MotionSearch``;
DTW: one query's distances to the library; re-rank: the search plus its K DTW distances.

Protocols. Generated (``fmdistance.datasets.styled``, 8 contents x 5 styles x N subjects): content
across styles, style across contents, content across subjects, content plain leave-one-out. CMU (the
shared AMC and BVH files that ``paper226.csv`` labels; subject as group): action across subjects, scored on
the queries whose action another subject also did (the others cannot be right), and plain
leave-one-out.

``--ablation`` instead measures, on the same protocols, each idea of issue 25 as a block added to (or
replacing one of) the plus blocks, computed in NumPy from the frames (per-frame energies of the Rust pass
with ``curves=True``, forward kinematics): LF (log energies minus their mean over the channels: level-free),
TS (10/50/90% quantiles of each body part's log energy over 0.25 s blocks, minus the part's mean), PER
(the dominant frequency of each body part's energy, log Hz), SYM (left-right log energy differences of
arms and legs, and the correlations of the left and right limbs' energy curves: phase), POSE (the
effectors' positions in the heading frame from the frames, mean and spread), the shipped PM and CT, and the
move sets' ROM and CAD (also CAD at half weight, "CAD/2"); then the move set less each block, the paper's 61
set with and without the hands' finger, thumb and hand joints, and the move blocks under other rules (ROOT as
three blocks of one unit each, every block centred on its rig's mean, the rig-centred blocks as one more block
or at a quarter of the weight, the L1 distance, the sum of the blocks' distances, a hubness correction).

Every table also has a row that answers each query with the label most common among the entries the
protocol allows (what a method that ignores the query scores). ``--confusions`` prints each method's wrong
queries (label pairs, and the take names where there are few) to stderr.

Usage::

    python bench/bench_accuracy.py [--subjects 4] [--seed 1] [--cmu PATH] [--shortlist 5,20] [--markdown] [--quick]
                                   [--confusions]
    python bench/bench_accuracy.py --ablation

The CMU data used here was obtained from mocap.cs.cmu.edu. The database was created with funding from NSF
EIA-0196217.
"""

from __future__ import annotations

import argparse
import csv
import sys
import tempfile
import time
import warnings
from pathlib import Path

import fmdistance
import numpy as np
from fmdistance.datasets.styled import make_styled_takes
from fmdistance.evaluation import leave_one_out, query_ms
from fmdistance.evaluation._dtw import _read_all, dtw_series, rerank_leave_one_out
from fmdistance.table import ProfileTable

CMU = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "cmu"
POSE = "pose-LOG-cons-nqua-unnorm"
SETS = ("61-LOG-cons-nqua-norm", "plus-LOG-cons-nqua-norm", "plus-LOG-cons-nqua-unnorm", "pose-LOG-cons-nqua-norm",
        POSE, "move-LOG-cons-nqua-norm", "move-LOG-cons-nqua-unnorm")  # fmt: skip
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


def dtw_matrix(series) -> tuple[np.ndarray, float]:
    """DTW-1NN's distances of every pair (channels z-normalised over the library, as ``evaluate --baseline dtw``)
    and its ms per query (one query's distances to the library: twice the matrix time over n)."""
    from fmdistance.evaluation._dtw import _normalised, dtw_distance_matrix

    t0 = time.perf_counter()
    D = dtw_distance_matrix(_normalised(series))
    return D, 2000.0 * (time.perf_counter() - t0) / len(series)


def protocol_rows(name: str, table: ProfileTable, exclude: str | None, series, shortlist, dtw) -> list[dict]:
    y = table.meta["label"].astype(str).to_numpy()
    mask = answerable(table, exclude)
    names = table.meta["name"].astype(str).to_numpy()
    right: dict[str, np.ndarray] = {}
    ms: dict[str, float] = {}
    for fs in SETS:
        r = leave_one_out(table, fs, exclude_same=exclude)
        right[fs] = (r.predictions["label"] == r.predictions["predicted"]).to_numpy()
        ms[fs] = query_ms(table, fs)
        nb = dict(zip(r.predictions["name"], r.predictions["neighbour"], strict=True))
        _confusions(name, fs, names, y, mask, right[fs], [nb.get(n, "") for n in names], table)
    for fs in () if QUICK else LDA:
        r = leave_one_out(table, fs, exclude_same=exclude, metric="lda")
        ok = dict(zip(r.predictions["name"], r.predictions["label"] == r.predictions["predicted"], strict=True))
        right[f"{fs} + LDA"] = np.array([bool(ok.get(n, False)) for n in table.meta["name"]])
        ms[f"{fs} + LDA"] = query_ms(table, fs, metric="lda")
    D, dtw_ms = dtw
    dd = D.copy()
    g = table.meta[exclude].astype(str).to_numpy() if exclude else np.arange(len(table)).astype(str)
    dd[g[:, None] == g[None, :]] = np.inf
    right["DTW-1NN"] = y[np.argmin(dd, axis=1)] == y
    ms["DTW-1NN"] = dtw_ms
    _confusions(name, "DTW-1NN", names, y, mask, right["DTW-1NN"], names[np.argmin(dd, axis=1)], table)
    t0 = time.perf_counter()
    right[MAJORITY] = majority_label(y, g) == y
    ms[MAJORITY] = 1000.0 * (time.perf_counter() - t0) / len(y)
    for k in () if QUICK else shortlist:
        rr = rerank_leave_one_out(table, POSE, shortlist=k, exclude_same=exclude, series=series)
        key = f"{POSE} -> DTW re-rank of {rr.shortlist}"
        right[key] = (rr.neighbour >= 0) & (y[np.maximum(rr.neighbour, 0)] == y)
        ms[key] = ms[POSE] + rr.ms_per_query
    base = right["DTW-1NN"][mask]
    print(f"  ({name}: done)", file=sys.stderr, flush=True)
    return [
        {"protocol": name, "n": int(mask.sum()), "method": m, "accuracy": float(v[mask].mean()),
         "p vs DTW": "-" if m == "DTW-1NN" else f"{mcnemar(v[mask], base):.3g}", "ms/query": ms[m]}
        for m, v in right.items()
    ]  # fmt: skip


QUICK = False  # --quick: the sets and DTW only
CONFUSIONS = False  # --confusions: print the wrong answerable queries
MAJORITY = "majority label of the allowed entries (no features)"


def majority_label(y: np.ndarray, g: np.ndarray) -> np.ndarray:
    """Each query's most common label among the entries the protocol allows (another group; ties: the first
    label in sorted order): what a method that ignores the query scores."""
    classes, code = np.unique(y, return_inverse=True)
    out = np.empty(len(y), dtype=object)
    for i in range(len(y)):
        allowed = (g != g[i]) & (np.arange(len(y)) != i)
        out[i] = classes[np.argmax(np.bincount(code[allowed], minlength=len(classes)))] if allowed.any() else ""
    return out.astype(str)


def _confusions(protocol: str, method: str, names, y, mask, right, neighbour, table) -> None:
    """With ``--confusions``: the wrong answerable queries of one method, as label pairs with their counts
    (and the take names where there are at most 12)."""
    if not CONFUSIONS:
        return
    ynb = dict(zip(names, y, strict=True))
    rows = zip(names, y, right, neighbour, mask, strict=True)
    wrong = [(n, lab, str(nb), ynb.get(str(nb), "-")) for n, lab, ok, nb, a in rows if a and not ok]
    pairs: dict[tuple[str, str], list[str]] = {}
    for n, lab, nb, plab in wrong:
        pairs.setdefault((lab, plab), []).append(f"{n}->{nb}")
    text = "; ".join(f"{a} -> {b}: {len(v)}" + (f" ({', '.join(v)})" if len(wrong) <= 12 else "")
                     for (a, b), v in sorted(pairs.items(), key=lambda kv: -len(kv[1])))  # fmt: skip
    print(f"  [{protocol}] {method}: {len(wrong)} wrong{': ' + text if text else ''}", file=sys.stderr, flush=True)


ALL_ROWS: list[tuple[str, dict]] = []  # (data set, row): the summary table at the end


def print_summary() -> None:
    """One markdown table: a row per method, a column per data set and protocol (accuracy, McNemar p against
    DTW), and the median ms/query over them."""
    cols = list(dict.fromkeys(f"{d}: {r['protocol']} (n={r['n']})" for d, r in ALL_ROWS))
    methods = list(dict.fromkeys(r["method"] for _, r in ALL_ROWS))
    cell = {(m, f"{d}: {r['protocol']} (n={r['n']})"): r for d, r in ALL_ROWS for m in [r["method"]]}
    print("\n## Summary: 1-NN accuracy (McNemar p against DTW-1NN), median ms/query\n")
    print("| method | " + " | ".join(cols) + " | ms/query |")
    print("| --- |" + " --- |" * (len(cols) + 1))
    for m in methods:
        vals = []
        for c in cols:
            r = cell.get((m, c))
            vals.append("-" if r is None else f"{r['accuracy']:.3f}" + ("" if r["p vs DTW"] == "-" else
                                                                         f" ({r['p vs DTW']})"))  # fmt: skip
        med = float(np.median([r["ms/query"] for _, r in ALL_ROWS if r["method"] == m]))
        print(f"| {m} | " + " | ".join(vals) + f" | {med:.1f} |")


def print_rows(title: str, rows: list[dict], markdown: bool) -> None:
    ALL_ROWS.extend((title.split(":")[0], r) for r in rows)
    print(f"\n## {title}\n")
    cols = ["protocol", "n", "method", "accuracy", "p vs DTW", "ms/query"]
    fmt = {"accuracy": "{:.3f}", "ms/query": "{:.2f}"}
    if markdown:
        print("| " + " | ".join(cols) + " |")
        print("| " + " | ".join("---" for _ in cols) + " |")
    for r in rows:
        vals = [fmt[c].format(r[c]) if c in fmt else str(r[c]) for c in cols]
        print(("| " + " | ".join(vals) + " |") if markdown else "  ".join(f"{v:<12}" for v in vals), flush=True)


def generated(args) -> None:
    takes = make_styled_takes(subjects=args.subjects, seed=args.seed)
    profiles = [fmdistance.profile(tk.motion) for tk in takes]
    table = ProfileTable.from_profiles(
        profiles, names=[tk.name for tk in takes],
        columns={"content": [tk.content for tk in takes], "style": [tk.style for tk in takes],
                 "subject": [tk.subject for tk in takes]},
    )  # fmt: skip
    series = [dtw_series(tk.motion) for tk in takes]
    dtw = dtw_matrix(series)
    rows = []
    protocols = (
        ("content across styles", "content", "style"),
        ("style across contents", "style", "content"),
        ("content across subjects", "content", "subject"),
        ("content, plain LOO", "content", None),
    )
    for name, label, ex in protocols:
        rows += protocol_rows(name, relabel(table, label), ex, series, args.shortlist, dtw)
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
        dtw = dtw_matrix(series)
        rows = protocol_rows("action across subjects (answerable queries)", table, "subject", series, args.shortlist,
                             dtw)  # fmt: skip
        rows += protocol_rows("action, plain LOO", table, None, series, args.shortlist, dtw)
    print_rows(f"CMU {ext}: {len(table)} takes of paper226.csv, {table.meta['label'].nunique()} actions, "
               f"{table.meta['subject'].nunique()} subjects", rows, args.markdown)  # fmt: skip


# ---------------------------------------------------------------- --ablation: the ideas of issue 25, one by one

PARTS = ("trunk", "left_arm", "right_arm", "left_leg", "right_leg")


def _balanced(x: np.ndarray) -> np.ndarray:
    """A block centred and divided by the square root of its total variance (the unnorm rule)."""
    x = np.asarray(x, dtype=float)
    x = x - x.mean(axis=0)
    tv = float((x * x).mean(axis=0).sum())
    return x / np.sqrt(tv) if tv > 0 else x


def _zscored(x: np.ndarray) -> np.ndarray:
    """Every column z-normalised over the library (a constant column left at 0): the paper's ``norm``."""
    x = np.asarray(x, dtype=float)
    sd = x.std(axis=0)
    return np.where(sd > 0, (x - x.mean(axis=0)) / np.where(sd > 0, sd, 1.0), 0.0)


HAND = ("lhand", "lfingers", "lthumb", "rhand", "rfingers", "rthumb")  # canonical joints beyond the wrist


def _hand_columns(table: ProfileTable, cols) -> np.ndarray:
    """Which columns of a per-channel set (``<joint>.<channel>``) belong to a joint beyond the wrist."""
    from fmdistance.features._bodymap import _cached

    canon = {}
    for sk in table.skeletons.values() if isinstance(table.skeletons, dict) else table.skeletons:
        canon.update({j: pl.canonical for j, pl in _cached(sk, ()).placements.items()})
    return np.array([canon.get(str(c).split(".", 1)[0]) in HAND for c in cols], dtype=bool)


def _part_curves(p) -> np.ndarray:
    """(frames, 5) per-frame rotation energy of each body part (trunk, arms, legs) from the profile's curves."""
    from fmdistance.features._bodymap import _cached

    bm = _cached(p.skeleton, ())
    part = {}
    for j, pl in bm.placements.items():
        part[j] = "trunk" if pl.limb_trunk == "trunk" else f"{pl.side}_{'arm' if pl.upper_lower == 'upper' else 'leg'}"
    cols = {k: [i for i, c in enumerate(p.skeleton.channels) if c.kind == "rotation" and part.get(c.joint) == k]
            for k in PARTS}  # fmt: skip
    return np.stack([p.curves_euler[:, cols[k]].sum(axis=1) for k in PARTS], axis=1)


def _idea_blocks(motions, profiles) -> dict[str, np.ndarray]:
    from fmdistance.features._bodymap import _cached
    from fmdistance.kinematics import forward_kinematics

    ts, per, sym, pose = [], [], [], []
    for m, p in zip(motions, profiles, strict=True):
        pc = np.log1p(_part_curves(p))
        h = max(1, int(round(m.fps * 0.25)))
        nb = max(1, len(pc) // h)
        blocks = pc[: nb * h].reshape(nb, -1, len(PARTS)).mean(axis=1) if len(pc) >= h else pc.mean(0, keepdims=True)
        ts.append((np.quantile(blocks, (0.1, 0.5, 0.9), axis=0) - blocks.mean(axis=0)).ravel())
        row = []
        for k in range(len(PARTS)):
            x = pc[:, k] - pc[:, k].mean()
            spec = np.abs(np.fft.rfft(x * np.hanning(len(x)), 4 * len(x))) ** 2
            fr = np.fft.rfftfreq(4 * len(x), 1.0 / m.fps)
            ok = (fr > 0.3) & (fr < 6.0)
            row.append(np.log(fr[ok][np.argmax(spec[ok])]))
        per.append(row)

        def corr(a, b):
            a, b = a - a.mean(), b - b.mean()
            d = np.sqrt((a * a).sum() * (b * b).sum())
            return float((a * b).sum() / d) if d > 0 else 0.0

        la, ra, ll, rl = (pc[:, k] for k in (1, 2, 3, 4))
        sym.append(
            [la.mean() - ra.mean(), ll.mean() - rl.mean(), corr(la, ra), corr(ll, rl), corr(la, rl), corr(ra, ll)]
        )
        fk = forward_kinematics(m)
        pos = fk.positions[p.skipped_frames :: 4]
        names = list(fk.names)
        canon = {}
        for j, pl in _cached(m.skeleton, ()).placements.items():
            if pl.canonical:
                canon.setdefault(pl.canonical, j)
        up = "xyz".index(p.up_axis)
        upv = np.eye(3)[up]
        ix = {
            e: names.index(canon[e]) for e in ("root", "head", "lhand", "rhand", "lfoot", "rfoot", "lfemur", "rfemur")
        }
        lat = pos[:, ix["lfemur"]] - pos[:, ix["rfemur"]]
        lat[:, up] = 0
        lat /= np.linalg.norm(lat, axis=1, keepdims=True) + 1e-12
        fwd = np.cross(lat, upv)
        height = float(np.median(pos[:, :, up].max(axis=1) - pos[:, :, up].min(axis=1)))
        ground = pos[:, :, up].min(axis=1)
        loc = []
        for e in ("head", "lhand", "rhand", "lfoot", "rfoot"):
            v = pos[:, ix[e]] - pos[:, ix["root"]]
            loc.append(np.stack([(v * fwd).sum(1), (v * lat).sum(1), pos[:, ix[e], up] - ground], axis=1) / height)
        f = np.concatenate(loc, axis=1)
        pose.append(np.concatenate([f.mean(axis=0), f.std(axis=0)]))
    return {"TS": np.array(ts), "PER": np.array(per), "SYM": np.array(sym), "POSE": np.array(pose)}


def _nn_right(X: np.ndarray, y: np.ndarray, groups: np.ndarray) -> np.ndarray:
    d = ((X[:, None] - X[None]) ** 2).sum(-1)
    d[groups[:, None] == groups[None, :]] = np.inf
    np.fill_diagonal(d, np.inf)
    return y[np.argmin(d, axis=1)] == y


def ablation_table(title: str, table: ProfileTable, motions, profiles, protocols, dtw_series_list) -> None:
    from fmdistance.evaluation._dtw import _normalised, dtw_distance_matrix
    from fmdistance.features import compute_features

    x, cols = compute_features(table, "move-LOG-cons-nqua-unnorm")
    block = np.array([c.split("/", 1)[0] for c in cols])
    e = x[:, block == "E"]
    raw = {b: x[:, block == b] for b in ("E", "RPOS", "ROOT", "PM", "CT", "ROM", "CAD")}
    raw["LF"] = e - e.mean(axis=1, keepdims=True)
    raw.update(_idea_blocks(motions, profiles))
    blocks = {k: _balanced(v) for k, v in raw.items()}
    blocks["CAD/2"] = blocks["CAD"] * np.sqrt(0.5)  # CAD at half the weight of a block
    x61, c61 = compute_features(table, "61-LOG-cons-nqua-norm")
    blocks["61"] = _zscored(x61)
    blocks["61 without the hands' fingers"] = _zscored(x61[:, ~_hand_columns(table, c61)])
    D = dtw_distance_matrix(_normalised(dtw_series_list))
    np.fill_diagonal(D, np.inf)
    combos = [("E", "RPOS", "ROOT"), ("LF", "RPOS", "ROOT"), ("E", "LF", "RPOS", "ROOT"), ("E", "RPOS", "ROOT", "TS"),
              ("E", "RPOS", "ROOT", "PER"), ("E", "RPOS", "ROOT", "SYM"), ("E", "RPOS", "ROOT", "POSE"),
              ("E", "RPOS", "ROOT", "PM"), ("E", "RPOS", "ROOT", "CT"), ("E", "RPOS", "ROOT", "PM", "CT"),
              ("LF", "RPOS", "ROOT", "PM", "CT"), ("E", "RPOS", "ROOT", "PM", "CT", "TS"),
              ("E", "RPOS", "ROOT", "PM", "CT", "SYM"), ("E", "RPOS", "ROOT", "PM", "CT", "ROM"),
              ("E", "RPOS", "ROOT", "PM", "CT", "CAD"), ("E", "RPOS", "ROOT", "PM", "CT", "ROM", "CAD"),
              ("E", "RPOS", "ROOT", "PM", "CT", "ROM", "CAD/2")]  # fmt: skip
    move = ("E", "RPOS", "ROOT", "PM", "CT", "ROM", "CAD")
    combos += [c for drop in move if (c := tuple(b for b in move if b != drop)) not in combos]  # less one block
    combos += [("61",), ("61 without the hands' fingers",)]
    print(f"\n## Ablation, {title} (blocks balanced as unnorm; 1-NN accuracy)\n")
    names = list(protocols)
    print("| blocks | " + " | ".join(names) + " |")
    print("| --- |" + " --- |" * len(names))
    ans = {}
    for k, (y, g) in protocols.items():
        dd = D.copy()
        dd[g[:, None] == g[None, :]] = np.inf
        ans[k] = np.array([np.any((y == y[i]) & (g != g[i])) for i in range(len(y))])
        right = y[np.argmin(dd, axis=1)] == y
        ans[k] = (ans[k], right)
    print("| DTW-1NN | " + " | ".join(f"{ans[k][1][ans[k][0]].mean():.3f}" for k in names) + " |")
    for c in combos:
        X = np.hstack([blocks[b] for b in c])
        accs = [_nn_right(X, *protocols[k])[ans[k][0]].mean() for k in names]
        print(f"| {' + '.join(c)} | " + " | ".join(f"{a:.3f}" for a in accs) + " |")
    for label, dist in _variants(raw, blocks, table.meta["skeleton_key"].astype(str).to_numpy()).items():
        accs = [_nn_right_d(dist, *protocols[k])[ans[k][0]].mean() for k in names]
        print(f"| {label} | " + " | ".join(f"{a:.3f}" for a in accs) + " |")


MOVE = ("E", "RPOS", "ROOT", "PM", "CT", "ROM", "CAD")


def _sqdist(x: np.ndarray) -> np.ndarray:
    s = (x * x).sum(axis=1)
    return np.maximum(s[:, None] + s[None] - 2.0 * x @ x.T, 0.0)


def _variants(raw: dict, blocks: dict, rig: np.ndarray) -> dict[str, np.ndarray]:
    """The move set's blocks under other rules (distance matrices): ROOT as three blocks of one unit each,
    every block centred on its rig's mean, the L1 distance, the sum of the blocks' Euclidean distances, and
    a hubness correction (CSLS: ``2 d(q, x) - r(q) - r(x)``, ``r`` the mean distance to the 10 nearest)."""
    move = np.hstack([blocks[b] for b in MOVE])
    root = raw["ROOT"]
    split = [_balanced(root[:, a:b]) for a, b in ((0, 6), (6, 8), (8, 20))]  # travel, turn (deg/s), tilt
    out = {"move, ROOT as travel + turn + tilt": _sqdist(np.hstack([blocks[b] for b in MOVE if b != "ROOT"] + split))}
    centred, within = [], []
    for b in MOVE:
        x, z = raw[b].astype(float).copy(), blocks[b].copy()
        for r in np.unique(rig):
            x[rig == r] -= x[rig == r].mean(axis=0)
            z[rig == r] -= z[rig == r].mean(axis=0)
        centred.append(_balanced(x))
        within.append(z)
    out["move, every block centred on its rig"] = _sqdist(np.hstack(centred))
    # RIG: the balanced blocks less their rig's mean, one more block (on a library of one rig: the move set)
    out["move + RIG (the move blocks centred on their rig, as one block)"] = _sqdist(
        np.hstack([move, _balanced(np.hstack(within))])
    )
    out["move at 3/4 + every block centred on its rig at 1/4 (a weight chosen on these data)"] = _sqdist(
        np.hstack([np.sqrt(0.75) * move, np.sqrt(0.25) * np.hstack(centred)])
    )
    out["move, L1 distance"] = np.abs(move[:, None] - move[None]).sum(-1)
    out["move, sum of the blocks' distances"] = sum(np.sqrt(_sqdist(blocks[b])) for b in MOVE)
    d = np.sqrt(_sqdist(move))
    r = np.sort(d + np.diag(np.full(len(d), np.inf)), axis=1)[:, :10].mean(axis=1)
    out["move, CSLS (k = 10)"] = 2 * d - r[:, None] - r[None]
    return out


def _nn_right_d(dist: np.ndarray, y: np.ndarray, groups: np.ndarray) -> np.ndarray:
    d = dist.astype(float).copy()
    d[groups[:, None] == groups[None, :]] = np.inf
    np.fill_diagonal(d, np.inf)
    return y[np.argmin(d, axis=1)] == y


def ablation(args) -> None:
    takes = make_styled_takes(subjects=args.subjects, seed=args.seed)
    motions = [tk.motion for tk in takes]
    profiles = [fmdistance.profile(m, curves=True) for m in motions]
    table = ProfileTable.from_profiles(profiles, names=[tk.name for tk in takes])
    meta = {k: np.array([getattr(tk, k) for tk in takes]) for k in ("content", "style", "subject")}
    protocols = {"content across styles": (meta["content"], meta["style"]),
                 "style across contents": (meta["style"], meta["content"]),
                 "content across subjects": (meta["content"], meta["subject"]),
                 "content, plain LOO": (meta["content"], np.arange(len(takes)))}  # fmt: skip
    ablation_table(f"generated ({len(takes)} takes)", table, motions, profiles, protocols,
                   [dtw_series(m) for m in motions])  # fmt: skip
    root = Path(args.cmu)
    if not root.is_dir():
        return
    labels = {r["trial"]: r["category_name"] for r in csv.DictReader(open(root / "paper226.csv", encoding="utf-8"))}
    for fmt, ext in (("asfamc", "amc"), ("bvh", "bvh")):
        found = sorted(p for p in (root / fmt).glob(f"*/*.{ext}") if p.stem in labels)
        motions = [fmdistance.read(p, **({"fps": 120} if ext == "amc" else {})) for p in found]
        profiles = [fmdistance.profile(m, curves=True) for m in motions]
        table = ProfileTable.from_profiles(profiles, names=[p.stem for p in found])
        y = np.array([labels[p.stem] for p in found])
        subject = np.array([p.stem.split("_")[0] for p in found])
        protocols = {"action across subjects (answerable)": (y, subject), "action, plain LOO": (y, np.arange(len(y)))}
        ablation_table(f"CMU {ext} ({len(found)} takes)", table, motions, profiles, protocols,
                       [dtw_series(m, p.up_axis) for m, p in zip(motions, profiles, strict=True)])  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--subjects", type=int, default=4, help="generated subjects (takes: 8 contents x 5 styles x N)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--cmu", default=str(CMU), help="the shared CMU folder (asfamc/, bvh/, paper226.csv)")
    ap.add_argument("--shortlist", default="5,20", help="K of the DTW re-rank, comma-separated (default 5,20)")
    ap.add_argument("--markdown", action="store_true", help="markdown tables (for the README)")
    ap.add_argument("--ablation", action="store_true", help="each idea of issue 25 as a block, measured (NumPy)")
    ap.add_argument("--quick", action="store_true", help="the feature sets and DTW only (no LDA, no re-rank)")
    ap.add_argument("--confusions", action="store_true", help="print each method's wrong queries (to stderr)")
    args = ap.parse_args()
    global QUICK, CONFUSIONS
    QUICK, CONFUSIONS = args.quick, args.confusions
    args.shortlist = [int(k) for k in str(args.shortlist).split(",") if k.strip()]
    warnings.simplefilter("ignore")
    from threadpoolctl import threadpool_limits

    threadpool_limits(1, user_api="blas")  # a shared machine: threaded BLAS on small matrices only waits
    t0 = time.perf_counter()
    if args.ablation:
        ablation(args)
        print(f"\n{time.perf_counter() - t0:.0f} s in all")
        return
    generated(args)
    if Path(args.cmu).is_dir():
        cmu(args, "asfamc")
        cmu(args, "bvh")
    else:
        print(f"\n(CMU data not found at {args.cmu}: skipped)")
    print_summary()
    print(f"\n{time.perf_counter() - t0:.0f} s in all")


if __name__ == "__main__":
    main()
