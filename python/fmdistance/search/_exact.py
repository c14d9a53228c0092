"""The exact k-nearest-neighbour kernel: blockwise float32 screening, float64 distances (no pandas)."""

from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from ..errors import FMDistanceError

_PAIRS = 1 << 20  # candidate pairs whose distance is recomputed at once
#: Block of the screening pass: queries x library rows whose float32 distances are held at once
#: (1024 x 8192 x 4 bytes = 32 MB, whatever the library size).
_BQ, _BX = 1024, 8192
_FEW = 64  # up to this many queries at once are screened without the augmented copy; above, copies are merged
_EXPAND = 1 << 15  # query rows whose answers are expanded from their copy groups at once
_U32 = float(np.finfo(np.float32).eps) / 2  # unit roundoff of float32


def _sq_distances(q: np.ndarray, X: np.ndarray, xx: np.ndarray) -> np.ndarray:
    """||q_i - x_j||^2 by the expansion ``|q|^2 + |x|^2 - 2 q.x`` (one matrix product), clipped at 0."""
    d = xx[None, :] + (q * q).sum(axis=1)[:, None] - 2.0 * (q @ X.T)
    np.maximum(d, 0.0, out=d)
    return d


def pairwise_sq_distances(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Squared Euclidean distances between the rows of ``a`` (m, d) and ``b`` (n, d), clipped at 0.

    >>> pairwise_sq_distances(np.array([[0.0, 0.0]]), np.array([[3.0, 4.0], [0.0, 1.0]]))
    array([[25.,  1.]])
    """
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    return _sq_distances(a, b, (b * b).sum(axis=1))


def _direct_sq_distances(q: np.ndarray, X: np.ndarray, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
    """||q[rows] - X[cols]||^2 pair by pair in float64, summed over the columns in a fixed order: the
    same two vectors always give the same bits, wherever they sit (a matrix product does not promise that)."""
    out = np.zeros(len(rows))
    for s in range(0, len(rows), _PAIRS):
        r, c = rows[s : s + _PAIRS], cols[s : s + _PAIRS]
        acc = np.zeros(len(r))
        for j in range(q.shape[1]):
            diff = np.subtract(q[r, j], X[c, j], dtype=np.float64)
            acc += diff * diff
        out[s : s + _PAIRS] = acc
    return out


def _non_finite() -> FMDistanceError:
    return FMDistanceError("cannot search: the library or the queries hold NaN or infinite values")


class ExactIndex:
    """Exact k-nearest-neighbour search over the rows of ``X``, in blocks of bounded memory.

    The library is kept as given (float64 or float32) plus one float32 copy, augmented with two
    columns so that a single float32 matrix product gives, for a block of queries and a block of
    rows, a lower bound of each squared distance (the expansion ``|q|^2 + |x|^2 - 2 q.x`` less a
    bound of its rounding error, ``eps (|q|^2 + |x|^2)``). Only the pairs whose lower bound can
    beat the current ``k``-th nearest are recomputed exactly, pair by pair in float64, and kept in
    a running top-``k``; so results are those of an exact float64 search, ties broken by the lower
    row index, while the screening holds one block (32 MB) per thread at a time. With more than a few
    queries, groups of identical library rows (exact copies) are searched once, by their first row,
    and each answer expanded to the group's rows in (distance, index) order; blocks of queries run on
    as many threads as the process has cores, with one BLAS thread each.

    Parameters
    ----------
    X : array of shape (n, d)
        The library's vectors (float64 or float32; a memory-mapped array is read block by block).
    sq_norms : array of shape (n,), optional
        The rows' squared norms, if already known.

    Examples
    --------
    >>> index = ExactIndex(np.array([[0.0], [1.0], [3.0]]))
    >>> index.query(np.array([[0.9]]), 2)
    (array([[1, 0]]), array([[0.1, 0.9]]))
    >>> index.kind, index.exact
    ('exact', True)
    """

    kind = "exact"
    exact = True
    note: str | None = None  # why this index was chosen, when it was not what was asked for

    def __init__(self, X: np.ndarray, *, sq_norms: np.ndarray | None = None) -> None:
        X = np.asarray(X)
        if X.dtype not in (np.float32, np.float64):
            X = X.astype(np.float64)
        if X.ndim != 2:
            raise FMDistanceError(f"the library must be a 2-D array of vectors, got shape {X.shape}")
        self.X = X
        n, d = X.shape
        self.xx = _row_sq_norms(X) if sq_norms is None else np.asarray(sq_norms, dtype=np.float64)
        self.finite = bool(np.isfinite(self.xx).all())
        # error of the float32 expansion, relative to |q|^2 + |x|^2: at most (2d + 8) u (a dot product of d + 2
        # terms whose absolute sum is at most 2 (|q|^2 + |x|^2), plus the rounding of q, x and the two norms to
        # float32); eps is 4 times that (tests/test_knn_blocks.py sees about 8 u at 62 features)
        self.eps = 8.0 * (d + 4) * _U32
        self._aug = None
        self._groups = None  # the library's groups of identical rows, once found ((): none)
        self._unique = None  # the index of one row per group, once made

    @property
    def nbytes(self) -> int:
        own = self.X.nbytes + self.xx.nbytes + (self._aug.nbytes if self._aug is not None else 0)
        return int(own + (self._unique.nbytes if self._unique is not None else 0))

    def _augmented(self) -> np.ndarray:
        """``[x, |x|^2 (1 - eps), 1]`` in float32, one row per library row (made once)."""
        if self._aug is None:
            n, d = self.X.shape
            aug = np.empty((n, d + 2), dtype=np.float32)
            for s in range(0, n, 1 << 16):
                aug[s : s + (1 << 16), :d] = self.X[s : s + (1 << 16)]
            aug[:, d] = self.xx * (1.0 - self.eps)
            aug[:, d + 1] = 1.0
            self._aug = aug
        return self._aug

    def query(
        self,
        queries: np.ndarray,
        k: int,
        *,
        exclude_self: bool = False,
        groups: np.ndarray | None = None,
        query_groups: np.ndarray | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """The ``k`` nearest rows of each query: (indices, distances), nearest first (see :func:`nearest`)."""
        X = self.X
        n, d = X.shape
        Q = np.atleast_2d(np.asarray(queries))
        if Q.dtype not in (np.float32, np.float64):
            Q = Q.astype(np.float64)
        if Q.shape[1] != d:
            raise FMDistanceError(f"the queries have {Q.shape[1]} features, the library {d}")
        m_all = len(Q)
        if exclude_self and m_all != n:
            raise FMDistanceError("exclude_self needs the queries to be the library's rows")
        gx = gq = None
        if groups is not None:
            gx = np.asarray(groups)
            if gx.shape != (n,):
                raise FMDistanceError(f"groups must hold one value per library row ({n}), got shape {gx.shape}")
            gq = gx if query_groups is None else np.asarray(query_groups)
            if gq.shape != (m_all,):
                raise FMDistanceError(f"query_groups must hold one value per query ({m_all}), got shape {gq.shape}")
        kk = min(k, n - 1 if exclude_self else n)
        if kk < 1:
            raise FMDistanceError(f"need at least {k + (1 if exclude_self else 0)} entries to search, have {n}")
        qq_all = _row_sq_norms(Q) if Q is not X else self.xx
        if not self.finite or not np.isfinite(qq_all).all():
            raise _non_finite()
        # the queries are the library's rows (leave-one-out, leave-one-group-out): copies among them are merged too
        same_groups = gx is None or gq is gx
        own = (exclude_self or Q is X) and same_groups
        idx, sq = None, None
        if m_all > _FEW and (same_groups or not exclude_self):
            idx, sq = self._query_merged(Q, qq_all, kk, exclude_self, gx, gq, own)
        if idx is None:
            idx, sq = self._query_blocks(Q, qq_all, kk, exclude_self, gx, gq)
        return idx, np.sqrt(sq)

    def _copy_groups(self, codes: np.ndarray | None) -> tuple[np.ndarray, np.ndarray] | None:
        """The library's groups of identical rows (and equal ``codes``): ``(first, inverse)``, the lowest row
        of each group (ascending) and each row's group, or None when every row is its own group."""
        if codes is None and self._groups is not None:
            return self._groups or None
        out = _identical_rows(self.X, codes)
        if codes is None:
            self._groups = out or ()
        return out

    def _query_merged(self, Q, qq_all, kk, exclude_self, gx, gq, own):
        """The search over one row per group of identical library rows, each answer then expanded to the
        group's rows by (distance, index): the rows of a group are at the same distance from any query, so
        the ``kk`` nearest rows lie in the ``kk`` nearest groups (ordered by distance, then lowest row), plus
        the query's own group when it is a library row. (None, None) when the library has no copies."""
        n = len(self.X)
        codes = None
        if gx is not None:  # copies are merged within a group only
            try:
                codes = np.unique(gx, return_inverse=True)[1].ravel()
            except TypeError:  # group values that do not sort (mixed types): no merging
                return None, None
        plan = self._copy_groups(codes)
        if plan is None:
            return None, None
        first, inverse = plan
        nu = len(first)
        if codes is None and self._unique is not None:
            unique = self._unique
        else:
            unique = ExactIndex(self.X[first], sq_norms=self.xx[first])
            if codes is None:
                self._unique = unique  # the distinct rows' index, kept for later calls (as the float32 copy is)
        gu = None if gx is None else gx[first]
        if own:
            ku = min(kk, nu - 1 if exclude_self else nu)
            uq = unique.X
            if ku >= 1:
                ui, ud = unique._query_blocks(uq, unique.xx, ku, exclude_self, gu, gu)
            else:  # every row is a copy of every other: only the query's own group is left
                ui, ud = np.empty((nu, 0), dtype=np.int64), np.empty((nu, 0))
            ui, ud = ui[inverse], ud[inverse]
        else:
            ku = min(kk, nu)
            ui, ud = unique._query_blocks(Q, qq_all, ku, False, gu, gq)
        return _expand(ui, ud, first, inverse, kk, n, own_rows=exclude_self and gx is None and own)

    def _query_blocks(self, Q, qq_all, kk, exclude_self, gx, gq) -> tuple[np.ndarray, np.ndarray]:
        """The blockwise search: (indices, squared distances); blocks of queries run on a thread each."""
        X = self.X
        n, d = X.shape
        m_all = len(Q)
        eps = self.eps
        few = m_all <= _FEW  # a few queries: no augmented copy, the library is read once per call anyway
        aug = None if few else self._augmented()
        xxlo = (self.xx * (1.0 - eps)).astype(np.float32) if few else None
        idx_out = np.empty((m_all, kk), dtype=np.int64)
        d_out = np.empty((m_all, kk))

        def block(s: int) -> None:
            q = np.asarray(Q[s : s + _BQ])
            m = len(q)
            qq = qq_all[s : s + m]
            if few:
                q32 = q.astype(np.float32)
                qqlo = (qq * (1.0 - eps)).astype(np.float32)
            else:
                qa = np.empty((m, d + 2), dtype=np.float32)
                qa[:, :d] = q
                qa[:, :d] *= -2.0
                qa[:, d] = 1.0
                qa[:, d + 1] = qq * (1.0 - eps)
            best_d = np.full((m, kk), np.inf)
            best_i = np.full((m, kk), n, dtype=np.int64)
            G = np.empty(m * min(_BX, n), dtype=np.float32)
            for c0 in range(0, n, _BX):
                # a query whose kk nearest are all at distance 0 (exact copies) is settled: the rows of later
                # blocks have higher indices, so they lose the ties; only the others are screened
                rows = np.flatnonzero(best_d[:, kk - 1] > 0.0)
                if not len(rows):
                    break
                full = len(rows) == m
                mr = len(rows)
                b = min(_BX, n - c0)
                g = G[: mr * b].reshape(mr, b)  # contiguous, so the product writes into it
                if few:  # lower bounds of the squared distances
                    np.matmul(q32 if full else q32[rows], np.asarray(X[c0 : c0 + b], dtype=np.float32).T, out=g)
                    g *= -2.0
                    g += xxlo[None, c0 : c0 + b]
                    g += (qqlo if full else qqlo[rows])[:, None]
                else:
                    np.matmul(qa if full else qa[rows], aug[c0 : c0 + b].T, out=g)
                if exclude_self:
                    j = s + rows - c0
                    ok = (j >= 0) & (j < b)
                    g[np.flatnonzero(ok), j[ok]] = np.inf
                if gx is not None:
                    g[gq[s + rows, None] == gx[None, c0 : c0 + b]] = np.inf

                def fold(r, c, s=s, c0=c0, q=q, best_d=best_d, best_i=best_i, rows=rows):
                    _fold(q, X, best_d, best_i, rows[r], c + c0, kk, s, exclude_self, gq, gx)

                if kk == 1:
                    # the block's nearest by the lower bound, then any other pair within the error band; one pass
                    # over the block when no row can improve (the usual case once the nearest so far are close)
                    hit = np.flatnonzero(g.min(axis=1) <= best_d[rows, 0])
                    if not len(hit):
                        continue
                    part = 4 * len(hit) < mr  # a copy of a few rows costs less than a pass over all
                    jmin = g[hit].argmin(axis=1) if part else g.argmin(axis=1)[hit]
                    fold(hit, jmin)
                    g[hit, jmin] = np.inf
                    second = g[hit].min(axis=1) if part else g.min(axis=1)[hit]
                    near = hit[second <= best_d[rows[hit], 0]]
                    if len(near):
                        r, c = _pairs(g[near] <= best_d[rows[near], 0][:, None])
                        fold(near[r], c)
                    continue
                thr = best_d[rows, kk - 1].copy()
                open_ = np.flatnonzero(~np.isfinite(thr))  # rows with fewer than kk neighbours so far
                if len(open_):
                    # an upper bound of the kk-th distance from this block: its kk-th lower bound plus the error band
                    kth = _kth_smallest(g[open_], kk)
                    xmax = float(self.xx[c0 : c0 + b].max())
                    thr[open_] = np.minimum(thr[open_], kth + 2.0 * eps * (qq[rows[open_]] + xmax))
                lo = g.min(axis=1)
                hit = np.flatnonzero(lo <= thr)  # rows where some pair of the block can enter the top kk
                if len(hit):
                    r, c = _pairs(g[hit] <= thr[hit, None])
                    fold(hit[r], c)
            if np.any(best_i[:, -1] == n):
                if gx is None:
                    raise _non_finite()
                best_i[best_i == n] = -1  # fewer than kk candidates outside the query's group: -1 / inf
            idx_out[s : s + m] = best_i
            d_out[s : s + m] = best_d

        starts = range(0, m_all, _BQ)
        workers = 1 if few else min(_workers(), len(starts))
        if workers > 1:
            from threadpoolctl import threadpool_limits  # lazy: only many queries run on threads

            # one BLAS thread per block of queries: the blocks need no barrier, so a thread held up by other
            # work on the machine does not stall the others
            with threadpool_limits(limits=1, user_api="blas"), ThreadPoolExecutor(workers) as pool:
                list(pool.map(block, starts))
        else:
            for s in starts:
                block(s)
        return idx_out, d_out


def _pairs(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``np.nonzero`` of a 2-D mask, by its flat positions (several times faster on a mostly false mask)."""
    return np.divmod(np.flatnonzero(mask), mask.shape[1])


def _kth_smallest(g: np.ndarray, k: int) -> np.ndarray:
    """The ``k``-th smallest value of each row of ``g`` (a block's own copy): ``k`` passes of argmin for a
    small ``k``, which cost less than a partition."""
    if k > 4:
        return np.partition(g, k - 1, axis=1)[:, k - 1]
    at = np.arange(len(g))
    for _ in range(k - 1):
        g[at, g.argmin(axis=1)] = np.inf
    return g.min(axis=1)


def _workers() -> int:
    """The cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def _identical_rows(X: np.ndarray, codes: np.ndarray | None) -> tuple[np.ndarray, np.ndarray] | None:
    """Groups of identical rows of ``X`` (with equal ``codes``, when given): ``(first, inverse)``, the lowest
    row of each group in ascending order and each row's group; None when no two rows are identical. Rows
    are sorted by a hash (a fixed-order float64 sum, the same for equal rows, 0.0 and -0.0 alike) and
    each is compared with the first of its run: a row that is not equal to it stays a group of its own."""
    n, d = X.shape
    w = np.random.default_rng(12345).uniform(1.0, 2.0, size=d)
    h = np.zeros(n)
    for s in range(0, n, 1 << 16):
        b = np.asarray(X[s : s + (1 << 16)], dtype=np.float64)
        acc = h[s : s + len(b)]
        for j in range(d):
            acc += b[:, j] * w[j]
    keys = (np.arange(n), h) if codes is None else (np.arange(n), codes, h)
    order = np.lexsort(keys)
    hs = h[order]
    new = np.ones(n, dtype=bool)
    new[1:] = hs[1:] != hs[:-1]
    if codes is not None:
        cs = codes[order]
        new[1:] |= cs[1:] != cs[:-1]
    if new.all():
        return None
    head = order[np.maximum.accumulate(np.where(new, np.arange(n), 0))]
    rep = order.copy()
    dup = np.flatnonzero(~new)
    for s in range(0, len(dup), 1 << 16):
        p = dup[s : s + (1 << 16)]
        a, b = order[p], head[p]
        same = (np.asarray(X[a]) == np.asarray(X[b])).all(axis=1)
        rep[p[same]] = b[same]
    labels = np.empty(n, dtype=np.int64)
    labels[order] = rep
    first, inverse = np.unique(labels, return_inverse=True)
    if len(first) == n:
        return None
    return first, inverse.ravel()


def _expand(ui, ud, first, inverse, kk, n, *, own_rows):
    """Rows' answers from their groups' answers: the first ``kk`` rows of each of the ``kk`` nearest groups
    (``ui``: group indices, -1 where none; ``ud``: squared distances), and with ``own_rows`` (query ``i`` is
    row ``i``) the other rows of the query's own group at distance 0, sorted by (distance, row)."""
    m = len(ui)
    nu = len(first)
    order = np.argsort(inverse, kind="stable")  # rows by group, ascending within each
    cnt = np.bincount(inverse, minlength=nu)
    start = np.concatenate([[0], np.cumsum(cnt)[:-1]])
    t = np.arange(kk)
    idx_out = np.empty((m, kk), dtype=np.int64)
    d_out = np.empty((m, kk))
    for s in range(0, m, _EXPAND):
        u = ui[s : s + _EXPAND]
        e = len(u)
        ok = (u >= 0)[:, :, None] & (t[None, None, :] < cnt[np.maximum(u, 0)][:, :, None])
        pos = np.where(ok, start[np.maximum(u, 0)][:, :, None] + t[None, None, :], 0)
        rows = np.where(ok, order[pos], n).reshape(e, -1)
        dist = np.where(ok, ud[s : s + e, :, None], np.inf).reshape(e, -1)
        if own_rows:
            me = np.arange(s, s + e)
            g = inverse[me]
            t1 = np.arange(kk + 1)
            ok1 = t1[None, :] < cnt[g][:, None]
            r1 = np.where(ok1, order[np.where(ok1, start[g][:, None] + t1[None, :], 0)], n)
            r1[r1 == me[:, None]] = n
            rows = np.hstack([rows, r1])
            dist = np.hstack([dist, np.where(r1 < n, 0.0, np.inf)])
        o = np.lexsort((rows, dist), axis=-1)[:, :kk]
        idx_out[s : s + e] = np.take_along_axis(rows, o, axis=1)
        d_out[s : s + e] = np.take_along_axis(dist, o, axis=1)
    idx_out[idx_out == n] = -1
    return idx_out, d_out


def _row_sq_norms(X: np.ndarray) -> np.ndarray:
    out = np.empty(len(X))
    for s in range(0, len(X), 1 << 16):
        b = np.asarray(X[s : s + (1 << 16)], dtype=np.float64)
        out[s : s + len(b)] = np.einsum("ij,ij->i", b, b)
    return out


def _fold(q, X, best_d, best_i, r, c, kk, s, exclude_self, gq, gx) -> None:
    """Exact distances of candidate pairs (query ``r`` of the block starting at ``s``, library row ``c``),
    excluded pairs dropped, folded into the running top ``kk``."""
    keep = np.ones(len(r), dtype=bool)
    if exclude_self:
        keep &= s + r != c
    if gx is not None:
        keep &= gq[s + r] != gx[c]
    r, c = r[keep], c[keep]
    if len(r):
        _merge(best_d, best_i, r, c, _direct_sq_distances(q, X, r, c), kk)


def _merge(best_d: np.ndarray, best_i: np.ndarray, r: np.ndarray, c: np.ndarray, dist: np.ndarray, kk: int) -> None:
    """Folds candidate pairs (query row ``r``, library row ``c``, exact ``dist``) into the running top ``kk``
    of each row, ordered by distance then index."""
    rows = np.unique(r)
    pos = np.searchsorted(rows, r)
    nr = len(rows)
    all_r = np.concatenate([np.repeat(np.arange(nr), kk), pos])
    all_c = np.concatenate([best_i[rows].ravel(), c])
    all_d = np.concatenate([best_d[rows].ravel(), dist])
    order = np.lexsort((all_c, all_d, all_r))
    all_r, all_c, all_d = all_r[order], all_c[order], all_d[order]
    start = np.searchsorted(all_r, np.arange(nr))
    take = (start[:, None] + np.arange(kk)[None, :]).ravel()
    best_i[rows] = all_c[take].reshape(nr, kk)
    best_d[rows] = all_d[take].reshape(nr, kk)


def nearest(
    X: np.ndarray,
    queries: np.ndarray,
    k: int,
    *,
    exclude_self: bool = False,
    groups: np.ndarray | None = None,
    query_groups: np.ndarray | None = None,
    sq_norms: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Exact k nearest rows of ``X`` for each query row: (indices, distances), nearest first.

    Ties are broken by the lower row index. With ``exclude_self``, query i must be row i of ``X``
    and is never its own neighbour (leave-one-out). With ``groups`` (one value per row of ``X``),
    row j is never a neighbour of query i when they share a group: ``query_groups`` gives the
    queries' groups (default: ``groups`` itself, the queries being the library's rows), so
    ``nearest(X, X, 1, groups=subject)`` is leave-one-subject-out; a query with fewer than ``k``
    candidates left gets index -1 and distance inf in the slots it cannot fill. ``sq_norms`` are
    the rows' squared norms, if already known.

    The search runs in blocks of bounded memory (about 32 MB of float32 screening distances at a
    time, plus one float32 copy of ``X``), whatever the library size. A float32 matrix product
    screens the rows with a bound of its rounding error; the distances of the rows that can be
    among the ``k`` nearest are then computed pair by pair in float64, so results equal those of a
    float64 brute-force search, equal rows give equal distances and the tie rule holds exactly.
    Identical rows (copies) are searched once and their answers expanded by the same rule, so a
    library with 30% copies costs about half the float32 products of one without.
    :class:`ExactIndex` keeps the float32 copy between calls.

    >>> X = np.array([[0.0], [1.0], [3.0]])
    >>> nearest(X, np.array([[0.9]]), 2)
    (array([[1, 0]]), array([[0.1, 0.9]]))
    >>> nearest(np.array([[0.0], [2.0], [2.0], [4.0]]), np.array([[2.0]]), 2, exclude_self=False)[0]
    array([[1, 2]])
    >>> nearest(np.array([[0.0], [0.1], [1.0]]), np.array([[0.0], [0.1], [1.0]]), 1, groups=[0, 0, 1])[0].ravel()
    array([2, 2, 1])
    """
    return ExactIndex(X, sq_norms=sq_norms).query(
        queries, k, exclude_self=exclude_self, groups=groups, query_groups=query_groups
    )
