"""What the rig layer says about each entry's rig, as library columns (``humanoid``, ``rig``)."""

from __future__ import annotations

import os
from collections.abc import Mapping
from typing import Any

from ..errors import FMDistanceError
from ..motion import Skeleton
from ..rig import map_rig, overrides_of, read_mapping_file

__all__ = ["add_rig_columns", "RIG_COLUMNS"]

#: The columns :func:`add_rig_columns` fills.
RIG_COLUMNS = ("humanoid", "rig")
_UNMAPPED = ("drop", "warn", "error")


def add_rig_columns(
    rows: list[dict[str, Any]],
    skeletons: Mapping[str, Skeleton],
    *,
    body_map: str | os.PathLike | None = None,
    unmapped: str = "drop",
) -> list[str]:
    """Sets ``humanoid`` (bool) and ``rig`` (why, in words) on every row with a profile; returns notes.

    One note per rig that is not humanoid, and (``unmapped="warn"``) per humanoid rig with joints
    that have rotation channels the map cannot place; ``unmapped="error"`` raises for those instead.
    """
    if unmapped not in _UNMAPPED:
        raise FMDistanceError(f"unmapped must be one of {list(_UNMAPPED)}, got {unmapped!r}")
    overrides = overrides_of(read_mapping_file(body_map)) if body_map is not None else ()
    by_key: dict[str, tuple[Any, list[str]]] = {}
    for r in rows:
        key = r.get("skeleton_key")
        if r.get("status") != "ok" or key not in skeletons:
            r["humanoid"], r["rig"] = None, None
            continue
        if key not in by_key:
            skel = skeletons[key]
            rig = map_rig(skel, overrides)
            moving = {c.joint for c in skel.channels if c.kind == "rotation"}
            by_key[key] = (rig, [j for j in rig.unmapped if j in moving])
        rig, _ = by_key[key]
        r["humanoid"], r["rig"] = bool(rig.humanoid), rig.summary().split(";")[0]
    notes: list[str] = []
    seen: set[str] = set()
    for rig, unplaced in by_key.values():
        if rig.signature in seen:
            continue
        seen.add(rig.signature)
        takes = [r for r in rows if r.get("skeleton_key") in by_key and by_key[r["skeleton_key"]][0].signature
                 == rig.signature]  # fmt: skip
        example = f", e.g. {takes[0].get('path') or takes[0].get('name')}" if takes else ""  # names repeat
        if not rig.humanoid:
            notes.append(f"rig {rig.signature} ({len(takes)} take(s){example}) is {rig.summary()}")
        if unplaced and unmapped != "drop" and rig.humanoid:  # other rigs are not mapped joint by joint
            msg = (
                f"rig {rig.signature} ({len(takes)} take(s){example}): joint(s) with rotation channels the map cannot "
                f"place: {', '.join(unplaced)}"
            )
            if unmapped == "error":
                raise FMDistanceError(msg + "; map them with body_map=FILE (joint,canonical) or use unmapped='drop'")
            notes.append(msg + " (left out of body-part sets)")
    return notes
