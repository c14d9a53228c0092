"""The on-disk form of a library: one Parquet file, one row per motion file.

Row columns are listed in :data:`COLUMNS`. The energy arrays are
``list<float64>`` columns (null for a file that failed). The Parquet schema
metadata holds, under the key ``fmdistance``, a JSON object with the format
name and version, the fmdistance version that wrote it, the settings of the
run, and the skeletons: ``skeleton_key`` -> joints, channels and units. A
``skeleton_key`` is a hash of the whole skeleton (offsets and units included),
so that every row's skeleton is kept exactly; ``skeleton`` is the
:attr:`Skeleton.signature` that says which rows can be compared channel by
channel.

Files are written atomically: a temporary file in the same folder, flushed and
fsynced, then renamed over the target (and the folder fsynced), so a reader
sees the old library or the new one, never a part.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from ..errors import FMDistanceError
from ..io.writers import atomic_write
from ..motion import Channel, Joint, Skeleton

__all__ = ["FORMAT_NAME", "FORMAT_VERSION", "COLUMNS", "ARRAY_COLUMNS", "write_library_file", "read_library_file"]

FORMAT_NAME = "fmdistance-library"
#: Bumped when the layout changes in a way older readers cannot follow.
FORMAT_VERSION = 1
META_KEY = b"fmdistance"

_S, _I, _F = pa.string(), pa.int64(), pa.float64()
_FL = pa.list_(pa.float64())

#: Column name -> Arrow type, in stored order.
COLUMNS: dict[str, pa.DataType] = {
    "path": _S,  # relative (POSIX) to the library's folder when under it, else absolute
    "name": _S,
    "root": _S,  # stored like path
    "format": _S,
    "status": _S,  # "ok" or "failed"
    "error": _S,
    "error_kind": _S,  # the exception's class name
    "label": _S,
    "skeleton": _S,  # Skeleton.signature
    "skeleton_key": _S,  # key of the full skeleton in the metadata
    "n_channels": _I,
    "fps": _F,
    "fps_source": _S,
    "n_frames": _I,
    "duration": _F,
    "size": _I,
    "mtime_ns": _I,
    "sha256": _S,
    "asf": _S,  # AMC only: the skeleton file used (stored like path), null for the standard layout
    "asf_size": _I,
    "asf_mtime_ns": _I,
    "asf_sha256": _S,
    "up_axis": _S,
    "skip_frames": _I,
    "warnings": pa.list_(pa.string()),
    "humanoid": pa.bool_(),  # whether the rig is a human body (fmdistance.rig.map_rig), with --body-map
    "rig": _S,  # why, in words
    "glitch_frames": _I,  # fmdistance.glitch: frames whose pose jumps away and back (null: not known)
    "glitch_events": _I,
    "glitch_score": _F,
    "euler": _FL,
    "quaternion": _FL,
    "mean_pose": _FL,
}
ARRAY_COLUMNS = ("euler", "quaternion", "mean_pose")
#: Columns added since format version 1 first appeared: a file without them reads with nulls.
OPTIONAL_COLUMNS = ("humanoid", "rig", "glitch_frames", "glitch_events", "glitch_score")
PATH_COLUMNS = ("path", "root", "asf")
SCHEMA = pa.schema([pa.field(k, v) for k, v in COLUMNS.items()])


# ---------------------------------------------------------------- skeletons


def skeleton_to_dict(s: Skeleton) -> dict[str, Any]:
    """A JSON-ready dict of every field of a skeleton."""
    return {
        "signature": s.signature,
        "joints": [
            {
                "name": j.name,
                "parent": j.parent,
                "offset": [float(v) for v in j.offset],
                "columns": [int(c) for c in j.columns],
                "rotation_order": j.rotation_order,
                "end_sites": [[float(v) for v in e] for e in j.end_sites],
                "axis": None if j.axis is None else [[float(v) for v in j.axis[0]], j.axis[1]],
            }
            for j in s.joints
        ],
        "channels": [{"joint": c.joint, "kind": c.kind, "axis": c.axis} for c in s.channels],
        "angle_unit": s.angle_unit,
        "length_unit": s.length_unit,
        "length_scale": float(s.length_scale),
        "root": int(s.root),
    }


def skeleton_from_dict(d: dict[str, Any]) -> Skeleton:
    """The inverse of :func:`skeleton_to_dict` (checks the signature)."""
    joints = tuple(
        Joint(
            name=j["name"],
            parent=j["parent"],
            offset=tuple(float(v) for v in j["offset"]),
            columns=tuple(int(c) for c in j["columns"]),
            rotation_order=j["rotation_order"],
            end_sites=tuple(tuple(float(v) for v in e) for e in j.get("end_sites", ())),
            axis=None if j.get("axis") is None else (tuple(float(v) for v in j["axis"][0]), j["axis"][1]),
        )
        for j in d["joints"]
    )
    channels = tuple(Channel(c["joint"], c["kind"], c["axis"]) for c in d["channels"])
    s = Skeleton(joints, channels, d["angle_unit"], d["length_unit"], float(d["length_scale"]), int(d["root"]))
    if "signature" in d and s.signature != d["signature"]:
        raise ValueError(f"skeleton signature {d['signature']} does not match its joints ({s.signature})")
    return s


def skeleton_key(d: dict[str, Any]) -> str:
    """A short hash of a skeleton dict: equal for identical skeletons."""
    text = json.dumps(d, sort_keys=True, separators=(",", ":"))
    return hashlib.sha1(text.encode()).hexdigest()[:16]


# ---------------------------------------------------------------- paths


def store_path(p: str | None, base: Path) -> str | None:
    """``p`` (absolute) relative to ``base`` as POSIX text when under it, else absolute."""
    if p is None:
        return None
    try:
        return Path(p).relative_to(base).as_posix()
    except ValueError:
        return str(p)


def load_path(p: str | None, base: Path) -> str | None:
    if p is None:
        return None
    q = Path(p)
    return str(q) if q.is_absolute() else os.path.normpath(base / q)


def absolute(p: str | os.PathLike) -> str:
    """An absolute, normalised path without resolving symbolic links."""
    return os.path.abspath(os.fspath(p))


# ---------------------------------------------------------------- write / read


def _fsync_dir(folder: Path) -> None:
    with contextlib.suppress(OSError):  # not possible everywhere (Windows); the rename is atomic regardless
        fd = os.open(folder, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


def _array_column(values: list[np.ndarray | None]) -> pa.Array:
    sizes = np.array([0 if v is None else len(v) for v in values], dtype=np.int64)
    offsets = np.zeros(len(values) + 1, dtype=np.int32 if sizes.sum() < 2**31 else np.int64)
    np.cumsum(sizes, out=offsets[1:])
    flat = np.concatenate([np.asarray(v, dtype=np.float64) for v in values if v is not None] or [np.zeros(0)])
    mask = pa.array([v is None for v in values], type=pa.bool_())
    return pa.ListArray.from_arrays(pa.array(offsets), pa.array(flat, type=pa.float64()), mask=mask)


def build_table(rows: list[dict[str, Any]], base: Path, meta: dict[str, Any]) -> pa.Table:
    """The Arrow table of ``rows`` (absolute paths; arrays as ndarrays or None)."""
    cols = {}
    for name, typ in COLUMNS.items():
        if name in ARRAY_COLUMNS:
            cols[name] = _array_column([r.get(name) for r in rows])
            continue
        values = [r.get(name) for r in rows]
        if name in PATH_COLUMNS:
            values = [store_path(v, base) for v in values]
        if name == "warnings":
            values = [list(v) if v is not None else [] for v in values]
        cols[name] = pa.array(values, type=typ)
    table = pa.table(cols, schema=SCHEMA)
    return table.replace_schema_metadata({META_KEY: json.dumps(meta, sort_keys=True).encode()})


def write_library_file(path: str | os.PathLike, table: pa.Table) -> Path:
    """Writes ``table`` to ``path`` atomically (temp file beside it, fsync, rename, fsync folder)."""
    target = Path(path)
    with atomic_write(target, "wb") as f:
        pq.write_table(table, f, compression="zstd")
    _fsync_dir(target.parent)
    return target


def read_library_file(path: str | os.PathLike) -> tuple[pa.Table, dict[str, Any]]:
    """The table and metadata of a library file; :class:`FMDistanceError` when it is not one."""
    p = Path(path)
    if not p.exists():
        raise FMDistanceError(f"no library at {p}")
    if p.is_dir():
        raise FMDistanceError(f"{p} is a folder, not a library file")
    try:
        table = pq.read_table(p)
    except (pa.ArrowException, OSError) as e:
        raise FMDistanceError(f"{p} is not a readable fmdistance library (not Parquet, or damaged): {e}") from None
    raw = (table.schema.metadata or {}).get(META_KEY)
    if raw is None:
        raise FMDistanceError(f"{p} is a Parquet file but not an fmdistance library (no fmdistance metadata)")
    try:
        meta = json.loads(raw)
    except ValueError as e:
        raise FMDistanceError(f"{p}: the library metadata is damaged ({e})") from None
    if not isinstance(meta, dict) or meta.get("format") != FORMAT_NAME:
        raise FMDistanceError(f"{p} is a Parquet file but not an fmdistance library (format {meta.get('format')!r})")
    version = meta.get("version")
    if not isinstance(version, int) or version > FORMAT_VERSION:
        raise FMDistanceError(
            f"{p} is a library of format version {version!r}; this fmdistance reads versions up to {FORMAT_VERSION}"
        )
    for c in OPTIONAL_COLUMNS:
        if c not in table.column_names:
            table = table.append_column(pa.field(c, COLUMNS[c]), pa.nulls(len(table), type=COLUMNS[c]))
    missing = [c for c in COLUMNS if c not in table.column_names]
    if missing:
        raise FMDistanceError(f"{p}: the library lacks the column(s) {', '.join(missing)}")
    for c in OPTIONAL_COLUMNS:
        if c not in table.column_names:
            table = table.append_column(pa.field(c, COLUMNS[c]), pa.nulls(len(table), COLUMNS[c]))
    return table, meta


def array_column(table: pa.Table, name: str) -> list[np.ndarray | None]:
    """A ``list<float64>`` column as one ndarray (or None for a null) per row."""
    col = table.column(name).combine_chunks()
    if isinstance(col, pa.ChunkedArray):  # no rows at all
        col = pa.array([], type=_FL)
    offsets = col.offsets.to_numpy()
    values = col.values.to_numpy(zero_copy_only=False)
    nulls = col.is_null().to_numpy(zero_copy_only=False)
    out: list[np.ndarray | None] = []
    for i in range(len(col)):
        if nulls[i]:
            out.append(None)
        else:
            out.append(np.array(values[offsets[i] : offsets[i + 1]], dtype=np.float64))
    return out
