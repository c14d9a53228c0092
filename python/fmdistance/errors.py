"""Exceptions and warnings raised by fmdistance.

Every problem a user can cause is a subclass of :class:`FMDistanceError`, and
every problem in a file names the file and, where it can, the line and column.
"""

from __future__ import annotations

import os
from pathlib import Path

__all__ = [
    "FMDistanceError",
    "MotionFileError",
    "MotionFileNotFoundError",
    "UnsupportedFormatError",
    "NotMotionError",
    "OptionalDependencyError",
    "ParseError",
    "EmptyFileError",
    "FormatSyntaxError",
    "NumberError",
    "NonFiniteError",
    "TokenCountError",
    "FrameCountError",
    "FrameSequenceError",
    "MissingBoneError",
    "UnknownBoneError",
    "DuplicateBoneError",
    "EncodingError",
    "NotRegularFileError",
    "TooLargeError",
    "SkeletonMismatchError",
    "TooFewFramesError",
    "FMDistanceWarning",
    "AssumedValueWarning",
]


def show_path(path: str | os.PathLike | None) -> str:
    """A path as text, with undecodable bytes escaped rather than failing."""
    if path is None:
        return "<memory>"
    text = os.fsdecode(path) if not isinstance(path, Path) else str(path)
    return text.encode("utf-8", "backslashreplace").decode("utf-8") if _has_surrogates(text) else text


def _has_surrogates(text: str) -> bool:
    try:
        text.encode("utf-8")
    except UnicodeEncodeError:
        return True
    return False


class FMDistanceError(Exception):
    """Base class of every error fmdistance raises for bad input or arguments."""


class MotionFileError(FMDistanceError):
    """A problem with one motion file: ``path``, ``line`` and ``column`` say where.

    ``line`` and ``column`` are 1-based, or ``None`` when they do not apply.
    """

    def __init__(
        self,
        message: str,
        *,
        path: str | os.PathLike | None = None,
        line: int | None = None,
        column: int | None = None,
    ) -> None:
        self.message = message
        self.path = path
        self.line = line or None
        self.column = column or None
        super().__init__(str(self))

    def __str__(self) -> str:
        where = show_path(self.path)
        if self.line:
            where += f":{self.line}"
            if self.column:
                where += f":{self.column}"
        return f"{where}: {self.message}"

    def __reduce__(self):  # keep pickling (multiprocessing) working with keyword arguments
        return (_rebuild, (type(self), self.message, self.path, self.line, self.column))


def _rebuild(cls, message, path, line, column):
    return cls(message, path=path, line=line, column=column)


class MotionFileNotFoundError(MotionFileError, FileNotFoundError):
    """The file does not exist or cannot be opened."""


class UnsupportedFormatError(MotionFileError, ValueError):
    """The file is not a format fmdistance reads (.bvh, .amc with .asf, .npz, .c3d, compressed)."""


class NotMotionError(UnsupportedFormatError):
    """A file of a motion format that holds no motion, such as AMASS's ``shape.npz`` (betas only)."""


class OptionalDependencyError(FMDistanceError, ImportError):
    """A format needs an optional package that is not installed (the message says which extra)."""


class ParseError(MotionFileError, ValueError):
    """The bytes of the file do not follow its format."""


class EmptyFileError(ParseError):
    """The file holds nothing (or only blank lines)."""


class FormatSyntaxError(ParseError):
    """A keyword, brace or structure is not what the format requires."""


class NumberError(ParseError):
    """A value could not be read as a number."""


class NonFiniteError(NumberError):
    """A value is NaN or infinite."""


class TokenCountError(ParseError):
    """A line holds the wrong number of values."""


class FrameCountError(ParseError):
    """The declared frame count disagrees with the data by more than one frame."""


class FrameSequenceError(ParseError):
    """AMC frame numbers with a gap, a repeat or going backwards."""


class SkeletonMismatchError(ParseError):
    """The motion does not match its skeleton (an AMC and an ASF that do not belong together)."""


class MissingBoneError(SkeletonMismatchError):
    """An AMC frame lacks a bone that has degrees of freedom."""


class UnknownBoneError(SkeletonMismatchError):
    """An AMC frame names a bone the ASF does not define."""


class DuplicateBoneError(ParseError):
    """An AMC frame names the same bone twice."""


class EncodingError(ParseError):
    """Bytes that are not UTF-8 text where names or keywords are expected."""


class TooFewFramesError(MotionFileError, ValueError):
    """Fewer frames than the 5-frame filter and one velocity need (6)."""


class FMDistanceWarning(UserWarning):
    """Something was read, but not quite as the file said (see the message)."""


class AssumedValueWarning(FMDistanceWarning):
    """A value the file does not carry (frame rate, skeleton) was assumed."""


class NotRegularFileError(MotionFileError):
    """The path is a FIFO, a device, a socket or a folder, not a regular file: it is not read."""


class TooLargeError(MotionFileError, MemoryError):
    """Reading the file would take more memory than the limit allows (:func:`fmdistance.io.set_max_array_bytes`)."""


KIND_TO_ERROR: dict[str, type[MotionFileError]] = {
    "empty": EmptyFileError,
    "syntax": FormatSyntaxError,
    "number": NumberError,
    "non_finite": NonFiniteError,
    "token_count": TokenCountError,
    "frame_count": FrameCountError,
    "frame_sequence": FrameSequenceError,
    "missing_bone": MissingBoneError,
    "unknown_bone": UnknownBoneError,
    "duplicate_bone": DuplicateBoneError,
    "encoding": EncodingError,
    "not_regular": NotRegularFileError,
    "too_large": TooLargeError,
}
