"""The cheap stage of ``duplicates``: candidate pairs from the stored profiles alone, and copy counts."""

from __future__ import annotations

import hashlib
import warnings

import numpy as np
import pandas as pd

from ..errors import FMDistanceError
from ..rig import map_rig
from ..search import APPROXIMATE_ABOVE, MotionSearch, build_index, nearest
from ..table import ProfileTable
from ._frames import _other_side
from ._report import NEAR_ZERO, DuplicateReport

# ---------------------------------------------------------------- cheap stage (profiles only)


def profile_hashes(table) -> np.ndarray:
    """A hash per entry of its stored energy profile (skeleton, frames, Euler energies): equal for entries
    whose decoded motions are the same (the same values give bit-identical profiles)."""
    meta = table.meta
    sigs = meta["skeleton"].astype(str).tolist()
    frames = meta["n_frames"].tolist() if "n_frames" in meta else [""] * len(table)
    out = []
    for i in range(len(table)):
        h = hashlib.sha1(f"{sigs[i]}|{frames[i]}".encode())
        h.update(np.ascontiguousarray(table.euler[i], dtype=np.float64).tobytes())
        out.append(h.hexdigest())
    return np.asarray(out, dtype=object)


def mirror_table(table):
    """The table with each entry's left and right channels swapped (the energies of its mirror image)."""

    perms: dict[str, np.ndarray] = {}
    for sig, skel in table.skeletons.items():
        rig = map_rig(skel)
        canon = {j.joint: j.canonical for j in rig.joints}
        by_canon = {}
        for j in rig.joints:
            if j.canonical is not None and j.canonical not in by_canon:
                by_canon[j.canonical] = j.joint
        col = {(c.joint, c.kind, c.axis): k for k, c in enumerate(skel.channels)}
        perm = np.arange(len(skel.channels))
        for k, c in enumerate(skel.channels):
            other = by_canon.get(_other_side(canon.get(c.joint) or ""))
            if other is not None and (other, c.kind, c.axis) in col:
                perm[k] = col[(other, c.kind, c.axis)]
        perms[sig] = perm
    sigs = table.meta["skeleton"].to_numpy()

    def swap(arrays):
        return [np.asarray(a)[perms[s]] if s in perms and len(a) == len(perms[s]) else a
                for a, s in zip(arrays, sigs, strict=True)]  # fmt: skip

    return ProfileTable(meta=table.meta, euler=swap(table.euler), quaternion=swap(table.quaternion),
                        mean_pose=list(table.mean_pose), skeletons=table.skeletons, bodies=table.bodies)  # fmt: skip


def _fit(table, feature_set: str, body_map):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return MotionSearch(feature_set=feature_set, body_map=body_map).fit(table)


def candidate_pairs(table, *, feature_set: str | None = None, k: int = 10, candidate_ratio: float = 0.5,
                    mirror: bool = True, body_map=None) -> tuple[pd.DataFrame, float, list[str]]:  # fmt: skip
    """Candidate pairs from the nearest-neighbour search (module documentation, stage 1).

    Returns
    -------
    (DataFrame, float, list of str)
        Pairs ``a < b`` (rows of ``table``) with their feature ``distance`` and ``mirrored`` (found with
        one side swapped); the typical neighbour distance; notes.
    """
    from ..features import default_feature_set  # lazy: 14 more modules at import

    search = _fit(table, feature_set or default_feature_set(table), body_map)
    X, kept = search.features_, np.asarray(search.kept_, dtype=int)
    n = len(X)
    if n < 2:
        return pd.DataFrame(columns=["a", "b", "distance", "mirrored"]), float("nan"), list(search.notes_)
    kk = int(min(k, n - 1))
    if n > APPROXIMATE_ABOVE:  # the library's approximate index (faiss HNSW), as search uses above that size
        index = build_index(X)
        idx, dist = index.query(X, kk + 1)
        self_hit = idx == np.arange(n)[:, None]
        dist = np.where(self_hit, np.inf, dist)
        order = np.argsort(dist, axis=1, kind="stable")[:, :kk]
        idx, dist = np.take_along_axis(idx, order, 1), np.take_along_axis(dist, order, 1)
    else:
        idx, dist = nearest(X, X, kk, exclude_self=True, sq_norms=search.sq_norms_)
    typical = float(np.median(dist[:, -1]))
    limit = candidate_ratio * typical
    rows = []
    sel = dist < limit
    q, j = np.nonzero(sel)
    rows.append(pd.DataFrame({"a": kept[q], "b": kept[idx[q, j]], "distance": dist[q, j], "mirrored": False}))
    if mirror:
        Xm = search.transform(mirror_table(table[kept] if len(kept) < len(table) else table))
        midx, mdist = nearest(X, Xm, kk, sq_norms=search.sq_norms_)
        own = midx == np.arange(n)[:, None]  # a symmetric take is its own mirror image: no pair
        sel = (mdist < limit) & ~own
        q, j = np.nonzero(sel)
        rows.append(pd.DataFrame({"a": kept[q], "b": kept[midx[q, j]], "distance": mdist[q, j], "mirrored": True}))
    out = pd.concat(rows, ignore_index=True)
    out = out[out["a"] != out["b"]]
    lo, hi = np.minimum(out["a"], out["b"]), np.maximum(out["a"], out["b"])
    out = out.assign(a=lo, b=hi).sort_values("distance").drop_duplicates(["a", "b"]).reset_index(drop=True)
    return out, typical, list(search.notes_)


def count_copies(table, *, feature_set: str | None = None, body_map=None,
                 max_search: int | None = None) -> dict[str, int]:
    """The cheap count: entries with an identical profile, and entries with another entry at a
    near-zero feature distance (under :data:`NEAR_ZERO` times the typical neighbour distance).

    ``max_search``: above this many entries only identical profiles are counted (the 1-NN search
    is skipped; ``near_zero`` is then None), so a large ``index`` run stays quick.

    Returns
    -------
    dict
        ``identical`` (entries sharing a profile hash with an earlier one), ``near_zero`` (entries with
        a neighbour at a near-zero distance, identical ones included), ``entries``.

    Examples
    --------
    >>> import fmdistance
    >>> from fmdistance.datasets import synthetic
    >>> from fmdistance.table import ProfileTable
    >>> ps = [fmdistance.profile(synthetic.make_motion(k, seed=i)) for i, k in enumerate(["walk", "run"] * 4)]
    >>> count_copies(ProfileTable.from_profiles(ps + ps[:1]))
    {'entries': 9, 'identical': 1, 'near_zero': 2}
    """
    n = len(table)
    if n < 2:
        return {"entries": n, "identical": 0, "near_zero": 0}
    h = profile_hashes(table)
    identical = int(n - len(set(h)))
    if max_search is not None and n > max_search:
        return {"entries": n, "identical": identical, "near_zero": None}
    try:
        pairs, typical, _ = candidate_pairs(table, feature_set=feature_set, k=1, candidate_ratio=NEAR_ZERO,
                                            mirror=False, body_map=body_map)  # fmt: skip
        near = int(len(set(pairs["a"]) | set(pairs["b"])))
    except FMDistanceError:
        near = 0
    return {"entries": n, "identical": identical, "near_zero": near}


def with_copy_groups(table, report: DuplicateReport, column: str = "copy_group"):
    """The table with a meta column of each entry's group of copies in ``report`` (None: no copy),
    matched by file path (``evaluate --dedupe`` leaves a query's copies out of its neighbours)."""
    group = dict(zip(report.groups["path"], report.groups["group"], strict=True)) if len(report.groups) else {}
    values = [group.get(p) for p in table.meta["path"]]
    table.meta = table.meta.assign(**{column: pd.Series(values, index=table.meta.index, dtype=object)})
    return table
