"""The CMU catalogue shipped with the package: the paper's 226 trials, CMU's index of trials and
their frame rates, and trial ids (``02_01``, a subject, a file of them) resolved to trials."""

from __future__ import annotations

import csv
import functools
import io
import os
import re
from collections.abc import Iterable
from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING

from ..errors import FMDistanceError, show_path

if TYPE_CHECKING:  # pandas is imported when a table is asked for, not with the package
    import pandas as pd

_TRIAL_RE = re.compile(r"^(\d{1,3})_(\d{1,3})$")
_SUBJECT_RE = re.compile(r"^\d{1,3}$")


# --------------------------------------------------------------------------- tables shipped with the package


def _data_text(name: str) -> str:
    return resources.files("fmdistance.datasets").joinpath("data").joinpath(name).read_text(encoding="utf-8")


def _csv_rows(name: str) -> list[dict[str, str]]:
    text = _data_text(name)
    lines = [ln for ln in io.StringIO(text, newline="") if not ln.lstrip().startswith("#")]
    return [{k.strip(): (v or "").strip() for k, v in row.items()} for row in csv.DictReader(lines)]


@functools.cache
def _paper226_rows() -> tuple[dict[str, str], ...]:
    return tuple(_csv_rows("paper226.csv"))


@functools.cache
def _index_rows() -> tuple[dict[str, str], ...]:
    return tuple(_csv_rows("cmu_index.csv"))


@functools.cache
def _index_map() -> dict[str, dict[str, str]]:
    return {r["trial"]: r for r in _index_rows()}


@functools.cache
def _paper_map() -> dict[str, dict[str, str]]:
    return {r["trial"]: r for r in _paper226_rows()}


def paper226() -> pd.DataFrame:
    """The paper's 226 trials and their 12 categories, one row per trial.

    Columns ``trial`` (``SS_TT``), ``category_code`` (``A01`` to ``A12``),
    ``category_name``, ``confidence`` (``high``, ``medium`` or ``low``: the list
    is a reconstruction from CMU's descriptions, not the paper's own) and
    ``description`` (CMU's).

    >>> t = paper226()
    >>> len(t), t.category_code.nunique()
    (226, 12)
    """
    import pandas as pd  # lazy: loads pandas, pyarrow

    cols = ["trial", "category_code", "category_name", "confidence", "description"]
    return pd.DataFrame([{c: r.get(c, "") for c in cols} for r in _paper226_rows()], columns=cols)


def paper226_labels(path: str | os.PathLike | None = None) -> dict[str, str]:
    """trial (``SS_TT``) -> the paper's category name, for its 226 trials.

    The one mapping from the paper's trial list to labels (``labels.csv`` of a download,
    :func:`~fmdistance.datasets.cmu.cmu_labels` and ``reproduce`` use it).

    Parameters
    ----------
    path : path-like, optional
        A CSV like the packaged list (columns ``trial`` and ``category_name``, e.g. the data's own
        ``paper226.csv``); by default the list shipped with the package.

    >>> labels = paper226_labels()
    >>> len(labels), labels["07_01"], labels["09_01"]
    (226, 'Walking', 'Running')
    """
    if path is None:
        rows = _paper226_rows()
    else:
        with open(path, newline="", encoding="utf-8") as f:
            rows = [{k.strip(): (v or "").strip() for k, v in r.items()} for r in csv.DictReader(f)]
    return {r["trial"]: r["category_name"] for r in rows}


def cmu_index() -> pd.DataFrame:
    """CMU's index of all trials: ``trial``, ``subject``, ``description`` and ``fps`` (float).

    >>> ix = cmu_index()
    >>> sorted(ix.fps.unique().tolist())
    [60.0, 120.0]
    """
    import pandas as pd  # lazy: loads pandas, pyarrow

    rows = [
        {"trial": r["trial"], "subject": r["subject"], "description": r["description"], "fps": float(r["fps"])}
        for r in _index_rows()
    ]
    return pd.DataFrame(rows, columns=["trial", "subject", "description", "fps"])


# --------------------------------------------------------------------------- trial ids


def normalize_trial(trial: object) -> str:
    """A trial id as CMU writes it (``SS_TT``, zero-padded to two digits).

    >>> normalize_trial("5_2"), normalize_trial(" 143_01 ")
    ('05_02', '143_01')
    """
    text = str(trial).strip()
    m = _TRIAL_RE.match(text)
    if not m:
        raise FMDistanceError(f"{text!r} is not a CMU trial id: expected SUBJECT_TRIAL such as 05_02")
    return f"{int(m.group(1)):02d}_{int(m.group(2)):02d}"


def _normalize_subject(text: str) -> str:
    return f"{int(text):02d}"


def _sort_key(trial: str) -> tuple[int, int]:
    s, t = trial.split("_")
    return int(s), int(t)


def _subject_trials(subject: str) -> list[str]:
    subject = _normalize_subject(subject)
    found = [r["trial"] for r in _index_rows() if r["subject"] == subject]
    if not found:
        raise FMDistanceError(f"subject {subject!r} has no trials in CMU's index")
    return found


def _items_of_file(path: Path) -> list[str]:
    try:
        text = path.read_text(encoding="utf-8-sig")
    except (OSError, UnicodeDecodeError) as e:
        raise FMDistanceError(f"trial list {show_path(path)} cannot be read: {e}") from None
    lines = [ln for ln in text.splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
    if not lines:
        raise FMDistanceError(f"trial list {show_path(path)} names no trials")
    rows = list(csv.reader(lines))
    header = [h.strip().lower() for h in rows[0]]
    if "trial" in header:  # a CSV with a trial column, such as paper226.csv or a labels file
        col = header.index("trial")
        return [r[col].strip() for r in rows[1:] if len(r) > col and r[col].strip()]
    items: list[str] = []
    for r in rows:  # one id (or several, comma-separated) a line
        items += [x.strip() for x in r if x.strip()]
    return items


def _resolve(item: str, out: list[str], *, depth: int = 0) -> None:
    low = item.strip().lower()
    if low == "paper226":
        out += [r["trial"] for r in _paper226_rows()]
    elif low == "all":
        out += [r["trial"] for r in _index_rows()]
    elif _SUBJECT_RE.match(low):
        out += _subject_trials(low)
    elif _TRIAL_RE.match(low):
        out.append(normalize_trial(low))
    elif depth == 0 and "," not in item and Path(item).is_file():
        for sub in _items_of_file(Path(item)):
            _resolve(sub, out, depth=1)
    else:
        raise FMDistanceError(
            f"{item!r} is not a trial id (05_02), a subject (05), 'paper226', 'all' or an existing file of trial ids"
        )


def trials_for(spec: str | os.PathLike | Iterable[str]) -> list[str]:
    """The trial ids a specification names, sorted by subject and trial, without repeats.

    ``spec`` is ``"paper226"`` (the paper's 226 trials), ``"all"`` (every trial
    in CMU's index), a subject (``"05"``: all its trials), a trial
    (``"05_02"``), a comma-separated list of any of these, a file of them (one
    or more a line, ``#`` comments; or a CSV with a ``trial`` column), or an
    iterable of them. Every trial must be in CMU's index.

    >>> trials_for("05_03, 5_2,05_03")
    ['05_02', '05_03']
    >>> len(trials_for("paper226"))
    226
    """
    out: list[str] = []
    if isinstance(spec, os.PathLike):
        if not Path(spec).is_file():
            raise FMDistanceError(f"trial list {show_path(spec)} does not exist")
        for sub in _items_of_file(Path(spec)):
            _resolve(sub, out, depth=1)
    elif isinstance(spec, str):
        s = spec.strip()
        if not s:
            raise FMDistanceError("no trials given: use paper226, all, a subject, trial ids or a file")
        if "," in s and not Path(s).is_file():
            for part in s.split(","):
                if part.strip():
                    _resolve(part, out, depth=1)
        else:
            _resolve(s, out)
    else:
        for item in spec:
            _resolve(str(item), out, depth=1)
    known = _index_map()
    unknown = sorted({t for t in out if t not in known}, key=_sort_key)
    if unknown:
        shown = ", ".join(unknown[:10]) + (f" and {len(unknown) - 10} more" if len(unknown) > 10 else "")
        raise FMDistanceError(f"not in CMU's index of trials: {shown}")
    if not out:
        raise FMDistanceError(f"{spec!r} names no trials")
    return sorted(set(out), key=_sort_key)
