"""What each API route answers, as plain dicts: calls into the library API, no web framework here.

Poses travel compactly: every point's world position (from :func:`fmdistance.kinematics.forward_kinematics`)
quantised to 16-bit integers on one scale per take, little-endian, base64 in the JSON. A client
decodes ``xyz = origin + q * scale``. At 1/65534 of the take's largest extent, the error is far
below what a screen shows (0.3 mm on a 20 m walk), and a minute at 120 fps of a 31-joint skeleton
is about 1.6 MB before compression.
"""

from __future__ import annotations

import os
import re
import secrets
import shutil
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from ..errors import FMDistanceError
from ..io import _formats
from ..library._reread import read_entry
from ..motion import Motion
from ._poses import _motion_poses, encode_poses  # noqa: F401 (re-exported)
from ._state import CachedJSON, Snapshot, _clean

__all__ = [
    "encode_poses",
    "take_detail",
    "take_poses",
    "take_energy",
    "neighbours",
    "search_upload",
    "map_points",
    "outlier_rows",
    "UploadError",
]

from ..duplicates import find_duplicates
from ..features._default import DEFAULT_FEATURE_SET, default_feature_set  # noqa: F401 (one default, the CLI's)
from ..features._default import MIXED_RIG_FEATURE_SET as CROSS_FEATURE_SET

MAP_FEATURE_SET = "3-LOG-est-nqua-norm"
_SAFE_NAME = re.compile(r"[^A-Za-z0-9._-]+")


class UploadError(FMDistanceError):
    """An uploaded file that cannot be searched with (its message names the file as uploaded)."""


def _entry_up(row: pd.Series) -> str:
    up = row.get("up_axis")
    return up if isinstance(up, str) and up in ("x", "y", "z") else "y"


def _entry_skip(row: pd.Series) -> int:
    """The leading frames the entry's profile left out (as given, or the bind pose found)."""
    for key in ("skipped_frames", "skip_frames"):
        v = row.get(key)
        if v is not None and pd.notna(v):
            return int(v)
    return 0


def _require_ok(row: pd.Series) -> None:
    if row.get("status") != "ok":
        raise FMDistanceError(f"{row.get('name')} could not be indexed: {row.get('error')}")


def _motion(state, snap: Snapshot, take_id: str, row: pd.Series) -> Motion:
    return state.motions.get((snap.stamp, take_id), lambda: read_entry(row))


def take_poses(state, snap: Snapshot, take_id: str) -> CachedJSON:
    """Joint positions of every frame of an entry's file, as JSON (cached per entry)."""
    row = snap.row(take_id)

    def make():
        m = _motion(state, snap, take_id, row)
        return CachedJSON(_motion_poses(m, _entry_up(row), _entry_skip(row)))

    return state.poses.get((snap.stamp, take_id), make)


# ------------------------------------------------------------------------------------------------ energy
def _energy_of(profile, *, variant: str, threshold: float, n_channels: int) -> dict[str, Any]:
    from ..analysis import energy_curves, energy_spikes, top_channels  # lazy: 25 more modules at import

    curves = energy_curves(profile, variant)
    spikes = energy_spikes(profile, threshold, variant=variant)
    top = top_channels(curves, n_channels)
    return {
        "variant": variant,
        "fps": float(profile.fps),
        "frames": curves.index.to_numpy().tolist(),
        "total": curves.sum(axis=1).to_numpy(dtype=np.float32).tolist(),
        "channels": [{"name": c, "values": curves[c].to_numpy(dtype=np.float32).tolist()} for c in top],
        "spikes": [{k: _clean(v) for k, v in r.items()} for r in spikes.to_dict("records")],
        "threshold": float(threshold),
        "skipped_frames": int(profile.skipped_frames),
        "unit": "(deg/s)^2",
    }


def take_energy(state, snap: Snapshot, take_id: str, *, variant: str, threshold: float) -> CachedJSON:
    """Energy against time (Figure 8) of an entry, its top channels and its spikes (cached)."""
    from ..profile import profile  # lazy: 25 more modules at import

    row = snap.row(take_id)
    _require_ok(row)

    def make():
        m = _motion(state, snap, take_id, row)
        # Figure 8 as the energy command makes it: per-frame energies of the paper's 5-frame filter
        p = profile(m, skip_frames=_entry_skip(row), curves=True, up_axis=_entry_up(row), time_base="paper")
        return CachedJSON(_energy_of(p, variant=variant, threshold=threshold, n_channels=6))

    return state.energy.get((snap.stamp, take_id, variant, float(threshold)), make)


# ------------------------------------------------------------------------------------------------ takes
def take_detail(snap: Snapshot, take_id: str) -> dict[str, Any]:
    """An entry's row, its skeleton and its most energetic channels."""
    row = snap.row(take_id)
    out = snap.record(snap.row_of[take_id])
    out["skeleton_info"] = None
    out["top_channels"] = []
    k = snap.row_of[take_id]
    skel = snap.library.skeleton_of(k)
    if skel is not None:
        out["skeleton_info"] = {
            "signature": skel.signature,
            "n_joints": len(skel.joints),
            "n_channels": len(skel.channels),
            "angle_unit": skel.angle_unit,
            "length_unit": skel.length_unit,
        }
    if row.get("status") == "ok":
        p = snap.library.profile(k)
        e = p.as_series("euler").sort_values(ascending=False, kind="stable").head(8)
        out["top_channels"] = [{"channel": str(c), "energy": float(v)} for c, v in e.items()]
    return out


# ------------------------------------------------------------------------------------------------ search
def _hits(search, res: pd.DataFrame, snap: Snapshot) -> list[dict[str, Any]]:
    meta = search.table_.meta
    hits = []
    for r in res.itertuples(index=False):
        i = int(r.index)
        tid = str(meta["id"].iloc[i])
        row = snap.entries.iloc[snap.row_of[tid]]
        rec = snap.records[snap.row_of[tid]]
        hits.append(
            {
                "rank": int(r.rank),
                "id": tid,
                "name": _clean(row["name"]),
                "label": _clean(row["label"]),
                "distance": float(r.distance),
                "format": _clean(row["format"]),
                "duration": rec.get("duration"),  # the file's, as the Take page shows it
                "fps": _clean(row["fps"]),
                # whole-take search; a window search (issue 11) fills these with the matching window
                "start_s": None,
                "end_s": None,
                "start_frame": None,
                "end_frame": None,
            }
        )
    return hits


def _run_search(
    snap: Snapshot, query, *, k: int, feature_set: str, pca: int | None, fallback: bool = False
) -> tuple[list, str | None, str]:
    """Hits, a note, and the feature set used. With ``fallback``, a per-channel set that no entry of the
    query's skeleton can answer gives way to the cross-skeleton default (and the note says so)."""
    from ..features import parse_feature_set  # lazy: 25 more modules at import
    from ..search import restrict_for_query  # lazy: 25 more modules at import

    def run(fs: str):
        table, mapped, note = restrict_for_query(snap.table, fs, query)
        if not isinstance(query, int) and isinstance(mapped, int | np.integer):
            # a file of a rig no entry has, under a cross-rig set: the search compares it on the joints both have
            search = snap.search(fs, pca, None)
            return _hits(search, search.query(query, k=k), snap), note
        signature = None if table is snap.table else str(table.meta["skeleton"].iloc[0])
        search = snap.search(fs, pca, signature)
        return _hits(search, search.query(mapped, k=k), snap), note

    try:
        hits, note = run(feature_set)
    except FMDistanceError:
        cross = parse_feature_set(feature_set).cross_skeleton
        if isinstance(query, int) and cross and not fallback:
            # an entry of a rig that is not humanoid, under a set asked for: body-part sets compare humans only
            row = snap.entries.iloc[snap.row_of[str(snap.table.meta["id"].iloc[query])]]
            raise FMDistanceError(
                f"{row['name']} is {_rig_text(row)}: {feature_set} compares humans only; choose a per-channel set "
                "(59, 61, 62) to compare it with takes of its own rig"
            ) from None
        if fallback and cross:
            # the default for several rigs compares humans: a take of another body is compared with its own rig
            hits, note = run(DEFAULT_FEATURE_SET)
            if isinstance(query, int):
                row = snap.entries.iloc[snap.row_of[str(snap.table.meta["id"].iloc[query])]]
                what = f"{row['name']} is {_rig_text(row)}"
            else:
                what = "this take's rig is not humanoid"
            note = (
                f"{what}, and {feature_set} compares humans: searched with {DEFAULT_FEATURE_SET} among the takes "
                "of its own rig" + (f" ({note})" if note else "")
            )
            return hits, note, DEFAULT_FEATURE_SET
        if not fallback or isinstance(query, int) or cross:
            raise
        hits, note = run(CROSS_FEATURE_SET)
        note = (
            f"{feature_set} compares channels and no library entry has this file's skeleton "
            f"({query.skeleton.signature}): searched with {CROSS_FEATURE_SET}, which compares body parts "
            "across skeletons"
        )
        feature_set = CROSS_FEATURE_SET
    return hits, note, feature_set


def _rig_text(row: pd.Series) -> str:
    """'not humanoid (only 3 of the 11 core joints map)' from an entry's ``rig`` column, short."""
    rig = row.get("rig")
    if not isinstance(rig, str) or not rig:
        return "not humanoid"
    head, _, why = rig.partition(": ")
    why = why.split(" (by ")[0].split(";")[0]
    return f"{head} ({why})" if why else head


def neighbours(
    snap: Snapshot, take_id: str, *, k: int, feature_set: str, pca: int | None, fallback: bool = False
) -> dict[str, Any]:
    """The k nearest other entries of an entry. With ``fallback`` (no set asked for), an entry that the
    cross-skeleton default cannot compare (a rig that is not humanoid) is compared with takes of its own
    rig under the per-channel default, and the note says so."""
    row = snap.row(take_id)
    _require_ok(row)
    hits, note, feature_set = _run_search(
        snap, snap.table_row_of[take_id], k=k, feature_set=feature_set, pca=pca, fallback=fallback
    )
    return {
        "query": {"kind": "entry", "id": take_id, "name": _clean(row["name"]), "label": _clean(row["label"])},
        "feature_set": feature_set,
        "pca": pca,
        "k": k,
        "note": note,
        "mode": "take",
        "hits": hits,
    }


def _safe_filename(name: str | None, default: str) -> str:
    base = os.path.basename((name or "").replace("\\", "/")).strip() or default
    base = _SAFE_NAME.sub("_", base).lstrip(".") or default
    return base[:120]


def _default_limits():
    from ._uploads import UploadLimits  # lazy: loads multiprocessing

    return UploadLimits()


def search_upload(
    state,
    snap: Snapshot,
    files: list[tuple[str | None, bytes]],
    *,
    k: int,
    feature_set: str,
    pca: int | None,
    fps: float | None,
    fallback: bool = False,
) -> dict[str, Any]:
    """Neighbours of an uploaded BVH or AMC file (with its ASF, if given), read with the usual readers.

    The files are written to a private temporary folder for the readers and removed at once; nothing
    goes into the library. The query's poses are kept in memory for a while so the page can play it.
    Reading is bounded (:mod:`fmdistance.web._uploads`: limits, a worker process, a few at a time).
    """
    motions = [(n, b) for n, b in files if not (n or "").lower().endswith(".asf")]
    asfs = [(n, b) for n, b in files if (n or "").lower().endswith(".asf")]
    if len(motions) != 1:
        n = len(motions)
        raise UploadError(f"upload one .bvh or .amc file (and, for an AMC, its .asf); got {n} motion file(s)")
    if len(asfs) > 1:
        raise UploadError("upload at most one .asf skeleton with the AMC")
    shown, data = motions[0]
    shown = shown or "upload"
    name = _safe_filename(shown, "upload.bvh")
    suffix = Path(name).suffix.lower()
    if _formats.by_extension(suffix) is None:  # the format registry: by content when the name does not say
        fmt = _formats.sniff(data[:1024])
        if fmt is None:
            raise UploadError(
                f"{shown}: not a BVH or AMC file, nor another motion file fmdistance reads "
                f"(expected {', '.join(_formats.extensions())})"
            )
        suffix = fmt.extensions[0]
        name = Path(name).stem + suffix
    from ._uploads import UploadReader, check_declared  # lazy: loads multiprocessing

    reader = getattr(state, "upload_reader", None) or UploadReader(_default_limits())
    if suffix == ".bvh":
        check_declared(data, shown, reader.limits)  # refused before it is read
    tmp = Path(tempfile.mkdtemp(prefix="fmdistance-upload-"))
    try:
        path = tmp / name
        path.write_bytes(data)
        asf_path = None
        if asfs:
            asf_path = tmp / _safe_filename(asfs[0][0], "skeleton.asf")
            asf_path.write_bytes(asfs[0][1])
        try:
            got = reader.read(path, asf_path, fps, shown)
        except FMDistanceError as e:
            msg = str(e)
            if asfs:
                msg = msg.replace(asf_path.name, asfs[0][0] or asf_path.name)
            raise type(e)(msg) from None
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    p, notes = got["profile"], got["notes"]
    uid = secrets.token_hex(8)
    state.uploads.put(uid, {"poses": CachedJSON(got["poses"]), "name": shown})
    hits, note, feature_set = _run_search(snap, p, k=k, feature_set=feature_set, pca=pca, fallback=fallback)
    return {
        "query": {
            "kind": "upload",
            "id": uid,
            "name": shown,
            "label": None,
            "format": p.format,
            **got["facts"],
            "skeleton": p.skeleton.signature,
            "warnings": list(dict.fromkeys(notes)),
        },
        "feature_set": feature_set,
        "pca": pca,
        "k": k,
        "note": note,
        "mode": "take",
        "hits": hits,
    }


# ------------------------------------------------------------------------------------------------ map, outliers
def _restricted(snap: Snapshot, skeleton: str | None):
    from ..search import select_skeleton  # lazy: 25 more modules at import

    return snap.table if not skeleton else select_skeleton(snap.table, skeleton)


def _scored(snap: Snapshot, table, feature_set: str, k: int):
    """Outlier scores of the entries of ``table`` the set compares, as the CLI's ``outliers`` gives them:
    (rows most unusual first, each with its entry id and source path; the notes on what was left out)."""
    from ..analysis import outlier_scores  # lazy: 25 more modules at import
    from ..features import select_entries  # lazy: 25 more modules at import

    compared = len(select_entries(table, feature_set)[0])
    kk = max(min(int(k), compared - 1), 1)
    scores = outlier_scores(table, feature_set=feature_set, k=kk)
    # each score row names the table row it scores: the set may leave entries out (rigs that are not humanoid)
    scores.insert(0, "id", table.meta["id"].to_numpy()[scores["entry"].to_numpy(dtype=int)])
    scores = scores.sort_values("rank", kind="stable").drop(columns=["entry"])
    rows = [{c: _clean(v) for c, v in r.items()} for r in scores.to_dict("records")]
    return rows, list(scores.attrs.get("notes", []))


def outlier_rows(
    snap: Snapshot, *, feature_set: str | None, k: int, skeleton: str | None = None, notes: list | None = None
) -> list[dict[str, Any]]:
    """The outlier scores (:func:`fmdistance.analysis.outlier_scores`) of every entry the feature set
    compares (default: the CLI's, :func:`~fmdistance.features.default_feature_set`), most unusual first.
    ``notes``, a list, receives what was left out (takes whose rig is not humanoid, with how many)."""
    table = _restricted(snap, skeleton)
    feature_set = feature_set or default_feature_set(table)
    rows, said = snap.analyses.get(("outliers", feature_set, int(k), skeleton),
                                   lambda: _scored(snap, table, feature_set, k))  # fmt: skip
    if notes is not None:
        notes.extend(said)
    return rows


def map_points(
    snap: Snapshot, *, feature_set: str, pca: bool | None, n_outliers: int, skeleton: str | None = None,
    copies: bool = False,
) -> dict[str, Any]:
    """Three coordinates per entry (:func:`fmdistance.analysis.map_data`), with the outliers marked."""
    from ..analysis import map_data  # lazy: 25 more modules at import
    from ..features import parse_feature_set  # lazy: 25 more modules at import

    spec = parse_feature_set(feature_set)
    use_pca = spec.size != 3 if pca is None else bool(pca)

    def make():
        table = _restricted(snap, skeleton)
        try:
            df = map_data(table, feature_set, pca=use_pca)
        except ValueError as e:
            raise FMDistanceError(str(e)) from None
        # outliers as the Outliers page ranks them by default
        out_fs = default_feature_set(table)
        marked: set[str] = set()
        notes = list(dict.fromkeys(df.attrs.get("notes", [])))
        if n_outliers > 0 and len(table) > 2:
            said: list[str] = []
            try:
                out = outlier_rows(snap, feature_set=out_fs, k=5, skeleton=skeleton, notes=said)
            except FMDistanceError as e:  # e.g. too few takes the outlier set compares: the map still draws
                out, said = [], [f"outliers not marked: {e}"]
            marked = {r["id"] for r in out[: int(n_outliers)]}
            notes += said
        # the takes left out, once (both sets leave out the same rigs); the joint-by-joint detail is the CLI's
        kept: dict[str, str] = {}
        for n in notes:
            if "leaves out" in n or "not marked" in n:
                kept.setdefault(n.split(" ", 1)[-1], n)  # the same words after the set's name: said once
        notes = list(kept.values())
        axes = [str(c) for c in df.columns[2:5]]
        ids = table.meta["id"].to_numpy()[df["entry"].to_numpy(dtype=int)]  # the rows the map set compares
        pts = df[axes].to_numpy(dtype=float)
        return {
            "feature_set": feature_set,
            "pca": use_pca,
            "axes": axes,
            "outlier_feature_set": out_fs,
            "notes": notes,
            "points": [
                {"id": str(i), "name": str(n), "x": float(p[0]), "y": float(p[1]), "z": float(p[2]),
                 "outlier": str(i) in marked, "copy_group": group.get(str(i))}
                for i, n, p in zip(ids, df["name"], pts, strict=True)
            ],  # fmt: skip
        }

    group = duplicate_groups(snap)["members"] if copies else {}
    return snap.analyses.get(("map", feature_set, use_pca, int(n_outliers), skeleton, bool(copies)), make)


def duplicate_groups(snap: Snapshot) -> dict[str, Any]:
    """The copies of the library (:func:`fmdistance.duplicates.find_duplicates`, with its default
    thresholds), each pair with the ids of its two takes; made once per library version."""

    def make():
        rep = find_duplicates(snap.library)
        ids = {p: i for p, i in zip(snap.table.meta["path"], snap.table.meta["id"], strict=True)}
        pairs = [
            {"group": int(r["group"]), "kind": str(r["kind"]), "a": ids.get(r["path_a"]), "b": ids.get(r["path_b"]),
             "name_a": _clean(r["name_a"]), "name_b": _clean(r["name_b"]), "path_a": _clean(r["path_a"]),
             "path_b": _clean(r["path_b"]), "frame_error": _clean(float(r["frame_error"])),
             "offset_s": _clean(float(r["offset_s"])), "mirrored": bool(r["mirrored"]), "evidence": str(r["evidence"])}
            for r in rep.pairs.to_dict("records")
        ]  # fmt: skip
        members: dict[str, int] = {}
        for g, path in zip(rep.groups["group"], rep.groups["path"], strict=True):
            if path in ids:
                members[ids[path]] = int(g)
        th = {k: (_clean(v) if not isinstance(v, str) else v) for k, v in rep.thresholds.items()}
        return {"thresholds": th, "summary": rep.summary(), "notes": list(rep.notes), "pairs": pairs,
                "groups": int(rep.groups["group"].nunique()) if len(rep.groups) else 0, "members": members}  # fmt: skip

    return snap.analyses.get(("duplicates",), make)
