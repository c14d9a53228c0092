"""Procedural motions on a CMU-like skeleton, written as real ASF/AMC and BVH files.

Each class (walk, run, jump, kick, punch, wave) is a few periodic or impulsive
joint-angle patterns; every take varies speed, amplitude, timing, duration and
noise, so a library of them behaves like a small real one.

>>> m = make_motion("walk", seed=3)
>>> m.n_channels, m.fps
(62, 120.0)
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ..io.asf import AsfSkeleton, parse_asf
from ..io.cmu import asf_text
from ..io.writers import atomic_write, write_amc, write_bvh
from ..motion import Motion

__all__ = ["CLASSES", "skeleton", "make_motion", "write_demo_take", "write_demo_library"]

CLASSES = ("walk", "run", "jump", "kick", "punch", "wave")


def skeleton() -> AsfSkeleton:
    """The generated CMU-like skeleton (31 bones, 62 channels)."""
    return parse_asf(asf_text(name="fmdistance-synthetic"), path="<synthetic skeleton>")


def _wave(t, f, phase, harmonic=1):
    return np.sin(2 * np.pi * f * harmonic * t + phase)


def _pulses(t, rate, phase, width):
    """Smooth bumps in [0, 1], ``rate`` per second."""
    x = (t * rate + phase / (2 * np.pi)) % 1.0
    return np.exp(-0.5 * ((x - 0.5) / width) ** 2)


def make_motion(kind: str, *, seed: int = 0, fps: float = 120.0, seconds: float | None = None) -> Motion:
    """One take of ``kind`` (one of :data:`CLASSES`), reproducible from ``seed``."""
    if kind not in CLASSES:
        raise ValueError(f"kind must be one of {CLASSES}, got {kind!r}")
    rng = np.random.default_rng(seed)
    asf = skeleton()
    skel = asf.skeleton
    secs = seconds if seconds is not None else float(rng.uniform(3.0, 5.0))
    n = max(int(secs * fps), 6)
    t = np.arange(n) / fps
    speed = rng.uniform(0.85, 1.15)
    amp = rng.uniform(0.8, 1.2)
    ph = rng.uniform(0, 2 * np.pi)
    x = np.zeros((n, len(skel.channels)))
    col = {c.name: i for i, c in enumerate(skel.channels)}

    def add(name: str, values) -> None:
        x[:, col[name]] += values

    # resting posture and a slow turn of the whole body
    add("root.ty", 17.0)
    add("root.ry", rng.uniform(-180, 180) + rng.uniform(-10, 10) * t)
    add("lhumerus.rz", 60.0)
    add("rhumerus.rz", -60.0)
    if kind in ("walk", "run"):
        f = (0.9 if kind == "walk" else 1.4) * speed
        hip, knee, arm, elbow = (25, 30, 15, 15) if kind == "walk" else (45, 70, 35, 60)
        v = (23.0 if kind == "walk" else 60.0) * speed
        add("root.tz", v * t)
        add("root.ty", (0.5 if kind == "walk" else 2.0) * amp * _wave(t, f, ph, 2))
        for side, s in (("l", 1), ("r", -1)):
            add(f"{side}femur.rx", -hip * amp * s * _wave(t, f, ph))
            add(f"{side}tibia.rx", knee * amp * (1 + _wave(t, f, ph + s * np.pi / 2)) / 2)
            add(f"{side}foot.rx", 10 * amp * s * _wave(t, f, ph + 0.5))
            add(f"{side}humerus.rx", arm * amp * s * _wave(t, f, ph))
            add(f"{side}radius.rx", elbow * amp * (1 + _wave(t, f, ph)) / 2)
        add("lowerback.ry", 5 * amp * _wave(t, f, ph))
        add("thorax.ry", -6 * amp * _wave(t, f, ph))
    elif kind == "jump":
        rate = 0.7 * speed
        p = _pulses(t, rate, ph, 0.12)
        add("root.ty", 12 * amp * p)
        add("root.tz", 8 * speed * t)
        for side in "lr":
            add(f"{side}femur.rx", -50 * amp * _pulses(t, rate, ph - 0.6, 0.1))
            add(f"{side}tibia.rx", 80 * amp * _pulses(t, rate, ph - 0.6, 0.1))
            add(f"{side}humerus.rx", -70 * amp * p)
        add("lowerback.rx", 20 * amp * _pulses(t, rate, ph - 0.6, 0.1))
    elif kind == "kick":
        rate = 0.6 * speed
        side = "r" if rng.random() < 0.5 else "l"
        p = _pulses(t, rate, ph, 0.07)
        add(f"{side}femur.rx", -80 * amp * p)
        add(f"{side}tibia.rx", 60 * amp * _pulses(t, rate, ph - 0.3, 0.06))
        add("lowerback.rx", -10 * amp * p)
        add("lhumerus.rx", 10 * amp * p)
        add("rhumerus.rx", -10 * amp * p)
    elif kind == "punch":
        rate = 1.2 * speed
        for side, shift in (("l", 0.0), ("r", np.pi)):
            p = _pulses(t, rate / 2, ph + shift, 0.06)
            add(f"{side}humerus.rx", -75 * amp * p)
            add(f"{side}radius.rx", 90 * amp * (1 - p) + 10)
        add("thorax.ry", 20 * amp * _wave(t, rate / 2, ph))
        add("lfemur.rx", -10)
        add("rfemur.rx", 10)
    elif kind == "wave":
        f = 1.8 * speed
        side = "r" if rng.random() < 0.5 else "l"
        sign = -1 if side == "r" else 1
        add(f"{side}humerus.rz", sign * -110)
        add(f"{side}radius.rx", 40 + 35 * amp * _wave(t, f, ph))
        add(f"{side}wrist.ry", 20 * amp * _wave(t, f, ph + 1))
        add("head.ry", 5 * amp * _wave(t, f / 3, ph))
    # every joint takes part in a motion in its own way: a class "style" of small
    # oscillations over all angles (fixed per class), jittered per take
    style = np.random.default_rng(1000 + CLASSES.index(kind))
    rot = np.array([c.kind == "rotation" for c in skel.channels])
    n_rot = int(rot.sum())
    style_amp = style.lognormal(mean=0.5, sigma=0.8, size=n_rot)
    style_f = style.uniform(0.3, 2.5, size=n_rot)
    jitter = rng.uniform(0.8, 1.25, size=n_rot)
    phases = rng.uniform(0, 2 * np.pi, size=n_rot)
    x[:, rot] += style_amp * jitter * np.sin(2 * np.pi * np.outer(t, style_f * speed) + phases)
    # capture noise on every channel
    x += rng.normal(0.0, 0.05, size=x.shape)
    return Motion(channels=x, skeleton=skel, fps=float(fps), fps_source="argument", format="array")


def write_demo_take(path: str | os.PathLike, kind: str, *, seed: int = 0, fps: float = 120.0) -> Path:
    """Writes one generated take as ``.bvh`` or ``.amc`` (with ``SS.asf`` beside it) and returns its path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    m = make_motion(kind, seed=seed, fps=fps)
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
    folder: str | os.PathLike, *, per_class: int = 6, seed: int = 0, formats: tuple[str, ...] = ("amc", "bvh")
) -> list[tuple[Path, str]]:
    """Writes ``per_class`` takes of every class, alternating formats; returns (path, label) pairs."""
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
            out.append((write_demo_take(sub / name, kind, seed=seed * 1000 + ci * 100 + i), kind))
    return out
