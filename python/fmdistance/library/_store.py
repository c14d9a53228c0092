"""The on-disk form of a library: one Parquet file, one row per motion file.

Row columns are listed in :data:`COLUMNS`. The energy arrays are
``list<float64>`` columns (null for a file that failed). The Parquet schema
metadata holds, under the key ``fmdistance``, a small JSON object: the format
name and version, the fmdistance version that wrote it and the settings of the
run.

Skeletons (format version 2) are a table of their own inside the file: the
column :data:`SKELETON_COLUMN` holds the JSON of each distinct skeleton once,
on the first row that uses it (null on the others), so the file's metadata
stays small however many skeletons or joints a library has (Parquet readers
refuse footers over about 100 MB). A ``skeleton_key`` is a hash of the whole
skeleton (offsets and units included), so that every row's skeleton is kept
exactly; ``skeleton`` is the :attr:`Skeleton.signature` that says which rows
can be compared channel by channel. Version 1 files (skeletons in the
metadata) are read as before and written as version 2.

A column this version knows but a file lacks (a column added since the file
was written) reads as nulls; only :data:`REQUIRED_COLUMNS` must be present.

Files are written atomically (:func:`fmdistance.io.writers.atomic_write`): a
temporary file in the same folder, flushed and fsynced, read back and checked,
then renamed over the target (and the folder fsynced), so a reader sees the old
library or the new one, never a part, and never a file it cannot open.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import uuid
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from ..errors import FMDistanceError
from ..io.writers import atomic_write
from ..motion import Channel, Joint, Skeleton

__all__ = [
    "FORMAT_NAME",
    "FORMAT_VERSION",
    "COLUMNS",
    "ARRAY_COLUMNS",
    "REQUIRED_COLUMNS",
    "SKELETON_COLUMN",
    "write_library_file",
    "read_library_file",
]

FORMAT_NAME = "fmdistance-library"
#: Bumped when the layout changes in a way older readers cannot follow (2: skeletons in a column).
FORMAT_VERSION = 2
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
    "inode": _I,  # the file's inode when indexed (a stat-only rerun check; null: not known)
    "sha256": _S,
    "asf": _S,  # AMC only: the skeleton file used (stored like path), null for the standard layout
    "asf_size": _I,
    "asf_mtime_ns": _I,
    "asf_sha256": _S,
    "up_axis": _S,
    "skip_frames": _I,  # the option: null = leading bind-pose frames found on each take
    "skipped_frames": _I,  # frames the profile left out (the option, or the bind pose found)
    "bind_pose_frames": _I,
    "body_root": _S,  # the joint whose world position gives the root energies (fmdistance.rig.root_chain)
    "root_energy_x": _F,
    "root_energy_y": _F,
    "root_energy_z": _F,
    "mean_rotation": _FL,  # each rotating joint's mean rotation matrix, row-major (ROT-POS sets)
    "heading": _FL,  # the root's motion in the heading frame: HeadingStats.as_array(), 20 (plus sets); null: no sides
    "metadata": _S,  # JSON object: the label CSV's other columns (style, subject, ...), or null
    "warnings": pa.list_(pa.string()),
    "humanoid": pa.bool_(),  # whether the rig is a human body (fmdistance.rig.map_rig), with --body-map
    "rig": _S,  # why, in words
    "glitch_frames": _I,  # fmdistance.glitch: frames whose pose jumps away and back (null: not known)
    "glitch_events": _I,
    "glitch_score": _F,
    "time_base": _S,  # fmdistance.profile's filter: "seconds" or "paper" (null: made before, the paper's)
    "body_height": _F,  # file units per body height, the unit of every length (null: lengths in file units)
    "euler": _FL,
    "quaternion": _FL,
    "mean_pose": _FL,
}
ARRAY_COLUMNS = ("euler", "quaternion", "mean_pose")
#: Columns added since format version 1 first appeared: a file without them reads with nulls.
OPTIONAL_COLUMNS = (
    "humanoid", "rig", "glitch_frames", "glitch_events", "glitch_score", "skipped_frames", "bind_pose_frames",
    "body_root", "root_energy_x", "root_energy_y", "root_energy_z", "mean_rotation", "heading", "metadata",
    "time_base", "body_height", "inode",
)  # fmt: skip
PATH_COLUMNS = ("path", "root", "asf")
#: Columns a file must have to be read (the rest read as nulls when absent).
REQUIRED_COLUMNS = ("path", "status", "skeleton_key", *ARRAY_COLUMNS)
#: The stored column of skeleton JSON (not a row column: :class:`Library` rows do not carry it).
SKELETON_COLUMN = "skeleton_def"
SCHEMA = pa.schema([pa.field(k, v) for k, v in COLUMNS.items()] + [pa.field(SKELETON_COLUMN, _S)])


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
    p, b = str(p), str(base)
    if os.sep == "/" and p.startswith("/") and os.path.normpath(p) == p and os.path.normpath(b) == b:
        # the common case (normalised absolute paths), without a Path per row
        top = b.rstrip("/") + "/"
        return "." if p == b else p[len(top) :] if p.startswith(top) else p
    try:
        return Path(p).relative_to(base).as_posix()
    except ValueError:
        return p


def store_paths(values: list[str | None], base: Path) -> list[str | None]:
    """:func:`store_path` of each of ``values``, the base worked out once (normalised absolute POSIX
    paths, told apart by string tests: no call per path); other paths go through :func:`store_path`."""
    b = str(base)
    if os.sep != "/" or not _plain(b):
        return [store_path(v, base) for v in values]
    top = b.rstrip("/") + "/"
    n = len(top)
    out: list[str | None] = []
    for p in values:
        if p.__class__ is str and p[:1] == "/" and "//" not in p and "/./" not in p and "/../" not in p \
                and p[-2:] != "/." and p[-3:] != "/.." and p[-1:] != "/":  # fmt: skip
            out.append("." if p == b else p[n:] if p[:n] == top else p)
        else:
            out.append(store_path(p, base))
    return out


def _plain(p: str) -> bool:
    """Whether ``p`` is an absolute POSIX path that ``os.path.normpath`` leaves as it is (no empty,
    ``.`` or ``..`` part, no trailing ``/``)."""
    return (p[:1] == "/" and "//" not in p and "/./" not in p and "/../" not in p and p[-2:] != "/."
            and p[-3:] != "/.." and (p[-1:] != "/" or p == "/"))  # fmt: skip


def load_path(p: str | None, base: Path) -> str | None:
    if p is None:
        return None
    if os.sep == "/":  # string work: no Path per row
        return p if p.startswith("/") else os.path.normpath(f"{base}/{p}")
    q = Path(p)
    return str(q) if q.is_absolute() else os.path.normpath(base / q)


def absolute(p: str | os.PathLike) -> str:
    """An absolute, normalised path without resolving symbolic links."""
    return os.path.abspath(os.fspath(p))


# ---------------------------------------------------------------- write / read


def _array_column(values: list[np.ndarray | None]) -> pa.Array:
    sizes = np.array([0 if v is None else len(v) for v in values], dtype=np.int64)
    offsets = np.zeros(len(values) + 1, dtype=np.int32 if sizes.sum() < 2**31 else np.int64)
    np.cumsum(sizes, out=offsets[1:])
    flat = np.concatenate([np.asarray(v, dtype=np.float64) for v in values if v is not None] or [np.zeros(0)])
    mask = pa.array([v is None for v in values], type=pa.bool_())
    return pa.ListArray.from_arrays(pa.array(offsets), pa.array(flat, type=pa.float64()), mask=mask)


def build_table(
    rows: list[dict[str, Any]], base: Path, meta: dict[str, Any], skeletons: dict[str, dict[str, Any]]
) -> pa.Table:
    """The Arrow table of ``rows`` (absolute paths; arrays as ndarrays or None).

    ``skeletons`` maps each ``skeleton_key`` to its :func:`skeleton_to_dict`;
    its JSON is stored on the first row with that key.
    """
    cols = {}
    for name, typ in COLUMNS.items():
        values = [r[name] if name in r else None for r in rows]  # r.get(name), without a call per row
        if name in ARRAY_COLUMNS:
            cols[name] = _array_column(values)
            continue
        if name in PATH_COLUMNS:
            values = store_paths(values, base)
        if name == "warnings":
            values = [list(v) if v is not None else [] for v in values]
        cols[name] = pa.array(values, type=typ)
    defs: list[str | None] = []
    placed: set[str] = set()
    for key in cols["skeleton_key"].to_pylist():
        if key is not None and key not in placed and key in skeletons:
            placed.add(key)
            defs.append(json.dumps(skeletons[key], sort_keys=True, separators=(",", ":")))
        else:
            defs.append(None)
    cols[SKELETON_COLUMN] = pa.array(defs, type=_S)
    table = pa.table(cols, schema=SCHEMA)
    return table.replace_schema_metadata({META_KEY: json.dumps(meta, sort_keys=True).encode()})


def _check_written(path: Path, table: pa.Table) -> None:
    """Reads a just-written file back as a library (footer, metadata, skeletons, row count)."""
    try:
        back, _meta, skeletons = read_library_file(path, columns=["path", "skeleton_key", SKELETON_COLUMN])
    except FMDistanceError as e:
        raise FMDistanceError(f"the library just written cannot be read back, so it was not kept: {e}") from None
    if back.num_rows != table.num_rows:
        raise FMDistanceError(
            f"the library just written holds {back.num_rows} rows instead of {table.num_rows}, so it was not kept"
        )
    keys = {k for k in table.column("skeleton_key").to_pylist() if k is not None}
    lost = keys - set(skeletons)
    if lost:
        raise FMDistanceError(f"the library just written lacks {len(lost)} skeleton(s), so it was not kept")


def write_library_file(path: str | os.PathLike, table: pa.Table) -> Path:
    """Writes ``table`` to ``path`` atomically (temp file beside it, fsync, read back, rename, fsync folder)."""
    target = Path(path)
    # no min/max statistics of skeleton JSON in the footer: they would grow it with the skeletons
    stats = [c for c in table.column_names if c != SKELETON_COLUMN]
    with atomic_write(target, "wb", verify=lambda tmp: _check_written(tmp, table)) as f:
        pq.write_table(table, f, compression="zstd", write_statistics=stats)
    return target


def _null_column(typ: pa.DataType, n: int) -> pa.Array:
    return pa.nulls(n, type=typ)


def read_library_file(
    path: str | os.PathLike, columns: list[str] | None = None
) -> tuple[pa.Table, dict[str, Any], dict[str, dict[str, Any]]]:
    """The table, metadata and skeleton dicts (key -> :func:`skeleton_to_dict`) of a library file.

    ``columns`` reads only those (and the skeletons). Columns of :data:`COLUMNS`
    the file lacks come back as nulls. Raises :class:`FMDistanceError` when the
    file is not a library this version can read, saying why.
    """
    p = Path(path)
    if not p.exists():
        raise FMDistanceError(f"no library at {p}")
    if is_parts_library(p):
        return read_library_parts(p, columns)
    if p.is_dir():
        raise FMDistanceError(f"{p} is a folder, not a library file (nor a library of parts: no {MANIFEST})")
    try:
        pf = pq.ParquetFile(p)
        names = pf.schema_arrow.names
    except (pa.ArrowException, OSError) as e:
        hint = ""
        if "thrift" in str(e).lower() or "size limit" in str(e).lower():
            hint = (
                " (its metadata is too large to read: a library written by fmdistance before format version 2 "
                "with very many or very large skeletons; rebuild it with rebuild=True)"
            )
        raise FMDistanceError(
            f"{p} is not a readable fmdistance library (not Parquet, or damaged): {e}{hint}"
        ) from None
    raw = (pf.schema_arrow.metadata or {}).get(META_KEY)
    if raw is None:
        raise FMDistanceError(f"{p} is a Parquet file but not an fmdistance library (no fmdistance metadata)")
    try:
        meta = json.loads(raw)
    except ValueError as e:
        raise FMDistanceError(f"{p}: the library metadata is damaged ({e})") from None
    if not isinstance(meta, dict) or meta.get("format") != FORMAT_NAME:
        fmt = meta.get("format") if isinstance(meta, dict) else None
        raise FMDistanceError(f"{p} is a Parquet file but not an fmdistance library (format {fmt!r})")
    version = meta.get("version")
    if not isinstance(version, int) or isinstance(version, bool) or version < 1:
        raise FMDistanceError(f"{p}: the library metadata has no valid format version ({version!r})")
    if version > FORMAT_VERSION:
        raise FMDistanceError(
            f"{p} is a library of format version {version}, written by a newer fmdistance "
            f"({meta.get('fmdistance', '?')}); this fmdistance reads versions up to {FORMAT_VERSION}: upgrade it"
        )
    missing = [c for c in REQUIRED_COLUMNS if c not in names]
    if missing:
        raise FMDistanceError(f"{p}: the library lacks the column(s) {', '.join(missing)}")
    wanted = list(COLUMNS) if columns is None else list(columns)
    want_defs = version >= 2 and SKELETON_COLUMN in names
    read = [c for c in wanted if c in names and c != SKELETON_COLUMN]
    if want_defs:
        read.append(SKELETON_COLUMN)
    try:
        table = pf.read(columns=read)
    except (pa.ArrowException, OSError) as e:
        raise FMDistanceError(f"{p} is damaged: its rows cannot be read ({e})") from None
    skeletons: dict[str, dict[str, Any]] = {}
    try:
        if want_defs:
            keys = table.column("skeleton_key").to_pylist() if "skeleton_key" in table.column_names else []
            defs = table.column(SKELETON_COLUMN).to_pylist()
            for k, d in zip(keys, defs, strict=True):
                if d is not None:
                    skeletons[k] = json.loads(d)
            table = table.drop_columns([SKELETON_COLUMN])
        elif version == 1:
            skeletons = dict(meta.get("skeletons") or {})
    except (ValueError, TypeError) as e:
        raise FMDistanceError(f"{p}: the skeletons stored in the library are damaged ({e})") from None
    for c in wanted:  # columns added after the file was written
        if c not in table.column_names and c in COLUMNS and c != SKELETON_COLUMN:
            table = table.append_column(pa.field(c, COLUMNS[c]), _null_column(COLUMNS[c], table.num_rows))
    if columns is None:
        table = table.select(list(COLUMNS))
    return table, meta, skeletons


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


# ---------------------------------------------------------------- libraries of Parquet parts

#: The file of a parts library that lists its parts; written last, it is the commit point of a write.
MANIFEST = "manifest.json"
#: Entries per part by default (a few hundred MB of Parquet at most for real rigs).
PART_ROWS = 50_000


def is_parts_library(path: str | os.PathLike) -> bool:
    """Whether ``path`` is a folder library: Parquet parts and a :data:`MANIFEST`."""
    p = Path(path)
    return p.is_dir() and (p / MANIFEST).is_file()


def write_library_parts(
    folder: str | os.PathLike,
    rows: list[dict[str, Any]],
    base: Path,
    meta: dict[str, Any],
    skeletons: dict[str, dict[str, Any]],
    part_rows: int = PART_ROWS,
) -> Path:
    """Writes a library as a folder of Parquet parts (each a library file of ``part_rows`` entries
    with the skeletons its rows use, written atomically and read back one by one) and then its
    manifest (atomically: the commit point); parts of the previous write are removed after it.

    A write killed at any point leaves the previous library readable as it was.
    """
    target = Path(folder)
    if target.exists() and not target.is_dir():
        raise FMDistanceError(f"{target} is a file; a library of parts is a folder")
    if target.is_dir() and any(target.iterdir()) and not is_parts_library(target):
        raise FMDistanceError(f"{target} is a folder that is not an fmdistance library: not written into")
    if isinstance(part_rows, bool) or not isinstance(part_rows, int) or part_rows < 1:
        raise FMDistanceError(f"part_rows must be a whole number >= 1, got {part_rows!r}")
    target.mkdir(exist_ok=True)
    old = set(_manifest(target)["parts_files"]) if is_parts_library(target) else set()
    token = uuid.uuid4().hex[:10]
    parts = []
    for i, start in enumerate(range(0, max(len(rows), 1), part_rows)):
        chunk = rows[start : start + part_rows]
        used = {r.get("skeleton_key") for r in chunk}
        table = build_table(chunk, base, meta, {k: v for k, v in skeletons.items() if k in used})
        name = f"part-{token}-{i:05d}.parquet"
        write_library_file(target / name, table)
        parts.append({"file": name, "rows": table.num_rows})
    manifest = {"format": FORMAT_NAME, "version": FORMAT_VERSION, "kind": "parts", "rows": len(rows),
                "part_rows": part_rows, "parts": parts, "fmdistance": meta.get("fmdistance")}  # fmt: skip
    with atomic_write(target / MANIFEST) as f:
        json.dump(manifest, f, indent=1, sort_keys=True)
    keep = {p["file"] for p in parts}
    for name in os.listdir(target):  # the previous write's parts, and those of writes killed before
        if name.startswith("part-") and name.endswith(".parquet") and name not in keep:
            if name in old or not name.startswith(f"part-{token}"):
                with contextlib.suppress(OSError):
                    os.unlink(target / name)
    return target


def parts_of(folder: str | os.PathLike) -> dict[str, Any]:
    """The manifest of a folder library (``parts``, ``rows``, ``part_rows``, ...)."""
    return _manifest(Path(folder))


def _manifest(folder: Path) -> dict[str, Any]:
    path = folder / MANIFEST
    try:
        m = json.loads(path.read_text())
    except (OSError, ValueError) as e:
        raise FMDistanceError(f"{folder}: the manifest of the library cannot be read ({e})") from None
    if not isinstance(m, dict) or m.get("format") != FORMAT_NAME or not isinstance(m.get("parts"), list):
        raise FMDistanceError(f"{folder}: {MANIFEST} is not an fmdistance library manifest")
    if not isinstance(m.get("version"), int) or m["version"] > FORMAT_VERSION:
        raise FMDistanceError(
            f"{folder} is a library of format version {m.get('version')!r}; this fmdistance reads versions up "
            f"to {FORMAT_VERSION}: upgrade it"
        )
    try:
        m["parts_files"] = [str(p["file"]) for p in m["parts"]]
    except (KeyError, TypeError):
        raise FMDistanceError(f"{folder}: {MANIFEST} lists its parts wrongly") from None
    return m


def read_library_parts(
    folder: str | os.PathLike, columns: list[str] | None = None
) -> tuple[pa.Table, dict[str, Any], dict[str, dict[str, Any]]]:
    """:func:`read_library_file` for a folder library: its parts in manifest order, as one table."""
    p = Path(folder)
    m = _manifest(p)
    tables, meta, skeletons = [], None, {}
    for part in m["parts"]:
        t, part_meta, sk = read_library_file(p / part["file"], columns)
        if t.num_rows != part.get("rows"):
            raise FMDistanceError(
                f"{p}: part {part['file']} holds {t.num_rows} rows, the manifest says {part.get('rows')}"
            )
        tables.append(t)
        skeletons.update(sk)
        meta = meta or part_meta
    if not tables:
        raise FMDistanceError(f"{p}: the manifest lists no parts")
    return pa.concat_tables(tables), dict(meta or {}), skeletons
