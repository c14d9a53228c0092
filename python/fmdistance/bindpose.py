"""Leading bind-pose (T-pose) frames: found on the take itself, dropped by default.

Many exports (CMU's BVH conversions, MotionBuilder, Maya, Blender) start with one or
more frames of a bind pose that is not part of the motion. The jump from it into the
first real frame can dominate a joint's energy. The rule, on the take alone:

* the pose change of a frame-to-frame step is the sum over joints of the chord
  ``|q(i+1) - q(i)| = 2 sin(angle / 4)`` of each joint's rotation, and the take's
  *typical speed* is the median step times the frame rate (from a histogram of every
  step, kept by the core in one pass);
* the first :data:`HEAD` frames are split at each step ``t``: frames ``0..t`` are a bind
  pose when no frame after the split (within the head) comes within ``GAP_SECONDS`` of
  typical motion of any frame before it, i.e. the pose jumps far outside the take's own
  motion *and never comes back* (a capture glitch jumps back, a bind pose does not);
* the latest such split wins, and at most half the take (and never so much that fewer
  than ``MIN_FRAMES`` remain) is dropped.

On the CMU files here the gap is 18 to 127 typical 120-fps steps for the BVH T-pose
frame, and at most 10 for anything at the start of an AMC take (which has no bind pose);
:data:`GAP_SECONDS` sits between the two (13 steps at 120 fps), and scales with the
frame rate, because the rule compares the jump with how far the take moves in that time
(with a floor of ``MIN_GAP_STEPS`` steps, and no detection below ``MIN_FPS``, where frames are
keyframes or the rate is wrong).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import _core

__all__ = ["BindPose", "detect_bind_pose", "GAP_SECONDS", "HEAD", "MIN_FPS", "MIN_GAP_STEPS", "pose_change_quantile"]

#: Frames at the start of a take the core keeps apart, so any number of them can be dropped.
HEAD = int(_core.HEAD)
#: A bind pose is farther from every later frame than the take's typical motion in this time.
GAP_SECONDS = 0.11
#: ... and never closer than this many typical steps, whatever the frame rate.
MIN_GAP_STEPS = 4.0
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
        How far the kept frames stay from the dropped ones, in typical steps of the take.
    threshold : float
        The gap a bind pose needs, in the same unit (``GAP_SECONDS`` times the frame rate).
    """

    frames: int
    gap: float
    threshold: float

    def message(self) -> str:
        f = "frame" if self.frames == 1 else "frames"
        return (
            f"dropped {self.frames} leading bind-pose {f}: the pose jumps {self.gap:.0f} typical steps away "
            f"(a bind pose needs {self.threshold:.0f}) and never comes back; --keep-leading-frames keeps them"
        )


def pose_change_quantile(hist: np.ndarray, zero: int, q: float) -> float:
    """A quantile of the frame-to-frame pose change from the core's histogram (bin centres)."""
    counts = np.concatenate([[zero], np.asarray(hist, dtype=np.int64)])
    total = int(counts.sum())
    if total == 0:
        return 0.0
    i = int(np.searchsorted(np.cumsum(counts), q * total))
    return 0.0 if i == 0 else float(2.0 ** ((i - 1 + 0.5) / _BINS - _MIN_OCTAVE))


def _chords(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(A, B) pose distance between frames: the sum over joints of 2 sin(angle / 4) of R_a^T R_b."""
    # cos(angle) from the trace of R_a^T R_b, per joint: a batched product over joints
    tr = np.ascontiguousarray(a.transpose(1, 0, 2)) @ np.ascontiguousarray(b.transpose(1, 2, 0))  # (J, A, B)
    cos = np.clip((tr - 1.0) / 2.0, -1.0, 1.0)
    half = np.sqrt((1.0 + cos) / 2.0)  # cos(angle / 2)
    return (2.0 * np.sqrt(np.maximum(0.0, (1.0 - half) / 2.0))).sum(axis=0)


def detect_bind_pose(res: dict, fps: float, *, min_frames: int) -> BindPose:
    """How many leading frames of a profiled take are a bind pose (see the module doc).

    ``res`` is the core's result dict (``pose_change_*`` and ``head_rotation``).
    """
    n = int(res["n_frames"])
    rot = np.asarray(res["head_rotation"], dtype=float)
    typical = pose_change_quantile(res["pose_change_hist"], int(res["pose_change_zero"]), 0.5)
    threshold = max(GAP_SECONDS * float(fps), MIN_GAP_STEPS)
    degenerate = rot.ndim != 3 or rot.shape[1] == 0 or len(rot) < 2
    if fps < MIN_FPS or degenerate or typical <= 0.0 or not np.isfinite(typical):
        return BindPose(0, 0.0, threshold)
    limit = min(len(rot) - 1, n // 2, n - min_frames)
    steps = np.asarray(res["pose_change_head"], dtype=float)[: max(limit, 0)] / typical
    # the gap after frame t is at most the step from t to t + 1 (the same chord sum), so only
    # steps that jump that far can end a bind pose; the latest one that never comes back wins
    for t in np.flatnonzero(steps >= threshold * (1 - 1e-9))[::-1]:
        t = int(t)
        gap = float(_chords(rot[: t + 1], rot[t + 1 :]).min()) / typical
        if gap >= threshold:
            return BindPose(t + 1, gap, threshold)
    return BindPose(0, 0.0, threshold)
