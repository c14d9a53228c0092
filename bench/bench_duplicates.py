"""``fmdistance duplicates`` measured: recall and precision per kind of copy on CMU trials, and its scale.

Accuracy (needs the shared CMU files): every trial that has both its AMC and its BVH becomes a group
of eight takes written into a temporary folder - the AMC, a byte copy of it (exact), the BVH
(format), the BVH resampled to 60 fps (rate), trimmed to 25-80 % of its length (trim), mirrored
left-right (mirror), on a body 1.25 times as large (rig), and the AMC with its timing varied
smoothly by up to 35 ms (near). The truth of a pair is its most specific difference (the order of
:data:`~fmdistance.duplicates.KINDS`); takes of different trials are never copies (different trials
of one subject and action among them: counted on their own).

Scale (no files needed): ``--scale N`` times the profile stages (hashes, kNN candidates, mirrored
candidates) on N generated profiles.

    python bench/bench_duplicates.py [--data ../shared/data/cmu] [--trials 30] [--scale 100000]
"""

from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
import time
from itertools import combinations
from pathlib import Path

import numpy as np


def build(data: Path, out: Path, n_trials: int) -> dict[str, tuple[str, str]]:
    """Writes the copies; returns file stem -> (trial, what)."""
    from fmdistance.duplicates._copies import jittered, mirrored, resampled, rescaled, trimmed
    from fmdistance.io import read
    from fmdistance.io.writers import write_amc, write_bvh

    trials = sorted(p.stem for p in (data / "bvh").glob("*/*.bvh")
                    if (data / "asfamc" / p.stem[:2] / f"{p.stem}.amc").is_file()
                    and (data / "asfamc" / p.stem[:2] / f"{p.stem[:2]}.asf").is_file())[:n_trials]  # fmt: skip
    truth = {}
    for what in ("amc", "exact", "bvh", "rate", "trim", "mirror", "rig", "near"):
        (out / what).mkdir(parents=True, exist_ok=True)
    for t in trials:
        s = t[:2]
        amc, asf = data / "asfamc" / s / f"{t}.amc", data / "asfamc" / s / f"{s}.asf"
        bvh = data / "bvh" / s / f"{t}.bvh"
        for what in ("amc", "exact", "near"):
            shutil.copy(asf, out / what / f"{s}.asf")
        shutil.copy(amc, out / "amc" / f"{t}.amc")
        shutil.copy(amc, out / "exact" / f"{t}.amc")
        shutil.copy(bvh, out / "bvh" / f"{t}.bvh")
        b = read(bvh)
        write_bvh(out / "rate" / f"{t}.bvh", resampled(b, 60.0))
        write_bvh(out / "trim" / f"{t}.bvh", trimmed(b, 0.25 * b.duration, 0.8 * b.duration))
        write_bvh(out / "mirror" / f"{t}.bvh", mirrored(b))
        write_bvh(out / "rig" / f"{t}.bvh", rescaled(b, 1.25))
        write_amc(out / "near" / f"{t}.amc", jittered(read(amc, asf=asf), 0.035, seed=int(t.replace("_", ""))))
    for what in ("amc", "exact", "bvh", "rate", "trim", "mirror", "rig", "near"):
        for p in (out / what).glob(f"*.{'amc' if what in ('amc', 'exact', 'near') else 'bvh'}"):
            truth[f"{what}/{p.name}"] = (p.stem, what)
    return truth


_OP = {"exact": set(), "amc": set(), "bvh": {"format"}, "rate": {"format", "rate"}, "trim": {"format", "trim"},
       "mirror": {"format", "mirror"}, "rig": {"format", "rig"}, "near": {"near"}}  # fmt: skip


def true_kind(x: str, y: str) -> str:
    from fmdistance.duplicates import KINDS

    if {x, y} <= {"amc", "exact"}:
        return "exact"
    ops = _OP[x] ^ _OP[y]
    if "near" in _OP[x] | _OP[y]:  # a near duplicate's copies are near duplicates too (mirrored: said in the evidence)
        return "either" if "trim" in ops else "near"  # a piece of a near duplicate: a trimmed copy, or no pair
    return next((k for k in KINDS if k in ops), "exact")


def accuracy(data: Path, n_trials: int, keep: Path | None = None) -> int:
    import pandas as pd
    from fmdistance.duplicates import KINDS, find_duplicates
    from fmdistance.library import index_library

    with tempfile.TemporaryDirectory(prefix="fmd_dupes_") as tmp:
        tmp = Path(tmp) if keep is None else keep
        t0 = time.perf_counter()
        if keep is not None and (keep / "lib.fmd").exists():  # made by an earlier run: reused
            truth = {f"{p.parent.name}/{p.name}": (p.stem, p.parent.name) for p in (keep / "takes").glob("*/*.*")
                     if p.suffix in (".amc", ".bvh")}  # fmt: skip
        else:
            truth = build(data, tmp / "takes", n_trials)
        t1 = time.perf_counter()
        index_library([tmp / "takes"], tmp / "lib.fmd", jobs=2)
        t2 = time.perf_counter()
        rep = find_duplicates(tmp / "lib.fmd")
        t3 = time.perf_counter()
        print(
            f"{len(truth)} takes of {n_trials} trials: written {t1 - t0:.1f} s, indexed {t2 - t1:.1f} s, "
            f"duplicates {t3 - t2:.1f} s ({rep.checked} candidate pairs checked frame by frame)"
        )
        print(rep.summary())

        def key(p: str) -> str:
            q = Path(p)
            return f"{q.parent.name}/{q.name}"

        by_file = {}
        for k in truth:
            by_file.setdefault(truth[k][0], []).append(k)
        expected = {}
        for files in by_file.values():
            for x, y in combinations(sorted(files), 2):
                expected[frozenset((x, y))] = true_kind(truth[x][1], truth[y][1])
        rows_ab = rep.pairs[["path_a", "path_b", "kind"]].itertuples(index=False)
        found = {frozenset((key(a), key(b))): kd for a, b, kd in rows_ab}
        either = [p for p, v in expected.items() if v == "either"]  # left out of the scores, said how they went
        how = pd.Series([found.get(p) or "no pair" for p in either]).value_counts().to_dict()
        for p in either:
            expected.pop(p)
            found.pop(p, None)
        rows = []
        for kd in KINDS:
            true_pairs = {p for p, v in expected.items() if v == kd}
            said = {p for p, v in found.items() if v == kd}
            hit = len(true_pairs & said)
            rows.append({"kind": kd, "true pairs": len(true_pairs), "reported": len(said),
                         "recall": hit / len(true_pairs) if true_pairs else float("nan"),
                         "precision": hit / len(said) if said else float("nan")})  # fmt: skip
        cross = [p for p in found if len({truth[f][0] for f in p}) > 1]
        same_subject = [p for p in cross if len({truth[f][0][:2] for f in p}) == 1]
        missed = [(sorted(p), v, found.get(p)) for p, v in expected.items()
                  if found.get(p) != v]  # fmt: skip
        table = pd.DataFrame(rows)
        fe = rep.pairs.assign(truth=[expected.get(frozenset((key(a), key(b)))) for a, b in
                                     rep.pairs[["path_a", "path_b"]].itertuples(index=False)])  # fmt: skip
        print(
            "frame error by true kind:",
            ", ".join(f"{k} {g.min():.3f}-{g.max():.3f}" for k, g in fe.groupby("truth")["frame_error"]),
        )
        print(table.to_string(index=False, float_format=lambda v: f"{v:.3f}"))
        print(f"pieces of a near duplicate (a trimmed copy or no pair: not scored): {len(either)}, reported as {how}")
        print(f"pairs of different trials reported as copies: {len(cross)} ({len(same_subject)} of the same subject)")
        c = rep.candidates
        paths = rep.pairs.attrs.get("paths")
        if c is not None and len(c):
            from fmdistance.library import Library

            names = [key(p) for p in Library.open(tmp / "lib.fmd").table().meta["path"]]
            other = c[[truth[names[a]][0] != truth[names[b]][0] for a, b in zip(c["a"], c["b"], strict=True)]]
            if len(other):
                print(
                    f"candidate pairs of different trials: {len(other)}, smallest frame error "
                    f"{other['frame_error'].min():.3f} (median {other['frame_error'].median():.3f})"
                )
        del paths
        # the margin: each trial's AMC against the other trials of its subject, frame by frame
        from fmdistance.duplicates import align, pose_track
        from fmdistance.io import read

        amcs = sorted((tmp / "takes" / "amc").glob("*.amc"))
        tracks = {p.stem: pose_track(read(p, asf=p.parent / f"{p.stem[:2]}.asf")) for p in amcs}
        errs = [align(tracks[x], tracks[y]).error for x, y in combinations(sorted(tracks), 2) if x[:2] == y[:2]]
        if errs:
            print(
                f"different trials of one subject ({len(errs)} pairs), frame error: smallest {min(errs):.3f}, "
                f"median {float(np.median(errs)):.3f} (near duplicates: <= {rep.thresholds['near_tolerance']:g})"
            )
        for m in missed[:15]:
            print("  wrong:", m)
        return 0


def scale(n: int) -> int:
    import fmdistance
    from fmdistance.datasets import synthetic
    from fmdistance.duplicates import candidate_pairs, profile_hashes
    from fmdistance.table import ProfileTable

    base = [fmdistance.profile(synthetic.make_motion(k, seed=i)) for i, k in enumerate(synthetic.CLASSES * 4)]
    t = ProfileTable.from_profiles(base)
    rng = np.random.default_rng(0)
    idx = rng.integers(0, len(base), n)
    noise = rng.lognormal(0.0, 0.3, (n, len(base[0].euler)))
    copies = rng.choice(n, n // 100, replace=False)  # 1 % of the entries: a copy of the entry before them
    noise[copies[copies > 0]] = noise[copies[copies > 0] - 1] * rng.lognormal(0.0, 0.001, (len(copies[copies > 0]), 1))
    idx[copies[copies > 0]] = idx[copies[copies > 0] - 1]
    big = ProfileTable(meta=t.meta.iloc[idx].reset_index(drop=True).assign(name=[f"e{i}" for i in range(n)]),
                       euler=[t.euler[j] * noise[i] for i, j in enumerate(idx)],
                       quaternion=[t.quaternion[j] * noise[i] for i, j in enumerate(idx)],
                       mean_pose=[t.mean_pose[j] for j in idx], skeletons=t.skeletons, bodies=t.bodies)  # fmt: skip
    t0, c0 = time.perf_counter(), time.process_time()
    h = profile_hashes(big)
    t1 = time.perf_counter()
    pairs, typical, _ = candidate_pairs(big, k=10, candidate_ratio=0.5)
    t2, c2 = time.perf_counter(), time.process_time()
    print(
        f"{n} generated profiles ({len(copies)} near copies): profile hashes {t1 - t0:.1f} s "
        f"({len(h) - len(set(h))} identical), kNN + mirrored candidates {t2 - t1:.1f} s ({len(pairs)} candidate "
        f"pairs, typical distance {typical:.3g}); {c2 - c0:.0f} s of CPU"
    )
    return 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", type=Path, default=Path(__file__).resolve().parents[1] / ".." / "shared" / "data" / "cmu")
    ap.add_argument("--trials", type=int, default=30)
    ap.add_argument(
        "--keep",
        type=Path,
        metavar="DIR",
        help="write the takes and library here and keep them (a second run reuses them)",
    )
    ap.add_argument("--scale", type=int, default=0, metavar="N", help="time the profile stages on N generated profiles")
    a = ap.parse_args(argv)
    if a.scale:
        return scale(a.scale)
    if not (a.data / "bvh").is_dir():
        print(f"no CMU files at {a.data} (bvh/ and asfamc/ of the same trials)", file=sys.stderr)
        return 1
    return accuracy(a.data, a.trials, a.keep)


if __name__ == "__main__":
    sys.exit(main())
