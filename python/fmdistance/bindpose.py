"""Leading bind-pose (T-pose) frames: found on the take itself, dropped by default.

Many exports (CMU's BVH conversions, MotionBuilder, Maya, Blender) start with one or
more frames of a bind pose that is not part of the motion. The jump from it into the
first real frame can dominate a joint's energy. A bind pose is known by its nature, not
by a threshold in time: it is a pose the take leaves by **one discontinuous step**, far
larger than every step of the take near it, and never comes back to. A take that starts
from rest and then moves (however fast) has no such step: its first steps grow smoothly.

The rule, on the take alone:

* the pose change of a frame-to-frame step is the sum over joints of the chord
  ``|q(i+1) - q(i)| = 2 sin(angle / 4)`` of each joint's rotation; the take's *typical step*
  is the median of every step (from a histogram the core keeps in one pass);
* step ``t`` (from frame ``t`` to ``t + 1``, within the first :data:`HEAD` frames) ends a bind
  pose of frames ``0..t`` when it is at least :data:`JUMP_RATIO` times the steps near it: every
  step before it (the bind pose itself is still) and every one within :data:`NEAR_SECONDS` after
  it (at least :data:`NEAR_MIN_STEPS`; for a jump of :data:`GLARING_TYPICAL_STEPS` typical steps
  or more, their median, so that a glitch frame right after a bind pose does not hide it), at
  least :data:`MIN_TYPICAL_STEPS` typical steps, and
  no later frame in the head comes back nearer to frames ``0..t`` than :data:`COME_BACK_SHARE` of
  the jump (a capture glitch jumps back, a bind pose does not);
* the latest such step wins, and at most half the take (and never so much that fewer
  than ``min_frames`` remain) is dropped. Below :data:`MIN_FPS` (keyframes, or a wrong
  rate) nothing is dropped.

On the CMU BVH files here the T-pose jump is 18 to 127 typical steps and several times the
largest step after it; a take that starts still and raises both arms in 0.3 s at 30 fps has
steps that grow from zero (ratio about 1), and its frames are all kept.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import _core

__all__ = [
    "BindPose", "detect_bind_pose", "HEAD", "MIN_FPS", "JUMP_RATIO", "MIN_TYPICAL_STEPS", "NEAR_SECONDS",
    "NEAR_MIN_STEPS", "COME_BACK_SHARE", "GLARING_TYPICAL_STEPS", "pose_change_quantile",
]  # fmt: skip

#: Frames at the start of a take the core keeps apart, so any number of them can be dropped.
HEAD = int(_core.HEAD)
#: The step out of a bind pose is at least this many times every step near it.
JUMP_RATIO = 4.0
#: ... and at least this many typical (median) steps of the take.
MIN_TYPICAL_STEPS = 4.0
#: A jump this many typical steps or more is compared with the median of the steps after it.
GLARING_TYPICAL_STEPS = 15.0
#: "Near it": every step before it and those within this time after it ...
NEAR_SECONDS = 0.1
#: ... at least this many steps after it, whatever the frame rate.
NEAR_MIN_STEPS = 3
#: No later frame comes back nearer to the bind pose than this share of the jump.
COME_BACK_SHARE = 0.5
#: Below this rate frames are keyframes or the rate is wrong (:mod:`fmdistance.checks`): no detection.
MIN_FPS = 10.0
_BINS = int(_core.POSE_BINS_PER_OCTAVE)
_MIN_OCTAVE = int(_core.POSE_MIN_OCTAVE)


@dataclass(frozen=True)
class BindPose:
    """What :func:`detect_bind_pose` found.

    Attributes
    ----------
    frames : int
        Leading frames to drop (0: none).
    gap : float
        The jump out of the bind pose, in typical (median) steps of the take.
    threshold : float
        The jump over the largest step near it (a bind pose needs :data:`JUMP_RATIO`).
    """

    frames: int
    gap: float
    threshold: float

    def message(self) -> str:
        f = "frame" if self.frames == 1 else "frames"
        return (
            f"dropped {self.frames} leading bind-pose {f}: the pose jumps away in one step of {self.gap:.0f} "
            f"typical steps, {self.threshold:.0f} times any step near it, and never comes back; "
            "--keep-leading-frames keeps them"
        )


def pose_change_quantile(hist: np.ndarray, zero: int, q: float) -> float:
    """A quantile of the frame-to-frame pose change from the core's histogram (bin centres)."""
    counts = np.concatenate([[zero], np.asarray(hist, dtype=np.int64)])
    total = int(counts.sum())
    if total == 0:
        return 0.0
    i = int(np.searchsorted(np.cumsum(counts), q * total))
    return 0.0 if i == 0 else float(2.0 ** ((i - 1 + 0.5) / _BINS - _MIN_OCTAVE))


#: The rule's constants in the order the native core takes them.
_RULE = (JUMP_RATIO, MIN_TYPICAL_STEPS, GLARING_TYPICAL_STEPS, NEAR_SECONDS, NEAR_MIN_STEPS, COME_BACK_SHARE, MIN_FPS)


def detect_bind_pose(res: dict, fps: float, *, min_frames: int) -> BindPose:
    """How many leading frames of a profiled take are a bind pose (see the module doc).

    ``res`` is the core's result dict (``pose_change_*`` and ``head_rotation``). The rule runs in the
    native core (``_core.bind_pose``; its NumPy statement, ``tests/naive.py``, is checked against it).
    """
    frames, gap, threshold = _core.bind_pose(
        res["head_rotation"], res["pose_change_head"], res["pose_change_hist"], int(res["pose_change_zero"]),
        int(res["n_frames"]), float(fps), int(min_frames), _RULE,
    )  # fmt: skip
    return BindPose(frames, gap, threshold) if frames else _NONE


_NONE = BindPose(0, 0.0, 0.0)
