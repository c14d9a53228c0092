"""The copies in a library: candidates from the energy features, confirmed frame by frame.

Stages (each one a general rule from the motion, none tuned to a library):

1. **Candidates.** Entries whose stored energy profiles are identical (a hash of the profile arrays)
   are candidates for exact copies. The other candidates come from the nearest-neighbour search
   (:func:`~fmdistance.search.nearest`, never all pairs): an entry's ``k`` nearest neighbours under the
   feature set, kept when their distance is below ``candidate_ratio`` times the library's *typical*
   neighbour distance (the median over entries of the distance to the ``k``-th neighbour; a copy is
   far closer than that). Mirrored copies are found the same way with each entry's left and right
   channels swapped (a mirror image has the energies of the other side). Trimmed copies come from
   the subsequence search (:class:`~fmdistance.subsequence.WindowSearch`, where the library has its
   window profiles): an entry's best windows of other, longer takes, kept under the same ratio of the
   typical best-window distance.
2. **Confirmation.** Both takes are read again and compared frame by frame
   (:mod:`fmdistance.duplicates._frames`): the frame error at the best offset, as they are and
   mirrored. A pair is a copy when its frame error is at most ``copy_tolerance``, a near duplicate
   when at most ``near_tolerance``, within ``copy_tolerance`` once re-timed (dynamic time warping
   within 0.1 s, :func:`~fmdistance.duplicates._frames.warped_error`: other performances of one action
   by one actor drift further) and the two cover one another (a short piece may resemble a stretch
   of any long take of the same action: a piece must be a copy); otherwise it is no copy, however
   close its energies.
3. **Kind.** ``exact`` (the decoded motions hash the same), else ``mirror`` (the mirror image matches
   better), ``trim`` (one take is a piece of the other: the shorter covers less than
   ``1 - trim_fraction`` of the longer; with its offset), ``rate`` (other frame rates), ``format``
   (other file formats), ``rig`` (another skeleton: other joints, names or bone lengths), else
   ``near``. Copies are grouped by connected pairs.
"""

from __future__ import annotations

import hashlib
import os
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from ..errors import FMDistanceError
from ._frames import WARP_S, PoseTrack, align, motion_hash, pose_track, warped_error

__all__ = ["KINDS", "DEFAULTS", "DuplicateReport", "find_duplicates", "profile_hashes", "count_copies",
           "mirror_table", "candidate_pairs", "with_copy_groups"]  # fmt: skip

#: Every kind of copy, most specific first.
KINDS = ("exact", "mirror", "trim", "rate", "format", "rig", "near")
#: The default thresholds (every one printed with the answer and settable).
DEFAULTS = {
    "candidate_ratio": 0.5,
    "copy_tolerance": 0.08,
    "near_tolerance": 0.22,
    "trim_fraction": 0.05,
    "k": 10,
}
#: A copy whose frame error re-timing (:func:`~fmdistance.duplicates._frames.warped_error`) brings under
#: this fraction of it was re-timed: a near duplicate (format, rate and rig copies keep their timing:
#: about 1.0 on the CMU trials, re-timed copies 0.2-0.6).
RETIMED = 0.75
#: Feature distance below this fraction of the typical neighbour distance counts as "near zero"
#: (the cheap count of :func:`count_copies`).
NEAR_ZERO = 0.05
#: Above this many entries the subsequence stage (one window search per entry, each over every window of
#: the library) is left out unless asked for with ``windows=True``: trimmed copies then come from the
#: nearest neighbours only (said in the notes).
WINDOW_LIMIT = 20_000
#: Groups up to this size have every pair checked (larger ones: their candidate pairs only).
MAX_CLOSURE = 40

Progress = Callable[[str, int, int | None], None]


@dataclass
class DuplicateReport:
    """What :func:`find_duplicates` found.

    Attributes
    ----------
    pairs : DataFrame
        One row per pair of copies: ``group, kind, a, b, name_a, name_b, path_a, path_b, distance``
        (feature distance), ``frame_error``, ``offset_s`` (where the shorter, ``b``, starts in ``a``),
        ``evidence`` (in words). ``a`` and ``b`` are rows of the library's table.
    groups : DataFrame
        One row per entry in a group: ``group, entry, name, path, kinds``.
    thresholds : dict
        Every threshold used, and the typical neighbour distance measured.
    checked : int
        Candidate pairs compared frame by frame.
    notes : list of str
    candidates : DataFrame
        Every pair compared frame by frame: ``a, b, source`` (``profile hash``, ``neighbours``, ``windows``
        or ``group``), ``distance``, ``frame_error`` (NaN: not read), ``kind`` (None: no copy).
    """

    pairs: pd.DataFrame
    groups: pd.DataFrame
    thresholds: dict[str, Any]
    checked: int = 0
    notes: list[str] = field(default_factory=list)
    candidates: pd.DataFrame | None = None

    @property
    def n_copies(self) -> int:
        """Entries that are a copy of another (every group member but one per group)."""
        return int(len(self.groups) - self.groups["group"].nunique()) if len(self.groups) else 0

    def summary(self) -> str:
        t = self.thresholds
        counts = self.pairs["kind"].value_counts().to_dict() if len(self.pairs) else {}
        kinds = ", ".join(f"{k} {counts[k]}" for k in KINDS if k in counts) or "none"
        return (
            f"{len(self.pairs)} pairs of copies in {self.groups['group'].nunique() if len(self.groups) else 0} "
            f"groups ({kinds}); {self.checked} candidate pairs checked frame by frame\n"
            f"thresholds: candidates under {t['candidate_ratio']:g} x the typical neighbour distance "
            f"{t['typical_distance']:.4g} ({t['feature_set']}, k={t['k']}); copy frame error <= "
            f"{t['copy_tolerance']:g}, near <= {t['near_tolerance']:g}; trimmed when the shorter covers less "
            f"than {1 - t['trim_fraction']:g} of the longer"
        )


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
    from ..rig import map_rig
    from ._frames import _other_side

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
    from ..table import ProfileTable

    def swap(arrays):
        return [np.asarray(a)[perms[s]] if s in perms and len(a) == len(perms[s]) else a
                for a, s in zip(arrays, sigs, strict=True)]  # fmt: skip

    return ProfileTable(meta=table.meta, euler=swap(table.euler), quaternion=swap(table.quaternion),
                        mean_pose=list(table.mean_pose), skeletons=table.skeletons, bodies=table.bodies)  # fmt: skip


def _fit(table, feature_set: str, body_map):
    from ..search import MotionSearch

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
    from ..features import default_feature_set
    from ..search import APPROXIMATE_ABOVE, build_index, nearest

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


# ---------------------------------------------------------------- confirmation


def _read(row: pd.Series):
    from ..io import read
    from ..io.fbx import split_take

    path = row.get("path")
    if not isinstance(path, str) or not Path(split_take(path)[0]).is_file():
        raise FMDistanceError(f"the file of {row.get('name')!r} is no longer at {path!r}: index the library again")
    kwargs: dict[str, Any] = {}
    if row.get("fps_source") not in (None, "file") and pd.notna(row.get("fps")):
        kwargs["fps"] = float(row["fps"])
    asf = row.get("asf")
    if isinstance(asf, str) and Path(asf).is_file():
        kwargs["asf"] = asf
    skip = row.get("skipped_frames")
    if skip is not None and pd.notna(skip):
        kwargs["skip_frames"] = int(skip)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return read(path, **kwargs)


class _Tracks:
    """Decoded motions' pose tracks and hashes, each read once (the most recent ones kept)."""

    def __init__(self, meta: pd.DataFrame, body_map, keep: int = 64) -> None:
        from ..features._bodymap import resolve_overrides, rig_overrides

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
            m = _read(row)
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


def find_duplicates(
    library,
    *,
    kinds=KINDS,
    feature_set: str | None = None,
    k: int = DEFAULTS["k"],
    candidate_ratio: float = DEFAULTS["candidate_ratio"],
    copy_tolerance: float = DEFAULTS["copy_tolerance"],
    near_tolerance: float = DEFAULTS["near_tolerance"],
    trim_fraction: float = DEFAULTS["trim_fraction"],
    windows: bool | None = None,
    body_map=None,
    progress: Progress | None = None,
) -> DuplicateReport:
    """The copies of a library, grouped, each pair with its kind and evidence.

    Parameters
    ----------
    library : path-like or Library
    kinds : iterable of str
        The kinds to report (:data:`KINDS`).
    feature_set : str, optional
        The feature space of the candidate search (default: the library's default set, as ``search``'s).
    k : int
        Neighbours per entry in the candidate search (and the neighbour of the typical distance).
    candidate_ratio : float
        Candidates are nearer than this times the typical neighbour distance.
    copy_tolerance, near_tolerance : float
        Largest frame error of a copy, and of a near duplicate (module documentation).
    trim_fraction : float
        A pair is a trimmed copy when the shorter take covers less than ``1 - trim_fraction`` of the longer.
    windows : bool, optional
        Also look for trimmed copies with the subsequence search (where the library has windows); default:
        up to :data:`WINDOW_LIMIT` entries.
    body_map
        As for :class:`~fmdistance.search.MotionSearch`.
    progress : callable, optional
        ``progress(stage, done, total)``.

    Returns
    -------
    DuplicateReport
    """
    from ..library import Library

    kinds = tuple(kinds)
    bad = [x for x in kinds if x not in KINDS]
    if bad:
        raise FMDistanceError(f"unknown kind(s) {', '.join(bad)}: choose among {', '.join(KINDS)}")
    for name, v in (("candidate_ratio", candidate_ratio), ("copy_tolerance", copy_tolerance),
                    ("near_tolerance", near_tolerance)):  # fmt: skip
        if not (isinstance(v, int | float) and np.isfinite(v) and v > 0):
            raise FMDistanceError(f"{name} must be a positive number, got {v!r}")
    if near_tolerance < copy_tolerance:
        raise FMDistanceError(
            f"near_tolerance ({near_tolerance:g}) must be at least copy_tolerance ({copy_tolerance:g})"
        )
    if not 0 <= trim_fraction < 1:
        raise FMDistanceError(f"trim_fraction must be in [0, 1), got {trim_fraction!r}")
    say = progress or (lambda *a: None)
    lib = library if isinstance(library, Library) else Library.open(library)
    table = lib.table()
    meta = table.meta.reset_index(drop=True)
    notes: list[str] = []
    if len(table) < 2:
        raise FMDistanceError(f"{lib.path}: {len(table)} entries; duplicates need at least 2")

    from ..features import default_feature_set

    feature_set = feature_set or default_feature_set(table)
    say("candidates: identical profiles", 0, None)
    h = profile_hashes(table)
    cand: dict[tuple[int, int], dict[str, Any]] = {}
    first: dict[str, int] = {}
    for i, v in enumerate(h):
        if v in first:
            cand[(first[v], i)] = {"distance": 0.0, "mirrored": False, "source": "profile hash"}
        else:
            first[v] = i
    say("candidates: nearest neighbours", 0, None)
    pairs, typical, n_notes = candidate_pairs(table, feature_set=feature_set, k=k, candidate_ratio=candidate_ratio,
                                              mirror=True, body_map=body_map)  # fmt: skip
    notes += n_notes
    for a, b, d, mir in pairs[["a", "b", "distance", "mirrored"]].itertuples(index=False):
        cand.setdefault((int(a), int(b)), {"distance": float(d), "mirrored": bool(mir), "source": "neighbours"})
    if windows is None and len(table) > WINDOW_LIMIT:
        notes.append(f"{len(table)} entries: no subsequence search for trimmed copies (more than {WINDOW_LIMIT}; "
                     "--windows runs it): trimmed copies only among the nearest neighbours")  # fmt: skip
        windows = False
    if (windows is None or windows) and "trim" in kinds:
        for key, v in _window_candidates(lib, table, feature_set, k, candidate_ratio, trim_fraction, say,
                                         notes).items():  # fmt: skip
            cand.setdefault(key, v)

    tracks = _Tracks(meta, body_map)
    tol = {"copy": copy_tolerance, "near": near_tolerance, "trim": trim_fraction}
    rows: dict[tuple[int, int], dict[str, Any]] = {}
    seen: list[dict] = []
    keys = sorted(cand)
    for n_done, key in enumerate(keys):
        say("confirming frame by frame", n_done, len(keys))
        r = _confirm(key, cand[key], tracks, meta, typical, tol, notes, seen)
        if r is not None:
            rows[key] = r
    say("confirming frame by frame", len(keys), len(keys))
    # copies of one take are copies of one another: every other pair of a group is checked too
    checked = set(keys)
    more = []
    for members in _components(list(rows)).values():
        if len(members) > MAX_CLOSURE:
            notes.append(f"a group of {len(members)} copies: only its candidate pairs were checked")
            continue
        more += [(a, b) for i, a in enumerate(members) for b in members[i + 1 :] if (a, b) not in checked]
    for n_done, key in enumerate(more):
        say("checking the rest of each group", n_done, len(more))
        r = _confirm(key, {"distance": np.nan, "mirrored": False, "source": "group"}, tracks, meta, typical, tol,
                     notes, seen)  # fmt: skip
        if r is not None:
            rows[key] = r
    rows = [rows[k] for k in sorted(rows)]
    n_checked = len(keys) + len(more)
    cols = ["kind", "a", "b", "name_a", "name_b", "path_a", "path_b", "distance", "frame_error", "offset_s",
            "mirrored", "evidence"]  # fmt: skip
    out = pd.DataFrame(rows, columns=cols)
    out = out[out["kind"].isin(kinds)].reset_index(drop=True)
    out, groups = _group(out, meta)
    thresholds = {"feature_set": feature_set, "k": int(k), "candidate_ratio": float(candidate_ratio),
                  "typical_distance": typical, "copy_tolerance": float(copy_tolerance),
                  "near_tolerance": float(near_tolerance), "trim_fraction": float(trim_fraction)}  # fmt: skip
    return DuplicateReport(pairs=out, groups=groups, thresholds=thresholds, checked=n_checked, notes=notes,
                           candidates=pd.DataFrame(seen, columns=["a", "b", "source", "distance", "frame_error",
                                                                  "kind"]))  # fmt: skip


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
    from ..subsequence import WindowSearch, windows_path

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
