"""Generated takes for the glitch tests: vigorous clean motions, and known glitches injected into takes."""

from __future__ import annotations

import numpy as np
from fmdistance.datasets import synthetic
from fmdistance.motion import Motion

#: Joints a glitch is injected into: big enough to move the body (hands, feet, head: see the README).
MAJOR = ("lfemur", "rfemur", "ltibia", "rtibia", "lhumerus", "rhumerus", "lradius", "rradius", "lowerback",
         "thorax", "root")  # fmt: skip



def _pulses(t, rate, phase, width):
    """Smooth bumps in [0, 1], ``rate`` per second."""
    x = (t * rate + phase / (2 * np.pi)) % 1.0
    return np.exp(-0.5 * ((x - 0.5) / width) ** 2)

def _with(m: Motion, x: np.ndarray) -> Motion:
    return Motion(channels=x, skeleton=m.skeleton, fps=m.fps, fps_source=m.fps_source, format=m.format)


def vigorous(kind: str, *, seed: int, fps: float = 120.0, seconds: float = 4.0) -> Motion:
    """A clean but vigorous take: ``run`` (sprint), ``jump`` (high jumps with hard landings), ``dance``
    (spins through +-180 degrees, leaps, fast arm sweeps, kicks) or ``fight`` (punches and kicks)."""
    rng = np.random.default_rng(seed)
    base = {"run": "run", "jump": "jump", "dance": "wave", "fight": "punch"}[kind]
    m = synthetic.make_motion(base, seed=seed, fps=fps, seconds=seconds, glitches=False)
    x = m.channels.copy()
    col = {c: i for i, c in enumerate(m.skeleton.channel_names)}
    t = np.arange(len(x)) / fps
    ph = rng.uniform(0, 2 * np.pi, size=8)

    def add(name, v):
        x[:, col[name]] += v

    def landing(rate, phase, depth):
        """Knee flexion that starts abruptly at each landing (a velocity step, as on impact) and recovers."""
        u = (t * rate + phase / (2 * np.pi)) % 1.0
        return depth * np.where(u < 0.3, np.sin(np.pi * u / 0.3), 0.0)

    if kind == "run":  # a sprint: faster, larger strides, arms pumping
        f = rng.uniform(2.5, 3.2)
        for side, s in (("l", 1), ("r", -1)):
            add(f"{side}femur.rx", -s * 60 * np.sin(2 * np.pi * f * t + ph[0]))
            add(f"{side}tibia.rx", 50 * (1 + np.sin(2 * np.pi * f * t + ph[0] + s * np.pi / 2)))
            add(f"{side}humerus.rx", s * 55 * np.sin(2 * np.pi * f * t + ph[0]))
            add(f"{side}radius.rx", 40 * (1 + np.sin(2 * np.pi * f * t + ph[1])))
        add("root.tz", 90 * t)  # with the base run: some 8 m/s
        add("root.ty", 3 * np.abs(np.sin(2 * np.pi * f * t + ph[0])))  # bounces with a kink at each step
    elif kind == "jump":  # high jumps, hard landings, arms thrown up
        rate = rng.uniform(0.8, 1.2)
        for side in "lr":
            add(f"{side}tibia.rx", landing(rate, ph[0], 110))
            add(f"{side}femur.rx", -landing(rate, ph[0], 80))
            add(f"{side}humerus.rz", (1 if side == "l" else -1) * 90 * np.sin(2 * np.pi * rate * t + ph[1]) ** 2)
        air = (t * rate + ph[0] / (2 * np.pi)) % 1.0
        add("root.ty", 25 * np.where(air > 0.3, np.sin(np.pi * (air - 0.3) / 0.7), 0.0))
        add("lowerback.rx", landing(rate, ph[0], 35))
    elif kind == "dance":  # pirouettes through +-180 degrees, leaps, sweeping arms, high kicks
        add("root.ry", rng.choice([-1, 1]) * rng.uniform(540, 900) * t)  # 1.5-2.5 turns a second
        add("root.ty", 8 * np.abs(np.sin(2 * np.pi * 0.9 * t + ph[2])))
        for side, s in (("l", 1), ("r", -1)):
            add(f"{side}humerus.rz", s * 80 * np.sin(2 * np.pi * 2.2 * t + ph[3]))
            add(f"{side}humerus.ry", 70 * np.sin(2 * np.pi * 1.7 * t + ph[4] + s))
            add(f"{side}radius.rx", 60 * (1 + np.sin(2 * np.pi * 2.6 * t + ph[5])))
        add("rfemur.rx", -110 * _pulses(t, 1.1, ph[6], 0.08))
        add("lfemur.rz", 50 * np.sin(2 * np.pi * 1.3 * t + ph[7]))
        add("thorax.ry", 35 * np.sin(2 * np.pi * 1.6 * t + ph[1]))
        add("lowerback.rx", 30 * np.sin(2 * np.pi * 0.8 * t + ph[2]))
    else:  # fight: fast punches and a roundhouse kick
        for side, shift in (("l", 0.0), ("r", np.pi)):
            p = _pulses(t, 1.6, ph[0] + shift, 0.09)  # out and back in some 0.2 s
            add(f"{side}humerus.rx", -100 * p)
            add(f"{side}radius.rx", 120 * (1 - p))
        k = _pulses(t, 0.7, ph[1], 0.08)
        add("rfemur.rx", -120 * k)
        add("rfemur.rz", 60 * k)
        add("rtibia.rx", 90 * _pulses(t, 0.7, ph[1] - 0.4, 0.07))
        add("thorax.ry", 50 * np.sin(2 * np.pi * 0.8 * t + ph[2]))
        add("root.ry", 120 * _pulses(t, 0.7, ph[1], 0.1))
    x += rng.normal(0.0, 0.15, size=x.shape)  # capture noise
    return _with(m, x)


def inject(m: Motion, *, n: int, seed: int, spacing: float = 0.4) -> tuple[Motion, list[tuple[int, int, str]]]:
    """``n`` glitches at random frames, at least ``spacing`` seconds apart: a joint that jumps 30-170
    degrees (a half turn for some) for 1-5 frames, the arms swapped for 1-8 frames, the root displaced
    for 1-4 frames. Returns the motion and (first, last, kind) of each, 0-based frames."""
    rng = np.random.default_rng(seed)
    x = m.channels.copy()
    names = m.skeleton.channel_names
    col = {c: i for i, c in enumerate(names)}
    # one glitch in each of n equal parts of the take, away from the ends of the part
    edges = np.linspace(0, len(x), n + 1).astype(int)
    margin = int(spacing * m.fps / 2)
    if edges[1] - edges[0] < 2 * margin + 10:
        raise ValueError(f"a take of {len(x)} frames is too short for {n} glitches {spacing} s apart")
    starts = [int(rng.integers(a + margin, b - margin - 8)) for a, b in zip(edges[:-1], edges[1:], strict=True)]
    out = []
    for f in sorted(starts):
        kind = rng.choice(["flip", "swap", "root"], p=[0.6, 0.2, 0.2])
        if kind == "flip":
            joint = str(rng.choice(MAJOR))
            axes = [c for c in names if c.startswith(f"{joint}.r")]
            length = int(rng.integers(1, 6))
            amp = 180.0 if rng.random() < 0.25 else rng.uniform(30, 170)
            x[f : f + length, col[str(rng.choice(axes))]] += rng.choice([-1, 1]) * amp
        elif kind == "swap":  # where the arms are apart (a swap of arms in the same pose changes nothing)
            length = int(rng.integers(1, 9))
            left = [col[f"l{b}.r{a}"] for b in ("humerus", "radius") for a in "xyz" if f"l{b}.r{a}" in col]
            right = [col["r" + names[i][1:]] for i in left]
            if np.abs(x[f : f + length, left] - x[f : f + length, right]).max() < 40:
                kind, left, right = "flip", left[:1], left[:1]
                x[f : f + length, left] += 120.0
            else:
                x[f : f + length, left + right] = x[f : f + length, right + left]
        else:
            length = int(rng.integers(1, 5))
            v = rng.normal(size=3)
            leap = v / np.linalg.norm(v) * rng.uniform(3, 8)  # a sixth to a half of the body's reach
            x[f : f + length, [col["root.tx"], col["root.ty"], col["root.tz"]]] += leap
        out.append((f, f + length - 1, str(kind)))
    return _with(m, x), out
