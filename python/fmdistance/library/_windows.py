"""Window blocks of a take, and their storage beside the library (``LIB.fmd`` -> ``LIB.fmd.windows.parquet``).

A take's *blocks* are the sums of its per-velocity energies (Euler, quaternion and the body root's
world position) over consecutive runs of ``hop_frames`` velocities, the hop being about
``window_hop`` seconds (default :data:`DEFAULT_HOP`). Block ``j`` sums velocities
``start_frame + j * hop_frames`` up to (not including) ``start_frame + (j + 1) * hop_frames``, counted
in frames of the file; velocity ``v`` comes from frames ``v .. v + M`` (``filter_frames``: the
smoothing window of the profile's time base, 5 for the paper's 5-frame filter and one difference).
Bind-pose frames a profile dropped are not in any block; a last partial hop is left out.

The mean energy of any window of whole blocks is then a difference of two prefix sums divided by the
number of velocities, exactly the take profile of those frames (:mod:`fmdistance.subsequence._features`).

Storage: one Parquet row per take that profiled (``path``, ``sha256``, ``hop_frames``, ``start_frame``,
``fps``, ``n_blocks``, ``n_channels`` and float32 lists ``euler``, ``quaternion`` (``n_blocks x K``,
row-major) and ``root`` (``n_blocks x 3``)), written atomically like the library. A take's blocks are
used only while its sha256 and hop match the library's entry, so a library and a windows file
written by different runs never mix.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from ..errors import FMDistanceError
from ..io._rate import fps_from_frame_time
from ..io.bvh import bvh_skeleton
from ..io.writers import atomic_write, remove_stale_temporaries
from ._store import store_paths  # the windows file borrows the library's stored paths

__all__ = [
    "DEFAULT_HOP",
    "DEFAULT_LENGTHS",
    "WindowBlocks",
    "windows_path",
    "profile_hop",
    "window_blocks_of",
    "attach_previous_windows",
    "store_windows",
    "read_windows",
    "BLOCKS_KEY",
]

#: Seconds between window starts (and the block size) unless ``--window-hop`` says otherwise.
DEFAULT_HOP = 0.25
#: A set of window lengths in seconds (``find --windows 1,2,4,8``); by default ``find`` uses the query's own length.
DEFAULT_LENGTHS = (1.0, 2.0, 4.0, 8.0)
#: The key under which a library row carries its take's blocks between profiling and storing.
BLOCKS_KEY = "_window_blocks"
_META_KEY = b"fmdistance-windows"
_FORMAT = "fmdistance-windows"
_VERSION = 1


@dataclass(frozen=True)
class WindowBlocks:
    """The block sums of one take (see the module documentation).

    Attributes
    ----------
    euler, quaternion : ndarray of shape (n_blocks, K), float32
    root : ndarray of shape (n_blocks, 3), float32
    hop_frames : int
        Velocities (frames) per block.
    start_frame : int
        File frame (0-based) of the first velocity of block 0.
    fps : float
    hop_seconds : float
        The hop asked for (``hop_frames / fps`` is the one used).
    """

    euler: np.ndarray
    quaternion: np.ndarray
    root: np.ndarray
    hop_frames: int
    start_frame: int
    fps: float
    hop_seconds: float
    #: The content hash of the file the blocks came from (as read from a windows file).
    sha256: str | None = None
    #: M: velocity ``v`` comes from frames ``v .. v + M`` (:attr:`EnergyProfile.filter_frames`; 5: the paper's).
    filter_frames: int = 5

    @property
    def n_blocks(self) -> int:
        return int(self.euler.shape[0])


def windows_path(library: str | os.PathLike) -> Path:
    """The windows file of a library file: ``LIB.fmd`` -> ``LIB.fmd.windows.parquet``."""
    p = Path(library)
    return p.with_name(p.name + ".windows.parquet")


def check_hop(window_hop: float | None) -> float:
    """``window_hop`` in seconds (0 or None: no windows), checked."""
    if window_hop is None:
        return 0.0
    if isinstance(window_hop, bool) or not isinstance(window_hop, int | float | np.floating | np.integer):
        raise FMDistanceError(f"window_hop must be a number of seconds >= 0 (0: no windows), got {window_hop!r}")
    h = float(window_hop)
    if not np.isfinite(h) or h < 0:
        raise FMDistanceError(f"window_hop must be a number of seconds >= 0 (0: no windows), got {window_hop!r}")
    return h


def check_lengths(lengths) -> list[float] | None:
    """Window lengths in seconds (each > 0, sorted, no repeats); None stays None (the default)."""
    if lengths is None:
        return None
    if isinstance(lengths, str):
        lengths = [t for t in lengths.replace(" ", "").split(",") if t]
    try:
        out = sorted({float(v) for v in lengths})
    except (TypeError, ValueError):
        raise FMDistanceError(f"window lengths must be numbers of seconds, got {lengths!r}") from None
    if not out or any(not np.isfinite(v) or v <= 0 for v in out):
        raise FMDistanceError(f"window lengths must be seconds > 0, got {lengths!r}")
    return out


def profile_hop(window_hop: float, fps: float | None, path=None, format: str | None = None) -> int:
    """The ``window_hop`` (velocities) to profile with: the hop in frames when the rate is known before
    reading (AMC, or a BVH's ``Frame Time``, read from its header), else 1 (every running sum;
    :func:`window_blocks_of` takes every n-th)."""
    if not window_hop:
        return 0
    if fps is None and path is not None and format == "bvh":
        try:
            fps, _ = fps_from_frame_time(bvh_skeleton(path)[1]["frame_time"])
        except Exception:  # a bad header: the profile says what is wrong with it
            fps = None
    if fps is None or not np.isfinite(fps) or fps <= 0:
        return 1
    return max(1, round(window_hop * float(fps)))


def window_blocks_of(p, window_hop: float = DEFAULT_HOP) -> WindowBlocks | None:
    """The blocks of a profile made with ``window_hop=`` (frames) > 0; None when it has no running sums.

    Parameters
    ----------
    p : EnergyProfile
        Made with ``fmdistance.profile(..., window_hop=h)``: its running sums every ``h`` velocities.
    window_hop : float
        Block length in seconds; rounded to a whole number of frames, and to a multiple of ``h``.

    Returns
    -------
    WindowBlocks or None
    """
    h = int(p.window_hop or 0)
    if h <= 0 or p.window_euler is None:
        return None
    fps = float(p.fps)
    want = max(1, round(window_hop * fps))
    step = max(1, round(want / h))
    hop_frames = step * h
    offset = int(p.window_offset)  # bind-pose velocities at the start: left out
    r0 = -(-offset // h)
    base = int(p.skipped_frames) - offset  # file frame of velocity 0 of the running sums

    def blocks(a: np.ndarray | None, k: int) -> np.ndarray:
        if a is None:
            return np.zeros((0, k), dtype=np.float32)
        rows = np.asarray(a, dtype=np.float64)[r0::step]
        # np.diff(rows, axis=0), which is this subtraction, without its Python wrapper
        return (rows[1:] - rows[:-1]).astype(np.float32) if rows.shape[0] > 1 else np.zeros((0, k), dtype=np.float32)

    k = len(p.skeleton.channels)
    e, q = blocks(p.window_euler, k), blocks(p.window_quaternion, k)
    root = blocks(p.window_root, 3)
    if root.shape[0] != e.shape[0]:
        root = np.zeros((e.shape[0], 3), dtype=np.float32)
    m = int(p.filter_frames or 5)
    return WindowBlocks(e, q, root, hop_frames, base + r0 * h, fps, float(window_hop), filter_frames=m)


# ---------------------------------------------------------------- storage


def _schema() -> pa.Schema:
    f32 = pa.list_(pa.float32())
    return pa.schema(
        [
            ("path", pa.string()),
            ("sha256", pa.string()),
            ("hop_frames", pa.int64()),
            ("start_frame", pa.int64()),
            ("fps", pa.float64()),
            ("hop_seconds", pa.float64()),
            ("n_blocks", pa.int64()),
            ("n_channels", pa.int64()),
            ("euler", f32),
            ("quaternion", f32),
            ("root", f32),
            ("filter_frames", pa.int64()),
        ]
    )


def _store_path(p: str, base: Path) -> str:
    p, b = os.fspath(p), str(base)
    if os.sep == "/" and p.startswith("/") and os.path.normpath(p) == p and os.path.normpath(b) == b:
        # normalised absolute paths (the common case): string work, no Path per row
        top = b.rstrip("/") + "/"
        return "." if p == b else p[len(top) :] if p.startswith(top) else p
    try:
        return Path(p).relative_to(base).as_posix()
    except ValueError:
        return str(p)


def _load_path(p: str, base: Path) -> str:
    q = Path(p)
    return str(q) if q.is_absolute() else os.path.normpath(base / q)


def _list_column(arrays: list[np.ndarray]) -> pa.Array:
    sizes = np.array([a.size for a in arrays], dtype=np.int64)
    offsets = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int32 if sizes.sum() < 2**31 else np.int64)
    values = (
        np.concatenate([np.ascontiguousarray(a, dtype=np.float32).ravel() for a in arrays])
        if arrays
        else (np.zeros(0, dtype=np.float32))
    )
    if offsets.dtype == np.int64:
        return pa.LargeListArray.from_arrays(pa.array(offsets), pa.array(values)).cast(pa.list_(pa.float32()))
    return pa.ListArray.from_arrays(pa.array(offsets), pa.array(values, type=pa.float32()))


def store_windows(rows: list[dict[str, Any]], out: str | os.PathLike, window_hop: float) -> Path | None:
    """Writes the blocks the ``rows`` of a library carry (:data:`BLOCKS_KEY`) to its windows file, atomically.

    Entries that failed, or carry no blocks, have none; files gone from ``rows`` lose theirs. With
    ``window_hop`` 0 any windows file is removed (the library then has no windows).

    Returns
    -------
    Path or None
        The windows file written (None when windows are off).
    """
    target = windows_path(out)
    remove_stale_temporaries(target)  # of a write that was killed
    if not window_hop:
        if target.exists():
            target.unlink()
        return None
    base = Path(os.path.abspath(out)).parent
    keep = []
    for r in rows:  # r.get(...) without a call per row
        b = r[BLOCKS_KEY] if BLOCKS_KEY in r else None
        if "status" in r and r["status"] == "ok" and isinstance(b, WindowBlocks):
            keep.append((r, b))
    cols = {
        "path": pa.array(store_paths([r["path"] for r, _ in keep], base), type=pa.string()),
        "sha256": pa.array([r["sha256"] if "sha256" in r else None for r, _ in keep], type=pa.string()),
        "hop_frames": pa.array([b.hop_frames for _, b in keep], type=pa.int64()),
        "start_frame": pa.array([b.start_frame for _, b in keep], type=pa.int64()),
        "fps": pa.array([b.fps for _, b in keep], type=pa.float64()),
        "hop_seconds": pa.array([b.hop_seconds for _, b in keep], type=pa.float64()),
        "n_blocks": pa.array([b.euler.shape[0] for _, b in keep], type=pa.int64()),
        "n_channels": pa.array([b.euler.shape[1] for _, b in keep], type=pa.int64()),
        "euler": _list_column([b.euler for _, b in keep]),
        "quaternion": _list_column([b.quaternion for _, b in keep]),
        "filter_frames": pa.array([b.filter_frames for _, b in keep], type=pa.int64()),
        "root": _list_column([b.root for _, b in keep]),
    }
    meta = {"format": _FORMAT, "version": _VERSION, "window_hop": float(window_hop)}
    table = pa.table(cols, schema=_schema()).replace_schema_metadata({_META_KEY: json.dumps(meta).encode()})

    def verify(tmp: Path) -> None:
        back = pq.ParquetFile(tmp)
        if back.metadata.num_rows != table.num_rows:
            raise FMDistanceError(f"the windows file just written ({tmp}) reads back wrong, so it was not kept")

    try:
        with atomic_write(target, "wb", verify=verify) as f:
            pq.write_table(table, f, compression="zstd")
    except OSError as e:
        raise FMDistanceError(f"cannot write the windows file {target}: {e.strerror or e}") from e
    return target


def read_windows(library: str | os.PathLike) -> tuple[dict[str, WindowBlocks], dict[str, Any]]:
    """path (absolute) -> (sha256, :class:`WindowBlocks`) of a library's windows file, and its metadata.

    Returns ``({}, {})`` when the library has no windows file.

    Raises
    ------
    FMDistanceError
        When the file exists but is not a windows file this version reads.
    """
    target = windows_path(library)
    if not target.exists():
        return {}, {}
    try:
        t = pq.read_table(target)
        raw = (t.schema.metadata or {}).get(_META_KEY)
        meta = json.loads(raw) if raw else {}
    except (OSError, pa.ArrowException, ValueError) as e:
        raise FMDistanceError(f"{target}: not a readable windows file ({e}); index the library again") from None
    if meta.get("format") != _FORMAT:
        raise FMDistanceError(f"{target} is not an fmdistance windows file; remove it and index the library again")
    if int(meta.get("version", 0)) > _VERSION:
        raise FMDistanceError(f"{target} was written by a newer fmdistance (windows format {meta.get('version')})")
    base = Path(os.path.abspath(library)).parent
    if t.num_rows == 0:
        return {}, meta
    cols = {c: t.column(c).to_numpy() for c in ("hop_frames", "start_frame", "fps", "hop_seconds", "n_blocks",
                                                 "n_channels")}  # fmt: skip
    paths = t.column("path").to_pylist()
    shas = t.column("sha256").to_pylist()
    # files written before the seconds time base hold the paper's 5-frame window
    filt = t.column("filter_frames").to_numpy() if "filter_frames" in t.column_names else np.full(len(paths), 5)
    flat = {}
    for c in ("euler", "quaternion", "root"):
        col = t.column(c).combine_chunks()
        flat[c] = (col.offsets.to_numpy(), col.values.to_numpy(zero_copy_only=False))
    out: dict[str, WindowBlocks] = {}
    for i, p in enumerate(paths):
        nb, k = int(cols["n_blocks"][i]), int(cols["n_channels"][i])

        def arr(c: str, width: int, i: int = i, nb: int = nb) -> np.ndarray:
            off, vals = flat[c]
            return vals[off[i] : off[i + 1]].reshape(nb, width)

        out[_load_path(p, base)] = WindowBlocks(
            arr("euler", k), arr("quaternion", k), arr("root", 3), int(cols["hop_frames"][i]),
            int(cols["start_frame"][i]), float(cols["fps"][i]), float(cols["hop_seconds"][i]), shas[i],
            int(filt[i]),
        )  # fmt: skip
    return out, meta


def attach_previous_windows(out: str | os.PathLike, rows: dict[str, dict[str, Any]]) -> None:
    """Gives each previous entry (path -> row) its stored blocks and ``window_hop`` where the windows
    file has them for the same content (sha256), so an unchanged take keeps its blocks."""
    try:
        stored, _meta = read_windows(out)
    except FMDistanceError:
        return  # a damaged windows file: every take gets its blocks again
    for path, r in rows.items():
        b = stored.get(path)
        if b is not None and r.get("status") == "ok" and b.sha256 == r.get("sha256"):
            r[BLOCKS_KEY] = b
            r["window_hop"] = b.hop_seconds


def row_windows(p, window_hop: float) -> dict[str, Any]:
    """The row fields of a take profiled with windows: its blocks and the hop (nothing when off)."""
    if not window_hop:
        return {}
    b = window_blocks_of(p, window_hop)
    if b is None:  # no running sums (a take with gaps): an empty set, so that it is not read again for them
        k = len(p.skeleton.channels)
        z = np.zeros((0, k), dtype=np.float32)
        b = WindowBlocks(z, z, np.zeros((0, 3), dtype=np.float32), 1, 0, float(p.fps), float(window_hop))
    return {BLOCKS_KEY: b, "window_hop": float(window_hop)}
