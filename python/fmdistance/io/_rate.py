"""Frame-rate policy shared by the readers."""

from __future__ import annotations

#: Frame rate assumed when a file carries none (AMC) and none is given: CMU's usual rate.
DEFAULT_FPS = 120.0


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
    from .. import _core

    return _core.fps_from_frame_time(float(frame_time))


def check_fps(fps: float | None, path) -> float | None:
    from ..errors import FMDistanceError

    if fps is None:
        return None
    try:
        value = float(fps)
    except (TypeError, ValueError):
        raise FMDistanceError(f"fps must be a number, got {fps!r} (for {path})") from None
    if not (value > 0 and value < float("inf")):
        raise FMDistanceError(f"fps must be a positive number, got {fps!r} (for {path})")
    return value
