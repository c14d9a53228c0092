"""The user's mapping file: joint -> canonical joint and/or body-part classes.

A CSV with a ``joint`` column and a ``canonical`` column, the classes ``upper_lower``,
``limb_trunk``, ``side``, or both; or JSON: ``{"joint": "canonical"}`` (``null`` leaves a joint
out), ``{"joint": {"canonical": ..., "upper_lower": ...}}`` or a list of objects with a ``joint``
key. ``joint`` may be a pattern with ``*`` and ``?`` (exact names win over patterns, patterns
apply in file order). A row with a canonical joint and no classes takes that joint's classes; a
row with classes and no canonical joint places the joint in body-part sets only; a row with
neither (an empty ``canonical``) leaves the joint out on purpose (a prop, a camera), without a
note. Example::

    joint,canonical
    Bone_Pelvis,root
    Bone_Thigh_L,lfemur
    Bone_Shin_L,ltibia
    Sword,
    *_Twist*,
"""

from __future__ import annotations

import csv
import json
import os
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

from ..errors import FMDistanceError
from ._canonical import CMU_JOINTS
from ._map import JointOverride

__all__ = ["MappingRow", "MappingFileError", "read_mapping_file", "mapping_row", "overrides_of"]


class MappingFileError(FMDistanceError, ValueError):
    """A mapping file (or mapping) that cannot be read: the message says where and what was expected."""


@dataclass(frozen=True)
class MappingRow:
    """One row of a mapping file: a joint (or pattern), its canonical joint and/or classes (None: not given)."""

    joint: str
    canonical: str | None = None
    upper_lower: str | None = None
    limb_trunk: str | None = None
    side: str | None = None

    @property
    def placed(self) -> bool:
        """False for a row that leaves its joint out on purpose."""
        return self.canonical is not None or self.upper_lower is not None


_CLASSES = ("upper_lower", "limb_trunk", "side")
_NONE = ("", "-", "none", "null")
_VALUES = {
    "upper_lower": {"upper": "upper", "lower": "lower"},
    "limb_trunk": {"limb": "limb", "limbs": "limb", "trunk": "trunk"},
    "side": {
        "right": "right",
        "r": "right",
        "left": "left",
        "l": "left",
        "centre": "centre",
        "center": "centre",
        "c": "centre",
        "middle": "centre",
        "none": "centre",
    },
}


def mapping_row(row: Mapping, *, where: str) -> MappingRow:
    """One row from a dict with ``joint`` and ``canonical`` and/or ``upper_lower``, ``limb_trunk``, ``side``."""
    joint = row.get("joint")
    if joint is None or str(joint).strip() == "":
        raise MappingFileError(f"{where}: 'joint' is missing")
    joint = str(joint).strip()
    given = {k: str(row[k]).strip() for k in _CLASSES if row.get(k) is not None and str(row[k]).strip() != ""}
    if given and len(given) < 3:
        absent = [k for k in _CLASSES if k not in given]
        raise MappingFileError(
            f"{where}: '{absent[0]}' is missing (a row gives all of upper_lower, limb_trunk, side, or none of them)"
        )
    vals: dict[str, str | None] = dict.fromkeys(_CLASSES)
    for key, v in given.items():
        allowed = _VALUES[key]
        if v.lower() not in allowed:
            raise MappingFileError(f"{where}: {key} {v!r} is not one of {sorted(set(allowed.values()))}")
        vals[key] = allowed[v.lower()]
    canonical = row.get("canonical")
    canonical = None if canonical is None or str(canonical).strip().lower() in _NONE else str(canonical).strip()
    if canonical is not None and canonical not in CMU_JOINTS:
        raise MappingFileError(f"{where}: canonical {canonical!r} is not a CMU joint; one of {list(CMU_JOINTS)}")
    return MappingRow(joint, canonical, vals["upper_lower"], vals["limb_trunk"], vals["side"])


def read_mapping_file(path: str | os.PathLike) -> tuple[MappingRow, ...]:
    """Reads a mapping file (module documentation), rows in file order.

    Raises
    ------
    MappingFileError
        Naming the file and line (CSV) or entry (JSON) and what was expected.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> f = pathlib.Path(tempfile.mkdtemp()) / "map.csv"
    >>> _ = f.write_text("joint,canonical\\nBone_Thigh_L,lfemur\\nSword,\\n")
    >>> [(r.joint, r.canonical, r.placed) for r in read_mapping_file(f)]
    [('Bone_Thigh_L', 'lfemur', True), ('Sword', None, False)]
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8-sig")
    except OSError as e:
        raise MappingFileError(f"cannot read the mapping file {path}: {e.strerror or e}") from None
    rows: list
    if path.suffix.lower() == ".json":
        try:
            data = json.loads(text)
        except json.JSONDecodeError as e:
            raise MappingFileError(f"{path}:{e.lineno}:{e.colno}: not valid JSON: {e.msg}") from None
        if isinstance(data, Mapping):
            rows = []
            for k, v in data.items():
                if isinstance(v, Mapping):
                    rows.append({"joint": k, **v})
                elif v is None or isinstance(v, str):
                    rows.append({"joint": k, "canonical": v})
                else:
                    rows.append(v)
        elif isinstance(data, list):
            rows = data
        else:
            raise MappingFileError(f"{path}: a JSON mapping must be a list or an object")
        wheres = [f"{path}: entry {i + 1}" for i in range(len(rows))]
    else:
        reader = csv.DictReader(text.splitlines())
        fields = [f.strip() for f in (reader.fieldnames or [])]
        classes = [c for c in _CLASSES if c in fields]
        if "joint" not in fields or (0 < len(classes) < 3) or ("canonical" not in fields and not classes):
            missing = sorted(({"joint"} - set(fields)) | (set(_CLASSES) - set(fields) if classes else set()))
            raise MappingFileError(
                f"{path}: the CSV header must have joint and canonical, or joint,upper_lower,limb_trunk,side, "
                f"or all five; missing {missing or ['canonical']}"
            )
        rows = [{(k or "").strip(): v for k, v in r.items()} for r in reader]
        wheres = [f"{path}:{i + 2}" for i in range(len(rows))]
    out: list[MappingRow] = []
    seen: set[str] = set()
    for row, where in zip(rows, wheres, strict=True):
        if not isinstance(row, Mapping):
            raise MappingFileError(f"{where}: expected an object with joint and canonical (or the three classes)")
        r = mapping_row(row, where=where)
        if r.joint in seen:
            raise MappingFileError(f"{where}: joint {r.joint!r} is listed twice")
        seen.add(r.joint)
        out.append(r)
    return tuple(out)


def overrides_of(rows) -> tuple[JointOverride, ...]:
    """The rig layer's overrides from mapping rows (canonical joints, sides, joints left out)."""
    out = []
    for r in rows:
        side = r.side if r.side in ("left", "right") else None
        out.append(JointOverride(r.joint, r.canonical, side, placed=r.placed))
    return tuple(out)
