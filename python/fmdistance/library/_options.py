"""Labels and frame rates for library entries: CSV tables, dicts and path patterns.

A table (labels or frame rates) is keyed by something that names a file. A
file matches a key equal to, in this order: its path relative to its root
(``02/02_01.amc``), that path without the extension (``02/02_01``), its file
name (``02_01.amc``), its stem (``02_01``), or its absolute path. Keys are
compared after turning ``\\`` into ``/`` and dropping a leading ``./``; the
comparison is case-sensitive.
"""

from __future__ import annotations

import csv
import math
import os
import re
from collections.abc import Mapping
from pathlib import Path, PurePosixPath

from ..errors import FMDistanceError

__all__ = ["read_labels", "read_fps_table", "label_regex", "match_key", "KEY_COLUMNS"]

#: Column names taken as the key of a label or frame-rate table, first match wins (case-insensitive).
KEY_COLUMNS = ("trial", "name", "file", "path")

#: ``label_from`` shortcuts and the pattern each stands for.
LABEL_FROM = {"folder": r"(?:^|/)(?P<label>[^/]+)/[^/]+$"}


def _norm_key(key: object) -> str:
    text = str(key).strip().replace("\\", "/")
    while text.startswith("./"):
        text = text[2:]
    return text


def candidate_keys(rel: str, abspath: str) -> tuple[str, ...]:
    """The keys a file answers to, most specific first (see the module doc)."""
    p = PurePosixPath(rel)
    no_ext = str(p.with_suffix("")) if p.suffix else str(p)
    return (rel, no_ext, p.name, p.stem, _norm_key(abspath))


def match_key(table: Mapping[str, object], rel: str, abspath: str) -> object | None:
    """The value of the first key of the file that ``table`` holds, else ``None``."""
    if not table:
        return None
    for k in candidate_keys(rel, abspath):
        if k in table:
            return table[k]
    return None


def _read_csv(path: str | os.PathLike, what: str) -> tuple[list[str], list[tuple[int, dict[str, str]]]]:
    p = Path(path)
    try:
        with open(p, newline="", encoding="utf-8-sig") as f:
            reader = csv.DictReader(f)
            header = [h.strip() for h in (reader.fieldnames or [])]
            reader.fieldnames = header
            rows = [(reader.line_num, row) for row in reader]
    except FileNotFoundError:
        raise FMDistanceError(f"{what} file {p} does not exist") from None
    except (OSError, UnicodeDecodeError, csv.Error) as e:
        raise FMDistanceError(f"{what} file {p} cannot be read: {e}") from None
    if len(header) < 2:
        raise FMDistanceError(f"{what} file {p} needs at least two columns (a key and a value), got {header}")
    return header, rows


def _pick(header: list[str], wanted: str | None, fallback: tuple[str, ...], path, what: str) -> str | None:
    lower = {h.lower(): h for h in header}
    if wanted is not None:
        if wanted in header:
            return wanted
        if wanted.lower() in lower:
            return lower[wanted.lower()]
        raise FMDistanceError(f"{what} file {path} has no column {wanted!r} (columns: {', '.join(header)})")
    for name in fallback:
        if name in lower:
            return lower[name]
    return None


def read_labels(
    source: str | os.PathLike | Mapping[str, object], *, key_column: str | None = None, label_column: str | None = None
) -> dict[str, str]:
    """Key -> label from a CSV file or a mapping.

    Parameters
    ----------
    source : path-like or mapping
        A CSV with a header row, or a mapping key -> label.
    key_column : str, optional
        The key column; by default the first of ``trial``, ``name``, ``file``,
        ``path`` present, else the first column.
    label_column : str, optional
        The label column; by default ``label`` if present, else the first
        column other than the key. Rows with an empty label are left out.

    Returns
    -------
    dict
        Normalised key -> label (keys as described in the module doc).

    Examples
    --------
    >>> read_labels({"02_01": "walk", "./run/x.bvh": "run"})
    {'02_01': 'walk', 'run/x.bvh': 'run'}
    """
    if isinstance(source, Mapping):
        return {_norm_key(k): str(v) for k, v in source.items() if v is not None and str(v) != ""}
    header, rows = _read_csv(source, "labels")
    key = _pick(header, key_column, KEY_COLUMNS, source, "labels") or header[0]
    label = _pick(header, label_column, ("label",), source, "labels")
    if label is None:
        label = next(h for h in header if h != key)
    out: dict[str, str] = {}
    for _line, row in rows:
        k, v = (row.get(key) or "").strip(), (row.get(label) or "").strip()
        if k and v:
            out[_norm_key(k)] = v
    return out


def read_label_metadata(
    source: str | os.PathLike, *, key_column: str | None = None, label_column: str | None = None
) -> dict[str, dict[str, str]]:
    """Key -> the other columns of a label CSV (not the key, not the label): entry metadata such as
    ``style``, ``subject`` or ``session``. Empty values are left out; rows without a key too."""
    header, rows = _read_csv(source, "labels")
    key = _pick(header, key_column, KEY_COLUMNS, source, "labels") or header[0]
    label = _pick(header, label_column, ("label",), source, "labels")
    if label is None:
        label = next(h for h in header if h != key)
    others = [h for h in header if h not in (key, label) and h]
    out: dict[str, dict[str, str]] = {}
    for _line, row in rows:
        k = (row.get(key) or "").strip()
        if not k:
            continue
        extra = {h: v.strip() for h in others if (v := row.get(h)) is not None and v.strip() != ""}
        if extra:
            out[_norm_key(k)] = extra
    return out


def _fps_value(value: object, where: str) -> float:
    try:
        v = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise FMDistanceError(f"{where}: frame rate {value!r} is not a number") from None
    if not (v > 0 and math.isfinite(v)):
        raise FMDistanceError(f"{where}: frame rate {value!r} is not a positive number")
    return v


def read_fps_table(
    source: str | os.PathLike | Mapping[str, object], *, key_column: str | None = None, fps_column: str = "fps"
) -> dict[str, float]:
    """Key -> frame rate from a CSV file (such as the CMU ``index.csv``) or a mapping.

    Parameters
    ----------
    source : path-like or mapping
        A CSV with a header row, or a mapping key -> frames per second.
    key_column : str, optional
        By default the first of ``trial``, ``name``, ``file``, ``path``
        present, else the first column.
    fps_column : str
        The frame-rate column (``fps``). Rows with an empty value are left
        out; a value that is not a positive number is an error naming its line.

    Examples
    --------
    >>> read_fps_table({"01_01": 120, "01_02": "60"})
    {'01_01': 120.0, '01_02': 60.0}
    """
    if isinstance(source, Mapping):
        return {_norm_key(k): _fps_value(v, f"fps table entry {k!r}") for k, v in source.items()}
    header, rows = _read_csv(source, "frame-rate")
    key = _pick(header, key_column, KEY_COLUMNS, source, "frame-rate") or header[0]
    col = _pick(header, fps_column, (), source, "frame-rate")
    out: dict[str, float] = {}
    for line, row in rows:
        k, v = (row.get(key) or "").strip(), (row.get(col) or "").strip()
        if k and v:
            out[_norm_key(k)] = _fps_value(v, f"{source}:{line}")
    return out


def label_regex(label_pattern: str | re.Pattern | None, label_from: str | None) -> re.Pattern | None:
    """The compiled label pattern: it needs a group named ``label`` (or exactly one group).

    >>> label_regex(None, "folder").search("walk/a.bvh").group("label")
    'walk'
    """
    if label_pattern is not None and label_from is not None:
        raise FMDistanceError("give label_pattern or label_from, not both")
    if label_from is not None:
        if label_from not in LABEL_FROM:
            raise FMDistanceError(f"label_from must be one of {sorted(LABEL_FROM)}, got {label_from!r}")
        label_pattern = LABEL_FROM[label_from]
    if label_pattern is None:
        return None
    try:
        rx = label_pattern if isinstance(label_pattern, re.Pattern) else re.compile(label_pattern)
    except re.error as e:
        raise FMDistanceError(f"label_pattern {label_pattern!r} is not a valid regular expression: {e}") from None
    if "label" not in rx.groupindex and rx.groups != 1:
        raise FMDistanceError(
            f"label_pattern {rx.pattern!r} needs a group named 'label', e.g. (?P<label>[^/]+)/ for folder names"
        )
    return rx


def pattern_label(rx: re.Pattern | None, rel: str) -> str | None:
    """The label the pattern finds in a root-relative POSIX path, or ``None``."""
    if rx is None:
        return None
    m = rx.search(rel)
    if m is None:
        return None
    value = m.group("label") if "label" in rx.groupindex else m.group(1)
    return value or None
