"""Where a command writes: one rule for every output path (``index -o``, ``report -o``, ``energy -o``,
``demo --out``).

fmdistance creates the output itself (a file, or a report's or demo's folder) but never the folders
above it: a missing parent folder is refused (a typo would otherwise scatter files), as is an output
that is the wrong kind of thing (a folder where a file is wanted, a file or a device where a folder is
wanted, a device such as ``/dev/null`` where a file is renamed into place).
"""

from __future__ import annotations

import os
from pathlib import Path

from .errors import FMDistanceError, show_path

__all__ = ["output_file", "output_folder"]


def _parent(p: Path, given) -> None:
    parent = p.parent if str(p.parent) else Path(".")
    if not parent.is_dir():
        what = "is not a folder" if parent.exists() else "does not exist"
        raise FMDistanceError(
            f"the folder of {show_path(given)} ({show_path(parent)}) {what}: fmdistance creates the output, "
            "not the folders above it"
        )


def output_file(path: str | os.PathLike, what: str = "output", example: str = "out.png") -> Path:
    """``path`` as a file to write (atomically: a temporary file beside it, then renamed).

    Raises
    ------
    FMDistanceError
        For a folder, a device or other non-regular file, or a missing parent folder.
    """
    p = Path(path)
    if p.is_dir():
        raise FMDistanceError(f"{what} {show_path(path)} is a folder: give a file name, such as "
                              f"{show_path(p / example)}")  # fmt: skip
    if p.exists() and not p.is_file():
        raise FMDistanceError(f"{what} {show_path(path)} is not a regular file (a device or a pipe): give a file name")
    _parent(p, path)
    return p


def output_folder(path: str | os.PathLike, what: str = "output folder") -> Path:
    """``path`` as a folder to write into (created when missing; its parent must exist).

    Raises
    ------
    FMDistanceError
        For a file or a device, or a missing parent folder.
    """
    p = Path(path)
    if p.exists() and not p.is_dir():
        kind = "a file" if p.is_file() else "not a folder (a device or a pipe)"
        raise FMDistanceError(f"{what} {show_path(path)} is {kind}: give a folder, new or existing")
    if not p.exists():
        _parent(p, path)
    return p
