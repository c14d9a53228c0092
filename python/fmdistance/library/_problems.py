"""Quiet problems of an indexing run, counted by kind, so that each is said once.

Each kind is a plural noun phrase, printed with its count ("AMC files read without their ASF ...: 3");
:meth:`IndexReport.warn <fmdistance.library.IndexReport.warn>` records one item (a file, a key or a
folder) under its kind, and the command line prints every kind once, with its count and a few
examples. Adding a kind is one call of ``report.warn(KIND, item)`` where the problem is seen.
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Mapping
from typing import Any

from ._options import candidate_keys
from ._scan import FoundFile
from ._store import absolute

__all__ = [
    "collect_problems",
    "rig_count_note",
    "LABEL_KEYS_UNMATCHED",
    "LABELS_MATCH_NOTHING",
    "FILES_UNLABELLED",
    "AMC_WITHOUT_ASF",
    "FPS_ASSUMED",
    "EMPTY_FOLDERS",
]

LABEL_KEYS_UNMATCHED = "label keys matching no file"
LABELS_MATCH_NOTHING = "label tables of which no key matches a file (check the key column, --key-column)"
FILES_UNLABELLED = "files without a label"
AMC_WITHOUT_ASF = "AMC files read without their ASF (the standard CMU 31-bone layout was assumed)"
FPS_ASSUMED = "AMC files at an assumed 120 fps (no --fps-table row, no --fps)"
BIND_POSE_DROPPED = "files with leading bind-pose frames dropped (--keep-leading-frames keeps them)"
EMPTY_FOLDERS = "folders with no .amc or .bvh file"


def _links_note(folder: str) -> str:
    """Why a folder may look empty: the symbolic links to folders in it, which the walk does not follow."""
    try:
        links = sum(1 for e in os.scandir(folder) if e.is_symlink() and e.is_dir())
    except OSError:
        return ""
    return f" (its {links} symbolic link(s) to folders are not followed: give them as folders)" if links else ""


def rig_count_note(rows: Iterable[Mapping[str, Any]], *, shown: int = 6) -> str | None:
    """How many rigs the library holds, counted as ``fmdistance info`` and ``--skeleton`` count them (one
    skeleton signature each), with how many takes each has and whether it is humanoid; None for one rig.

    >>> rows = [{"status": "ok", "skeleton": s, "humanoid": h} for s, h in [("a", True), ("a", True), ("b", False)]]
    >>> rig_count_note(rows).split(": ", 1)[1]
    'a 2 takes (humanoid), b 1 take (not humanoid)'
    """
    counts: dict[str, list] = {}
    for r in rows:
        if r.get("status", "ok") == "ok" and r.get("skeleton"):
            c = counts.setdefault(str(r["skeleton"]), [0, r.get("humanoid")])
            c[0] += 1
    if len(counts) <= 1:
        return None
    order = sorted(counts.items(), key=lambda kv: -kv[1][0])
    parts = []
    for sig, (n, humanoid) in order[:shown]:
        kind = "" if humanoid is None else (" (humanoid)" if humanoid else " (not humanoid)")
        parts.append(f"{sig} {n} take{'s' if n != 1 else ''}{kind}")
    more = f", and {len(order) - shown} more" if len(order) > shown else ""
    total = sum(n for n, _ in counts.values())
    return (
        f"the library holds {total} takes of {len(counts)} rigs (skeleton signatures, as fmdistance info prints "
        f"them; --skeleton SIG picks one): " + ", ".join(parts) + more
    )


def collect_problems(
    report,
    roots: Iterable[str | os.PathLike],
    found: list[FoundFile],
    rows: Iterable[Mapping[str, Any]],
    label_map: Mapping[str, object],
    *,
    labelling: bool,
) -> None:
    """Records on ``report`` (an :class:`~fmdistance.library.IndexReport`) the quiet problems of a run.

    ``rows`` are the library's entries after the run; ``label_map`` the labels table given (keys as
    :func:`~fmdistance.library.read_labels` reads them); ``labelling`` whether any way of labelling
    (a table, a pattern, folders) was asked for: only then are unlabelled files a problem.
    """
    for root in roots:
        top = absolute(root)
        if os.path.isdir(top) and not any(f.root == top for f in found):
            report.warn(EMPTY_FOLDERS, str(root) + _links_note(top))
    if label_map:
        used = set()
        for f in found:
            key = next((k for k in candidate_keys(f.rel, f.path) if k in label_map), None)
            if key is not None:
                used.add(key)
        for key in label_map:
            if key not in used:
                report.warn(LABEL_KEYS_UNMATCHED, str(key))
        if not used and found:
            example = f"{len(label_map)} keys such as {next(iter(label_map))!r}, files such as {found[0].rel!r}"
            report.warn(LABELS_MATCH_NOTHING, example)
    rows = list(rows)
    note = rig_count_note(rows)
    if note and hasattr(report, "notes"):
        report.notes.append(note)
    if labelling:
        from ..table import has_label  # lazy: loads pandas, only when labels are checked
    for r in rows:
        ok = r.get("status", "ok") == "ok"
        if labelling and not bool(has_label([r.get("label")])[0]):
            report.warn(FILES_UNLABELLED, str(r["path"]))
        if ok and r.get("format") == "amc":
            if r.get("asf") is None:
                report.warn(AMC_WITHOUT_ASF, str(r["path"]))
            if r.get("fps_source") == "assumed":
                report.warn(FPS_ASSUMED, str(r["path"]))
        if ok and r.get("bind_pose_frames"):
            report.warn(BIND_POSE_DROPPED, str(r["path"]))
