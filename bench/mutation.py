"""A small mutation run: put one small bug at a time into search/, subsequence/, features/ and evaluation/,
run the tests that cover it, and count how many bugs the tests catch.

    PYTHONPATH=python python bench/mutation.py [--only PACKAGE] [--list] [--timeout 300]

Each mutant is a plain text replacement (it must match exactly once, else the script stops: the code
moved) made in a copy of ``python/``, ``tests/`` and ``pyproject.toml`` in a temporary folder, so the
working tree is never touched. A mutant is *caught* when its test subset fails (or runs past the
timeout), *survives* when it passes. The mutants are the kinds of bug the issue 23 review found:
rounding and flooring, off-by-one frames, a tie rule reversed, a left-out candidate set, statistics
fitted on the wrong rows, a threshold ignored. Prints one line per mutant and the share caught per
package and overall.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PKG = "python/fmdistance/"
FIND = ["tests/test_find_reference.py"]
SUB = "tests/test_subsequence.py"

#: (package, file under python/fmdistance, text, replacement, pytest arguments)
MUTANTS: list[tuple[str, str, str, str, list[str]]] = [
    # ---------------------------------------------------------------- search
    (
        "search",
        "search/_ann.py",
        "width = min(n, max(int(ef), int(want)))",
        "width = min(n, int(want))",
        ["tests/test_ann.py"],
    ),
    (
        "search",
        "search/_ann.py",
        "order = np.lexsort((c, d))[:kk]",
        "order = np.argsort(d)[::-1][:kk]",
        ["tests/test_ann.py"],
    ),
    ("search", "search/_ann.py", "if recall >= self.target_recall:", "if recall >= 0.5:", ["tests/test_ann.py"]),
    (
        "search",
        "search/_ann.py",
        'self.ef_search = int(tuning.get("ef_search") or index.hnsw.efSearch or ef_search)',
        "self.ef_search = int(ef_search)",
        ["tests/test_ann.py"],
    ),
    (
        "search",
        "search/_knn.py",
        "            mean, scale = normalisation(x)\n        else:\n",
        "            mean, scale = normalisation(probe_rows(x, fm, self, qt))\n        else:\n",
        ["tests/test_search_normalisation.py"],
    ),
    (
        "search",
        "search/_knn.py",
        "keep = idx != exclude",
        "keep = idx >= 0",
        ["tests/test_search_normalisation.py", "-k", "own_results"],
    ),
    (
        "search",
        "search/_query.py",
        "if len(hits) == 1:",
        "if len(hits) >= 1:",
        ["tests/test_search_normalisation.py", "-k", "two_entries"],
    ),
    # the exact kernel (issue 26): a float32 bound too narrow, copies expanded without the tie rule or merged
    # across exclusion groups
    (
        "search",
        "search/_exact.py",
        "self.eps = 8.0 * (d + 4) * _U32",
        "self.eps = 3 * _U32",
        ["tests/test_knn_blocks.py"],
    ),
    (
        "search",
        "search/_exact.py",
        "o = np.lexsort((rows, dist), axis=-1)[:, :kk]",
        "o = np.argsort(dist, axis=-1)[:, :kk]",
        ["tests/test_knn_blocks.py"],
    ),
    (
        "search",
        "search/_exact.py",
        "codes = np.unique(gx, return_inverse=True)[1].ravel()",
        "codes = None",
        ["tests/test_knn_blocks.py"],
    ),
    # ---------------------------------------------------------------- subsequence
    (
        "subsequence",
        "subsequence/_find.py",
        "hit = (win.take == own[0]) & (win.start < b) & (win.start + win.length > a)",
        "hit = (win.take == own[0]) & (win.start < b) & (win.start >= a)",
        FIND,
    ),
    (
        "subsequence",
        "subsequence/_find.py",
        "ja = int(np.clip(round((a_s * b.fps - b.start_frame) / b.hop_frames)",
        "ja = int(np.clip(math.floor((a_s * b.fps - b.start_frame) / b.hop_frames)",
        FIND,
    ),
    (
        "subsequence",
        "subsequence/_find.py",
        "jb = int(np.clip(round((b_s * b.fps - b.start_frame) / b.hop_frames)",
        "jb = int(np.clip(math.ceil((b_s * b.fps - b.start_frame) / b.hop_frames)",
        FIND,
    ),
    (
        "subsequence",
        "subsequence/_find.py",
        "            return max(1, _n_blocks(duration, self.hop_))",
        "            return max(1, _n_blocks(duration, self.hop_) + 1)",
        FIND,
    ),
    (
        "subsequence",
        "subsequence/_find.py",
        "short = np.flatnonzero((nb < n_blocks) & (nb > 0))",
        "short = np.flatnonzero((nb < n_blocks) & (nb > 1))",
        FIND,
    ),
    (
        "subsequence",
        "subsequence/_find.py",
        "gap = max(1, math.ceil(n * (1.0 - overlap) - 1e-9))",
        "gap = max(1, math.floor(n * (1.0 - overlap)) - 1)",
        FIND,
    ),
    (
        "subsequence",
        "subsequence/_find.py",
        "order = np.lexsort((starts, rows, exact))[: int(k)]",
        "order = np.lexsort((starts, -rows, exact))[: int(k)]",
        FIND,
    ),
    (
        "subsequence",
        "subsequence/_find.py",
        "order = np.lexsort((start, take))  # by library row",
        "order = np.lexsort((take, start))  # by library row",
        FIND,
    ),
    (
        "subsequence",
        "subsequence/_find.py",
        "            if excluded is not None:\n                ok &=",
        "            if False:\n                ok &=",
        [SUB, "-k", "cli_json or refine"],
    ),
    (
        "subsequence",
        "subsequence/_find.py",
        "end_frame = start_frame + lengths * hop + filt - 1",
        "end_frame = start_frame + lengths * hop + filt",
        [SUB, "-k", "own_position or refinement"],
    ),
    ("subsequence", "subsequence/_features.py", "        out /= velocities\n", "        out /= velocities + 1\n", FIND),
    ("subsequence", "library/_windows.py", "r0 = -(-offset // h)", "r0 = offset // h", [SUB, "-k", "bind_pose"]),
    (
        "subsequence",
        "subsequence/_segment.py",
        'labels.append(hit["label"].iloc[0] if d <= threshold else UNKNOWN)',
        'labels.append(hit["label"].iloc[0])',
        [SUB, "-k", "says_unknown"],
    ),
    (
        "subsequence",
        "subsequence/_segment.py",
        "ef = last_frame if b == bounds[-1] else blocks.start_frame + b * blocks.hop_frames + half - 1",
        "ef = last_frame if b == bounds[-1] else blocks.start_frame + b * blocks.hop_frames + half + 4",
        [SUB, "-k", "says_unknown"],
    ),
    (
        "subsequence",
        "subsequence/_segment.py",
        "threshold = float(np.quantile(own, UNKNOWN_QUANTILE))",
        "threshold = float(np.max(own)) * 3",
        [SUB, "-k", "says_unknown"],
    ),
    # ---------------------------------------------------------------- features
    ("features", "features/_spread.py", "    std = x.std(axis=0)\n", "    std = x.std(axis=0, ddof=1)\n", FIND),
    (
        "features",
        "features/_paper.py",
        "    horizontal = trans.sum(axis=1) - vertical\n",
        "    horizontal = trans.sum(axis=1)\n",
        FIND,
    ),
    (
        "features",
        "features/_paper.py",
        "        x = np.hstack([angles, horizontal[:, None], vertical[:, None]])",
        "        x = np.hstack([angles, vertical[:, None], horizontal[:, None]])",
        FIND,
    ),
    (
        "features",
        "features/_metric.py",
        "    w_live = w_live / np.sqrt(np.where(var > 0, var, 1.0))",
        "    w_live = w_live * 0 + 1.0 / w_live.shape[0] ** 0.5",
        ["tests/test_metric.py", "-k", "beats or projects"],
    ),
    (
        "features",
        "features/_metric.py",
        "    live = within > (1e-12 * scale) ** 2 * len(z)",
        "    live = within >= 0",
        ["tests/test_metric.py", "-k", "projects"],
    ),
    # ---------------------------------------------------------------- evaluation
    (
        "evaluation",
        "evaluation/_loo.py",
        "        d[exclude[q][:, None] == exclude[None, :]] = np.inf\n",
        "",
        ["tests/test_metric.py", "tests/test_protocols.py"],
    ),
    (
        "evaluation",
        "evaluation/_loo.py",
        "        Z = m.transform(X)\n",
        "        Z = X\n",
        ["tests/test_metric.py", "-k", "beats or held"],
    ),
    (
        "evaluation",
        "evaluation/_loo.py",
        "        train = np.setdiff1d(np.arange(n), held)",
        "        train = np.arange(n)",
        ["tests/test_metric.py"],
    ),
]

#: A helper the normalisation mutant calls: the library's rows and the query's, as the old code fitted on.
_HELPER = """

def probe_rows(x, fm, search, qt):
    from ..features._bodymap import resolve_overrides
    from ..features._compute import _check_unmapped, _compute

    return _compute(search.table_.concat(qt), fm.spec_, resolve_overrides(search.body_map),
                    _check_unmapped(search.unmapped), fm.layout_)[0]
"""


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", choices=("search", "subsequence", "features", "evaluation"))
    ap.add_argument("--list", action="store_true", help="list the mutants and stop")
    ap.add_argument("--timeout", type=float, default=240.0, help="seconds per mutant (longer counts as caught)")
    ap.add_argument("--start", type=int, default=1, help="the first mutant to run (1-based; to resume a run)")
    args = ap.parse_args()
    mutants = [m for m in MUTANTS if args.only in (None, m[0])][args.start - 1 :]
    if args.list:
        for i, (pkg, f, old, new, tests) in enumerate(mutants, 1):
            print(f"{i:2d} {pkg:<12} {f:<28} {old.strip()[:60]!r} -> {new.strip()[:60]!r}  [{' '.join(tests)}]")
        return 0
    tmp = Path(tempfile.mkdtemp(prefix="fmd-mutation-"))
    try:
        shutil.copytree(ROOT / "python", tmp / "python", ignore=shutil.ignore_patterns("__pycache__"))
        shutil.copytree(ROOT / "tests", tmp / "tests", ignore=shutil.ignore_patterns("__pycache__", ".hypothesis"))
        shutil.copy(ROOT / "pyproject.toml", tmp / "pyproject.toml")
        env = dict(os.environ, PYTHONPATH=str(tmp / "python"), PYTHONDONTWRITEBYTECODE="1", FMD_QUICK_HYPOTHESIS="1")
        caught: dict[str, list[bool]] = {}
        t_all = time.perf_counter()
        for i, (pkg, f, old, new, tests) in enumerate(mutants, 1):
            path = tmp / PKG / f
            text = path.read_text(encoding="utf-8")
            if text.count(old) != 1:
                print(f"mutant {i} ({f}): the text to replace occurs {text.count(old)} times; update the script")
                return 2
            mutated = text.replace(old, new) + (_HELPER if "probe_rows" in new else "")
            path.write_text(mutated, encoding="utf-8")
            t0 = time.perf_counter()
            try:
                cmd = [sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider", *tests]
                run = subprocess.run(cmd, cwd=tmp, env=env, capture_output=True, text=True, timeout=args.timeout)
                hit, how = run.returncode != 0, "caught" if run.returncode != 0 else "SURVIVED"
            except subprocess.TimeoutExpired:
                hit, how = True, "caught (timeout)"
            finally:
                path.write_text(text, encoding="utf-8")
            caught.setdefault(pkg, []).append(hit)
            print(
                f"{i:2d} {pkg:<12} {f:<28} {how:<16} {time.perf_counter() - t0:5.1f} s  {new.strip()[:70]!r}",
                flush=True,
            )
        total = [h for v in caught.values() for h in v]
        print()
        for pkg, v in caught.items():
            print(f"{pkg:<12} {sum(v)} of {len(v)} caught ({100 * sum(v) / len(v):.0f}%)")
        print(f"{'all':<12} {sum(total)} of {len(total)} caught ({100 * sum(total) / len(total):.0f}%) "
              f"in {time.perf_counter() - t_all:.0f} s")  # fmt: skip
        return 0
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    raise SystemExit(main())
