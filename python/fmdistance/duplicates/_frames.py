"""Frame-by-frame confirmation of a copy: two takes' poses compared over time, whatever the rig.

Each take becomes a :class:`PoseTrack`: the world positions of the body's key joints (those the rig
map places on the CMU body: hips, knees, feet, spine, head, shoulders, elbows, wrists), relative to
the body root, turned into the body's own heading frame (x: right to left through the hips, the up
axis kept, z: forward), divided by the body's size (the median root-to-joint RMS distance, so a
rescaled copy is the same track) and resampled to :data:`RATE` frames per second (so a copy at
another frame rate is the same track). A mirrored take is the same track with left and right joints
swapped and the lateral coordinate negated (:meth:`PoseTrack.mirrored`).

:func:`align` slides the shorter track over the longer one and returns, at the best offset, the
*frame error*: the RMS difference of the two tracks after each is centred on its mean over the
compared frames (a constant offset, such as bones of other lengths on another rig, is not motion),
divided by the RMS spread of the two about those means. It is 0 for the same motion and about
``sqrt(2)`` for unrelated motions; a take that is still for most of its length is compared on what
little it does, so two still takes are not alike unless they move alike.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass

import numpy as np

from ..errors import FMDistanceError
from ..kinematics import forward_kinematics
from ..motion import Motion
from ..rig import map_rig

__all__ = ["RATE", "KEY_JOINTS", "PoseTrack", "pose_track", "align", "Alignment", "motion_hash", "warped_error"]

#: Frames per second of a pose track.
RATE = 120.0
#: The canonical joints compared frame by frame (those a rig has).
KEY_JOINTS = (
    "lfemur", "ltibia", "lfoot", "rfemur", "rtibia", "rfoot", "lowerback", "thorax", "head",
    "lhumerus", "lradius", "lwrist", "rhumerus", "rradius", "rwrist",
)  # fmt: skip
_AXES = "xyz"
#: The segments compared: (from, to) key joints; a segment is named by its far joint.
_SEGMENTS = (
    ("lfemur", "ltibia"), ("ltibia", "lfoot"), ("rfemur", "rtibia"), ("rtibia", "rfoot"), ("lowerback", "thorax"),
    ("thorax", "head"), ("lhumerus", "lradius"), ("lradius", "lwrist"), ("rhumerus", "rradius"), ("rradius", "rwrist"),
    ("rfemur", "lfemur"), ("rhumerus", "lhumerus"),
)  # fmt: skip


def motion_hash(motion: Motion, *, decimals: int = 4) -> str:
    """A hash of the decoded motion: channel names, frame rate and values rounded to ``decimals``
    (so the same motion written with other whitespace or float formatting hashes the same).

    >>> from fmdistance.datasets import synthetic
    >>> m = synthetic.make_motion("walk", seed=1, seconds=1.0)
    >>> motion_hash(m) == motion_hash(synthetic.make_motion("walk", seed=1, seconds=1.0))
    True
    """
    h = hashlib.sha256()
    h.update("|".join(motion.skeleton.channel_names).encode())
    h.update(f"{float(motion.fps):.6g}".encode())
    v = np.round(np.asarray(motion.channels, dtype=np.float64), decimals) + 0.0  # -0.0 -> 0.0
    h.update(np.ascontiguousarray(v).tobytes())
    return h.hexdigest()


@dataclass(frozen=True)
class PoseTrack:
    """Key-joint positions of a take over time (see the module documentation).

    Attributes
    ----------
    positions : ndarray of shape (T, J, 3)
        Lateral, up, forward, in body sizes, at :data:`RATE` fps.
    joints : tuple of str
        The canonical name of each of the J joints.
    """

    positions: np.ndarray
    joints: tuple[str, ...]

    @property
    def seconds(self) -> float:
        return max(len(self.positions) - 1, 0) / RATE

    def mirrored(self) -> PoseTrack:
        """The track of the left-right mirror image: sides swapped, lateral coordinate negated."""
        names = tuple(_other_side(n) for n in self.joints)
        p = self.positions.copy()
        p[..., 0] *= -1.0
        return PoseTrack(positions=p, joints=names)

    def select(self, names) -> np.ndarray:
        """(T, len(names) * 3) of the named joints."""
        idx = [self.joints.index(n) for n in names]
        return self.positions[:, idx].reshape(len(self.positions), -1)


def _other_side(name: str) -> str:
    if name[:1] == "l" and name not in ("lowerback", "lowerneck"):
        return "r" + name[1:]
    if name[:1] == "r" and name != "root":
        return "l" + name[1:]
    return name


def pose_track(motion: Motion, *, up_axis: str | None = None, overrides=()) -> PoseTrack:
    """The :class:`PoseTrack` of a motion (``overrides``: the body map's joint overrides, as
    :func:`~fmdistance.rig.map_rig` takes them).

    Raises
    ------
    FMDistanceError
        When the rig map places fewer than 4 key joints (not a body that can be compared).
    """

    up = (up_axis or motion.up_axis or "y").lower()
    rig = map_rig(motion.skeleton, tuple(overrides or ()))
    first: dict[str, int] = {}
    for i, j in enumerate(rig.joints):
        if j.canonical is not None and j.canonical not in first:
            first[j.canonical] = i
    names = tuple(n for n in KEY_JOINTS if n in first)
    if len(names) < 4:
        raise FMDistanceError(f"{motion!r}: its rig map places only {len(names)} of the key joints; not comparable")
    pos = forward_kinematics(motion).positions
    root = first.get("root", motion.skeleton.root)
    rel = pos[:, [first[n] for n in names]] - pos[:, root : root + 1]
    u = _AXES.index(up)
    h1, h2 = (u + 1) % 3, (u + 2) % 3
    pair = next(((a, b) for a, b in (("lfemur", "rfemur"), ("lhumerus", "rhumerus")) if a in names and b in names),
                None)  # fmt: skip
    out = np.empty_like(rel)
    if pair is not None:  # the heading frame: the right-to-left axis through the hips on the ground plane
        lat = rel[:, names.index(pair[0])] - rel[:, names.index(pair[1])]
        a, b = lat[:, h1], lat[:, h2]
        norm = np.hypot(a, b)
        norm[norm == 0] = 1.0
        c, s = (a / norm)[:, None], (b / norm)[:, None]
        out[..., 0] = c * rel[..., h1] + s * rel[..., h2]
        out[..., 2] = -s * rel[..., h1] + c * rel[..., h2]
    else:
        out[..., 0], out[..., 2] = rel[..., h1], rel[..., h2]
    out[..., 1] = rel[..., u]
    # each limb and spine segment as a unit direction: bone lengths (another rig, a rescaled body) drop out
    segs = [(a, b) for a, b in _SEGMENTS if a in names and b in names]
    if len(segs) < 4:
        raise FMDistanceError(f"{motion!r}: its rig map places only {len(segs)} body segments; not comparable")
    vec = out[:, [names.index(b) for _, b in segs]] - out[:, [names.index(a) for a, _ in segs]]
    length = np.linalg.norm(vec, axis=2, keepdims=True)
    length[length == 0] = 1.0
    out = vec / length
    names = tuple(b for _, b in segs)
    n = len(out)
    t = np.arange(n) / float(motion.fps)
    grid = np.arange(0.0, t[-1] + 1e-9, 1.0 / RATE) if n > 1 else np.zeros(1)
    flat = out.reshape(n, -1)
    res = np.empty((len(grid), flat.shape[1]))
    for k in range(flat.shape[1]):
        res[:, k] = np.interp(grid, t, flat[:, k])
    return PoseTrack(positions=res.reshape(len(grid), len(names), 3), joints=names)


@dataclass(frozen=True)
class Alignment:
    """The best alignment of two tracks.

    Attributes
    ----------
    error : float
        The frame error at the best offset (module documentation).
    offset_s : float
        Seconds into the longer track where the shorter one starts (negative: before it).
    overlap_s : float
        Seconds compared.
    swapped : bool
        Whether the first track given was the shorter one (the offset is into the second).
    """

    error: float
    offset_s: float
    overlap_s: float
    swapped: bool


def _sliding(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For every offset o of b (m x D) inside a (n x D): centred squared distance and spread sums."""
    n, m = len(a), len(b)
    size = 1 << int(np.ceil(np.log2(n + m)))
    fa = np.fft.rfft(a, size, axis=0)
    fb = np.fft.rfft(b[::-1], size, axis=0)
    corr = np.fft.irfft(fa * fb, size, axis=0)[m - 1 : n].sum(axis=1)  # sum_t a[o+t] . b[t]
    ca = np.concatenate([np.zeros((1, a.shape[1])), np.cumsum(a, axis=0)])
    ca2 = np.concatenate([[0.0], np.cumsum(np.sum(a * a, axis=1))])
    win_sum = ca[m:] - ca[:-m]  # (n - m + 1, D)
    win_sq = ca2[m:] - ca2[:-m]
    mb = b.sum(axis=0)
    sb2 = float(np.sum(b * b))
    sq = win_sq + sb2 - 2.0 * corr  # sum |a_w - b|^2
    diff_mean = win_sum / m - mb / m
    sq_c = sq - m * np.sum(diff_mean**2, axis=1)
    spread_a = win_sq - np.sum(win_sum**2, axis=1) / m
    spread_b = sb2 - float(np.sum(mb**2)) / m
    return np.maximum(sq_c, 0.0), np.maximum(0.5 * (spread_a + spread_b), 0.0)


def align(first: PoseTrack, second: PoseTrack, *, slack_s: float = 0.5) -> Alignment:
    """Slides the shorter track over the longer one; the best offset and its frame error.

    The shorter track may also lose up to ``slack_s`` seconds at each end (takes of one trial
    exported with a different number of leading or trailing frames still line up).

    >>> import numpy as np
    >>> t = np.linspace(0, 6, 721)[:, None, None] * np.ones((1, 4, 3))  # 6 s at RATE (120 fps)
    >>> track = PoseTrack(positions=np.sin(t * np.arange(1, 13).reshape(1, 4, 3)), joints=("a", "b", "c", "d"))
    >>> part = PoseTrack(positions=track.positions[120:480], joints=track.joints)
    >>> al = align(track, part)
    >>> round(al.error, 6), al.offset_s, al.swapped
    (0.0, 1.0, False)
    """
    names = [n for n in first.joints if n in second.joints]
    if len(names) < 4:
        return Alignment(error=float("inf"), offset_s=0.0, overlap_s=0.0, swapped=False)
    a, b = first.select(names), second.select(names)
    swapped = len(a) < len(b)
    if swapped:
        a, b = b, a
    slack = int(round(slack_s * RATE))
    if len(b) < 4 * slack + 4:
        slack = max((len(b) - 4) // 4, 0)
    core = b[slack : len(b) - slack] if slack else b
    if len(core) < 4:
        return Alignment(error=float("inf"), offset_s=0.0, overlap_s=0.0, swapped=swapped)
    sq, spread = _sliding(a, core)
    with np.errstate(divide="ignore", invalid="ignore"):
        err = np.sqrt(sq / spread)
    err[~np.isfinite(err)] = np.where(sq[~np.isfinite(err)] <= 1e-18, 0.0, np.inf)
    o = int(np.argmin(err))
    best, shift = float(err[o]), 0.0
    # between grid frames: the longer track read at fractions of a frame around the best offset
    m = len(core)
    for f in (-0.75, -0.5, -0.25, 0.25, 0.5, 0.75):
        lo = o + int(np.floor(f))
        w = f - np.floor(f)
        if lo < 0 or lo + m + 1 > len(a):
            continue
        e = _centred_error((1.0 - w) * a[lo : lo + m] + w * a[lo + 1 : lo + m + 1], core)
        if e < best:
            best, shift = e, f
    return Alignment(error=best, offset_s=(o + shift - slack) / RATE, overlap_s=(m - 1) / RATE, swapped=swapped)


#: How far a near duplicate's timing may wander from its original's (seconds): well under a step
#: of a walk, so two performances of one action are not re-timed onto each other.
WARP_S = 0.1


def warped_error(first: PoseTrack, second: PoseTrack, al: Alignment, *, band_s: float = WARP_S,
                 step: int = 1, slack_s: float = 0.5) -> float:
    """The frame error after re-timing: the frames :func:`align` compared (``al``'s offset, the shorter
    track's ends cut by ``slack_s``), aligned by dynamic time warping within ``band_s`` seconds of that
    offset (every ``step``-th frame), each centred on its mean; never above ``al.error`` but for the
    sub-frame shift ``align`` may add.

    A copy whose timing was varied smoothly (a near duplicate) comes back to the error of a copy;
    another performance of the same action does not, since its steps drift further than the band.

    >>> import numpy as np
    >>> t = np.linspace(0, 4, 481)
    >>> pos = lambda s: np.sin(np.stack([s, 2 * s, 3 * s], 1)[:, None, :] * np.arange(1, 5)[None, :, None])
    >>> a = PoseTrack(positions=pos(t), joints=("a", "b", "c", "d"))
    >>> b = PoseTrack(positions=pos(t + 0.1 * np.sin(np.pi * t / 4)), joints=a.joints)  # re-timed by 0.1 s
    >>> al = align(a, b)
    >>> bool(warped_error(a, b, al) < 0.75 * al.error)
    True
    """
    names = [n for n in first.joints if n in second.joints]
    if len(names) < 4 or not np.isfinite(al.error):
        return float("inf")
    a, b = first.select(names), second.select(names)
    if al.swapped:
        a, b = b, a  # ``a`` the longer: the offset is into it
    # the frames align compared: the shorter track's core (its ends cut by the same slack) at the offset
    slack = int(round(slack_s * RATE))
    if len(b) < 4 * slack + 4:
        slack = max((len(b) - 4) // 4, 0)
    core = b[slack : len(b) - slack] if slack else b
    i0 = int(round(al.offset_s * RATE)) + slack
    j0 = max(-i0, 0)
    i0 = max(i0, 0)
    n = min(len(a) - i0, len(core) - j0)
    if n < 4:
        return float("inf")
    x = a[i0 : i0 + n : step]
    y = core[j0 : j0 + n : step]
    x = x - x.mean(axis=0)
    y = y - y.mean(axis=0)
    spread = 0.5 * (float(np.mean(np.sum(x * x, axis=1))) + float(np.mean(np.sum(y * y, axis=1))))
    if spread <= 0:
        return float("inf")
    m, w = len(x), max(1, int(np.ceil(band_s * RATE / step)))
    # banded DTW (Sakoe-Chiba): cost and path length of the best path through each cell
    inf = np.inf
    cost = np.full((m + 1, m + 1), inf)
    steps = np.zeros((m + 1, m + 1))
    # open ends: either track may start (and end) up to the band later than the other, as inside
    cost[0, : w + 1] = 0.0
    cost[: w + 1, 0] = 0.0
    for i in range(1, m + 1):
        lo, hi = max(1, i - w), min(m, i + w)
        d = np.sum((y[lo - 1 : hi] - x[i - 1]) ** 2, axis=1)
        for k, j in enumerate(range(lo, hi + 1)):
            c = (cost[i - 1, j - 1], cost[i - 1, j], cost[i, j - 1])
            p = int(np.argmin(c))
            prev = ((i - 1, j - 1), (i - 1, j), (i, j - 1))[p]
            cost[i, j] = d[k] + c[p]
            steps[i, j] = steps[prev] + 1
    ends = [(m, j) for j in range(max(1, m - w), m + 1)] + [(i, m) for i in range(max(1, m - w), m)]
    mean = min((cost[e] / steps[e] for e in ends if np.isfinite(cost[e]) and steps[e] > 0), default=float("inf"))
    return float(np.sqrt(mean / spread)) if np.isfinite(mean) else float("inf")


def _centred_error(x: np.ndarray, y: np.ndarray) -> float:
    x = x - x.mean(axis=0)
    y = y - y.mean(axis=0)
    spread = 0.5 * (float(np.sum(x * x)) + float(np.sum(y * y)))
    sq = float(np.sum((x - y) ** 2))
    return 0.0 if sq <= 1e-18 else (float(np.sqrt(sq / spread)) if spread > 0 else float("inf"))
