"""Copies of a motion made in code: resampled, trimmed, mirrored, rescaled, jittered (for tests and benches).

>>> from fmdistance.datasets import synthetic
>>> m = synthetic.make_motion("walk", seed=0, seconds=2.0)
>>> resampled(m, 60.0).fps, trimmed(m, 0.5, 1.5).n_frames, mirrored(m).n_frames == m.n_frames
(60.0, 121, True)
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from ..motion import Motion

__all__ = ["resampled", "trimmed", "mirrored", "rescaled", "jittered"]


def resampled(motion: Motion, fps: float) -> Motion:
    """The motion at another frame rate (each channel interpolated linearly, angles unwrapped first)."""
    x = motion.channels
    t = np.arange(motion.n_frames) / motion.fps
    grid = np.arange(0.0, t[-1] + 1e-9, 1.0 / fps)
    rot = np.array([c.kind == "rotation" for c in motion.skeleton.channels])
    unit = 180.0 if motion.skeleton.angle_unit != "rad" else np.pi
    y = x.copy()
    y[:, rot] = np.unwrap(x[:, rot], period=2 * unit, axis=0)
    out = np.column_stack([np.interp(grid, t, y[:, k]) for k in range(x.shape[1])])
    out[:, rot] = (out[:, rot] + unit) % (2 * unit) - unit
    return replace(motion, channels=out, fps=float(fps), frame_time_raw=None, quaternions=None)


def trimmed(motion: Motion, start_s: float, end_s: float) -> Motion:
    """The frames from ``start_s`` to ``end_s`` (seconds, both included)."""
    a, b = int(round(start_s * motion.fps)), int(round(end_s * motion.fps))
    return replace(motion, channels=motion.channels[a : b + 1].copy(), quaternions=None)


def _partner(name: str, names: set[str]) -> str:
    pairs = (("Left", "Right"), ("left", "right"), ("L", "R"), ("l", "r"))
    for a, b in pairs:
        for x, y in ((a, b), (b, a)):
            if name.startswith(x) and y + name[len(x) :] in names:
                return y + name[len(x) :]
            if x in name and name.replace(x, y, 1) in names and len(x) > 1:
                return name.replace(x, y, 1)
    return name


def mirrored(motion: Motion, *, axis: int = 0) -> Motion:
    """The left-right mirror image: the reflection ``axis -> -axis``, each joint doing what its other-side
    partner did (partners by name: Left/Right, l/r prefixes).

    A reflection M turns a local rotation L into M L M: each elemental rotation about the mirrored
    axis keeps its angle and the other two change sign; offsets, end sites and ASF axis frames are
    reflected, translations along the axis change sign.
    """
    skel = motion.skeleton
    names = {j.name for j in skel.joints}
    idx = {j.name: i for i, j in enumerate(skel.joints)}
    ax = "xyz"[axis]
    flip = np.ones(3)
    flip[axis] = -1.0
    joints, x = [], np.empty_like(motion.channels)
    for j in skel.joints:
        p = skel.joints[idx[_partner(j.name, names)]]
        off = tuple(float(v) for v in np.asarray(p.offset) * flip)
        ends = tuple(tuple(float(v) for v in np.asarray(e) * flip) for e in p.end_sites)
        axis_frame = None
        if p.axis is not None:
            vals = np.asarray(p.axis[0], dtype=float)
            axis_frame = (tuple(float(v) if k == axis else -float(v) for k, v in enumerate(vals)), p.axis[1])
        joints.append(replace(j, offset=off, end_sites=ends, axis=axis_frame))
        by = {(skel.channels[c].kind, skel.channels[c].axis): c for c in p.columns}
        for c in j.columns:
            ch = skel.channels[c]
            src = by.get((ch.kind, ch.axis), c)
            v = motion.channels[:, src]
            if ch.kind == "rotation":
                v = v if ch.axis == ax else -v
            elif ch.kind == "translation":
                v = -v if ch.axis == ax else v
            x[:, c] = v
    new = replace(skel, joints=tuple(joints))
    new.__dict__.pop("signature", None)
    return replace(motion, channels=x, skeleton=new, quaternions=None)


def rescaled(motion: Motion, scale: float) -> Motion:
    """The same motion on a body ``scale`` times as large (offsets, end sites, translations)."""
    skel = motion.skeleton
    joints = tuple(replace(j, offset=tuple(float(v) * scale for v in j.offset),
                           end_sites=tuple(tuple(float(v) * scale for v in e) for e in j.end_sites))
                   for j in skel.joints)  # fmt: skip
    x = motion.channels.copy()
    tr = np.array([c.kind == "translation" for c in skel.channels])
    x[:, tr] *= scale
    return replace(motion, channels=x, skeleton=replace(skel, joints=joints), quaternions=None)


def jittered(motion: Motion, seconds: float, *, seed: int = 0) -> Motion:
    """A near duplicate: the same performance with its timing varied smoothly by up to ``seconds``
    (ahead here, behind there; the length kept), as in a take performed again almost the same."""
    rng = np.random.default_rng(seed)
    n = motion.n_frames
    t = np.arange(n) / motion.fps
    span = max(t[-1], 1e-9)
    phase = rng.uniform(0, 2 * np.pi)
    warp = t + seconds * np.sin(np.pi * t / span) * np.sin(2 * np.pi * t / min(span, 2.0) + phase)
    rot = np.array([c.kind == "rotation" for c in motion.skeleton.channels])
    unit = 180.0 if motion.skeleton.angle_unit != "rad" else np.pi
    y = motion.channels.copy()
    y[:, rot] = np.unwrap(y[:, rot], period=2 * unit, axis=0)
    out = np.column_stack([np.interp(np.clip(warp, 0, span), t, y[:, k]) for k in range(y.shape[1])])
    out[:, rot] = (out[:, rot] + unit) % (2 * unit) - unit
    return replace(motion, channels=out, quaternions=None)
