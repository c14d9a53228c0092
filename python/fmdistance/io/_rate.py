"""Frame-rate policy shared by the readers."""

from __future__ import annotations

from .. import _core
from ..errors import FMDistanceError, NumberError

#: Frame rate assumed when a file carries none (AMC) and none is given: CMU's usual rate.
DEFAULT_FPS = 120.0
#: A BVH ``Frame Time`` outside these seconds is refused (unless a rate is given), as is a rate
#: given outside their inverse: 100 kHz to one frame an hour (the Rust core holds the same bounds).
MIN_FRAME_TIME = 1e-5
MAX_FRAME_TIME = 3600.0
MAX_FPS = 1.0 / MIN_FRAME_TIME
MIN_FPS = 1.0 / MAX_FRAME_TIME


def fps_from_frame_time(frame_time: float) -> tuple[float, bool]:
    """The frame rate a BVH ``Frame Time`` means, and whether it was snapped.

    Truncated fractions such as ``0.033333`` or ``0.0083333`` snap to the whole
    rate they stand for (30, 120) when within a relative 1e-4; other values are
    kept as they are. (The rule lives in the Rust core, which profiles BVH files
    at this rate.)

    >>> fps_from_frame_time(0.0083333)
    (120.0, True)
    >>> fps_from_frame_time(0.04)
    (25.0, False)
    >>> round(fps_from_frame_time(1 / 29.97)[0], 2)
    29.97
    """
    return _core.fps_from_frame_time(float(frame_time))


def check_fps(fps: float | None, path) -> float | None:
    if fps is None:
        return None
    try:
        value = float(fps)
    except (TypeError, ValueError):
        raise FMDistanceError(f"fps must be a number, got {fps!r} (for {path})") from None
    if not (value > 0 and value < float("inf")):
        raise FMDistanceError(f"fps must be a positive number, got {fps!r} (for {path})")
    if not MIN_FPS <= value <= MAX_FPS:
        raise FMDistanceError(
            f"fps {fps!r} is outside {MIN_FPS:.3g} to {MAX_FPS:g} (one frame an hour to 100 kHz) (for {path})"
        )
    return value


def check_frame_time(header: dict, path) -> None:
    """Refuses a BVH ``Frame Time`` outside :data:`MIN_FRAME_TIME` to :data:`MAX_FRAME_TIME`, naming its line."""
    t = float(header["frame_time"])
    if not MIN_FRAME_TIME <= t <= MAX_FRAME_TIME:
        raise NumberError(
            f"Frame Time {header['frame_time_text']} s (a rate of {1.0 / t:.3e} fps) is outside "
            f"{MIN_FRAME_TIME:g} to {MAX_FRAME_TIME:g} s: the file's rate cannot be right; give the rate (fps=)",
            path=path,
            line=header.get("header_lines"),
            column=header.get("frame_time_column"),
        )
