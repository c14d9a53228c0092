"""Atomic file writes for figures and reports: thin wrappers of :func:`fmdistance.io.writers.atomic_write`."""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path
from typing import IO

from ..io.writers import atomic_write

__all__ = ["atomic_write_bytes", "save_text"]


def atomic_write_bytes(path: str | os.PathLike, write: Callable[[IO[bytes]], None]) -> Path:
    """Calls ``write(file)`` on a temporary binary file beside ``path`` (folders made as needed),
    then renames it to ``path`` (see :func:`~fmdistance.io.writers.atomic_write`)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_write(path, "wb") as f:
        write(f)
    return path


def save_text(text: str, path: str | os.PathLike) -> Path:
    """Writes text (UTF-8) atomically, making folders as needed.

    >>> import pathlib, tempfile
    >>> p = save_text("hello", pathlib.Path(tempfile.mkdtemp()) / "a" / "b.txt")
    >>> p.read_text(), oct(p.stat().st_mode & 0o777)
    ('hello', '0o644')
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_write(path, "w") as f:
        f.write(text)
    return path
