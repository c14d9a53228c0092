"""The confirmation stage of ``duplicates``: a candidate pair's frames read and its kind of copy told."""

from __future__ import annotations

import os
import warnings
from typing import Any

import numpy as np
import pandas as pd

from ..errors import FMDistanceError
from ..library._reread import read_entry
from ._frames import WARP_S, PoseTrack, align, motion_hash, pose_track, warped_error
from ._report import KINDS, RETIMED

# ---------------------------------------------------------------- confirmation


class _Tracks:
    """Decoded motions' pose tracks and hashes, each read once (the most recent ones kept)."""

    def __init__(self, meta: pd.DataFrame, body_map, keep: int = 64) -> None:
        from ..features._bodymap import resolve_overrides, rig_overrides  # lazy: 14 more modules at import

        self.meta, self.keep = meta, keep
        self.overrides = tuple(rig_overrides(resolve_overrides(body_map))) if body_map is not None else ()
        self._cache: dict[int, tuple[PoseTrack | None, str | None, str | None]] = {}
        self.last_error: float | None = None

    def get(self, i: int) -> tuple[PoseTrack | None, str | None, str | None]:
        if i in self._cache:
            v = self._cache.pop(i)
            self._cache[i] = v
            return v
        row = self.meta.iloc[i]
        try:
            m = read_entry(row, profiled_frames=True)
            up = row.get("up_axis") if isinstance(row.get("up_axis"), str) else None
            v = (pose_track(m, up_axis=up or m.up_axis, overrides=self.overrides), motion_hash(m), None)
        except FMDistanceError as e:
            v = (None, None, str(e))
        self._cache[i] = v
        if len(self._cache) > self.keep:
            self._cache.pop(next(iter(self._cache)))
        return v


def _kind(a: pd.Series, b: pd.Series, *, mirrored: bool, trimmed: bool) -> tuple[str, list[str]]:
    why = []
    fa, fb = float(a.get("fps") or 0), float(b.get("fps") or 0)
    rate = fa > 0 and fb > 0 and abs(fa - fb) > 0.01 * max(fa, fb)
    fmt = str(a.get("format")) != str(b.get("format"))
    rig = str(a.get("skeleton_key", a.get("skeleton"))) != str(b.get("skeleton_key", b.get("skeleton")))
    if rate:
        why.append(f"{fa:g} vs {fb:g} fps")
    if fmt:
        why.append(f"{a.get('format')} vs {b.get('format')}")
    if rig:
        why.append("other skeleton" if str(a.get("skeleton")) != str(b.get("skeleton")) else "other bone lengths")
    for name, flag in (("mirror", mirrored), ("trim", trimmed), ("rate", rate), ("format", fmt), ("rig", rig)):
        if flag:
            return name, why
    return "near", why


def _confirm(key, c, tracks: _Tracks, meta: pd.DataFrame, typical: float, tol: dict, notes: list[str],
             seen: list[dict]):  # fmt: skip
    """The row of a candidate pair that is a copy, else None (module documentation, stages 2 and 3);
    every pair compared is added to ``seen``."""
    a, b = key
    r = _confirm_pair(key, c, tracks, meta, typical, tol, notes)
    seen.append(
        {
            "a": a,
            "b": b,
            "source": c["source"],
            "distance": c["distance"],
            "frame_error": np.nan if r is None else r["frame_error"],
            "kind": None if r is None else r["kind"],
        }
    )
    if r is None and tracks.last_error is not None:
        seen[-1]["frame_error"] = tracks.last_error
    return r


def _confirm_pair(key, c, tracks: _Tracks, meta: pd.DataFrame, typical: float, tol: dict, notes: list[str]):
    a, b = key
    tracks.last_error = None
    ta, ha, ea = tracks.get(a)
    tb, hb, eb = tracks.get(b)
    if ta is None or tb is None:
        notes.append(f"{meta['name'].iloc[a if ta is None else b]}: {ea or eb}")
        return None
    ra, rb = meta.iloc[a], meta.iloc[b]
    if ha == hb:
        return _row(a, b, ra, rb, "exact", c["distance"], 0.0, 0.0, False, f"identical decoded motion (hash {ha[:12]})")
    al = align(ta, tb)
    am = align(ta, tb.mirrored())
    mirrored = am.error < al.error
    best = am if mirrored else al
    tracks.last_error = best.error
    if best.error > tol["near"]:
        return None
    short, long_ = (ta, tb) if best.swapped else (tb, ta)
    trimmed = short.seconds < (1.0 - tol["trim"]) * long_.seconds
    if best.error <= tol["copy"]:
        kind, why = _kind(ra, rb, mirrored=mirrored, trimmed=trimmed)
        if not trimmed and kind != "near" and best.error > 0.5 * tol["copy"]:
            # a copy whose error re-timing cuts by a quarter or more was re-timed: a near duplicate (a copy in
            # another format, rate or rig keeps its timing: re-timing leaves its error as it is)
            warped = warped_error(ta, tb.mirrored() if mirrored else tb, best)
            if warped < RETIMED * best.error:
                why = [f"re-timed (within {WARP_S:g} s) frame error {warped:.4f}"] + why
                kind = "near"
    elif trimmed:  # near duplicates are whole takes: a short piece can resemble a stretch of any long take
        return None
    else:
        # a near duplicate is a copy up to re-timing: aligned in time (within WARP_S of the best offset),
        # it must come back to a copy's frame error; another performance of the action does not
        warped = warped_error(ta, tb.mirrored() if mirrored else tb, best)
        if warped > tol["copy"]:
            return None
        kind, why = "near", [f"re-timed (within {WARP_S:g} s) frame error {warped:.4f}"]
    first, second = (b, a) if best.swapped else (a, b)  # ``a`` the longer: the offset is into it
    ev = [f"frame error {best.error:.4f}" + (" mirrored (left and right swapped)" if mirrored else "")]
    if trimmed:
        ev.append(f"{short.seconds:.2f} s of {long_.seconds:.2f} s from {best.offset_s:.2f} s")
    ev += why
    d = c["distance"]
    if np.isfinite(d):
        ev.append(f"feature distance {d:.3g}" + (f" ({d / typical:.2g} x typical)" if typical > 0 else ""))
    else:
        ev.append("in the group of a copy")
    return _row(first, second, meta.iloc[first], meta.iloc[second], kind, d, best.error, best.offset_s, mirrored,
                "; ".join(ev))  # fmt: skip


def _components(pairs) -> dict[int, list[int]]:
    parent: dict[int, int] = {}

    def find(x: int) -> int:
        parent.setdefault(x, x)
        while parent[x] != x:
            parent[x] = parent[parent[x]]
            x = parent[x]
        return x

    for a, b in pairs:
        ra, rb = find(int(a)), find(int(b))
        if ra != rb:
            parent[max(ra, rb)] = min(ra, rb)
    out: dict[int, list[int]] = {}
    for x in sorted(parent):
        out.setdefault(find(x), []).append(x)
    return out


def _row(a, b, ra, rb, kind, distance, error, offset, mirrored, evidence) -> dict[str, Any]:
    return {"kind": kind, "a": int(a), "b": int(b), "name_a": ra.get("name"), "name_b": rb.get("name"),
            "path_a": ra.get("path"), "path_b": rb.get("path"), "distance": float(distance),
            "frame_error": float(error), "offset_s": float(offset), "mirrored": bool(mirrored),
            "evidence": evidence}  # fmt: skip


def _group(pairs: pd.DataFrame, meta: pd.DataFrame) -> tuple[pd.DataFrame, pd.DataFrame]:
    members = _components(pairs[["a", "b"]].itertuples(index=False))
    root_of = {x: r for r, xs in members.items() for x in xs}

    def find(x: int) -> int:
        return root_of[x]

    order = sorted(members, key=lambda r: min(members[r]))
    gid = {r: g + 1 for g, r in enumerate(order)}
    pairs = pairs.assign(group=[gid[find(int(a))] for a in pairs["a"]]) if len(pairs) else pairs.assign(group=[])
    pairs = pairs[["group", *[c for c in pairs.columns if c != "group"]]].sort_values(["group", "a", "b"])
    kinds_of: dict[int, set[str]] = {}
    for a, b, kd in pairs[["a", "b", "kind"]].itertuples(index=False):
        kinds_of.setdefault(int(a), set()).add(kd)
        kinds_of.setdefault(int(b), set()).add(kd)
    grows = [{"group": gid[r], "entry": e, "name": meta["name"].iloc[e], "path": meta["path"].iloc[e],
              "kinds": ",".join(k for k in KINDS if k in kinds_of.get(e, ()))}
             for r in order for e in sorted(members[r])]  # fmt: skip
    return pairs.reset_index(drop=True), pd.DataFrame(grows, columns=["group", "entry", "name", "path", "kinds"])


def _window_candidates(lib, table, feature_set: str, k: int, ratio: float, trim_fraction: float, say,
                       notes) -> dict[tuple[int, int], dict]:  # fmt: skip
    """Trimmed-copy candidates: each entry's best windows in other, longer takes (subsequence search), nearer
    than ``ratio`` times the typical ``k``-th best window (one per event) of an entry."""
    from ..subsequence import WindowSearch, windows_path  # lazy: loads pyarrow

    if lib.path is None or not os.path.exists(windows_path(lib.path)):
        notes.append("no window profiles beside the library: trimmed copies only among the nearest neighbours")
        return {}
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            ws = WindowSearch(feature_set=feature_set, refine=False).fit(lib)
    except FMDistanceError as e:
        notes.append(f"no subsequence search ({e}): trimmed copies only among the nearest neighbours")
        return {}
    path_row = {p: i for i, p in enumerate(table.meta["path"])}
    dur = table.meta["duration"].to_numpy(dtype=float) if "duration" in table.meta else None
    hits = []
    n = len(ws.table_)
    for q in range(n):
        say("candidates: trimmed (subsequence search)", q, n)
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                found = ws.find(q, k=k)
        except FMDistanceError:
            continue
        qi = path_row.get(ws.table_.meta["path"].iloc[q])
        for p, d in zip(found["path"], found["distance"], strict=True):
            j = path_row.get(p)
            if qi is None or j is None or j == qi:
                continue
            if dur is not None and not dur[qi] < (1.0 - trim_fraction) * dur[j]:
                continue
            hits.append((qi, j, float(d)))
        hits.append((qi, -1, float(found["distance"].iloc[-1]) if len(found) >= k else np.nan))
    say("candidates: trimmed (subsequence search)", n, n)
    best = np.array([d for _, j, d in hits if j == -1 and np.isfinite(d)])
    if not len(best):
        return {}
    typical = float(np.median(best))
    out = {}
    for qi, j, d in hits:
        if j >= 0 and d < ratio * typical:
            out[(min(qi, j), max(qi, j))] = {"distance": d, "mirrored": False, "source": "windows"}
    return out
