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
(for queries that are files) and, for large libraries, the faiss HNSW graph.

The command line reads this without pandas, pyarrow or scikit-learn; the first search of a library
(or of a feature set) goes the full way and fills it.
"""

from __future__ import annotations

import hashlib
import json
import os
import pickle
from pathlib import Path
from typing import Any

import numpy as np

from .. import __version__

__all__ = ["FeatureCache", "cache_dirs", "generation"]

CACHE_VERSION = 1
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
            for c in _META_FIELDS:
                q = self._find(f"{c}.npy")
                if q is None:
                    return None
                out[c] = np.load(q, mmap_mode="r")
        except (OSError, ValueError):
            return None
        return out

    # ------------------------------------------------------------------ feature matrices
    def store_features(self, key: str, search, positions: np.ndarray, n_table: int, extra: dict | None = None) -> bool:
        """A fitted MotionSearch's float32 features, the ok-table positions of its rows, notes, transformer."""
        X = np.ascontiguousarray(search.features_, dtype=np.float32)
        rows = np.asarray(positions, dtype=np.int64)[np.asarray(search.kept_, dtype=np.int64)]
        info = {"feature_set": search.feature_set, "notes": list(search.notes_), "n_table": int(n_table),
                "n": len(X), "d": int(X.shape[1]), **(extra or {})}  # fmt: skip

        def transformer(path: Path) -> None:
            with open(path, "wb") as f:
                pickle.dump(search.transformer_, f, protocol=pickle.HIGHEST_PROTOCOL)

        return self._write({f"{key}.npy": self._npy(X), f"{key}.rows.npy": self._npy(rows),
                            f"{key}.fm.pkl": transformer, f"{key}.json": self._json(info)})  # fmt: skip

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
            out["X"] = np.load(xp, mmap_mode="r")
            out["rows"] = np.load(rp, mmap_mode="r")
        except (OSError, ValueError):
            return None
        out["key"] = key
        return out

    def transformer(self, key: str):
        p = self._find(f"{key}.fm.pkl")
        if p is None:
            return None
        try:
            with open(p, "rb") as f:
                return pickle.load(f)
        except (OSError, pickle.UnpicklingError, EOFError, AttributeError, ImportError):
            return None

    def index(self, key: str, X: np.ndarray, *, exact: bool | None):
        """The search index of a cached matrix: exact, or the faiss graph (loaded, or built and stored)."""
        from . import _ann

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
