"""How the command line writes tables: text for people, CSV, and JSON with snake_case keys."""

from __future__ import annotations

import csv
import json
import os
import re
from typing import TYPE_CHECKING

from .errors import show_path

if TYPE_CHECKING:  # pandas loads when a frame is printed, not with the command line
    import pandas as pd

__all__ = ["json_key", "json_records", "print_frame", "print_records", "short_path", "LABEL_COLUMNS"]

#: Columns that hold labels: in text tables a missing one reads :data:`~fmdistance.table.UNLABELLED`.
LABEL_COLUMNS = ("label", "predicted")
_SPECIAL = {"% error": "error_pct", "paper %": "paper_error_pct", "LOG %": "log_error_pct", "LIN %": "lin_error_pct"}


def json_key(name: object) -> str:
    """A column name as a snake_case JSON key.

    >>> [json_key(c) for c in ("% error", "paper %", "paper rank", "kth_distance", "m_j", "PC1 (57.0%)")]
    ['error_pct', 'paper_error_pct', 'paper_rank', 'kth_distance', 'm_j', 'pc1_57_0_pct']
    """
    text = str(name)
    if text in _SPECIAL:
        return _SPECIAL[text]
    text = text.replace("%", " pct ")
    return "_".join(re.findall(r"[A-Za-z0-9]+", text)).lower()


def json_records(df: pd.DataFrame) -> list[dict]:
    """The rows of a frame as dicts with :func:`json_key` keys; missing values are ``null``."""
    return json.loads(df.rename(columns=json_key).to_json(orient="records"))


def _for_people(df: pd.DataFrame) -> pd.DataFrame:
    from .table import UNLABELLED, has_label  # lazy: loads pandas, pyarrow

    out = df.copy()
    for c in LABEL_COLUMNS:
        if c in out:
            mask = has_label(out[c])
            out[c] = out[c].astype(object).where(mask, UNLABELLED)
    return out


def print_frame(df: pd.DataFrame, fmt: str, out) -> None:
    """Writes a frame as a text table (missing labels: ``(unlabelled)``), CSV (empty fields) or JSON
    (snake_case keys, ``null``)."""
    if fmt == "json":
        json.dump(json_records(df), out, indent=2)
        out.write("\n")
    elif fmt == "csv":
        df.to_csv(out, index=False)
    else:
        out.write(_for_people(df).to_string(index=False) + "\n")


def _cell(v: object) -> str:
    if v is None:
        return ""
    if isinstance(v, float):
        return f"{v:.6f}"
    return str(v)


def print_records(rows: list[dict], columns: list[str], fmt: str, out) -> None:
    """Rows of dicts as :func:`print_frame` writes a frame, without pandas (the fast paths of the
    command line): a right-aligned text table, CSV, or JSON records."""
    if fmt == "json":
        json.dump([{json_key(c): r.get(c) for c in columns} for r in rows], out, indent=2)
        out.write("\n")
        return
    if fmt == "csv":
        w = csv.writer(out, lineterminator="\n")
        w.writerow(columns)
        w.writerows([["" if r.get(c) is None else r.get(c) for c in columns] for r in rows])
        return
    unlabelled = "(unlabelled)"  # fmdistance.table.UNLABELLED, without importing pandas
    cells = [[unlabelled if c in LABEL_COLUMNS and not r.get(c) else _cell(r.get(c)) for c in columns] for r in rows]
    widths = [max([len(c)] + [len(row[j]) for row in cells]) for j, c in enumerate(columns)]
    lines = [" ".join(c.rjust(w) for c, w in zip(columns, widths, strict=True))]
    lines += [" ".join(v.rjust(w) for v, w in zip(row, widths, strict=True)) for row in cells]
    out.write("\n".join(lines) + "\n")


def short_path(path: object) -> str:
    """A path as a person wants it in a message: relative to the current folder when under it."""
    text = show_path(str(path))
    if not os.path.isabs(text):
        return text
    try:
        rel = os.path.relpath(text)
    except ValueError:
        return text
    return rel if not rel.startswith("..") else text
