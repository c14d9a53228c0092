"""ASF reader (Acclaim skeleton): units, root order/axis, bones, hierarchy.

Limits are read past and ignored. The result's :attr:`AsfSkeleton.layout` is
the bone order and value count of each AMC line, which the AMC reader needs.
"""

from __future__ import annotations

import math
import os
import re
import warnings
from dataclasses import dataclass
from pathlib import Path

from ..errors import (
    EmptyFileError,
    EncodingError,
    FMDistanceWarning,
    FormatSyntaxError,
    MotionFileError,
    NonFiniteError,
    NumberError,
    show_path,
)
from ..motion import Channel, Joint, Skeleton
from ._files import MAX_ASF_BYTES, MAX_NAME_CHARS, MAX_VALUE, read_regular
from ._open import compression_of, read_bytes

__all__ = ["AsfSkeleton", "read_asf", "parse_asf"]

_TOKEN = re.compile(r"\S+")

_DOF = {
    "tx": ("translation", "x"),
    "ty": ("translation", "y"),
    "tz": ("translation", "z"),
    "rx": ("rotation", "x"),
    "ry": ("rotation", "y"),
    "rz": ("rotation", "z"),
    "l": ("length", None),
}


@dataclass(frozen=True)
class Bone:
    name: str
    direction: tuple[float, float, float]
    length: float
    axis: tuple[float, float, float]
    axis_order: str
    dof: tuple[str, ...]
    line: int
    unknown: tuple[str, ...] = ()  # keywords of the bone that fmdistance does not know


@dataclass(frozen=True)
class AsfSkeleton:
    """An ASF file: the generic :class:`~fmdistance.motion.Skeleton` plus the AMC line layout."""

    skeleton: Skeleton
    #: (bone name, number of AMC values), root first, in ASF order.
    layout: tuple[tuple[str, int], ...]
    bones: tuple[Bone, ...]
    root_order: tuple[str, ...]
    root_axis: str
    path: Path | None
    name: str | None = None


class _Lines:
    def __init__(self, text: str, path) -> None:
        self.path = path
        self.rows = text.splitlines()
        self.i = 0

    def error(
        self, msg: str, cls=FormatSyntaxError, line: int | None = None, column: int | None = None
    ) -> MotionFileError:
        return cls(msg, path=self.path, line=line if line is not None else self.i, column=column)

    def column(self, line: int, tok: str) -> int | None:
        """1-based column of the first value token ``tok`` (not the leading keyword) on ``line``."""
        raw = self.rows[line - 1] if 0 < line <= len(self.rows) else ""
        for m in _TOKEN.finditer(raw.split("#", 1)[0]):
            if m.start() > 0 and raw[: m.start()].strip() and m.group() == tok:
                return m.start() + 1
        return None

    def next(self) -> tuple[int, list[str]] | None:
        while self.i < len(self.rows):
            raw = self.rows[self.i]
            self.i += 1
            body = raw.split("#", 1)[0].strip()
            if body:
                return self.i, body.split()
        return None

    def peek(self) -> list[str] | None:
        save = self.i
        got = self.next()
        self.i = save
        return got[1] if got else None


def _num(tok: str, lines: _Lines, line: int) -> float:
    try:
        v = float(tok)
    except ValueError:
        raise lines.error(f"malformed number '{tok}'", NumberError, line, lines.column(line, tok)) from None
    if not math.isfinite(v):
        raise lines.error(f"value '{tok}' is not a finite number", NonFiniteError, line, lines.column(line, tok))
    if abs(v) > MAX_VALUE:
        raise lines.error(
            f"value '{tok}' is out of range (at most {MAX_VALUE:g} in magnitude)", NumberError, line,
            lines.column(line, tok),
        )  # fmt: skip
    return v


def read_asf(path: str | os.PathLike) -> AsfSkeleton:
    """Reads an ASF file."""
    if isinstance(path, bytes):
        path = os.fsdecode(path)

    if compression_of(path) is not None:
        return parse_asf(read_bytes(path), path=path)
    raw = read_regular(path, MAX_ASF_BYTES)  # a FIFO or device is refused, not read
    return parse_asf(raw, path=path)


def parse_asf(data: bytes | str, *, path=None) -> AsfSkeleton:
    """Parses ASF text (bytes or str)."""
    if isinstance(data, bytes):
        body = data[3:] if data.startswith(b"\xef\xbb\xbf") else data
        try:
            text = body.decode("utf-8")
        except UnicodeDecodeError as e:
            line = body[: e.start].count(b"\n") + 1
            column = e.start - (body.rfind(b"\n", 0, e.start) + 1) + 1
            shown = body[e.start : e.start + 8].split(b"\n")[0].decode("utf-8", "backslashreplace")
            raise EncodingError(
                f"bytes that are not UTF-8 text: '{shown}'", path=path, line=line, column=column
            ) from None
    else:
        text = data
    if "\0" in text:
        line = text[: text.index("\0")].count("\n") + 1
        raise EncodingError("a NUL byte (binary data?)", path=path, line=line)
    lines = _Lines(text, path)
    if lines.peek() is None:
        raise EmptyFileError("the file is empty", path=path)

    angle_unit = "deg"
    length_scale = 1.0
    root_order: tuple[str, ...] | None = None
    root_axis = "XYZ"
    root_position = (0.0, 0.0, 0.0)
    bones: list[Bone] = []
    hierarchy: list[tuple[int, list[str]]] = []
    name = None
    seen_bonedata = False

    got = lines.next()
    while got is not None:
        ln, toks = got
        key = toks[0].lower()
        if not key.startswith(":"):
            raise lines.error(f"expected a ':section' keyword, found '{toks[0]}'", line=ln)
        if key == ":units":
            while (p := lines.peek()) is not None and not p[0].startswith(":"):
                ln2, t = lines.next()
                if len(t) < 2:
                    raise lines.error(f"'{t[0]}' without a value in :units", line=ln2)
                if t[0].lower() == "length":
                    length_scale = _num(t[1], lines, ln2)
                elif t[0].lower() == "angle":
                    unit = t[1].lower()
                    if unit not in ("deg", "rad"):
                        raise lines.error(f"angle unit must be 'deg' or 'rad', found '{t[1]}'", line=ln2)
                    angle_unit = unit
        elif key == ":root":
            while (p := lines.peek()) is not None and not p[0].startswith(":"):
                ln2, t = lines.next()
                field = t[0].lower()
                if field == "order":
                    root_order = tuple(x.lower() for x in t[1:])
                    for x in root_order:
                        if x not in _DOF or x == "l":
                            raise lines.error(f"unknown root channel '{x}' in order", line=ln2)
                    if len(set(root_order)) != len(root_order):
                        raise lines.error("a root channel listed twice in order", line=ln2)
                elif field == "axis":
                    if len(t) != 2 or sorted(t[1].upper()) != ["X", "Y", "Z"]:
                        raise lines.error("root axis must be an order such as XYZ", line=ln2)
                    root_axis = t[1].upper()
                elif field == "position":
                    if len(t) != 4:
                        raise lines.error("root position needs 3 numbers", line=ln2)
                    root_position = tuple(_num(x, lines, ln2) for x in t[1:])
        elif key == ":bonedata":
            seen_bonedata = True
            while (p := lines.peek()) is not None and not p[0].startswith(":"):
                bones.append(_bone(lines))
        elif key == ":hierarchy":
            got = lines.next()
            if got is None or got[1][0].lower() != "begin":
                raise lines.error("':hierarchy' must start with 'begin'")
            while True:
                got = lines.next()
                if got is None:
                    raise lines.error("':hierarchy' without 'end'")
                if got[1][0].lower() == "end":
                    break
                hierarchy.append(got)
        elif key == ":name":
            name = " ".join(toks[1:]) or None
        else:
            # :version, :documentation and anything else: skip its body
            while (p := lines.peek()) is not None and not p[0].startswith(":"):
                lines.next()
        got = lines.next()

    if root_order is None:
        raise FormatSyntaxError("no ':root' section with an 'order' line", path=path)
    if not seen_bonedata:
        raise FormatSyntaxError("no ':bonedata' section", path=path)
    unknown = sorted({k for b in bones for k in b.unknown})
    if unknown:  # once per file, not per bone

        first = min(b.line for b in bones if b.unknown)
        warnings.warn(
            f"{show_path(path)}:{first}: bone keyword(s) {', '.join(repr(k) for k in unknown[:8])} not known "
            f"(known: {', '.join(_BONE_KEYS)}): skipped",
            FMDistanceWarning,
            stacklevel=3,
        )
    return _build(bones, hierarchy, root_order, root_axis, root_position, angle_unit, length_scale, path, name)


#: The keywords of an ASF bone (others are skipped with one warning per file).
_BONE_KEYS = ("id", "name", "direction", "length", "axis", "dof", "limits", "bodymass", "cofmass")


def _bone(lines: _Lines) -> Bone:
    ln, toks = lines.next()
    if toks[0].lower() != "begin":
        raise lines.error(f"expected 'begin' of a bone, found '{toks[0]}'", line=ln)
    start = ln
    fields: dict[str, tuple[int, list[str]]] = {}
    while True:
        got = lines.next()
        if got is None:
            raise lines.error("bone without 'end'", line=start)
        ln, t = got
        k = t[0].lower()
        if k == "end":
            break
        if k in ("begin",) or k.startswith(":"):
            raise lines.error(f"'{t[0]}' inside a bone (missing 'end'?)", line=ln)
        if k.startswith("("):
            continue  # continuation of limits
        fields[k] = (ln, t[1:])
    if "name" not in fields or not fields["name"][1]:
        raise lines.error("bone without a name", line=start)
    name = fields["name"][1][0]
    if len(name) > MAX_NAME_CHARS:
        raise lines.error(f"bone name of {len(name)} characters (at most {MAX_NAME_CHARS})", line=fields["name"][0])

    def vec(key: str, default: tuple[float, float, float]) -> tuple[float, float, float]:
        if key not in fields:
            return default
        fl, vals = fields[key]
        if len(vals) < 3:
            raise lines.error(f"bone '{name}': '{key}' needs 3 numbers", line=fl)
        return tuple(_num(v, lines, fl) for v in vals[:3])

    direction = vec("direction", (0.0, 0.0, 0.0))
    length = 0.0
    if "length" in fields:
        fl, vals = fields["length"]
        if not vals:
            raise lines.error(f"bone '{name}': 'length' needs a number", line=fl)
        length = _num(vals[0], lines, fl)
    axis = vec("axis", (0.0, 0.0, 0.0))
    axis_order = "XYZ"
    if "axis" in fields and len(fields["axis"][1]) >= 4:
        axis_order = fields["axis"][1][3].upper()
        if sorted(axis_order) != ["X", "Y", "Z"]:
            raise lines.error(f"bone '{name}': axis order must be like XYZ", line=fields["axis"][0])
    dof: tuple[str, ...] = ()
    if "dof" in fields:
        fl, vals = fields["dof"]
        dof = tuple(v.lower() for v in vals)
        for d in dof:
            if d not in _DOF:
                raise lines.error(f"bone '{name}': unknown dof '{d}'", line=fl)
        if len(set(dof)) != len(dof):
            raise lines.error(f"bone '{name}': a dof listed twice", line=fl)
    return Bone(name, direction, length, axis, axis_order, dof, start, tuple(k for k in fields if k not in _BONE_KEYS))


def _composition(axes_in_application_order: str) -> str:
    # ASF/AMC lists axes in the order they are applied; R = R_last ... R_first
    return axes_in_application_order[::-1]


def _build(bones, hierarchy, root_order, root_axis, root_position, angle_unit, length_scale, path, name):
    names = ["root"] + [b.name for b in bones]
    if len(set(names)) != len(names):
        i = next(i for i, n in enumerate(names) if n in names[:i])
        raise FormatSyntaxError(f"bone name '{names[i]}' defined twice", path=path, line=bones[i - 1].line)
    index = {n: i for i, n in enumerate(names)}
    parent: dict[int, int] = {}
    parent_line: dict[int, int] = {}
    for ln, toks in hierarchy:
        for t in toks:
            if t not in index:
                raise FormatSyntaxError(f"':hierarchy' names unknown bone '{t}'", path=path, line=ln)
        p = index[toks[0]]
        for child in toks[1:]:
            c = index[child]
            if c in parent or c == 0:
                raise FormatSyntaxError(f"bone '{child}' has two parents", path=path, line=ln)
            parent[c] = p
            parent_line[c] = ln
    for i in range(1, len(names)):
        if i not in parent:
            line = bones[i - 1].line
            raise FormatSyntaxError(f"bone '{names[i]}' is not in ':hierarchy'", path=path, line=line)
    # no cycles: every bone must reach the root
    for i in range(1, len(names)):
        seen, j = set(), i
        while j != 0:
            if j in seen:
                raise FormatSyntaxError(
                    f"':hierarchy' has a cycle through '{names[i]}'", path=path, line=parent_line[i]
                )
            seen.add(j)
            j = parent[j]

    channels: list[Channel] = []
    layout: list[tuple[str, int]] = []
    joints: list[Joint] = []
    root_cols = []
    for d in root_order:
        root_cols.append(len(channels))
        kind, axis = _DOF[d]
        channels.append(Channel("root", kind, axis))
    root_rot = "".join(a for a in root_axis if ("r" + a.lower()) in root_order)
    joints.append(
        Joint(
            "root",
            None,
            tuple(root_position),
            tuple(root_cols),
            _composition(root_rot),
            (),
            ((0.0, 0.0, 0.0), root_axis),
        )
    )
    layout.append(("root", len(root_order)))
    ends = {0: (0.0, 0.0, 0.0)}
    for i, b in enumerate(bones, start=1):
        ends[i] = tuple(d * b.length for d in b.direction)
    has_child = set(parent.values())
    for i, b in enumerate(bones, start=1):
        cols = []
        rot = ""
        for d in b.dof:
            cols.append(len(channels))
            kind, axis = _DOF[d]
            channels.append(Channel(b.name, kind, axis))
            if kind == "rotation":
                rot += axis.upper()
        p = parent[i]
        offset = ends[p] if p != 0 else (0.0, 0.0, 0.0)
        end_sites = () if i in has_child else (ends[i],)
        joints.append(Joint(b.name, p, offset, tuple(cols), _composition(rot), end_sites, (b.axis, b.axis_order)))
        layout.append((b.name, len(b.dof)))
    skel = Skeleton(
        joints=tuple(joints),
        channels=tuple(channels),
        angle_unit=angle_unit,
        length_unit=f"ASF units (:units length {length_scale:g})",
        length_scale=length_scale,
    )
    return AsfSkeleton(skel, tuple(layout), tuple(bones), root_order, root_axis, Path(path) if path else None, name)
