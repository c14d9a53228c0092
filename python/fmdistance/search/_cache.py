"""Feature matrices cached beside a library, so that ``fmdistance search`` answers without reading it.

A library's cache is a folder ``.<library file name>.cache`` beside it (or, when that folder cannot be
written, ``$FMDISTANCE_CACHE_DIR`` / ``$XDG_CACHE_HOME/fmdistance`` / ``~/.cache/fmdistance``, one
sub-folder per library path). Every file in it is named after the library's *generation*: a hash of the
library file's absolute path, size, modification time and inode, and of this fmdistance version. A
library written again (fmdistance writes by renaming a new file over the old) is a new generation, so a
stale file is never read; older generations' files are deleted when a new one is written. Files are
written atomically (a temporary file renamed into place), so concurrent searches are safe.

Per generation: ``meta.json`` (the library's settings, entry count, skeleton signatures) and the entries'
``names``, ``labels``, ``paths``, ``formats``, ``skeletons`` as UTF-8 byte arrays (``.npy``); per
feature set (and body map, ``unmapped`` option, and the skeleton group searched): the float32 feature
matrix (``.npy``, memory-mapped when read), the entries it holds, its notes, the fitted transformer
(for queries that are files: its settings as JSON, its normalisation as ``.npy``) and, for large
libraries, the faiss HNSW graph.

Nothing here is ever unpickled (a library folder may be writable by others): arrays are read with
``allow_pickle=False`` and checked against the manifest written with them (``meta.json``, the
matrix's ``.json``: counts, shapes, finite values); a file that does not match is treated as absent,
so the next search goes the full way and writes it again.

The command line reads this without pandas, pyarrow or scikit-learn; the first search of a library
(or of a feature set) goes the full way and fills it.
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path
from typing import Any

import numpy as np

from .._version import __version__
from . import _ann

__all__ = ["FeatureCache", "cache_dirs", "generation"]

CACHE_VERSION = 3  # 2: no pickle (the transformer as JSON + .npy); 3: end joints with no end site get a bone (est)
_META_FIELDS = ("names", "labels", "paths", "formats", "skeletons")


def generation(library: str | os.PathLike) -> str:
    """The hash that names a library file's cache files: path, size, mtime, inode, fmdistance version."""
    path = os.path.abspath(os.fspath(library))
    st = os.stat(path)
    raw = f"{path}|{st.st_size}|{st.st_mtime_ns}|{st.st_ino}|{__version__}|{CACHE_VERSION}"
    return hashlib.sha1(raw.encode()).hexdigest()[:16]


def cache_dirs(library: str | os.PathLike) -> list[Path]:
    """Where a library's cache may live, in order: beside it, then the user's cache folder."""
    path = Path(os.path.abspath(os.fspath(library)))
    base = os.environ.get("FMDISTANCE_CACHE_DIR") or os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache"), "fmdistance"
    )
    user = Path(base) / hashlib.sha1(str(path).encode()).hexdigest()[:16]
    return [path.parent / f".{path.name}.cache", user]


def _body_map_id(body_map) -> Any:
    if body_map is None:
        return None
    if isinstance(body_map, str | os.PathLike):
        p = os.path.abspath(os.fspath(body_map))
        try:
            st = os.stat(p)
        except OSError:
            return p
        return [p, st.st_size, st.st_mtime_ns]
    return json.dumps(body_map, sort_keys=True, default=str)


def _bytes(values) -> np.ndarray:
    enc = [b"" if v is None or (isinstance(v, float) and v != v) else str(v).encode("utf-8") for v in values]
    return np.array(enc, dtype=f"S{max([len(e) for e in enc] + [1])}")


#: What reading a damaged or foreign cache file may raise (it is then treated as absent).
_DAMAGED = (OSError, ValueError, EOFError, IndexError, KeyError, TypeError, AttributeError, UnicodeDecodeError)


def _load(path: Path, *, mmap: bool = False) -> np.ndarray:
    """A ``.npy`` file, never unpickled (object arrays are refused)."""
    return np.load(path, mmap_mode="r" if mmap else None, allow_pickle=False)


def transformer_state(fm) -> tuple[dict, np.ndarray] | None:
    """A fitted :class:`~fmdistance.features.FMDistance` as JSON settings and a ``(2, d)`` float64 array
    (mean, scale); None when it cannot be stored so (an LDA metric, a packed-array fit, a body map
    that is not a path or JSON)."""
    if getattr(fm, "metric_", None) is not None or getattr(fm, "skeleton", None) is not None:
        return None
    if hasattr(fm, "n_features_in_"):
        return None
    body_map = fm.body_map
    if isinstance(body_map, os.PathLike):
        body_map = os.fspath(body_map)
    try:
        json.dumps(body_map)
    except (TypeError, ValueError):
        return None
    lay = fm.layout_
    state = {
        "feature_set": fm.spec_.name, "body_map": body_map, "up_axis": fm.up_axis, "unmapped": fm.unmapped,
        "columns": [str(c) for c in fm.columns_], "skeleton_signature": fm.skeleton_signature_,
        "layout": {"mode": lay.mode, "signature": lay.signature, "canonical": list(lay.canonical)},
        "notes": [str(n) for n in fm.notes_],
    }  # fmt: skip
    arrays = np.stack([np.asarray(fm.mean_, dtype=np.float64), np.asarray(fm.scale_, dtype=np.float64)])
    return state, arrays


def transformer_from_state(state: dict, arrays: np.ndarray):
    """The :class:`~fmdistance.features.FMDistance` of :func:`transformer_state` (ValueError when the
    two do not fit together)."""
    from ..features._compute import Layout  # lazy: loads pandas, pyarrow
    from ..features._names import parse_feature_set  # lazy: loads pandas, pyarrow
    from ..features._transformer import (  # lazy: loads pandas, pyarrow, scipy
        FMDistance,  # lazy: loads pandas, pyarrow, scipy, sklearn
    )

    cols = state["columns"]
    if not isinstance(cols, list) or arrays.dtype != np.float64 or arrays.shape != (2, len(cols)):
        raise ValueError("the transformer's arrays do not match its columns")
    if not (np.isfinite(arrays).all() and (arrays[1] > 0).all()):
        raise ValueError("the transformer's normalisation is not finite and positive")
    fm = FMDistance(feature_set=str(state["feature_set"]), body_map=state["body_map"],
                    up_axis=str(state["up_axis"]), unmapped=str(state["unmapped"]))  # fmt: skip
    fm.spec_ = parse_feature_set(fm.feature_set)
    fm.mean_, fm.scale_ = np.array(arrays[0]), np.array(arrays[1])
    fm.columns_ = np.asarray([str(c) for c in cols], dtype=object)
    fm.feature_names_out_ = fm.columns_
    sig = state["skeleton_signature"]
    fm.skeleton_signature_ = None if sig is None else str(sig)
    lay = state["layout"]
    fm.layout_ = Layout(str(lay["mode"]), lay["signature"], tuple(str(c) for c in lay["canonical"]))
    fm.notes_ = [str(n) for n in state["notes"]]
    fm.metric_ = None
    return fm


def text(value: bytes) -> str | None:
    """A stored byte string as text (``None`` for an empty one)."""
    return value.decode("utf-8") if value else None


class FeatureCache:
    """The cache of one library file (see the module's notes).

    Parameters
    ----------
    library : path-like
        The library file.
    """

    def __init__(self, library: str | os.PathLike) -> None:
        self.library = Path(os.path.abspath(os.fspath(library)))
        self.generation = generation(self.library)
        self.dirs = cache_dirs(self.library)

    # ------------------------------------------------------------------ files
    def _find(self, name: str) -> Path | None:
        for d in self.dirs:
            p = d / f"{self.generation}.{name}"
            if p.is_file():
                return p
        return None

    def _write(self, files: dict[str, Any]) -> bool:
        """Writes ``name -> writer(path)`` into the first cache folder that takes them; False if none does."""
        for d in self.dirs:
            try:
                d.mkdir(parents=True, exist_ok=True)
                for name, writer in files.items():
                    tmp = d / f".{self.generation}.{name}.{os.getpid()}.tmp"
                    try:
                        writer(tmp)
                        os.replace(tmp, d / f"{self.generation}.{name}")
                    finally:
                        if tmp.exists():
                            tmp.unlink()
            except OSError:
                continue
            self._prune(d)
            return True
        return False

    def _prune(self, d: Path) -> None:
        """Deletes the files of other generations (best effort)."""
        try:
            for p in d.iterdir():
                if not p.name.startswith((self.generation, ".")):
                    try:
                        p.unlink()
                    except OSError:
                        pass
        except OSError:
            pass

    @staticmethod
    def _npy(a: np.ndarray):
        def write(path: Path) -> None:
            with open(path, "wb") as f:
                np.save(f, a)
                f.flush()
                os.fsync(f.fileno())

        return write

    @staticmethod
    def _json(obj: Any):
        def write(path: Path) -> None:
            path.write_text(json.dumps(obj, sort_keys=True, default=str))

        return write

    @staticmethod
    def key(feature_set: str, body_map, unmapped: str, signature: str | None) -> str:
        """The name of one feature matrix: feature set, body map, ``unmapped`` and skeleton group (None: all)."""
        raw = json.dumps([feature_set, _body_map_id(body_map), unmapped, signature], default=str)
        return "f" + hashlib.sha1(raw.encode()).hexdigest()[:16]

    # ------------------------------------------------------------------ the library's entries
    def store_meta(self, library, table) -> bool:
        """The entries' names, labels, paths, formats and skeletons (a Library and its ok-entries table)."""
        m = table.meta
        sigs = m["skeleton"].astype(str)
        cols = ("name", "label", "path", "format", "skeleton")
        files = {
            f"{c}.npy": self._npy(_bytes(m[col] if col in m else [None] * len(m)))
            for c, col in zip(_META_FIELDS, cols, strict=True)
        }
        meta = {"settings": library.settings, "n": len(m), "signatures": sigs.value_counts(sort=False).to_dict()}
        files["meta.json"] = self._json(meta)  # last: it says the rest is there
        return self._write(files)

    def meta(self) -> dict | None:
        p = self._find("meta.json")
        if p is None:
            return None
        try:
            out = json.loads(p.read_text())
            n = int(out["n"])
            if not isinstance(out.get("signatures"), dict):
                return None
            for c in _META_FIELDS:
                q = self._find(f"{c}.npy")
                if q is None:
                    return None
                out[c] = _load(q, mmap=True)
                if out[c].shape != (n,) or out[c].dtype.kind != "S":
                    return None  # not what the manifest says: rebuilt by the next full search
        except _DAMAGED:
            return None
        return out

    # ------------------------------------------------------------------ feature matrices
    def store_features(self, key: str, search, positions: np.ndarray, n_table: int, extra: dict | None = None) -> bool:
        """A fitted MotionSearch's float32 features, the ok-table positions of its rows, notes, transformer."""
        X = np.ascontiguousarray(search.features_, dtype=np.float32)
        rows = np.asarray(positions, dtype=np.int64)[np.asarray(search.kept_, dtype=np.int64)]
        info = {"feature_set": search.feature_set, "notes": list(search.notes_), "n_table": int(n_table),
                "n": len(X), "d": int(X.shape[1]), **(extra or {})}  # fmt: skip

        files = {f"{key}.npy": self._npy(X), f"{key}.rows.npy": self._npy(rows)}
        fm = transformer_state(search.transformer_)
        if fm is not None:
            files[f"{key}.fm.json"] = self._json(fm[0])
            files[f"{key}.fm.npy"] = self._npy(fm[1])
        files[f"{key}.json"] = self._json(info)  # last: it says the rest is there
        return self._write(files)

    def features(self, key: str) -> dict | None:
        """``{"X", "rows", "notes", "n_table", ...}`` of one feature matrix, or None when not cached."""
        p = self._find(f"{key}.json")
        if p is None:
            return None
        try:
            out = json.loads(p.read_text())
            xp, rp = self._find(f"{key}.npy"), self._find(f"{key}.rows.npy")
            if xp is None or rp is None:
                return None
            X, rows = _load(xp, mmap=True), _load(rp, mmap=True)
            n, d = int(out["n"]), int(out["d"])
            if X.dtype != np.float32 or X.shape != (n, d) or rows.dtype != np.int64 or rows.shape != (n,):
                return None  # not what the manifest says: rebuilt by the next full search
            finite = all(np.isfinite(X[i : i + 65536]).all() for i in range(0, n, 65536))  # no n x d temporary
            if n and not (finite and rows[0] >= 0 and (np.diff(rows) > 0).all()):
                return None
            out["X"], out["rows"] = X, rows
        except _DAMAGED:
            return None
        out["key"] = key
        return out

    def transformer(self, key: str):
        """The fitted transformer of a cached matrix (None when absent or damaged: never unpickled)."""
        p, q = self._find(f"{key}.fm.json"), self._find(f"{key}.fm.npy")
        if p is None or q is None:
            return None
        try:
            return transformer_from_state(json.loads(p.read_text()), _load(q))
        except _DAMAGED:
            return None

    def index(self, key: str, X: np.ndarray, *, exact: bool | None):
        """The search index of a cached matrix: exact, or the faiss graph (loaded, or built and stored)."""
        if exact or (exact is None and (len(X) <= _ann.APPROXIMATE_ABOVE or not _ann.available())):
            return _ann.build(X, exact=exact)
        p = self._find(f"{key}.hnsw")
        if p is not None:
            try:
                return _ann.load(p, X)
            except Exception:  # noqa: BLE001 - a damaged or foreign file: build it again
                pass
        index = _ann.HNSWIndex(X)
        self._write({f"{key}.hnsw": index.save})
        return index
