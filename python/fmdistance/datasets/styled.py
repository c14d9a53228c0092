"""A generated library of contents x styles x subjects, where the classes differ in fine structure.

What plain energy features find hard, and what honest protocols expose:

* **turn-left vs turn-right**: the same walk along a path that curves one way or the other (the
  same energies; only the sign of the yaw rate and of the lateral lean differ);
* **raise vs wave** of the same arm: both lift the right arm to the same height; a raise lifts and
  lowers it slowly, a wave holds it up and swings the forearm;
* the same contents in several **styles** (neutral, energetic, tired, sneaky, proud: tempo, size of
  the movements, posture, knee bend, arm carriage), so a tired run is close to an energetic walk;
* several **subjects** (body size, personal posture and tempo), takes of 2.5 to 6 s, world heading
  drawn at random, idle time at the ends, capture noise and the shared standing body of
  :mod:`fmdistance.datasets.synthetic`.

Each take carries ``content``, ``style`` and ``subject``: the protocols "content across styles"
(``label=content``, ``exclude_same="style"``), "style across contents" and "content across
subjects" are one argument each (:func:`fmdistance.evaluation.leave_one_out`).

>>> takes = make_styled_takes(contents=("turn-left", "wave"), styles=("neutral",), subjects=2, seed=0)
>>> [(t.content, t.style, t.subject) for t in takes]
[('turn-left', 'neutral', 's0'), ('turn-left', 'neutral', 's1'), ('wave', 'neutral', 's0'), ('wave', 'neutral', 's1')]
>>> takes[0].motion.n_channels
62
"""

from __future__ import annotations

import csv
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..io.writers import atomic_write, write_bvh
from ..motion import Motion
from .synthetic import _coupling, _envelope, _gait, _sized, _smooth_noise, _Take, skeleton

__all__ = ["CONTENTS", "STYLES", "StyledTake", "make_styled_motion", "make_styled_takes", "write_styled_library"]

#: The contents (what is done).
CONTENTS = ("walk", "turn-left", "turn-right", "run", "raise", "wave", "kick", "punch")
#: The styles (how): tempo, movement size, trunk lean, knee bend, arm carriage, root height.
STYLES: dict[str, dict[str, float]] = {
    "neutral": {"tempo": 1.0, "amp": 1.0, "lean": 0.0, "knee": 0.0, "arms": 0.0, "height": 0.0},
    "energetic": {"tempo": 1.25, "amp": 1.35, "lean": -3.0, "knee": 4.0, "arms": 10.0, "height": 0.3},
    "tired": {"tempo": 0.75, "amp": 0.65, "lean": 14.0, "knee": 8.0, "arms": -8.0, "height": -0.8},
    "sneaky": {"tempo": 0.85, "amp": 0.8, "lean": 22.0, "knee": 28.0, "arms": 25.0, "height": -2.5},
    "proud": {"tempo": 0.95, "amp": 1.1, "lean": -12.0, "knee": -2.0, "arms": -15.0, "height": 0.6},
}


@dataclass(frozen=True)
class StyledTake:
    """One generated take and what it is."""

    name: str
    content: str
    style: str
    subject: str
    motion: Motion


def _subject(k: int) -> dict[str, float]:
    r = np.random.default_rng([4242, k])
    return {
        "size": float(r.uniform(0.85, 1.15)),
        "tempo": float(r.lognormal(0.0, 0.12)),
        "amp": float(r.lognormal(0.0, 0.15)),
        "lean": float(r.normal(0, 4)),
        "arm": float(r.normal(0, 6)),
        "knee": float(abs(r.normal(4, 3))),
    }


def make_styled_motion(content: str, style: str, subject: int, *, seed: int = 0, fps: float = 120.0) -> Motion:
    """One take of ``content`` in ``style`` by subject ``subject`` (module documentation)."""
    if content not in CONTENTS:
        raise ValueError(f"content must be one of {CONTENTS}, got {content!r}")
    if style not in STYLES:
        raise ValueError(f"style must be one of {tuple(STYLES)}, got {style!r}")
    st, sb = STYLES[style], _subject(subject)
    rng = np.random.default_rng([seed, CONTENTS.index(content), list(STYLES).index(style), subject])
    secs = float(rng.uniform(2.5, 6.0))
    n = int(secs * fps)
    size = sb["size"]
    skel = _sized(skeleton().skeleton, size)
    body, k = _Take(skel, n, fps), _Take(skel, n, fps)
    t = body.t
    tempo = st["tempo"] * sb["tempo"] * float(rng.lognormal(0.0, 0.1))
    amp = st["amp"] * sb["amp"] * float(rng.lognormal(0.0, 0.12))
    ph = float(rng.uniform(0, 2 * np.pi))
    start, end = float(rng.uniform(0.0, 0.15)) * secs, secs - float(rng.uniform(0.0, 0.12)) * secs
    env = _envelope(t, start, end)

    # the standing body: the style's and the subject's posture, sway, breathing, head and hands
    lean = st["lean"] + sb["lean"]
    posture = {
        "lowerback.rx": 3 + 0.6 * lean, "thorax.rx": 0.4 * lean, "lowerneck.rx": -3 - 0.3 * lean,
        "lhumerus.rz": 60 - st["arms"] - sb["arm"], "rhumerus.rz": -60 + st["arms"] + sb["arm"],
        "lradius.rx": 15 + 0.8 * st["arms"], "rradius.rx": 15 + 0.8 * st["arms"],
        "ltibia.rx": sb["knee"] + st["knee"], "rtibia.rx": sb["knee"] + st["knee"],
        "lfemur.rx": -3 - 0.6 * st["knee"], "rfemur.rx": -3 - 0.6 * st["knee"],
    }  # fmt: skip
    for name, v in posture.items():
        body.add(name, v + rng.normal(0, 2))
    body.add("root.ty", (17.0 + st["height"]) * size)
    heading = np.full(n, rng.uniform(-180, 180))
    sway = rng.uniform(0.5, 2.0)
    body.add("root.rz", sway * _smooth_noise(rng, t, 0.5))
    body.add("root.rx", 0.7 * sway * _smooth_noise(rng, t, 0.5))
    body.add("thorax.rx", rng.uniform(0.3, 1.2) * np.sin(2 * np.pi * rng.uniform(0.2, 0.35) * t + ph))
    for j in ("head.ry", "upperneck.ry", "head.rx"):
        body.add(j, rng.uniform(2, 8) * _smooth_noise(rng, t, 0.6))
    for side in "lr":
        for ch in ("wrist.ry", "hand.rx", "fingers.rx", "clavicle.rz"):
            body.add(f"{side}{ch}", rng.uniform(1, 5) * _smooth_noise(rng, t, 1.2))

    forward = np.zeros(n)
    if content in ("walk", "turn-left", "turn-right", "run"):
        run = content == "run"
        f = (1.3 if run else 1.0) * tempo
        hip, knee = (32 if run else 24) * amp, (70 if run else 52) * amp
        forward = _gait(k, rng, env, f=f, hip=hip, knee=knee, foot=11 * amp, arm=(22 if run else 13) * amp,
                        elbow=(22 if run else 10) * amp, bounce=(1.8 if run else 0.6) * amp,
                        speed=(44 if run else 26) * f * rng.lognormal(0.0, 0.12), size=size, ph=ph)  # fmt: skip
        if run:
            for s in "lr":
                k.add(f"{s}radius.rx", rng.normal(50, 12) * env)
        if content != "walk":
            # a steady turn along the path: the heading turns, the body leans into the curve
            rate = (1.0 if content == "turn-left" else -1.0) * rng.uniform(20, 55) * np.sqrt(tempo)
            turn = np.cumsum(rate * env) / fps
            heading = heading + turn
            k.add("root.rz", -0.08 * rate * env)  # the lean into the curve
            k.add("lowerback.ry", 0.05 * rate * env)
        else:
            heading = heading + rng.normal(0, 4) * t  # a walk wanders a little
    elif content in ("raise", "wave"):
        side, sign = "r", -1.0
        f = rng.uniform(1.5, 2.4) * tempo
        if content == "wave":  # up, swing the forearm, down
            up = _envelope(t, start, end, ramp=0.6)
            k.add(f"{side}humerus.rz", -sign * rng.uniform(95, 125) * up)
            k.add(f"{side}humerus.rx", -rng.uniform(5, 25) * up)
            swing = rng.uniform(12, 30) * amp
            k.add(f"{side}radius.rx", (rng.uniform(35, 55) + swing * np.sin(2 * np.pi * f * t)) * up)
            k.add(f"{side}wrist.ry", rng.uniform(5, 20) * amp * np.sin(2 * np.pi * f * t + 1) * up)
        else:  # lift and lower the straight arm, a few times, to the same height
            g = rng.uniform(0.35, 0.6) * tempo
            lift = 0.5 * (1 - np.cos(2 * np.pi * g * (t - start))) * env
            k.add(f"{side}humerus.rz", -sign * rng.uniform(95, 125) * lift)
            k.add(f"{side}humerus.rx", -rng.uniform(5, 25) * lift)
            k.add(f"{side}radius.rx", rng.uniform(5, 20) * lift)
            k.add(f"{side}wrist.ry", rng.uniform(2, 8) * amp * np.sin(2 * np.pi * f * t) * lift)
    elif content == "kick":
        for at in np.arange(start + 0.6, end - 0.4, rng.uniform(1.0, 1.6) / tempo):
            p = rng.uniform(0.09, 0.15) / tempo
            lift = np.exp(-0.5 * ((t - at) / p) ** 2)
            k.add("rfemur.rx", -rng.uniform(55, 95) * amp * lift)
            k.add("rtibia.rx", 60 * amp * lift)
            k.add("lowerback.rx", -10 * amp * lift)
    else:  # punch
        for s, sg in (("l", 1.0), ("r", -1.0)):
            k.add(f"{s}humerus.rx", -35 * env)
            k.add(f"{s}humerus.rz", -sg * 30 * env)
            k.add(f"{s}radius.rx", 80 * env)
        for i, at in enumerate(np.arange(start + 0.4, end - 0.3, rng.uniform(0.4, 0.7) / tempo)):
            s = "lr"[i % 2]
            p = np.exp(-0.5 * ((t - at) / rng.uniform(0.05, 0.08)) ** 2)
            k.add(f"{s}humerus.rx", -rng.uniform(40, 70) * amp * p)
            k.add(f"{s}radius.rx", -rng.uniform(55, 80) * amp * p)
            k.add("thorax.ry", (1 if s == "l" else -1) * rng.uniform(10, 25) * amp * p)

    rot = np.flatnonzero([c.kind == "rotation" for c in skel.channels])
    moving = k.x[:, rot] - k.x[:, rot].mean(axis=0)
    k.x[:, rot] += moving @ (_coupling(len(rot)) * rng.lognormal(0.0, 0.3, size=len(rot))[None, :])
    k.x += body.x
    k.add("root.ry", heading)
    h = np.radians(heading)
    k.add("root.tx", np.cumsum(forward * np.sin(h)) / fps)
    k.add("root.tz", np.cumsum(forward * np.cos(h)) / fps)
    x = k.x
    level = rng.lognormal(np.log(0.08), 0.5)
    x += rng.normal(0.0, 1.0, size=x.shape) * (level * rng.lognormal(0.0, 0.6, size=x.shape[1]))
    return Motion(channels=x, skeleton=skel, fps=float(fps), fps_source="argument", format="array")


def make_styled_takes(
    *,
    contents=CONTENTS,
    styles=tuple(STYLES),
    subjects: int = 4,
    seed: int = 0,
    fps: float = 120.0,
) -> list[StyledTake]:
    """One take of every content x style x subject (``subjects`` of them), reproducible from ``seed``."""
    out = []
    for c in contents:
        for s in styles:
            for k in range(subjects):
                m = make_styled_motion(c, s, k, seed=seed, fps=fps)
                out.append(StyledTake(f"{c}_{s}_s{k}", c, s, f"s{k}", m))
    return out


def write_styled_library(folder: str | os.PathLike, takes: list[StyledTake]) -> Path:
    """Writes the takes as BVH files into ``folder`` with ``labels.csv`` (name, content, style, subject);
    returns the CSV's path (index with ``--labels labels.csv --label-column content``)."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    for tk in takes:
        write_bvh(folder / f"{tk.name}.bvh", tk.motion)
    path = folder / "labels.csv"
    with atomic_write(path) as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(["name", "content", "style", "subject"])
        for tk in takes:
            w.writerow([tk.name, tk.content, tk.style, tk.subject])
    return path
