"""Procedural motions on a CMU-like skeleton, written as real ASF/AMC and BVH files.

The six classes (walk, run, jump, kick, punch, wave) are built the way a small real library
differs, so that feature sets spread out on it as they do on captured data:

* every take shares a standing body: posture, sway, breathing, head turns, hand fidgets and a
  slow turn left or right, none of which depends on the class;
* a class differs from the others in a few channels, and some pairs overlap: a fast walk and a
  slow run differ in tempo, knee bend and bounce; a punch and a wave both move the arms (one
  arm waves, both punch); some kicks start with a few steps and some waves are done walking;
* each take draws its own performer and capture: tempo, size of the movements, timing (idle
  time before and after, when the jumps, kicks and punches come), posture, body size (stride
  and hip height), capture noise per channel, and now and then a glitch (a one-frame spike or
  a short jump of one channel, as a swapped marker gives).

>>> m = make_motion("walk", seed=3)
>>> m.n_channels, m.fps
(62, 120.0)
"""

from __future__ import annotations

import os
from functools import cache
from pathlib import Path

import numpy as np

from ..io.asf import AsfSkeleton, parse_asf
from ..io.cmu import asf_text
from ..io.writers import atomic_write, write_amc, write_bvh
from ..motion import Joint, Motion, Skeleton

__all__ = ["CLASSES", "skeleton", "make_motion", "write_demo_take", "write_demo_library"]

CLASSES = ("walk", "run", "jump", "kick", "punch", "wave")


@cache
def _base_skeleton() -> AsfSkeleton:
    return parse_asf(asf_text(name="fmdistance-synthetic"), path="<synthetic skeleton>")


def skeleton() -> AsfSkeleton:
    """The generated CMU-like skeleton (31 bones, 62 channels)."""
    return _base_skeleton()


def _sized(skel: Skeleton, size: float) -> Skeleton:
    """The skeleton with every bone ``size`` times as long (same channels, same signature)."""
    joints = tuple(
        Joint(
            j.name,
            j.parent,
            tuple(size * v for v in j.offset),
            j.columns,
            j.rotation_order,
            tuple(tuple(size * v for v in e) for e in j.end_sites),
            j.axis,
        )
        for j in skel.joints
    )
    return Skeleton(joints, skel.channels, skel.angle_unit, skel.length_unit, skel.length_scale, skel.root)


def _smooth_noise(rng: np.random.Generator, t: np.ndarray, f_max: float, n: int = 4) -> np.ndarray:
    """A slow random signal of unit size: a few sines below ``f_max`` Hz with random phases."""
    f = rng.uniform(0.05, f_max, n)
    a = rng.uniform(0.3, 1.0, n)
    ph = rng.uniform(0, 2 * np.pi, n)
    return (a[None, :] * np.sin(2 * np.pi * t[:, None] * f[None, :] + ph[None, :])).sum(axis=1) / a.sum()


def _bump(t: np.ndarray, centre: float, width: float) -> np.ndarray:
    """A smooth bump of height 1 at ``centre`` (seconds), ``width`` seconds wide."""
    return np.exp(-0.5 * ((t - centre) / width) ** 2)


def _envelope(t: np.ndarray, start: float, end: float, ramp: float = 0.8) -> np.ndarray:
    """0 before ``start``, 1 from ``start + ramp`` to ``end - ramp``, 0 after ``end`` (smooth steps)."""
    up = np.clip((t - start) / ramp, 0.0, 1.0)
    down = np.clip((end - t) / ramp, 0.0, 1.0)
    s = np.minimum(up, down)
    return s * s * (3 - 2 * s)


def _events(rng: np.random.Generator, start: float, end: float, rate: float, min_gap: float) -> list[float]:
    """Times of irregular events (jumps, kicks, punches) between ``start`` and ``end``, about ``rate`` per second."""
    out, at = [], start + rng.uniform(0.1, 0.6) / rate
    while at < end:
        out.append(at)
        at += max(min_gap, rng.gamma(4.0, 1.0 / (4.0 * rate)))
    return out or [0.5 * (start + end)]


@cache
def _coupling(k: int) -> np.ndarray:
    """How much each rotation channel follows each other one (fixed: the body's mechanics, not a class's)."""
    m = np.random.default_rng(20070164).normal(0.0, 0.06, size=(k, k))
    np.fill_diagonal(m, 0.0)
    return m


class _Take:
    """Builds one take channel by channel."""

    def __init__(self, skel: Skeleton, n: int, fps: float) -> None:
        self.x = np.zeros((n, len(skel.channels)))
        self.t = np.arange(n) / fps
        self.col = {c.name: i for i, c in enumerate(skel.channels)}

    def add(self, name: str, values) -> None:
        self.x[:, self.col[name]] += values


def _gait(k: _Take, rng, env, *, f, hip, knee, foot, arm, elbow, bounce, speed, size, ph) -> None:
    """Walking or running: legs in anti-phase, arms against the legs, pelvis and spine twist, bounce."""
    t = k.t
    w = 2 * np.pi * f * t + ph
    for side, s in (("l", 1.0), ("r", -1.0)):
        sw = np.sin(w + (0 if s > 0 else np.pi))
        k.add(f"{side}femur.rx", -hip * sw * env)
        k.add(f"{side}femur.rz", s * 0.15 * hip * np.sin(w + 0.4) * env)
        k.add(f"{side}tibia.rx", knee * 0.5 * (1 + np.sin(w + (0 if s > 0 else np.pi) + 1.3)) * env)
        k.add(f"{side}foot.rx", foot * np.sin(w + (0 if s > 0 else np.pi) - 0.8) * env)
        k.add(f"{side}toes.rx", 0.4 * foot * np.maximum(0, np.sin(w + (0 if s > 0 else np.pi) - 1.6)) * env)
        k.add(f"{side}humerus.rx", arm * sw * env)
        k.add(f"{side}radius.rx", elbow * 0.5 * (1 + sw) * env)
    k.add("root.ry", 0.12 * hip * np.sin(w) * env)
    k.add("root.rz", 0.06 * hip * np.sin(w + 0.5) * env)
    k.add("lowerback.ry", -0.08 * hip * np.sin(w) * env)
    k.add("thorax.ry", -0.1 * arm * np.sin(w) * env)
    k.add("root.ty", bounce * size * np.sin(2 * w) * env)
    return speed * size * env  # forward speed per frame (length units / s)


def make_motion(
    kind: str, *, seed: int = 0, fps: float = 120.0, seconds: float | None = None, glitches: bool = True
) -> Motion:
    """One take of ``kind`` (one of :data:`CLASSES`), reproducible from ``seed``.

    Parameters
    ----------
    kind : str
        One of :data:`CLASSES`.
    seed : int
        Everything random about the take (performer, timing, capture) comes from it.
    fps : float
        Frame rate.
    seconds : float, optional
        Duration (default: 3 to 6 s, drawn from ``seed``).
    glitches : bool
        Now and then a capture glitch, as in real takes (``False``: the same take without them,
        for a take whose only spikes are those a test puts in).

    Returns
    -------
    Motion
        Degrees and ASF length units, on :func:`skeleton` scaled to the take's body size.
    """
    if kind not in CLASSES:
        raise ValueError(f"kind must be one of {CLASSES}, got {kind!r}")
    rng = np.random.default_rng(seed)
    secs = seconds if seconds is not None else float(rng.uniform(3.0, 6.0))
    n = max(int(secs * fps), 6)
    size = float(rng.uniform(0.85, 1.15))  # body size
    skel = _sized(skeleton().skeleton, size)
    k = _Take(skel, n, fps)
    t = k.t
    tempo = float(rng.lognormal(0.0, 0.15))  # how fast this performer moves
    amp = float(rng.lognormal(0.0, 0.18))  # how big
    ph = float(rng.uniform(0, 2 * np.pi))
    # timing: some idle standing before and after the motion itself
    start = float(rng.uniform(0.0, 0.2)) * secs
    end = secs - float(rng.uniform(0.0, 0.15)) * secs
    env = _envelope(t, start, end)

    # --- the standing body every take shares: posture, sway, breathing, head, hands, turning
    posture = {
        "lowerback.rx": rng.normal(3, 4), "thorax.rx": rng.normal(0, 3), "lowerneck.rx": rng.normal(-3, 4),
        "head.rx": rng.normal(0, 5), "lhumerus.rz": 60 + rng.normal(0, 8), "rhumerus.rz": -60 + rng.normal(0, 8),
        "lradius.rx": rng.normal(15, 8), "rradius.rx": rng.normal(15, 8), "ltibia.rx": abs(rng.normal(4, 3)),
        "rtibia.rx": abs(rng.normal(4, 3)), "lfemur.rx": rng.normal(-3, 3), "rfemur.rx": rng.normal(-3, 3),
        "lwrist.ry": rng.normal(0, 10), "rwrist.ry": rng.normal(0, 10),
    }  # fmt: skip
    for name, v in posture.items():
        k.add(name, v)
    k.add("root.ty", 17.0 * size)
    heading = rng.uniform(-180, 180) + rng.normal(0, 12) * t  # a slow turn, left or right
    k.add("root.ry", heading)
    sway = rng.uniform(0.5, 2.0)
    k.add("root.rz", sway * _smooth_noise(rng, t, 0.5))
    k.add("root.rx", 0.7 * sway * _smooth_noise(rng, t, 0.5))
    k.add("thorax.rx", rng.uniform(0.3, 1.2) * np.sin(2 * np.pi * rng.uniform(0.2, 0.35) * t + ph))
    for j in ("head.ry", "upperneck.ry", "head.rx"):
        k.add(j, rng.uniform(2, 10) * _smooth_noise(rng, t, 0.6))
    for side in "lr":
        for ch in ("wrist.ry", "hand.rx", "fingers.rx", "thumb.rx", "clavicle.rz"):
            k.add(f"{side}{ch}", rng.uniform(1, 6) * _smooth_noise(rng, t, 1.2))

    # --- the class: a few channels each, on top of the shared body
    body = k
    k = _Take(skel, n, fps)
    forward = np.zeros(n)
    side = "r" if rng.random() < 0.5 else "l"
    sign = 1.0 if side == "l" else -1.0
    if kind in ("walk", "run"):
        if kind == "walk":
            f, hip, knee, arm, elbow, bounce, v = 1.0 * tempo, 24, 55, 14, 12, 0.6, 26
        else:
            f, hip, knee, arm, elbow, bounce, v = 1.25 * tempo, 34, 75, 24, 25, 2.0, 45
            for s in "lr":
                k.add(f"{s}radius.rx", rng.normal(55, 20) * env)  # elbows bent while running
        arm *= rng.uniform(0.4, 1.3)  # some swing their arms, some do not
        forward = _gait(k, rng, env, f=f, hip=hip * amp, knee=knee * amp, foot=12 * amp, arm=arm * amp,
                        elbow=elbow * amp, bounce=bounce * amp, speed=v * f * rng.lognormal(0.0, 0.15),
                        size=size, ph=ph)  # fmt: skip
        k.add("lowerback.rx", (2 if kind == "walk" else 8) * env)
    elif kind == "jump":
        for at in _events(rng, start + 0.3, end - 0.5, 0.6 * tempo, 0.9):
            crouch, air = _bump(t, at - 0.25, 0.12), _bump(t, at, 0.1)
            height = rng.uniform(6, 16) * amp * size
            k.add("root.ty", height * air - 3 * size * crouch)
            for s in "lr":
                k.add(f"{s}femur.rx", -45 * amp * crouch - 10 * air)
                k.add(f"{s}tibia.rx", 70 * amp * crouch + 10 * air)
                k.add(f"{s}foot.rx", 20 * amp * crouch - 25 * air)
                k.add(f"{s}humerus.rx", -rng.uniform(30, 80) * amp * air + 20 * crouch)
            k.add("lowerback.rx", 20 * amp * crouch)
            forward += rng.uniform(0, 30) * size * _bump(t, at, 0.15)
    elif kind == "kick":
        steps_until = start
        if rng.random() < 0.5:  # a few steps first
            steps_until = start + rng.uniform(1.0, 1.8)
            forward = _gait(k, rng, _envelope(t, start, steps_until), f=0.9 * tempo, hip=20 * amp, knee=40 * amp,
                            foot=10 * amp, arm=10 * amp, elbow=8, bounce=0.5, speed=22, size=size, ph=ph)  # fmt: skip
        for at in _events(rng, steps_until + 0.4, end - 0.4, 0.6 * tempo, 1.0):
            p, w = rng.uniform(0.08, 0.14), rng.uniform(0.6, 1.0)
            lift, snap = _bump(t, at, p), _bump(t, at + 0.05, 0.6 * p)
            k.add(f"{side}femur.rx", -rng.uniform(60, 100) * amp * lift)
            k.add(f"{side}tibia.rx", 70 * amp * w * (lift - snap) + 30 * amp * lift)
            k.add(f"{side}foot.rx", -20 * amp * snap)
            other = "l" if side == "r" else "r"
            k.add(f"{other}tibia.rx", 12 * lift)
            k.add("lowerback.rx", -12 * amp * lift)
            k.add("lhumerus.rz", 15 * lift)
            k.add("rhumerus.rz", -15 * lift)
    elif kind == "punch":
        guard = rng.uniform(0.8, 1.2)
        for s, sg in (("l", 1.0), ("r", -1.0)):
            k.add(f"{s}humerus.rx", -35 * guard * env)
            k.add(f"{s}humerus.rz", -sg * 30 * guard * env)
            k.add(f"{s}radius.rx", 80 * guard * env)
        bob = 2 * np.pi * rng.uniform(1.5, 2.2) * tempo * t + ph  # footwork: bouncing on the legs
        for s in "lr":
            k.add(f"{s}femur.rx", -rng.uniform(3, 8) * np.sin(bob) * env)
            k.add(f"{s}tibia.rx", rng.uniform(4, 10) * (1 + np.sin(bob)) * env)
        k.add("root.ty", 0.6 * size * np.sin(2 * bob) * env)
        lead = rng.random() < 0.6  # mostly the lead hand, sometimes alternating
        for i, at in enumerate(_events(rng, start + 0.3, end - 0.3, 1.4 * tempo, 0.35)):
            s = side if lead and rng.random() < 0.7 else ("l" if i % 2 else "r")
            p = _bump(t, at, rng.uniform(0.05, 0.08))
            k.add(f"{s}humerus.rx", -rng.uniform(40, 70) * amp * p)
            k.add(f"{s}radius.rx", -rng.uniform(55, 80) * amp * p)
            k.add("thorax.ry", (1 if s == "l" else -1) * rng.uniform(10, 25) * amp * p)
    elif kind == "wave":
        raised = _envelope(t, start, end, ramp=0.6)  # raise the arm, wave, lower it
        k.add(f"{side}humerus.rz", -sign * rng.uniform(90, 130) * raised)
        k.add(f"{side}humerus.rx", -rng.uniform(0, 30) * raised)
        f = rng.uniform(1.4, 2.4) * tempo
        bend, swing = rng.uniform(35, 55), rng.uniform(15, 35) * amp
        k.add(f"{side}radius.rx", (bend + swing * np.sin(2 * np.pi * f * t)) * raised)
        k.add(f"{side}wrist.ry", rng.uniform(5, 25) * amp * np.sin(2 * np.pi * f * t + 1) * raised)
        k.add(f"{side}humerus.ry", rng.uniform(0, 10) * amp * np.sin(2 * np.pi * f * t + 2) * raised)
        if rng.random() < 0.3:  # waving while walking slowly
            forward = _gait(k, rng, env, f=0.8 * tempo, hip=15 * amp, knee=35 * amp, foot=8 * amp, arm=6 * amp,
                            elbow=5, bounce=0.4, speed=18, size=size, ph=ph)  # fmt: skip

    # --- the rest of the body follows the class's channels a little (the same mechanics for every class)
    rot = np.flatnonzero([c.kind == "rotation" for c in skel.channels])
    moving = k.x[:, rot] - k.x[:, rot].mean(axis=0)
    coupling = _coupling(len(rot)) * rng.lognormal(0.0, 0.3, size=len(rot))[None, :]
    k.x[:, rot] += moving @ coupling
    k.x += body.x

    # --- where the root goes: along the heading
    dt = 1.0 / fps
    h = np.radians(heading)
    k.add("root.tx", np.cumsum(forward * np.sin(h)) * dt)
    k.add("root.tz", np.cumsum(forward * np.cos(h)) * dt)

    # --- the capture: noise of each channel's own size, and now and then a glitch
    x = k.x
    level = rng.lognormal(np.log(0.05), 0.5)
    x += rng.normal(0.0, 1.0, size=x.shape) * (level * rng.lognormal(0.0, 0.6, size=x.shape[1]))
    for _ in range(rng.poisson(0.7) if glitches else 0):
        c, at = int(rng.choice(rot)), int(rng.integers(0, n))
        if rng.random() < 0.5:
            x[at, c] += rng.choice([-1, 1]) * rng.uniform(15, 70)  # a spike
        else:
            x[at : at + int(rng.integers(3, 15)), c] += rng.choice([-1, 1]) * rng.uniform(10, 40)  # a short jump
    return Motion(channels=x, skeleton=skel, fps=float(fps), fps_source="argument", format="array")


def write_demo_take(
    path: str | os.PathLike, kind: str, *, seed: int = 0, fps: float = 120.0, glitches: bool = True
) -> Path:
    """Writes one generated take as ``.bvh`` or ``.amc`` (with ``SS.asf`` beside it) and returns its path
    (``glitches`` as for :func:`make_motion`)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    m = make_motion(kind, seed=seed, fps=fps, glitches=glitches)
    if path.suffix.lower() == ".bvh":
        return write_bvh(path, m)
    if path.suffix.lower() == ".amc":
        asf_path = path.parent / f"{path.stem.split('_')[0]}.asf"
        if not asf_path.exists():
            with atomic_write(asf_path) as f:
                f.write(asf_text(name="fmdistance-synthetic"))
        return write_amc(path, m)
    raise ValueError(f"suffix must be .bvh or .amc, got {path.suffix!r}")


def write_demo_library(
    folder: str | os.PathLike,
    *,
    per_class: int = 6,
    seed: int = 0,
    formats: tuple[str, ...] = ("amc", "bvh"),
    glitches: bool = True,
) -> list[tuple[Path, str]]:
    """Writes ``per_class`` takes of every class, alternating formats; returns (path, label) pairs
    (``glitches`` as for :func:`make_motion`)."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    out = []
    k = 0
    for ci, kind in enumerate(CLASSES):
        for i in range(per_class):
            fmt = formats[k % len(formats)]
            k += 1
            name = f"{ci + 1:02d}_{i + 1:02d}.{fmt}" if fmt == "amc" else f"{kind}_{i + 1:02d}.bvh"
            sub = folder / fmt
            sub.mkdir(exist_ok=True)
            take = write_demo_take(sub / name, kind, seed=seed * 1000 + ci * 100 + i, glitches=glitches)
            out.append((take, kind))
    return out
