"""Subsequence search (issue 11) on real CMU takes joined into long sessions; speed over 10 hours.

Long takes: ``--sessions`` sessions, each joining one trial of each of ``--actions`` paper226 actions
(120 fps AMC) in a random order with 0.5 s cross-fades (fmdistance.subsequence._join.join_motions:
angles blended without wrap, root path continued); a take's true segment runs from the middle of
the fade before it to the middle of the one after. Queries: other trials of those actions, in no
session. A hit is right when it overlaps a true segment of the query's action with IoU >= 0.5.
Reported: top-1 rate and recall@10 (a right hit among the 10) of ``find`` (window length = the
query's duration, and the default nearest of 1/2/4/8 s with "inside" = at least half the window in
a true segment), the same for multi-dimensional MASS (stumpy: z-normalised Euclidean subsequence
matching of the 0.25 s log-energy signal) with its time, ``find`` speed over ~10 h of 120 fps
(the sessions' blocks tiled), window-build overhead on indexing, and memory.

    PYTHONPATH=python python bench/subsequence.py [--data ../shared/data/cmu] [--sessions 3]

The data used here was obtained from mocap.cs.cmu.edu. The database was created with funding from
NSF EIA-0196217.
"""

from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
import time
from pathlib import Path

import fmdistance
import numpy as np
import pandas as pd
from fmdistance.library import index_library
from fmdistance.subsequence import WindowSearch, read_windows, windows_path
from fmdistance.subsequence._join import join_motions

#: Labels of trials paper226.csv does not label, from their index.csv description (first match).
DESCRIPTION_LABELS = [
    ("basketball", "Basketball dribble"), ("soccer - kick", "Kicking"), ("jumping jacks", "Jumping jacks"),
    ("slow walk", "Walking slowly"), ("walk, 90-degree", "Walking, 90-degree turn"), ("run, 90-degree", None),
    ("run/jog, 90", None), ("run", "Running"), ("walk", "Walking"), ("forward jump", "Jumping"),
    ("high jump", "Jumping"), ("dance - ", "Modern dance"),
]  # fmt: skip


def label_of(trial: str, paper: dict, desc: dict) -> str | None:
    """paper226's category, else one from the index.csv description (subject 49's dances are modern)."""
    if trial in paper:
        return paper[trial]
    d = str(desc.get(trial, "")).lower()
    for key, lab in DESCRIPTION_LABELS:
        if d.startswith(key) or (key in ("run", "walk") and d.split(",")[0] in (key, "run/jog")):
            if lab == "Modern dance" and not trial.startswith("49_"):
                return None
            return lab
    return None


def iou(a0, a1, b0, b1) -> float:
    inter = max(0.0, min(a1, b1) - max(a0, b0))
    return inter / (max(a1, b1) - min(a0, b0))


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--data", type=Path, default=Path(__file__).resolve().parents[1] / "../shared/data/cmu")
    ap.add_argument("--sessions", type=int, default=2)
    ap.add_argument("--actions", type=int, default=12)
    ap.add_argument("--queries", type=int, default=3, help="queries per action")
    ap.add_argument("--hours", type=float, default=10.0)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--no-index-timing", action="store_true", help="skip indexing the CMU folders twice")
    ap.add_argument("--verbose", action="store_true", help="print the queries whose top hit is wrong")
    ap.add_argument(
        "--feature-sets",
        default="61-LOG-cons-nqua-norm,31-LOG-cons-qua-norm",
        help="comma-separated energy feature sets for find",
    )
    args = ap.parse_args()
    data = args.data.resolve()
    if not (data / "paper226.csv").exists():
        print(f"no CMU data at {data}: skipped")
        return 0
    paper = pd.read_csv(data / "paper226.csv", dtype=str).set_index("trial")["category_name"].to_dict()
    index = pd.read_csv(data / "index.csv", dtype=str).set_index("trial")
    fps, desc = index["fps"].astype(float), index["description"].to_dict()
    rng = np.random.default_rng(args.seed)
    pool: dict[str, list[Path]] = {}
    for p in sorted((data / "asfamc").glob("*/*.amc")):
        lab = label_of(p.stem, paper, desc)
        if lab is not None and fps.get(p.stem) == 120.0:
            pool.setdefault(lab, []).append(p)
    for v in pool.values():
        rng.shuffle(v)
    actions = sorted(a for a in pool if len(pool[a]) >= 2)[: args.actions]
    work = Path(tempfile.mkdtemp(prefix="fmd-sub-"))
    sess_dir = work / "sessions"
    sess_dir.mkdir()
    truth = []  # (session name, action, start, end)
    used: set[Path] = set()
    sig = None
    t0 = time.perf_counter()
    for s in range(args.sessions):
        order = list(rng.permutation(actions))
        motions, names = [], []
        for a in order:
            cand = [p for p in pool[a] if p not in used]
            if len(cand) < 2:  # keep at least one for the queries
                continue
            p = cand[0]
            m = fmdistance.read(p)
            if sig is None:
                sig = m.skeleton.signature
                asf0 = p.with_name(p.name.split("_")[0] + ".asf")
            if m.skeleton.signature != sig:
                continue
            if m.n_frames > 120 * 40:  # at most 40 s of each
                m = type(m)(**{**m.__dict__, "channels": m.channels[: 120 * 40]})
            used.add(p)
            motions.append(m)
            names.append(a)
        fade = 0.5
        long, spans = join_motions(motions, fade=fade)
        name = f"session{s:02d}"
        fmdistance.io.writers.write_amc(sess_dir / f"{name}.amc", long)
        shutil.copy(asf0, sess_dir / f"{name}.asf")
        # a take's true segment runs from the middle of the fade before it to the middle of the one after
        # (join_motions' spans hold both fades whole, so neighbours would share 0.5 s)
        half = fade / 2
        truth += [(name, a, a0 + half * (i > 0), a1 - half * (i < len(spans) - 1))
                  for i, (a, (a0, a1)) in enumerate(zip(names, spans, strict=True))]  # fmt: skip
    queries = []
    for a in actions:
        rest = [p for p in pool[a] if p not in used]
        queries += [(a, p) for p in rest[: args.queries]]
    lib = work / "sessions.fmd"
    t_idx = time.perf_counter()
    index_library([sess_dir], lib, jobs=1)
    t_idx = time.perf_counter() - t_idx
    lib0 = work / "nowin.fmd"
    t_nowin = time.perf_counter()
    index_library([sess_dir], lib0, jobs=1, window_hop=0)
    t_nowin = time.perf_counter() - t_nowin
    # the cost of the window blocks on indexing: the CMU folders, with and without, alternating, best of 5
    overhead = {}
    for folder in ("asfamc", "bvh") if not args.no_index_timing else ():
        if not (data / folder).is_dir():
            continue
        best = {0.25: np.inf, 0.0: np.inf}
        for rep in range(5):
            for hop in (0.25, 0.0):
                t = time.perf_counter()
                index_library([data / folder], work / f"cmu_{folder}_{hop}_{rep}.fmd", jobs=1, window_hop=hop)
                best[hop] = min(best[hop], time.perf_counter() - t)
        overhead[folder] = best
    total_s = sum(e - s for _, _, s, e in truth)
    print("actions: " + ", ".join(f"{a} ({len(pool[a])})" for a in actions))
    print(f"{args.sessions} sessions of {len(truth)} CMU takes ({len(actions)} actions), {total_s / 60:.1f} min; "
          f"{len(queries)} queries not in them (built in {time.perf_counter() - t0:.0f} s)")  # fmt: skip
    for folder, best in overhead.items():
        n_files = sum(1 for f in (data / folder).glob("*/*") if f.suffix in (".amc", ".bvh"))
        print(f"indexing CMU {folder}/ ({n_files} files, 1 job, best of 5): {best[0.25]:.2f} s with windows, "
              f"{best[0.0]:.2f} s without (+{100 * (best[0.25] - best[0.0]) / best[0.0]:.0f}%)")  # fmt: skip
    print(f"indexing the sessions (2 files, once): {t_idx:.2f} s with windows, {t_nowin:.2f} s without")

    truth_df = pd.DataFrame(truth, columns=["name", "action", "start", "end"])

    def right(hit, action: str, mode: str) -> bool:
        seg = truth_df[(truth_df.name == hit["name"]) & (truth_df.action == action)]
        for _, r in seg.iterrows():
            if mode == "iou" and iou(hit["start_s"], hit["end_s"], r.start, r.end) >= 0.5:
                return True
            inter = max(0.0, min(hit["end_s"], r.end) - max(hit["start_s"], r.start))
            if mode == "inside" and inter >= 0.5 * (hit["end_s"] - hit["start_s"]):
                return True
        return False

    profiles = {p: fmdistance.profile(p) for _, p in queries}
    # (mode, window length = the query's duration?, refined extents?, label)
    modes = (("iou", False, True, "default: nearest of 1/2/4/8 s, refined extents, IoU >= 0.5"),
             ("iou", True, True, "length = the query's duration, refined extents, IoU >= 0.5"),
             ("iou", True, False, "length = the query's duration, not refined, IoU >= 0.5"),
             ("iou", False, False, "nearest of 1/2/4/8 s, not refined, IoU >= 0.5"),
             ("inside", False, False, "nearest of 1/2/4/8 s, not refined, >= half the hit in the segment"))  # fmt: skip
    for fs in args.feature_sets.split(","):
        ws = WindowSearch(feature_set=fs).fit(lib)
        for mode, exact_length, refine, label in modes:
            top1 = rec = 0
            times = []
            for a, p in queries:
                prof = profiles[p]
                length = min(prof.duration, 40.0) if exact_length else None
                t = time.perf_counter()
                hits = ws.find(prof, k=10, length=length, refine=refine)
                times.append(time.perf_counter() - t)
                ok = [right(h, a, mode) for _, h in hits.iterrows()]
                if args.verbose and not ok[0]:
                    h = hits.iloc[0]
                    got = truth_df[(truth_df.name == h["name"]) & (truth_df.end > h["start_s"])
                                   & (truth_df.start < h["end_s"])].action.tolist()  # fmt: skip
                    print(f"  miss: {p.stem} ({a}, {prof.duration:.1f} s) -> {h['name']} "
                          f"{h['start_s']:.1f}-{h['end_s']:.1f} s: {got}")  # fmt: skip
                top1 += ok[0]
                rec += any(ok)
            n = len(queries)
            print(f"find {fs} ({label}): top-1 {100 * top1 / n:.0f}%, recall@10 {100 * rec / n:.0f}% "
                  f"({1000 * np.median(times):.1f} ms/query median, a new length's features included)")  # fmt: skip

    # MASS (stumpy): z-normalised Euclidean subsequence matching of the per-block log energies
    import stumpy

    blocks, _ = read_windows(lib)
    by_name = {Path(p).stem: b for p, b in blocks.items()}
    sig_of = {}
    for nm, b in by_name.items():
        sig_of[nm] = np.log1p(b.quaternion.astype(np.float64) / b.hop_frames)
    allx = np.vstack(list(sig_of.values()))
    mu, sd = allx.mean(0), allx.std(0) + 1e-9
    _, _, vt = np.linalg.svd((allx - mu) / sd, full_matrices=False)
    proj = vt[:6].T
    top1 = rec = 0
    times = []
    for a, p in queries:
        pq = fmdistance.profile(p, window_hop=1)
        from fmdistance.subsequence import window_blocks_of

        qb = window_blocks_of(pq, 0.25)
        qs = ((np.log1p(qb.quaternion.astype(np.float64) / qb.hop_frames) - mu) / sd) @ proj
        m = len(qs)
        t = time.perf_counter()
        hits = []
        for nm, x in sig_of.items():
            xs = ((x - mu) / sd) @ proj
            if len(xs) < m:
                continue
            d = sum(stumpy.mass(qs[:, j], xs[:, j]) for j in range(proj.shape[1]))
            d = np.where(np.isfinite(d), d, np.inf)
            order = np.argsort(d)
            chosen = []
            for i in order:
                if all(abs(i - c) >= m for c in chosen):
                    chosen.append(int(i))
                if len(chosen) == 10:
                    break
            b = by_name[nm]
            hits += [{"name": nm, "d": d[i], "start_s": (b.start_frame + i * b.hop_frames) / b.fps,
                      "end_s": (b.start_frame + (i + m) * b.hop_frames + 4) / b.fps} for i in chosen]  # fmt: skip
        hits = sorted(hits, key=lambda h: h["d"])[:10]
        times.append(time.perf_counter() - t)
        ok = [right(h, a, "iou") for h in hits]
        top1 += bool(ok and ok[0])
        rec += any(ok)
    n = len(queries)
    print(f"MASS (stumpy, 6 PCA dims of log block energies, query length): top-1 {100 * top1 / n:.0f}%, "
          f"recall@10 {100 * rec / n:.0f}% ({1000 * np.median(times):.1f} ms/query over "
          f"{total_s / 60:.1f} min)")  # fmt: skip

    # speed over ~10 hours: the sessions' blocks tiled into 10-minute takes
    base = list(ws.blocks_)
    per_take = sum(b.n_blocks for b in base) * base[0].hop_frames / base[0].fps
    reps = int(np.ceil(args.hours * 3600 / per_take))
    ws.blocks_ = base * reps
    ws.table_ = ws.table_.subset(list(range(len(base))) * reps)
    ws._cache = {}
    frames = sum(b.n_blocks * b.hop_frames for b in ws.blocks_)
    t = time.perf_counter()
    ws.windows(8)
    t_build = time.perf_counter() - t
    times = []
    for _, p in queries:
        t = time.perf_counter()
        ws.find(profiles[p], k=10, length=2.0)
        times.append(time.perf_counter() - t)
    win = ws.windows(8)
    ram = sum(b.euler.nbytes + b.quaternion.nbytes + b.root.nbytes for b in ws.blocks_) / 2**20
    print(f"speed over {frames / 120 / 3600:.1f} h ({frames / 1e6:.2f} M frames at 120 fps, {len(win.take)} windows "
          f"of 2 s): first query of a length {1000 * t_build:.0f} ms (features of every window), then "
          f"{1000 * np.median(times):.1f} ms/query median, {1000 * max(times):.1f} max (exact search)")  # fmt: skip
    # MASS over the same 10 hours (one long series of the tiled signal)
    xs = np.vstack([((sig_of[Path(p).stem] - mu) / sd) @ proj for p in ws.table_.meta["path"]])
    qs = xs[:8]  # a 2 s query (8 blocks)
    t = time.perf_counter()
    d = sum(stumpy.mass(qs[:, j], xs[:, j]) for j in range(proj.shape[1]))
    t_mass = time.perf_counter() - t
    print(f"MASS over the same {len(xs)} blocks (6 dims, 2 s query): {1000 * t_mass:.0f} ms/query "
          f"({d.shape[0]} offsets)")  # fmt: skip
    disk = windows_path(lib).stat().st_size / 2**20 * reps
    print(f"memory for that: blocks {ram:.0f} MiB in RAM (float32) + {win.features.nbytes / 2**20:.0f} MiB of "
          f"features per length; windows file about {disk:.0f} MiB on disk (the sessions' "
          f"{windows_path(lib).stat().st_size / 2**20:.2f} MiB x {reps})")  # fmt: skip
    shutil.rmtree(work, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
