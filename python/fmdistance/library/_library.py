"""The :class:`Library`: an indexed collection of energy profiles, read from or written to one file."""

from __future__ import annotations

import datetime as _dt
import json
import os
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .._version import __version__
from ..checks import decode, encode
from ..errors import FMDistanceError
from ..motion import Skeleton
from ..profile import EnergyProfile
from . import _store
from ._rig import add_rig_columns
from ._store import ARRAY_COLUMNS, COLUMNS, FORMAT_NAME, FORMAT_VERSION

if TYPE_CHECKING:  # pandas and the table load when a library is looked at, not for a rerun of index
    import pandas as pd

    from ..table import ProfileTable

__all__ = ["Library"]

#: Columns of :attr:`Library.entries` (every stored column but the arrays), ``name`` first.
ENTRY_COLUMNS = ["name"] + [c for c in COLUMNS if c not in ARRAY_COLUMNS and c != "name"]
_INT_COLUMNS = [c for c, t in COLUMNS.items() if str(t) == "int64"]


def metadata_columns(meta: pd.DataFrame) -> pd.DataFrame:
    """``meta`` with each key of its ``metadata`` JSON objects (the label CSV's other columns) as a column
    of its own (missing: None). A key that names a built-in column is kept as ``meta_<key>``."""
    if "metadata" not in meta.columns:
        return meta
    parsed = [json.loads(v) if isinstance(v, str) and v else {} for v in meta["metadata"]]
    keys = list(dict.fromkeys(k for d in parsed for k in d))
    for k in keys:
        col = k if k not in meta.columns else f"meta_{k}"
        meta[col] = [d.get(k) for d in parsed]
    return meta


class Library:
    """Energy profiles and metadata of many motion files, one row per file.

    A library is made by :func:`fmdistance.library.index_library` and kept in
    one Parquet file; :meth:`open` reads it back. Paths are handed out
    absolute (they are stored relative to the library's folder when under it).

    Parameters
    ----------
    rows : list of dict
        One dict per file with the keys of :data:`fmdistance.library.COLUMNS`
        (absolute paths; ``euler``, ``quaternion``, ``mean_pose`` ndarrays, or
        ``None`` for a file that failed).
    skeletons : dict
        ``skeleton_key`` -> :class:`~fmdistance.Skeleton` for every key the rows use.
    path : path-like, optional
        The file the library was read from or last saved to.
    settings : dict, optional
        The options of the indexing run that wrote it.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> from fmdistance.datasets import synthetic
    >>> from fmdistance.library import index_library, Library
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> _ = synthetic.write_demo_library(d / "takes", per_class=1)
    >>> report = index_library([d / "takes"], d / "lib.fmd", label_pattern=r"(?P<label>[a-z]+)_\\d+")
    >>> lib = Library.open(d / "lib.fmd")
    >>> len(lib), len(lib.failed), list(lib.skeletons.values())[0].channels[0].name
    (6, 0, 'root.tx')
    """

    def __init__(
        self,
        rows: list[dict[str, Any]],
        skeletons: Mapping[str, Skeleton],
        *,
        path: str | os.PathLike | None = None,
        settings: Mapping[str, Any] | None = None,
        meta: Mapping[str, Any] | None = None,
    ) -> None:
        # r[c] if c in r: r.get(c) without a call per value (thousands of rows times every column)
        self._rows = [{c: r[c] if c in r else None for c in COLUMNS} for r in rows]
        for r in self._rows:
            if r["name"] is None and r["path"] is not None:
                r["name"] = Path(r["path"]).stem
            if r["status"] is None:
                r["status"] = "ok" if r["euler"] is not None else "failed"
            missing = r["status"] == "ok" and r["skeleton_key"] not in skeletons
            if missing:
                raise FMDistanceError(f"entry {r['path']}: skeleton {r['skeleton_key']!r} is not in the library")
        self._skeletons = dict(skeletons)
        self.path = Path(path) if path is not None else None
        self.settings: dict[str, Any] = dict(settings or {})
        self.meta: dict[str, Any] = dict(meta or {})
        self._entries: pd.DataFrame | None = None

    # ------------------------------------------------------------ reading and writing

    @classmethod
    def open(cls, path: str | os.PathLike) -> Library:
        """Reads a library file.

        Raises
        ------
        FMDistanceError
            When there is no file at ``path``, or it is not Parquet, is damaged,
            is another program's Parquet file, or is of a newer format version.
        """
        table, meta, skeleton_dicts = _store.read_library_file(path)
        base = Path(_store.absolute(path)).parent
        try:
            skeletons = {k: _store.skeleton_from_dict(d) for k, d in skeleton_dicts.items()}
        except (KeyError, TypeError, ValueError, IndexError, AttributeError) as e:
            raise FMDistanceError(f"{path}: the skeletons stored in the library are damaged ({e})") from None
        arrays = {c: _store.array_column(table, c) for c in ARRAY_COLUMNS}
        rows = table.drop_columns(list(ARRAY_COLUMNS)).to_pylist()
        for i, r in enumerate(rows):
            for c in _store.PATH_COLUMNS:
                r[c] = _store.load_path(r[c], base)
            for c in ARRAY_COLUMNS:
                r[c] = arrays[c][i]
        return cls(rows, skeletons, path=path, settings=meta.get("settings"), meta=meta)

    def to_arrow(self, path: str | os.PathLike | None = None):
        """The library as a ``pyarrow.Table`` with the metadata it is saved with (paths
        relative to the folder of ``path``, default: :attr:`path`)."""
        target = Path(_store.absolute(path if path is not None else (self.path or "library.fmd")))
        meta, skeletons = self._meta_and_skeletons()
        return _store.build_table(self._rows, target.parent, meta, skeletons)

    def _meta_and_skeletons(self) -> tuple[dict[str, Any], dict[str, dict[str, Any]]]:
        used = {r["skeleton_key"] for r in self._rows if r["skeleton_key"] is not None}
        meta = {
            "format": FORMAT_NAME,
            "version": FORMAT_VERSION,
            "fmdistance": __version__,
            "written_at": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
            "settings": self.settings,
        }
        return meta, {k: _store.skeleton_to_dict(s) for k, s in self._skeletons.items() if k in used}

    def save(self, path: str | os.PathLike | None = None, *, part_rows: int | None = None) -> Path:
        """Writes the library atomically to ``path`` (default: where it was read from) and returns the path.

        Paths under the file's folder are stored relative to it, so the folder
        can be moved as a whole. With ``part_rows`` (or when ``path`` already is
        one), the library is a folder of Parquet parts of that many entries and a
        manifest (:func:`~fmdistance.library._store.write_library_parts`), for
        libraries too large for one file; every command reads both kinds.
        """
        if path is None and self.path is None:
            raise FMDistanceError("this library has no path yet: give save() one")
        target = Path(_store.absolute(path if path is not None else self.path))
        if part_rows is not None or _store.is_parts_library(target):
            if part_rows is None:  # a folder library keeps its part size
                part_rows = int(_store.parts_of(target).get("part_rows") or _store.PART_ROWS)
            meta, skeletons = self._meta_and_skeletons()
            try:
                _store.write_library_parts(target, self._rows, target.parent, meta, skeletons, part_rows)
            except OSError as e:
                raise FMDistanceError(f"cannot write the library {target}: {e.strerror or e}") from e
            self.path = target
            return target
        table = self.to_arrow(target)
        try:
            _store.write_library_file(target, table)
        except OSError as e:
            raise FMDistanceError(f"cannot write the library {target}: {e.strerror or e}") from e
        self.path = target
        return target

    @classmethod
    def from_profiles(
        cls,
        profiles: Iterable[EnergyProfile],
        *,
        labels: Iterable[str | None] | None = None,
        names: Iterable[str] | None = None,
    ) -> Library:
        """A library of profiles made in memory (no file stats or hashes: indexing into it re-reads)."""
        profiles = list(profiles)
        labels = list(labels) if labels is not None else [None] * len(profiles)
        names = list(names) if names is not None else [None] * len(profiles)
        if len(labels) != len(profiles) or len(names) != len(profiles):
            raise FMDistanceError("labels and names must have one entry per profile")
        skeletons: dict[str, Skeleton] = {}
        rows = []
        for i, (p, label, name) in enumerate(zip(profiles, labels, names, strict=True)):
            key, _ = _skeleton_entry(p.skeleton, skeletons)
            path = _store.absolute(p.path) if p.path is not None else None
            rows.append(
                profile_row(p, key)
                | {
                    "path": path,
                    "name": name if name is not None else (Path(path).stem if path else f"motion{i}"),
                    "label": None if label is None else str(label),
                }
            )
        add_rig_columns(rows, skeletons)
        return cls(rows, skeletons)

    # ------------------------------------------------------------ views

    def __len__(self) -> int:
        return len(self._rows)

    def __repr__(self) -> str:
        n_failed = sum(r["status"] != "ok" for r in self._rows)
        where = f" {self.path.name!r}" if self.path is not None else ""
        return (
            f"<Library{where}: {len(self)} entries ({len(self) - n_failed} ok, {n_failed} failed), "
            f"{len(self.skeletons)} skeleton(s)>"
        )

    @property
    def entries(self) -> pd.DataFrame:
        """One row per file, failed ones included, without the energy arrays."""
        if self._entries is None:
            import pandas as pd  # lazy: loads pandas, pyarrow

            data = {c: [r[c] for r in self._rows] for c in ENTRY_COLUMNS}
            df = pd.DataFrame(data, columns=ENTRY_COLUMNS)
            for c in _INT_COLUMNS:
                df[c] = pd.array(df[c].tolist(), dtype="Int64")
            for c in ("fps", "duration", "glitch_score"):
                df[c] = pd.to_numeric(df[c], errors="coerce").astype("float64")
            self._entries = df
        return self._entries.copy()

    @property
    def failed(self) -> pd.DataFrame:
        """The entries of files that could not be profiled, with ``error_kind`` and ``error``."""
        e = self.entries
        return e[e["status"] != "ok"].reset_index(drop=True)

    @property
    def ok(self) -> np.ndarray:
        """Indices of the entries that have a profile."""
        return np.array([i for i, r in enumerate(self._rows) if r["status"] == "ok"], dtype=int)

    @property
    def skeletons(self) -> dict[str, Skeleton]:
        """Skeleton signature -> skeleton (that of the first entry, in library order, with the signature).

        Entries of one signature can differ in bone offsets (different
        subjects); :meth:`skeleton_of` gives each entry's own.
        """
        out: dict[str, Skeleton] = {}
        for r in self._rows:
            if r["status"] == "ok" and r["skeleton"] not in out:
                out[r["skeleton"]] = self._skeletons[r["skeleton_key"]]
        return out

    def skeleton_of(self, i: int) -> Skeleton | None:
        """The exact skeleton of entry ``i`` (``None`` for a failed one)."""
        key = self._rows[i]["skeleton_key"]
        return self._skeletons.get(key) if key is not None else None

    def profile(self, i: int) -> EnergyProfile:
        """Entry ``i`` as an :class:`~fmdistance.EnergyProfile` (without per-frame curves)."""
        from ..table import ROOT_COLUMNS  # lazy: loads pandas, pyarrow

        r = self._rows[i]
        if r["status"] != "ok":
            raise FMDistanceError(f"{r['path']} has no profile: {r['error']}")
        return EnergyProfile(
            skeleton=self._skeletons[r["skeleton_key"]],
            euler=r["euler"].copy(),
            quaternion=r["quaternion"].copy(),
            mean_pose=r["mean_pose"].copy(),
            n_frames=int(r["n_frames"]),
            fps=float(r["fps"]),
            fps_source=r["fps_source"],
            up_axis=r["up_axis"] or "y",
            path=Path(r["path"]) if r["path"] is not None else None,
            format=r["format"] or "array",
            warnings=[decode(w) for w in r["warnings"] or []],
            skipped_frames=int(r.get("skipped_frames") or r["skip_frames"] or 0),
            root_energy=np.array([r[c] for c in ROOT_COLUMNS], dtype=float)
            if all(r.get(c) is not None for c in ROOT_COLUMNS)
            else None,
        )

    def table(self, include_failed: bool = False) -> ProfileTable:
        """The profiles as a :class:`~fmdistance.table.ProfileTable`.

        Parameters
        ----------
        include_failed : bool
            Keep failed entries too (with empty arrays and no skeleton).
        """
        from ..table import ProfileTable  # lazy: loads pandas, pyarrow

        e = self.entries
        keep = [i for i, r in enumerate(self._rows) if include_failed or r["status"] == "ok"]
        empty = np.zeros(0)
        meta = e.iloc[keep].reset_index(drop=True)
        if not include_failed or not meta["n_frames"].isna().any():
            meta["n_frames"] = meta["n_frames"].astype("int64")
        meta = metadata_columns(meta)

        def arrays(name: str) -> list[np.ndarray]:
            return [self._rows[i][name] if self._rows[i][name] is not None else empty for i in keep]

        return ProfileTable(
            meta=meta,
            euler=arrays("euler"),
            quaternion=arrays("quaternion"),
            mean_pose=arrays("mean_pose"),
            skeletons=self.skeletons,
            bodies={k: self._skeletons[k] for i in keep if (k := self._rows[i]["skeleton_key"]) in self._skeletons},
        )

    def groups(self) -> pd.DataFrame:
        """One row per skeleton signature: joints, channels, entries, entries per format, labels, humanoid."""
        import pandas as pd  # lazy: loads pandas, pyarrow

        rows = []
        for sig, skel in self.skeletons.items():
            mine = [r for r in self._rows if r["status"] == "ok" and r["skeleton"] == sig]
            rows.append(
                {
                    "skeleton": sig,
                    "n_joints": len(skel.joints),
                    "n_channels": len(skel.channels),
                    "entries": len(mine),
                    "amc": sum(r["format"] == "amc" for r in mine),
                    "bvh": sum(r["format"] == "bvh" for r in mine),
                    "npz": sum(r["format"] == "npz" for r in mine),
                    "c3d": sum(r["format"] == "c3d" for r in mine),
                    "labels": len({r["label"] for r in mine if r["label"] is not None}),
                    "humanoid": mine[0].get("humanoid"),
                    "example": mine[0]["name"],
                }
            )
        cols = ["skeleton", "n_joints", "n_channels", "entries", "amc", "bvh", "npz", "c3d", "labels", "humanoid"]
        cols.append("example")
        return (
            pd.DataFrame(rows, columns=cols)
            .sort_values("entries", ascending=False, kind="stable")
            .reset_index(drop=True)
        )

    def records(self) -> list[dict[str, Any]]:
        """The rows as dicts (absolute paths, arrays as ndarrays): what :func:`index_library` merges into."""
        return [dict(r) for r in self._rows]


def _skeleton_entry(skel: Skeleton, known: dict[str, Skeleton]) -> tuple[str, dict[str, Any]]:
    d = _store.skeleton_to_dict(skel)
    key = _store.skeleton_key(d)
    known.setdefault(key, skel)
    return key, d


def profile_row(p: EnergyProfile, key: str) -> dict[str, Any]:
    """The row fields that come from a profile."""
    from ..table import heading_column, root_columns  # lazy: loads pandas, pyarrow

    return {
        "format": p.format,
        "status": "ok",
        "error": None,
        "error_kind": None,
        "skeleton": p.skeleton.signature,
        "skeleton_key": key,
        "n_channels": len(p.skeleton.channels),
        "fps": float(p.fps),
        "fps_source": p.fps_source,
        "n_frames": int(p.n_frames),
        "duration": float(p.duration),
        "up_axis": p.up_axis,
        "skipped_frames": int(p.skipped_frames),
        "bind_pose_frames": int(p.bind_pose.frames) if p.bind_pose is not None else 0,
        "body_root": p.body_root,
        "time_base": p.time_base,
        "body_height": p.body_height,
        **root_columns(p),
        "mean_rotation": np.asarray(p.mean_rotation, dtype=np.float64).ravel() if p.mean_rotation is not None else None,
        "heading": heading_column(p),
        "warnings": [encode(w) for w in p.warnings],  # "[kind] message" (checks.encode)
        "euler": np.asarray(p.euler, dtype=np.float64),
        "quaternion": np.asarray(p.quaternion, dtype=np.float64),
        "mean_pose": np.asarray(p.mean_pose, dtype=np.float64),
    }
