"""Checks of a take's frame rate and frames: say so when its energies cannot be right.

Energy grows with the square of the frame rate, so a wrong rate makes every
energy of a take wrong by a large factor, silently; and a file of sparse or held
keyframes has energies of its keyframes, not of a motion. These pure functions
turn a few facts about a take (its rate and where the rate came from, its frame
count, how much its frames change, its runs of repeated frames) into
:class:`~fmdistance.motion.Note` warnings with a ``kind`` code. The readers,
:func:`fmdistance.profile` and the library call them; the CLI prints the notes.

The checks and their thresholds (module constants):

``fps_out_of_range``
    The rate is below :data:`FPS_MIN` (10) or above :data:`FPS_MAX` (1,000)
    frames per second: outside what capture and animation use (film 24, video
    25-60, optical capture 60-480). Below the range, the message also says
    whether the frames change as little as densely sampled motion does (mean
    change per frame below :data:`KEYFRAME_STEP_MIN`): then the rate, not the
    motion, is most likely wrong (a ``Frame Time: 1.0`` written by a tool that
    never set it).
``keyframes``
    The rate is below :data:`FPS_MIN` *and* the frames change by
    :data:`KEYFRAME_STEP_MIN` (3 degrees) or more from one to the next on average:
    far fewer frames than sampled motion would have over the take's duration,
    each far from the one before: sparse keyframes. (Real 120 fps captures change
    by under 1.3 degrees per frame on average, CMU's fastest takes included, so
    the same motions sampled at 50 fps or faster stay below 3 degrees.)
``held_frames``
    A *hold* is a run of :data:`HOLD_MIN_RUN` (5, the smoothing window) or more
    frames equal to the frame before in every channel. Fires when there are at
    least :data:`HOLD_MIN_RUNS` (3) holds, they hold at least
    :data:`HOLD_MIN_SHARE` (half) of the frames, and at least half of all runs
    (a run: a frame and the frames after it equal to it) are holds, that is,
    the take mostly jumps from one hold straight to the next: keyframes held
    between changes (stepped keys, or a low-rate animation padded to a higher
    rate). A hold of the filter's width or longer cannot be smoothed over: the
    energies come from the jumps between keys. Sampled capture never repeats a
    whole frame for long (sensor noise); a held start or end pose is one or two
    holds, and an animation that pauses between smooth moves has far more
    moving frames (runs of one) than holds, so neither fires.

"The mean change per frame" is the mean, over the rotation channels that move
at all, of the mean absolute difference between consecutive frames, in degrees
(unwrapped, before smoothing). The profile's streaming pass in the Rust core
measures it, and the runs of repeated frames, in the same pass as the energies;
:meth:`FrameFacts.from_channels` measures the same, alone, for a
:class:`~fmdistance.Motion` in memory (``tests/naive.py`` holds the NumPy
reference both are checked against).
"""

from __future__ import annotations

import math
import operator
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from . import _core
from .motion import Motion, Note, Skeleton, per_skeleton

__all__ = [
    "library_notes",
    "FPS_MIN",
    "FPS_MAX",
    "KEYFRAME_STEP_MIN",
    "HOLD_MIN_RUN",
    "HOLD_MIN_SHARE",
    "HOLD_MIN_RUNS",
    "KINDS",
    "FrameFacts",
    "check_rate",
    "check_keyframes",
    "check_holds",
    "check_take",
    "check_motion",
    "without_checks",
    "kind_of",
    "encode",
    "decode",
    "count_kinds",
    "flagged_rows",
    "summary_lines",
]

#: Rates (fps) below this are flagged.
FPS_MIN = 10.0
#: Rates (fps) above this are flagged.
FPS_MAX = 1000.0
#: Mean change per frame (degrees) at or above which low-rate frames are taken for keyframes.
KEYFRAME_STEP_MIN = 3.0
#: Runs of repeated frames this long (frames) or longer count as holds.
HOLD_MIN_RUN = 5
#: Share of the frames in holds, and of all runs that are holds, from which a take is flagged ...
HOLD_MIN_SHARE = 0.5
#: ... when it has at least this many holds.
HOLD_MIN_RUNS = 3

#: The kinds of warning these checks give (the ones ``index`` counts in its summary).
KINDS = ("fps_out_of_range", "keyframes", "held_frames")

_HOLD_CAP = int(_core.HOLD_CAP)
_SOURCE_WORDS = {"argument": "given", "table": "from the fps table", "assumed": "assumed"}


@dataclass(frozen=True)
class FrameFacts:
    """What the checks need to know of a take's frames.

    Attributes
    ----------
    n_frames : int
        Frames profiled (after skipping).
    mean_step : float or None
        Mean change per frame in degrees (see the module doc); ``None`` without
        rotation channels that move or with fewer than two frames.
    hold_counts : tuple of int
        ``hold_counts[r]``: runs of exactly ``r`` repeated frames (a frame and the
        frames after it equal to it), for ``r`` below the cap (64); the last
        entry: longer runs.
    hold_long_frames : int
        Frames in those longer runs.
    hold_longest : int
        Frames in the longest run.
    """

    n_frames: int
    mean_step: float | None
    hold_counts: tuple[int, ...]
    hold_long_frames: int
    hold_longest: int

    def holds(self, min_run: int = HOLD_MIN_RUN) -> tuple[int, int]:
        """(frames, runs) of the runs of at least ``min_run`` (at most the cap) repeated frames."""
        min_run = max(1, min(int(min_run), _HOLD_CAP))
        counts = self.hold_counts
        frames = sum(map(operator.mul, range(min_run, _HOLD_CAP), counts[min_run:_HOLD_CAP])) + self.hold_long_frames
        runs = sum(counts[min_run:])
        return int(frames), int(runs)

    @property
    def n_runs(self) -> int:
        """Runs of repeated frames (a take without repeats has one per frame)."""
        return int(sum(self.hold_counts))

    @classmethod
    def from_core(cls, res: Mapping, skeleton: Skeleton, *, step: bool = True) -> FrameFacts:
        """The facts of a profile result of the Rust core (``_core.profile_*``); ``step=False``: without
        :attr:`mean_step` (None), which only the checks of a rate below :data:`FPS_MIN` read."""
        return cls(
            n_frames=int(res["n_frames"]),
            mean_step=_mean_rotation_step(np.asarray(res["mean_step"], dtype=np.float64), skeleton) if step else None,
            hold_counts=tuple(map(int, res["hold_counts"])),
            hold_long_frames=int(res["hold_long_frames"]),
            hold_longest=int(res["hold_longest"]),
        )

    @classmethod
    def from_channels(cls, channels: np.ndarray, skeleton: Skeleton) -> FrameFacts:
        """The same facts of a frames x channels array (in the core, without profiling it)."""
        x = np.ascontiguousarray(channels, dtype=np.float64)
        rotation = [c.kind == "rotation" for c in skeleton.channels]
        deg = math.degrees(1.0) if skeleton.angle_unit == "rad" else 1.0
        scale = [deg if r else 1.0 for r in rotation]
        if x.ndim != 2 or x.shape[1] != len(rotation):
            raise ValueError(f"channels must be frames x {len(rotation)}, got shape {x.shape}")
        if not rotation:  # no channels: nothing to tell
            return cls(int(x.shape[0]), None, (0,) * (_HOLD_CAP + 1), 0, 0)
        return cls.from_core(_core.frame_facts(x, rotation, scale), skeleton)


@per_skeleton
def rotation_mask(skeleton: Skeleton) -> np.ndarray:
    """Which channels of ``skeleton`` are rotations (read-only; worked out once per skeleton object,
    which the takes of a rig share)."""
    mask = np.array([c.kind == "rotation" for c in skeleton.channels], dtype=bool)
    mask.flags.writeable = False
    return mask


def _mean_rotation_step(step: np.ndarray, skeleton: Skeleton) -> float | None:
    rot = rotation_mask(skeleton)
    if rot.size != step.size:
        return None
    s = step[rot]
    s = s[np.isfinite(s) & (s > 0)]
    return float(np.add.reduce(s) / s.size) if s.size else None  # s.mean(), without its Python wrappers


def _where(fps_source: str, frame_time_text: str | None) -> str:
    if fps_source == "file":
        return f"the file's Frame Time {frame_time_text}" if frame_time_text else "the file's frame time"
    return _SOURCE_WORDS.get(fps_source, fps_source)


def _fix(fps_source: str) -> str:
    if fps_source == "file":
        return (
            "if it was sampled at another rate, give that with --fps N "
            "(index: also --override-bvh-fps; fps=N in Python)"
        )
    return "check the rate given (--fps, fps=, or the fps table)"


def check_rate(fps: float, fps_source: str, *, frame_time_text: str | None = None,
               facts: FrameFacts | None = None) -> list[Note]:  # fmt: skip
    """``fps_out_of_range`` when ``fps`` is outside [:data:`FPS_MIN`, :data:`FPS_MAX`].

    >>> [n.kind for n in check_rate(1.0, "file", frame_time_text="1.00000000")]
    ['fps_out_of_range']
    >>> check_rate(120.0, "file")
    []
    """
    fps = float(fps)
    if FPS_MIN <= fps <= FPS_MAX:
        return []
    where = _where(fps_source, frame_time_text)
    if fps < FPS_MIN:
        text = (
            f"frame rate {fps:g} fps ({where}) is below {FPS_MIN:g} fps, slower than capture or animation "
            f"uses: energies grow with the square of the rate, so a take really sampled at 30 or 120 fps "
            f"gets energies {(30 / fps) ** 2:,.0f} or {(120 / fps) ** 2:,.0f} times too small"
        )
        step = facts.mean_step if facts is not None else None
        if step is not None and step < KEYFRAME_STEP_MIN:
            text += (
                f". Its frames change by only {step:.2g} degrees from one to the next on average, as motion "
                "sampled at tens of frames per second does: the rate is most likely wrong"
                + (" (tools that never set it write Frame Time 1.0)" if fps_source == "file" else "")
            )
    else:
        text = (
            f"frame rate {fps:g} fps ({where}) is above {FPS_MAX:,.0f} fps, faster than capture or animation "
            f"uses: energies grow with the square of the rate, so a take really sampled at 120 fps gets "
            f"energies {(fps / 120) ** 2:,.0f} times too large (a frame time in the wrong unit?)"
        )
    return [Note(f"{text}; {_fix(fps_source)}", kind="fps_out_of_range")]


def check_keyframes(fps: float, facts: FrameFacts) -> list[Note]:
    """``keyframes`` for a low rate whose frames change a lot from one to the next (see the module doc)."""
    fps = float(fps)
    step = facts.mean_step
    if fps >= FPS_MIN or step is None or step < KEYFRAME_STEP_MIN:
        return []
    seconds = max(facts.n_frames - 1, 0) / fps
    sampled = math.ceil(seconds * FPS_MIN) + 1
    return [
        Note(
            f"{facts.n_frames} frames over {seconds:.3g} s (sampled motion would have at least {sampled:,} at "
            f"{FPS_MIN:g} fps), changing by {step:.3g} degrees from one to the next on average: these look like "
            "keyframes, not sampled motion, and the energies describe the keyframes, not the motion",
            kind="keyframes",
        )
    ]


def check_holds(facts: FrameFacts) -> list[Note]:
    """``held_frames`` when most frames repeat the one before in long runs (see the module doc)."""
    n = facts.n_frames
    frames, runs = facts.holds(HOLD_MIN_RUN)
    if n <= 0 or runs < HOLD_MIN_RUNS or frames < HOLD_MIN_SHARE * n or runs < HOLD_MIN_SHARE * facts.n_runs:
        return []
    return [
        Note(
            f"{frames} of the {n} frames ({100 * frames / n:.0f}%) lie in {runs} holds of {HOLD_MIN_RUN} to "
            f"{facts.hold_longest} exactly repeated frames, with jumps between them: keyframes held between "
            "changes, not sampled motion; the energies describe the keyframes (the jumps), not the motion",
            kind="held_frames",
        )
    ]


def check_take(fps: float, fps_source: str, facts: FrameFacts | None = None, *,
               frame_time_text: str | None = None) -> list[Note]:  # fmt: skip
    """Every check for a take: rate, then (with ``facts``) keyframes and holds."""
    notes = check_rate(fps, fps_source, frame_time_text=frame_time_text, facts=facts)
    if facts is not None:
        notes += check_keyframes(fps, facts) + check_holds(facts)
    return notes


def check_motion(m: Motion) -> list[Note]:
    """:func:`check_take` for a :class:`~fmdistance.Motion` in memory."""
    facts = FrameFacts.from_channels(m.channels, m.skeleton)
    return check_take(m.fps, m.fps_source, facts, frame_time_text=m.frame_time_raw)


def without_checks(notes: Iterable[str]) -> list[str]:
    """``notes`` less those of these checks (before checking a take again)."""
    return [n for n in notes if kind_of(n) not in KINDS]


# ---------------------------------------------------------------- notes as stored text


def kind_of(note: str) -> str:
    """The kind of a note; ``"note"`` for a plain string."""
    return getattr(note, "kind", "note")


def encode(note: str) -> str:
    """A note as stored in a library: ``"[kind] message"`` (a plain note as its message)."""
    kind = kind_of(note)
    return str.__str__(note) if kind == "note" else f"[{kind}] {str.__str__(note)}"


def decode(text: str) -> Note:
    """The inverse of :func:`encode`.

    >>> decode(encode(Note("21 frames", kind="keyframes"))).kind
    'keyframes'
    """
    if text.startswith("[") and "] " in text:
        kind, _, message = text[1:].partition("] ")
        if kind and kind.replace("_", "").isalnum() and kind.islower():
            return Note(message, kind=kind)
    return Note(text)


def count_kinds(warning_lists: Iterable[Sequence[str] | None], kinds: Sequence[str] = KINDS) -> dict[str, int]:
    """How many entries carry each of ``kinds`` (stored or in-memory notes), most frequent first."""
    counts: dict[str, int] = {}
    for notes in warning_lists:
        seen = {n.kind if isinstance(n, Note) else decode(n).kind for n in notes or ()}
        for k in seen:
            if k in kinds:
                counts[k] = counts.get(k, 0) + 1
    return dict(sorted(counts.items(), key=lambda kv: (-kv[1], kv[0])))


def flagged_rows(rows: Iterable[Mapping]) -> list[tuple[str, list[Note]]]:
    """(path, notes of these checks) of every profiled library row (dicts with ``path``, ``status``,
    ``warnings``) that has any."""
    out = []
    for r in rows:
        if r.get("status") != "ok":
            continue
        notes = [n if isinstance(n, Note) else decode(n) for n in r.get("warnings") or ()]
        notes = [n for n in notes if n.kind in KINDS]
        if notes:
            out.append((str(r["path"]), notes))
    return out


def summary_lines(flagged: Sequence[tuple[str, Sequence[Note]]], max_listed: int = 20) -> list[str]:
    """Lines for a person: the takes flagged, counted by kind, and one message of each kind."""
    if not flagged:
        return []
    counts = count_kinds(notes for _p, notes in flagged)
    by_kind = ", ".join(f"{k} {n}" for k, n in counts.items())
    lines = [f"flagged {len(flagged)} take(s) whose energies may not describe the motion ({by_kind}):"]
    for path, notes in flagged[:max_listed]:
        lines.append(f"  {path}: {', '.join(dict.fromkeys(n.kind for n in notes))}")
    if len(flagged) > max_listed:
        lines.append(f"  ... and {len(flagged) - max_listed} more")
    for kind in counts:
        path, note = next((p, n) for p, notes in flagged for n in notes if n.kind == kind)
        lines.append(f"  {kind}, e.g. {path}: {note.message}")
    return lines


def library_notes(rows: list[dict]) -> list[str]:
    """What an ``index`` run says of a library made from several pipelines: the frame rates, time bases
    and length units its entries mix (``rows``: the library's entries)."""
    ok = [r for r in rows if r.get("status") == "ok"]
    if not ok:
        return []
    notes = []
    rates: dict[float, int] = {}
    for r in ok:
        if r.get("fps") is not None:
            rates[float(r["fps"])] = rates.get(float(r["fps"]), 0) + 1
    bases: dict[str, int] = {}
    for r in ok:
        b = r.get("time_base") or "paper"
        bases[b] = bases.get(b, 0) + 1
    if len(rates) > 1:
        shown = ", ".join(f"{n} at {f:g} fps" for f, n in sorted(rates.items(), key=lambda fn: -fn[1]))
        how = (
            "profiles in seconds: their energies do not depend on the rate"
            if set(bases) == {"seconds"}
            else "profiles with the paper's 5-frame filter depend on the rate: index with --time-base seconds "
            "--rebuild to compare them"
        )
        notes.append(f"the library mixes frame rates ({shown}); {how}")
    if len(bases) > 1:
        shown = ", ".join(f"{n} with time base {b}" for b, n in bases.items())
        notes.append(f"the library mixes profile filters ({shown}): features refuse it; index it again with --rebuild")
    in_heights = sum(r.get("body_height") is not None for r in ok)
    if bases.get("seconds") and 0 < in_heights < len(ok):
        notes.append(
            f"lengths of {in_heights} entries in body heights, of {len(ok) - in_heights} in their files' units "
            "(rigs that are not human bodies, or the paper's time base)"
        )
    return notes
