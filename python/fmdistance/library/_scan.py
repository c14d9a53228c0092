"""Finding motion files under folders."""

from __future__ import annotations

import os
import stat
import zipfile
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

from ..errors import FMDistanceError, show_path
from ..io import _formats
from ..io._files import not_regular_reason
from ..io._open import inner_name
from ..io.fbx import fbx_takes, may_hold_several_takes
from ..io.gltf import gltf_takes
from ..io.npz import is_motion_npz
from ._store import absolute

__all__ = ["FoundFile", "find_motion_files", "MOTION_SUFFIXES"]

#: File suffixes indexed (case-insensitive) and the format each means; each also with a
#: compression suffix (``.bvh.gz``, ``.amc.bz2``, ``.npz.xz``), and a ``.zip`` holding one of them.
MOTION_SUFFIXES = _formats.extensions()  # the format registry: .amc .bvh .npz .c3d .fbx .glb .gltf
_PACKED = (".gz", ".bz2", ".xz")


@dataclass(frozen=True)
class FoundFile:
    """A motion file found under a root."""

    #: Absolute path (symbolic links not resolved).
    path: str
    #: Absolute path of the root it was found under.
    root: str
    #: Path relative to the root, with ``/`` separators.
    rel: str
    format: str


def _encodable(path: str) -> bool:
    try:
        path.encode("utf-8")
    except UnicodeEncodeError:
        return False
    return True


def _format_of(name: str) -> str | None:
    stem, ext = os.path.splitext(name)
    if ext.lower() in _PACKED:
        ext = os.path.splitext(stem)[1]
    return MOTION_SUFFIXES.get(ext.lower())


def _check(path: str, name: str) -> tuple[str | None, str | None]:
    """(format, None) for a motion file; (None, note) for one skipped with a note; (None, None) otherwise.

    A ``.zip`` counts when it holds one motion file; an ``.npz`` when it holds a motion (not
    AMASS's ``shape.npz``). Both are told from the archive's list of members only.
    """
    fmt = _format_of(name)
    if fmt is None and name.lower().endswith(".zip"):
        try:
            fmt = _format_of(inner_name(path))
        except FMDistanceError as e:
            inner = [n for n in _zip_names(path) if _format_of(n)]
            return None, (f"{show_path(path)}: skipped, {getattr(e, 'message', e)}" if inner else None)
    if fmt == "npz":
        ok, why = is_motion_npz(path)
        if not ok:
            return None, f"{show_path(path)}: skipped, {why}"
    return fmt, None


def _zip_names(path: str) -> list[str]:
    try:
        with zipfile.ZipFile(path) as zf:
            return zf.namelist()
    except (OSError, zipfile.BadZipFile):
        return []


def takes_of(path: str, fmt: str) -> list[str]:
    """The takes of a file whose format may hold several (FBX stacks, glTF animations), when it has
    more than one; else ``[]`` (the file is one entry). A file that cannot be read is one entry,
    whose error its profile records."""
    f = _formats.by_name(fmt)
    if f is None or not f.takes:
        return []
    try:
        if fmt == "fbx":
            names = [t.name for t in fbx_takes(path)] if may_hold_several_takes(path) else []
        else:
            names = gltf_takes(path)
    except (FMDistanceError, OSError):
        return []
    return names if len(names) > 1 and len(set(names)) == len(names) else []


def _add(seen: dict[str, FoundFile], path: str, root: str, rel: str, fmt: str) -> None:
    """One entry per take of a file of several (``walk.fbx#Run``), else one for the file."""
    if path in seen:
        return
    takes = takes_of(path, fmt)
    if not takes:
        seen[path] = FoundFile(path, root, rel, fmt)
    for t in takes:
        seen.setdefault(f"{path}#{t}", FoundFile(f"{path}#{t}", root, f"{rel}#{t}", fmt))


def _rel(path: str, top: str) -> str:
    """``path`` (found under ``top``) relative to it, with ``/`` separators."""
    prefix = top.rstrip(os.sep) + os.sep
    if os.sep == "/" and path.startswith(prefix):
        return path[len(prefix) :]  # os.walk joins under top: no normalising needed
    return Path(os.path.relpath(path, top)).as_posix()


def find_motion_files(roots: Iterable[str | os.PathLike]) -> tuple[list[FoundFile], list[str]]:
    """The motion files under ``roots`` (``.amc``, ``.bvh``, ``.npz``, ``.c3d``, also compressed,
    see :data:`MOTION_SUFFIXES`), and notes on folders that could not be read and files skipped.

    Folders are walked recursively in sorted order; hidden files and folders
    (names starting with ``.``) are skipped, symbolic links to folders are not
    followed, and so are files whose names are not valid UTF-8 and paths that
    are not regular files, such as a FIFO or a link to a device (a note says
    which: reading them could hang or never end). A root may also be a single
    motion file. A file reached from two
    roots is listed once, under the first.

    Raises
    ------
    FMDistanceError
        When no roots are given or a root does not exist: a mistyped or
        unmounted folder must not look like a folder whose files were deleted.
    """
    roots = list(roots)
    if not roots:
        raise FMDistanceError("no folders to index were given")
    seen: dict[str, FoundFile] = {}
    notes: list[str] = []
    for root in roots:
        top = absolute(root)
        if os.path.isfile(top):
            fmt, note = _check(top, os.path.basename(top))
            if fmt is None:
                if note:
                    notes.append(note)
                    continue
                raise FMDistanceError(f"{root} is not a folder or a motion file ({', '.join(MOTION_SUFFIXES)})")
            _add(seen, top, os.path.dirname(top), os.path.basename(top), fmt)
            continue
        if not os.path.isdir(top):
            try:
                reason = not_regular_reason(os.stat(top).st_mode)
            except OSError:
                reason = None
            if reason is not None:
                raise FMDistanceError(f"{root} is {reason}")
            raise FMDistanceError(f"{root} does not exist (or is not a folder)")

        def onerror(e: OSError) -> None:
            notes.append(f"{e.filename}: folder skipped, {e.strerror or e}")

        for folder, dirs, files in os.walk(top, onerror=onerror):
            dirs[:] = sorted(d for d in dirs if not d.startswith("."))
            for name in sorted(files):
                if name.startswith("."):
                    continue
                path = os.path.join(folder, name)
                fmt, note = _check(path, name)
                if note:
                    notes.append(note)
                if fmt is None:
                    continue
                if not _encodable(path):
                    notes.append(f"{show_path(path)}: skipped, the name is not valid UTF-8 (it cannot be stored)")
                    continue
                try:
                    mode = os.stat(path).st_mode  # links followed: a link to a take is a take
                except OSError:
                    mode = stat.S_IFREG  # missing or unreadable: recorded with its reason when read
                reason = not_regular_reason(mode)
                if reason is not None:
                    notes.append(f"{show_path(path)}: skipped, {reason}")
                    continue
                _add(seen, path, top, _rel(path, top), fmt)
    return sorted(seen.values(), key=lambda f: f.path), notes
