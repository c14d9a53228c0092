"""Atomic file writes for figures and reports (a temporary file in the same folder, then renamed)."""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import IO

__all__ = ["atomic_write_bytes", "save_text"]


def _write_atomically(path: str | os.PathLike, mode: str, write: Callable[[IO], None]) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, mode, **({"encoding": "utf-8"} if "b" not in mode else {})) as f:
            write(f)
        os.chmod(tmp, 0o644)  # mkstemp makes 0600; a report is meant to be read
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def atomic_write_bytes(path: str | os.PathLike, write: Callable[[IO[bytes]], None]) -> Path:
    """Calls ``write(file)`` on a temporary binary file beside ``path``, then renames it to ``path``."""
    return _write_atomically(path, "wb", write)


def save_text(text: str, path: str | os.PathLike) -> Path:
    """Writes text (UTF-8) atomically: a temporary file in the same folder, then renamed.

    >>> import pathlib, tempfile
    >>> p = save_text("hello", pathlib.Path(tempfile.mkdtemp()) / "a" / "b.txt")
    >>> p.read_text(), oct(p.stat().st_mode & 0o777)
    ('hello', '0o644')
    """
    return _write_atomically(path, "w", lambda f: f.write(text))
