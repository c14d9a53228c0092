"""Search a library from its feature cache (``fmdistance search`` on a warm cache), and fill the cache.

:func:`cached_query` answers from the cache alone (no pandas, pyarrow or scikit-learn for a query that
names an entry) or returns ``None`` when it cannot, and the caller then takes the full path
(:class:`~fmdistance.search.MotionSearch` on the opened library) and calls :func:`fill_cache`.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ._cache import FeatureCache, text

__all__ = ["CachedResult", "cached_query", "fill_cache"]

COLUMNS = ("rank", "name", "label", "distance", "format", "path")


@dataclass
class CachedResult:
    """Rows (dicts of :data:`COLUMNS`), the query's name, the entries searched, the method, notes."""

    rows: list[dict]
    what: str
    n_searched: int
    search: str
    notes: list[str] = field(default_factory=list)


def _find_entry(meta: dict, query: str) -> int | None:
    """The ok-table position of the entry a query names (as ``resolve_query``), None when not exactly one."""
    paths = meta["paths"]
    if os.path.isfile(query):
        for form in {os.path.abspath(query), os.path.realpath(query)}:
            hits = np.flatnonzero(paths == form.encode("utf-8"))
            if len(hits):
                return int(hits[0])
        return None
    hits = np.flatnonzero(meta["names"] == str(query).encode("utf-8"))
    if not len(hits):
        hits = np.flatnonzero(np.char.endswith(paths, str(query).encode("utf-8")))
    return int(hits[0]) if len(hits) == 1 else None


def cached_query(
    library: str | os.PathLike,
    query: str,
    *,
    feature_set: str,
    k: int,
    body_map=None,
    unmapped: str | None = None,
    exact: bool | None = None,
    profile_options: dict | None = None,
) -> CachedResult | None:
    """The ``k`` nearest entries of ``query`` (an entry name or path, or a motion file) from the cache,
    or ``None`` when the cache cannot answer it (not filled yet, a cross-rig query, a name that is not
    one entry...). Distances are those of the float32 features."""
    cache = FeatureCache(library)
    meta = cache.meta()
    if meta is None:
        return None
    settings = meta.get("settings") or {}
    body_map = body_map or settings.get("body_map")
    unmapped = unmapped or settings.get("unmapped") or "drop"
    pos = _find_entry(meta, query)
    sigs = meta["signatures"]
    if pos is not None:
        sig = text(meta["skeletons"][pos])
        q_profile = None
    else:
        if not os.path.isfile(query):
            return None
        from ..profile import profile  # lazy: loads pandas, pyarrow

        q_profile = profile(Path(query), **(profile_options or {}))
        sig = q_profile.skeleton.signature
        if sig not in sigs:
            return None  # a rig the library lacks: the full path compares it (or says why not)
    entry = cache.features(cache.key(feature_set, body_map, unmapped, None))
    if entry is None or (entry.get("signature") is not None and entry["signature"] != sig):
        entry = cache.features(cache.key(feature_set, body_map, unmapped, sig))
    if entry is None:
        return None
    X, rows = entry["X"], entry["rows"]
    if len(rows) and rows[-1] >= len(meta["names"]):
        return None  # a matrix of other entries than the manifest's: the full path writes it again
    if q_profile is None:
        at = int(np.searchsorted(rows, pos))
        if at >= len(rows) or rows[at] != pos:
            return None  # not searched under this set: the full path says why
        q = np.asarray(X[at : at + 1], dtype=np.float32)
        kk, self_row = k + 1, at
    else:
        if entry.get("cross_skeleton"):
            return None  # body-part sets place a file's joints by its own rig: the full path does it
        fm = cache.transformer(entry["key"])
        if fm is None:
            return None
        q = np.asarray(fm.transform([q_profile]), dtype=np.float32)
        kk, self_row = k, None
    index = cache.index(entry["key"], X, exact=exact)
    idx, dist = index.query(q, min(kk, len(X)))
    idx, dist = idx[0], dist[0]
    if self_row is not None:
        keep = idx != self_row
        idx, dist = idx[keep][:k], dist[keep][:k]
    out = []
    for rank, (i, d) in enumerate(zip(idx, dist, strict=True), start=1):
        p = int(rows[i])
        fields = {c: text(meta[f"{c}s"][p]) for c in ("name", "label", "format", "path")}
        out.append({"rank": rank, **fields, "distance": float(d)})
    what = text(meta["names"][pos]) if q_profile is None else str(q_profile.path)
    notes = list(entry.get("notes") or []) + ([index.note] if index.note else [])
    if entry.get("restricted_note"):
        notes.insert(0, entry["restricted_note"])
    return CachedResult(out, what, int(entry["n_table"]), index.kind, notes)


def fill_cache(library: str | os.PathLike, lib, table, search, signature: str | None, note: str | None) -> bool:
    """Stores what :func:`cached_query` needs after a full search: the library's entries (``table``:
    its ok entries, ``lib.table()``) and the fitted ``search`` over them (all of them, or those of
    skeleton ``signature``). False when no cache folder could be written (nothing else happens)."""
    from ..features import parse_feature_set  # lazy: loads pandas, pyarrow

    try:
        cache = FeatureCache(library)
    except OSError:
        return False
    if cache.meta() is None and not cache.store_meta(lib, table):
        return False
    sigs = table.meta["skeleton"].astype(str).to_numpy()
    positions = np.arange(len(table)) if signature is None else np.flatnonzero(sigs == signature)
    key = cache.key(search.feature_set, search.body_map, search.unmapped, signature)
    extra = {"signature": signature, "cross_skeleton": bool(parse_feature_set(search.feature_set).cross_skeleton),
             "restricted_note": note}  # fmt: skip
    return cache.store_features(key, search, positions, len(positions), extra)
