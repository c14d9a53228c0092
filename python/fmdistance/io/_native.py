"""Calls into the Rust core, turning its errors into fmdistance errors with the path."""

from __future__ import annotations

import os
from collections.abc import Callable
from typing import TypeVar

from .. import _core
from ..errors import KIND_TO_ERROR, MotionFileError, MotionFileNotFoundError

T = TypeVar("T")


def call(path: str | os.PathLike | None, fn: Callable[..., T], *args, **kwargs) -> T:
    try:
        return fn(*args, **kwargs)
    except _core.CoreParseError as e:
        kind, message, line, column = e.args
        raise KIND_TO_ERROR[kind](message, path=path, line=line, column=column) from None
    except FileNotFoundError as e:
        raise MotionFileNotFoundError("no such file", path=path) from e
    except IsADirectoryError as e:
        raise MotionFileError("is a directory, not a motion file", path=path) from e
    except PermissionError as e:
        raise MotionFileError("permission denied", path=path) from e
    except OSError as e:
        raise MotionFileError(f"cannot be read: {e.strerror or e}", path=path) from e
