"""Labels and frame rates for CMU Graphics Lab trials (mocap.cs.cmu.edu).

The paper's 12 categories are used where a trial is one of its 226
(``paper226.csv``, a reconstruction from CMU's own descriptions); other trials
are labelled from CMU's description with a few keyword rules, or left
unlabelled. The data used with this module was obtained from mocap.cs.cmu.edu;
the database was created with funding from NSF EIA-0196217.
"""

from __future__ import annotations

import csv
import os
import re
from pathlib import Path

from ._download import paper226_labels

__all__ = ["label_from_description", "cmu_labels", "cmu_frame_rates"]

# checked in order: the first rule that matches gives the label
_RULES: tuple[tuple[str, str], ...] = (
    (r"jumping jacks", "Exercise"),
    (r"arabesque|jete|pirouette|ballet|attitude", "Ballet dancing"),
    (r"salsa", "Salsa dancing"),
    (r"\bdance|lambada|lindy|whirl", "Dancing"),
    (r"cartwheel", "Cartwheel"),
    (r"basketball|dribble", "Basketball"),
    (r"sword", "Swordplay"),
    (r"\bbox|punch|strike", "Boxing"),
    (r"\bkick", "Kicking"),
    (r"golf|swing", "Golf"),
    (r"climb", "Climbing"),
    (r"slow walk", "Walking slowly"),
    (r"\brun|jog", "Running"),
    (r"walk|stride", "Walking"),
    (r"jump|hop|leap", "Jumping"),
)


def label_from_description(description: str) -> str | None:
    """A coarse motion class from a CMU trial description, or ``None``.

    >>> label_from_description("run/jog, veer left"), label_from_description("walk, 90-degree left turn")
    ('Running', 'Walking')
    >>> label_from_description("wash self") is None
    True
    """
    text = description.lower()
    for pattern, label in _RULES:
        if re.search(pattern, text):
            return label
    return None


def _rows(path: str | os.PathLike) -> list[dict[str, str]]:
    with open(path, newline="", encoding="utf-8") as f:
        return list(csv.DictReader(f))


def cmu_labels(index_csv: str | os.PathLike, paper226_csv: str | os.PathLike | None = None) -> dict[str, str]:
    """trial (``SS_TT``) -> label: the paper's category where known, else from the description."""
    out: dict[str, str] = {}
    for r in _rows(index_csv):
        label = label_from_description(r.get("description", ""))
        if label:
            out[r["trial"]] = label
    if paper226_csv is not None and Path(paper226_csv).exists():
        out.update(paper226_labels(paper226_csv))
    return out


def cmu_frame_rates(index_csv: str | os.PathLike) -> dict[str, float]:
    """trial -> frame rate from CMU's index (120 fps for most trials, 60 for some)."""
    return {r["trial"]: float(r["fps"]) for r in _rows(index_csv) if r.get("fps")}
