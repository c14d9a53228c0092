"""Glitch frames: capture errors in a take, told apart from vigorous motion.

A *glitch* is a stretch of frames in which a joint's pose jumps away and back: a single-frame flip
of a joint, a marker swap that lasts a few frames, a root that leaps and returns, a limb that flips
between wrong solutions. Real motion, however vigorous, changes its velocity smoothly from one frame
to the next at capture rates (an impact stops a velocity, it does not reverse it within a frame); a
glitch moves the *pose* within one frame, and moves it again a few frames later.

The rule (:func:`find_glitches`), for every joint with rotation channels and every joint with
translation channels, on the motion's channel array:

1. **Steps.** Each frame's rotation is a unit quaternion (from the Euler angles in the joint's
   rotation order, so angle wrap-around and equivalent Euler triples are no jump); the step from
   frame ``t`` to ``t + 1`` is the chord vector ``2 sin(angle / 2) axis`` of ``q_t* q_(t+1)`` (how far
   a point at unit distance from the joint moves). For translations it is the change of position.
2. **Jumps.** The smooth motion is the running median of the steps over 5 steps; a step's residual
   ``r`` is how far it lies from it (a second difference that is blind to impacts and turning
   points, where the velocity changes quickly but does not come straight back). A step is a *jump*
   when ``r`` is

   * large on the body: ``r`` times the joint's *reach* (the distance to the farthest point below
     it in the rest pose) over the *body's reach* (the root's), the *displacement*, is above
     ``min_displacement`` (a translation: ``r`` over the body's reach);
   * large against the motion around it: above ``min_ratio`` times the smooth step there;
   * large against the take's own scale: its robust z-score ``(r - median r) / (1.4826 MAD r)``
     over the steps of that joint is above ``min_z``.
3. **Away and back.** Two jumps of one joint at most ``max_gap`` seconds apart make a glitch (its
   frames: from the first jump to the second) when the second *undoes* the first: the pose after it
   is within ``tolerance`` times the smaller jump of where the smooth motion would have taken the pose
   before the first (each jump pairs once, with the first later jump that undoes it). A large jump
   (45 degrees or more) that nothing undoes makes a glitch with the next jump, or else the one
   before it: a limb flipping about between wrong poses. A lone jump (a leading bind pose, a
   re-calibration, two takes joined) is no glitch.
4. **Events.** Glitch frames of all joints that touch or overlap form one event.

Scores: a glitch is as large as the smaller of its two jumps. The *strength* of a glitch frame is
the largest displacement of the glitches covering it, ``severity = sum(strength) / min_displacement``
(one frame with a glitch at the threshold counts 1), and the take's **glitch score** is
``log(1 + severity)``: 0 without glitches, 0.7 for one barely visible frame, about 7 for a leg that
flips back and forth for 60 frames. It is meant to be read beside robust z-scores
(:func:`fmdistance.analysis.outlier_scores`).

Frame numbers are 1-based frames of the file (``Motion.skipped_frames`` counted).

>>> from fmdistance.datasets import synthetic
>>> m = synthetic.make_motion("run", seed=1, glitches=False)
>>> find_glitches(m).n_frames
0
>>> col = m.skeleton.channel_names.index("rfemur.rx")
>>> m.channels[99:102, col] += 60.0           # frames 100-102 (1-based) jump 60 degrees and back
>>> g = find_glitches(m)
>>> g.frames.tolist(), g.events["joints"].iloc[0]
([100, 101, 102], 'rfemur')
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
import pandas as pd

from ._glitch_geometry import (  # noqa: F401
    _cached_reach,
    _joint_quaternions,
    _plan,
    _qmul,
    _step_vectors,
    _topological,
    body_reach,
    to_radians,
)
from .errors import FMDistanceError
from .io._frames import read_frames
from .motion import Motion, Skeleton, per_skeleton

__all__ = [
    "Glitches",
    "find_glitches",
    "glitches_of",
    "glitch_columns",
    "glitch_spec",
    "body_reach",
    "GLITCH_COLUMNS",
    "EVENT_COLUMNS",
]

#: Library entry columns that :func:`glitch_columns` fills.
GLITCH_COLUMNS = ("glitch_frames", "glitch_events", "glitch_score")
#: Columns of :attr:`Glitches.events`.
EVENT_COLUMNS = ["first", "last", "frames", "displacement", "angle", "z", "joints"]
_MAD = 1.4826
_MEAN_AD = 1.2533
#: The chord of 45 degrees: a large jump.
_LARGE = 2.0 * math.sin(math.radians(45.0) / 2)


# ---------------------------------------------------------------- the rule


def _median5(x: np.ndarray) -> np.ndarray:
    """Running median over 5 steps along axis 0 (ends padded with the end values), by a sorting network."""
    p = np.concatenate([x[:1], x[:1], x, x[-1:], x[-1:]])
    n = len(x)
    a, b, c, d, e = (p[i : i + n] for i in range(5))
    f = np.maximum(np.minimum(a, b), np.minimum(c, d))
    g = np.minimum(np.maximum(a, b), np.maximum(c, d))
    return np.maximum(np.minimum(e, f), np.minimum(np.maximum(e, f), g))


def _robust_z(r: np.ndarray) -> np.ndarray:
    """Robust z-scores down each column of ``r`` (MAD, else mean absolute deviation, else 0 / inf)."""
    med = np.median(r, axis=0)
    dev = np.abs(r - med)
    scale = _MAD * np.median(dev, axis=0)
    fallback = _MEAN_AD * dev.mean(axis=0)
    scale = np.where(scale > 0, scale, fallback)
    with np.errstate(divide="ignore", invalid="ignore"):
        z = (r - med) / scale
    return np.where(scale > 0, z, np.where(r > med, np.inf, 0.0))


def _jumps(step: list[np.ndarray], weight: np.ndarray, min_disp: float, min_z: float, min_ratio: float):
    """Residual, z and the jump mask of steps given as three (N - 1, P) components.

    The residual ``r`` is computed (and ``z``, NaN elsewhere) only for the columns with two or more
    jumps by the cheap tests, which compare squares.
    """
    smooth = [_median5(c) for c in step]
    r2 = sum((c - m) ** 2 for c, m in zip(step, smooth, strict=True))
    jump = (r2 > (min_disp / weight) ** 2) & (r2 > min_ratio**2 * sum(m * m for m in smooth))
    cols = np.flatnonzero(jump.sum(axis=0) >= 2)
    r = np.full(r2.shape, np.nan)
    z = np.full(r2.shape, np.nan)
    if len(cols):
        r[:, cols] = np.sqrt(r2[:, cols])
        z[:, cols] = _robust_z(r[:, cols])
        jump[:, cols] &= z[:, cols] > min_z
    jump[:, np.setdiff1d(np.arange(r2.shape[1]), cols)] = False
    return r, z, jump


def _pairs(
    s: np.ndarray, r: np.ndarray, track: np.ndarray, smooth: np.ndarray, rotation: bool, gap: int, tolerance: float
) -> list[tuple[int, int]]:
    """Index pairs (into the jump steps ``s`` of one joint) that form glitches (rule 3).

    ``track`` is the joint's (N, 4) quaternions or (N, 3) positions, ``smooth`` the smooth step at each
    jump, ``r`` each jump's residual.
    """

    def undone(i: int, j: int) -> bool:
        before, after, span = track[s[i]], track[s[j] + 1], s[j] - s[i] + 1
        v = (smooth[i] + smooth[j]) * (span / 2)  # the smooth motion in between (trapezoid rule)
        if rotation:  # the pose before, moved on by the smooth motion, against the pose after
            ang = float(np.linalg.norm(v))
            k = math.sin(ang / 2) / ang if ang > 1e-12 else 0.5
            e = _qmul(list(before), [math.cos(ang / 2), *(v * k)])
            d = _qmul([e[0], -e[1], -e[2], -e[3]], list(after))
            miss = 2.0 * math.sqrt(d[1] ** 2 + d[2] ** 2 + d[3] ** 2)  # chord of the rotation between them
        else:
            miss = float(np.linalg.norm(after - before - v))
        return miss <= tolerance * min(r[i], r[j])

    n = len(s)
    paired = np.zeros(n, dtype=bool)
    out = []
    for i in range(n):  # a jump and the first later one that undoes it
        if paired[i]:
            continue
        for j in range(i + 1, n):
            if s[j] - s[i] > gap:
                break
            if not paired[j] and undone(i, j):
                paired[i] = paired[j] = True
                out.append((i, j))
                break
    if rotation:  # then large jumps that nothing undoes, with a jump next to them: a limb flipping about
        for i in np.flatnonzero(~paired & (r >= _LARGE)):
            if i + 1 < n and s[i + 1] - s[i] <= gap:
                out.append((int(i), int(i + 1)))
            elif i > 0 and s[i] - s[i - 1] <= gap:
                out.append((int(i - 1), int(i)))
    return out


@dataclass(frozen=True, eq=False)
class Glitches:
    """The glitches of one motion, as :func:`find_glitches` finds them.

    Attributes
    ----------
    rows : list of dict
        The events (see :attr:`events`).
    strength : ndarray of shape (n_frames,)
        Per frame of the motion, the largest displacement of a glitch covering it (0 elsewhere).
    first_frame : int
        File frame number of ``strength[0]`` (``Motion.skipped_frames + 1``).
    min_displacement : float
        The threshold the glitches were found with.
    params : dict
        Every parameter of :func:`find_glitches`.
    """

    rows: list[dict]
    strength: np.ndarray
    first_frame: int = 1
    min_displacement: float = 0.1
    params: dict = field(default_factory=dict)

    @cached_property
    def events(self) -> pd.DataFrame:
        """One row per event, in time order: ``first``, ``last`` (1-based frames of the file),
        ``frames`` (how many), ``displacement`` (the largest glitch, in body reaches), ``angle`` (its
        joint's jump in degrees; NaN for a translation), ``z`` (the largest robust z of a glitch
        against the take's own scale), ``joints`` (comma-separated, largest displacement first)."""
        data = {c: [r[c] for r in self.rows] for c in EVENT_COLUMNS}
        types = {"first": "int64", "last": "int64", "frames": "int64", "displacement": "float64",
                 "angle": "float64", "z": "float64", "joints": "object"}  # fmt: skip
        return pd.DataFrame({c: pd.Series(v, dtype=types[c]) for c, v in data.items()}, columns=EVENT_COLUMNS)

    @property
    def n_events(self) -> int:
        return len(self.rows)

    @property
    def frames(self) -> np.ndarray:
        """1-based file frame numbers of every glitch frame."""
        return np.flatnonzero(self.strength > 0) + int(self.first_frame)

    @property
    def n_frames(self) -> int:
        """How many frames are glitch frames."""
        return int(np.count_nonzero(self.strength > 0))

    @property
    def severity(self) -> float:
        """``sum(strength) / min_displacement``: glitch frames weighted by how far they jump."""
        return float(self.strength.sum() / self.min_displacement)

    @property
    def score(self) -> float:
        """``log(1 + severity)``: 0 without glitches."""
        return float(np.log1p(self.severity))

    def columns(self) -> dict[str, float | int]:
        """The library entry columns :data:`GLITCH_COLUMNS`."""
        return {"glitch_frames": self.n_frames, "glitch_events": self.n_events, "glitch_score": self.score}

    def covers(self, first: int, last: int, margin: int = 0) -> bool:
        """Whether a glitch frame lies in file frames ``first - margin .. last + margin``."""
        f = self.frames
        return bool(np.any((f >= first - margin) & (f <= last + margin)))


def find_glitches(
    motion: Motion,
    *,
    min_displacement: float = 0.1,
    min_z: float = 8.0,
    min_ratio: float = 1.5,
    max_gap: float = 0.2,
    tolerance: float = 0.5,
    candidates: tuple[list[int], list[int]] | None = None,
) -> Glitches:
    """Frames of ``motion`` whose pose jumps away and back (the rule: module documentation).

    Parameters
    ----------
    motion : Motion
    min_displacement : float
        How far a jump must move the body, in body reaches (the rest-pose distance from the root to
        its farthest point, about half a person's height): 0.1 is some 10 cm on an adult, a 7-degree
        flip of a whole leg or a 90-degree flip of a hand.
    min_z : float
        How far a jump must lie outside the take's own step-to-step changes (robust z-score).
    min_ratio : float
        How many times the joint's smooth step around it a jump must be.
    max_gap : float
        The longest time, in seconds (at least one frame), between the two jumps of a glitch.
    tolerance : float
        How closely the second jump must undo the first, as a fraction of the smaller jump.
    candidates : (list of int, list of int), optional
        Only these of the rotation and translation tracks (indices into :func:`glitch_spec`'s lists)
        can hold a glitch: the native core's cheap pass (``_core.glitch_candidates``) has ruled out
        the others. The rule works track by track, so the answer is the same.

    Returns
    -------
    Glitches

    Raises
    ------
    FMDistanceError
        For bad parameters or non-finite channel values.

    Examples
    --------
    Two frames of the left arm swapped with the right one:

    >>> from fmdistance.datasets import synthetic
    >>> m = synthetic.make_motion("wave", seed=2, glitches=False)
    >>> names = m.skeleton.channel_names
    >>> left = [names.index(f"lhumerus.r{a}") for a in "xyz"]
    >>> right = [names.index(f"rhumerus.r{a}") for a in "xyz"]
    >>> m.channels[[[200], [201]], left + right] = m.channels[[[200], [201]], right + left]
    >>> find_glitches(m).events[["first", "last", "joints"]].values.tolist()
    [[201, 202, 'rhumerus,lhumerus']]
    """
    params = {"min_displacement": min_displacement, "min_z": min_z, "min_ratio": min_ratio, "max_gap": max_gap,
              "tolerance": tolerance}  # fmt: skip
    for name, v in params.items():
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v) or v <= 0:
            raise FMDistanceError(f"{name} must be a positive number, got {v!r}")
    x = motion.channels
    skel = motion.skeleton
    if not np.all(np.isfinite(x)):
        frame, col = (int(v) for v in np.argwhere(~np.isfinite(x))[0])
        raise FMDistanceError(f"{motion!r}: non-finite value at frame {frame + 1}, channel {skel.channels[col].name}")
    n = motion.n_frames
    first = int(motion.skipped_frames) + 1
    strength = np.zeros(n)
    found: list[tuple] = []
    gap = max(1, int(math.floor(max_gap * motion.fps + 0.5)))
    if n >= 4:
        reach = _cached_reach(skel)
        size = float(reach[skel.root])
        tracks = []  # (names, rotation?, track, steps as three (N - 1, P) components, weights (P,))
        rot = _rotation_tracks(skel, reach)
        if candidates is not None:
            rot = [rot[i] for i in candidates[0]]
        if rot:
            w = reach[rot] / size if size > 0 else np.ones(len(rot))  # no bone lengths: unit reach
            q = _joint_quaternions(x, skel, rot)
            tracks.append(([skel.joints[i].name for i in rot], True, q, _step_vectors(q), w))
        if size > 0:  # translations need a length scale
            tr = _translation_tracks(skel)
            joints = sorted({i for i, _ in tr})
            if candidates is not None:
                joints = [joints[i] for i in candidates[1]]
            if joints:
                pos = [np.zeros((n, len(joints))) for _ in range(3)]
                for i, c in tr:
                    pos["xyz".index(skel.channels[c].axis)][:, joints.index(i)] = x[:, c]
                step = [np.diff(c, axis=0) for c in pos]
                tracks.append(([skel.joints[i].name for i in joints], False, pos, step, np.full(len(joints), 1 / size)))
        for names, rotation, track, step, weight in tracks:
            r, z, jump = _jumps(step, weight, min_displacement, min_z, min_ratio)
            for p in np.flatnonzero(jump.sum(axis=0) >= 2):
                s = np.flatnonzero(jump[:, p])
                smooth = np.stack([_median5(c[:, p]) for c in step], axis=1)[s]
                col = np.stack([c[:, p] for c in track], axis=1)
                for i, j in _pairs(s, r[s, p], col, smooth, rotation, gap, tolerance):
                    a, b = int(s[i]) + 1, int(s[j])  # step s leads from frame s to s + 1 (0-based)
                    chord = float(min(r[s[i], p], r[s[j], p]))
                    d = chord * float(weight[p])
                    angle = math.degrees(2 * math.asin(min(chord / 2, 1.0))) if rotation else math.nan
                    strength[a : b + 1] = np.maximum(strength[a : b + 1], d)
                    found.append((a, b, d, angle, float(min(z[s[i], p], z[s[j], p])), names[p]))
    return Glitches(_events(found, first), strength, first, float(min_displacement), params)


def _rotation_tracks(skel: Skeleton, reach: np.ndarray) -> list[int]:
    size = float(reach[skel.root])
    return [i for i, j in enumerate(skel.joints) if j.rotation_order and (reach[i] > 0 or not size > 0)]


def _translation_tracks(skel: Skeleton) -> list[tuple[int, int]]:
    return [(i, c) for i, j in enumerate(skel.joints) for c in j.columns
            if skel.channels[c].kind == "translation" and skel.channels[c].axis]  # fmt: skip


@per_skeleton
def glitch_spec(skeleton: Skeleton) -> tuple:
    """What the native core's cheap pass (``_core.glitch_candidates``) needs for a skeleton's tracks:
    (rotation tracks as indices among the joints with rotations, whose steps the core computes while
    it reads, their weights, translation joints as a column per axis (-1: none), their weights)."""
    reach = _cached_reach(skeleton)
    size = float(reach[skeleton.root])
    rot = _rotation_tracks(skeleton, reach)
    among = {j: n for n, j in enumerate(i for i, jt in enumerate(skeleton.joints) if jt.rotation_order)}
    w = reach[rot] / size if size > 0 else np.ones(len(rot))
    trans: list[list[int]] = []
    if size > 0:
        tr = _translation_tracks(skeleton)
        joints = sorted({i for i, _ in tr})
        trans = [[-1, -1, -1] for _ in joints]
        for i, c in tr:
            trans[joints.index(i)]["xyz".index(skeleton.channels[c].axis)] = c
    return ([among[i] for i in rot], [float(v) for v in w], trans, [1.0 / size] * len(trans))


def _events(found: list[tuple], first: int) -> list[dict]:
    groups: list[list[tuple]] = []
    end = -2
    for item in sorted(found):
        if groups and item[0] <= end + 1:
            groups[-1].append(item)
            end = max(end, item[1])
        else:
            groups.append([item])
            end = item[1]
    rows = []
    for g in groups:
        top = max(g, key=lambda it: it[2])
        names: list[str] = []
        for it in sorted(g, key=lambda it: -it[2]):
            if it[5] not in names:
                names.append(it[5])
        a, b = g[0][0], max(it[1] for it in g)
        rows.append({"first": a + first, "last": b + first, "frames": b - a + 1, "displacement": top[2],
                     "angle": top[3], "z": max(it[4] for it in g), "joints": ",".join(names)})  # fmt: skip
    return rows


def glitches_of(
    path: str | os.PathLike,
    profile,
    *,
    asf: str | os.PathLike | None = None,
    format: str | None = None,
    **params,
) -> Glitches:
    """The glitches of the frames of ``path`` that ``profile`` was made from.

    The file is read again, quietly (the profile has reported what it assumed), with the profile's
    skeleton, frame rate and skipped frames.

    Parameters
    ----------
    path : path-like
    profile : EnergyProfile
        ``fmdistance.profile(path, ...)``.
    asf, format
        As the profile was made with.
    **params
        Passed to :func:`find_glitches`.

    Raises
    ------
    MotionFileError
        When the file cannot be read (any more).
    """
    data = read_frames(path, profile.skeleton, asf=asf, format=format)
    skip = int(profile.skipped_frames)
    m = Motion(channels=data[skip:], skeleton=profile.skeleton, fps=profile.fps, fps_source=profile.fps_source,
               format=profile.format, skipped_frames=skip)  # fmt: skip
    return find_glitches(m, **params)


def glitch_columns(
    path: str | os.PathLike,
    profile,
    *,
    asf: str | os.PathLike | None = None,
    format: str | None = None,
) -> dict[str, float | int | None]:
    """The :data:`GLITCH_COLUMNS` of a library entry (:func:`glitches_of` with the default rule).

    A file that cannot be read now gives nulls (not known) rather than an error.
    """
    try:
        return glitches_of(path, profile, asf=asf, format=format).columns()
    except Exception:  # never fail an entry over its glitch score: null is "not known", found again later
        return dict.fromkeys(GLITCH_COLUMNS)
