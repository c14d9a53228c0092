"""How often ``nearest`` breaks ties differently from a brute-force sort (the documented rule:
equal distances go to the lower row index).

    python bench/check_nearest_ties.py [--cases 2000] [--seed 0] [--max-rows 40]

Each case is a small library of integer coordinates (many exact ties), queried with itself
with or without ``exclude_self`` and a random k from 1 to n; a case counts as a mismatch when
any query's neighbour list differs from sorting all rows by (squared distance, index). Above 64
rows (``--max-rows 300``) the kernel merges copies and runs its blocks on threads.
"""

from __future__ import annotations

import argparse

import numpy as np


def brute_force(X: np.ndarray, Q: np.ndarray, k: int, exclude_self: bool) -> np.ndarray:
    out = []
    for i, q in enumerate(Q):
        d = ((X - q) ** 2).sum(axis=1)  # exact: small integers
        order = sorted((int(d[j]), j) for j in range(len(X)) if not (exclude_self and j == i))
        out.append([j for _, j in order[:k]])
    return np.array(out, dtype=np.int64)


def random_case(rng: np.random.Generator, max_rows: int = 40):
    n = int(rng.integers(2, max_rows))
    X = rng.integers(0, 3, size=(n, int(rng.integers(1, 4)))).astype(float)
    X[rng.integers(0, n)] = X[rng.integers(0, n)]  # often the same row twice, as a take indexed twice
    exclude_self = bool(rng.integers(0, 2))
    k = int(rng.integers(1, (n - 1 if exclude_self else n) + 1))
    return X, k, exclude_self


def count_mismatches(cases: int, seed: int, max_rows: int = 40) -> int:
    from fmdistance.search import nearest

    rng = np.random.default_rng(seed)
    bad = 0
    for _ in range(cases):
        X, k, exclude_self = random_case(rng, max_rows)
        got, _ = nearest(X, X, k, exclude_self=exclude_self)
        bad += not np.array_equal(got, brute_force(X, X, k, exclude_self))
    return bad


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=2000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--max-rows", type=int, default=40, help="largest library of a case")
    args = ap.parse_args()
    bad = count_mismatches(args.cases, args.seed, args.max_rows)
    print(f"nearest vs brute force: {bad} of {args.cases} random cases with tied distances differ")


if __name__ == "__main__":
    main()
