"""The labels CSV: read it onto a library's takes, and save accepted labels into it safely.

:func:`save_labels` holds an exclusive lock on the file (``.NAME.lock`` beside it,
:class:`~fmdistance.library.LibraryLock`) while it reads the file as it is now, sets the accepted
labels, copies the old file to ``NAME.bak`` and renames the new one into place
(:func:`~fmdistance.io.writers.atomic_write`): two saves at once (two browser tabs) run one after the
other, and the second starts from the first's file, so neither loses a label.
"""

from __future__ import annotations

import csv
import io
import os
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from ..errors import FMDistanceError
from ..io.writers import atomic_write
from ..table import ProfileTable

__all__ = ["apply_labels", "save_labels", "backup_path"]

_KEYS = ("trial", "name", "file", "path")


def backup_path(path: str | os.PathLike) -> Path:
    """``NAME.bak`` beside the labels file ``NAME``: the file as it was before the last save."""
    p = Path(path)
    return p.with_name(p.name + ".bak")


def _keys_of(name: str, path: str) -> list[str]:
    p = Path(path) if path else None
    keys = [name]
    if p is not None:
        keys += [p.name, p.stem, str(p)]
    return keys


def apply_labels(
    table: ProfileTable, labels_csv: str | os.PathLike, *, key_column: str | None = None,
    label_column: str | None = None,
) -> ProfileTable:  # fmt: skip
    """A copy of ``table`` whose labels (and other CSV columns, as metadata) come from ``labels_csv``.

    An entry is matched by its name, its file's name or stem, or its path; an entry the CSV does not
    label is unlabelled (whatever label the library stored).
    """
    from ..library._options import read_label_metadata, read_labels  # lazy: loads pyarrow

    lab = read_labels(labels_csv, key_column=key_column, label_column=label_column)
    meta = read_label_metadata(labels_csv, key_column=key_column, label_column=label_column)
    t = table.subset(np.arange(len(table)))
    names = t.meta["name"].astype(str).tolist()
    paths = t.meta["path"].astype(str).tolist() if "path" in t.meta else [""] * len(t)
    new, extra = [], []
    for n, p in zip(names, paths, strict=True):
        keys = _keys_of(n, p)
        new.append(next((lab[k] for k in keys if k in lab), None))
        extra.append(next((meta[k] for k in keys if k in meta), {}))
    t.meta["label"] = np.asarray(new, dtype=object)
    for col in sorted({c for e in extra for c in e}):
        if col in ("name", "label", "path"):
            continue
        t.meta[col] = [e.get(col) for e in extra]
    return t


def _read(path: Path) -> tuple[list[str], list[dict[str, str]]]:
    if not path.exists():
        return [], []
    try:
        text = path.read_text(encoding="utf-8-sig")
    except (OSError, UnicodeDecodeError) as e:
        raise FMDistanceError(f"labels file {path} cannot be read: {e}") from None
    reader = csv.DictReader(io.StringIO(text))
    header = [h.strip() for h in (reader.fieldnames or [])]
    reader.fieldnames = header
    return header, [dict(r) for r in reader]


def _pick(header: list[str], wanted: str | None, fallback: tuple[str, ...], path: Path) -> str | None:
    lower = {h.lower(): h for h in header}
    if wanted is not None:
        if wanted in header or wanted.lower() in lower:
            return wanted if wanted in header else lower[wanted.lower()]
        raise FMDistanceError(f"labels file {path} has no column {wanted!r} (columns: {', '.join(header)})")
    return next((lower[n] for n in fallback if n in lower), None)


def save_labels(
    path: str | os.PathLike,
    accepted: Mapping[str, str],
    *,
    key_column: str | None = None,
    label_column: str | None = None,
    wait: bool | float = 30.0,
) -> dict[str, int]:
    """Writes ``accepted`` (take key -> label) into the labels CSV ``path``, locked and atomically.

    A row whose key is in ``accepted`` gets the new label (its other columns kept); keys without a
    row get a new row. The old file is kept as :func:`backup_path`. A new file gets the header
    ``trial,label`` (or the given column names).

    Returns
    -------
    dict
        ``{"updated": n, "added": n, "rows": n}``.

    Examples
    --------
    >>> import pathlib, tempfile
    >>> p = pathlib.Path(tempfile.mkdtemp()) / "labels.csv"
    >>> _ = p.write_text("trial,label,subject\\n01_01,walk,01\\n")
    >>> save_labels(p, {"01_01": "run", "01_02": "jump"})
    {'updated': 1, 'added': 1, 'rows': 2}
    >>> p.read_text().splitlines()
    ['trial,label,subject', '01_01,run,01', '01_02,jump,']
    >>> backup_path(p).read_text().splitlines()[1]
    '01_01,walk,01'
    """
    from ..library import LibraryLock  # lazy: loads pyarrow

    p = Path(path)
    bad = [k for k, v in accepted.items() if not str(k).strip() or not str(v).strip() or "\n" in str(v)]
    if bad:
        raise FMDistanceError(f"cannot save empty keys or labels (or labels with a line break): {bad[:3]}")
    if not p.parent.is_dir():
        raise FMDistanceError(f"labels file {p}: its folder does not exist")
    with LibraryLock(p, wait=wait):
        header, rows = _read(p)
        if not header:
            header = [key_column or "trial", label_column or "label"]
        key = _pick(header, key_column, _KEYS, p) or header[0]
        label = _pick(header, label_column, ("label",), p) or next(h for h in header if h != key)
        todo = {str(k).strip(): str(v).strip() for k, v in accepted.items()}
        updated = 0
        for r in rows:
            k = (r.get(key) or "").strip()
            if k in todo:
                updated += r.get(label) != todo[k]
                r[label] = todo.pop(k)
        for k, v in todo.items():
            rows.append({key: k, label: v})
        if p.exists():
            old = p.read_bytes()
            with atomic_write(backup_path(p), "wb") as f:
                f.write(old)
        with atomic_write(p, newline="") as f:
            w = csv.DictWriter(f, fieldnames=header, extrasaction="ignore", lineterminator="\n")
            w.writeheader()
            for r in rows:
                w.writerow({h: (r.get(h) or "") for h in header})
    return {"updated": int(updated), "added": len(todo), "rows": len(rows)}
