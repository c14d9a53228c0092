"""Long takes made of short ones: smooth cross-fades, angles blended without wrap, the root path continued.

Used to build test and benchmark sessions whose true segments are known (:func:`join_motions`).
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ..errors import FMDistanceError
from ..motion import Motion

__all__ = ["join_motions", "write_demo_session"]


def join_motions(motions: Sequence[Motion], *, fade: float = 0.5, up_axis: str = "y") -> tuple[Motion, list[tuple]]:
    """One motion of ``motions`` one after another (same skeleton and rate), ``fade`` seconds cross-faded.

    Each take's rotation channels are shifted by whole turns (360 degrees or 2 pi) so that its first
    frame lies nearest the last frame of what comes before (a blend never crosses a wrap), and its
    horizontal root translation is moved so that its path starts where the previous one ends. The
    last ``fade`` seconds of one take and the first of the next are blended with a raised-cosine weight.

    Returns
    -------
    motion : Motion
    spans : list of (start_s, end_s)
        Where each input lies in the result (the fades shared by neighbours).
    """
    if not motions:
        raise FMDistanceError("nothing to join")
    first = motions[0]
    fps = float(first.fps)
    sig = first.skeleton.signature
    for m in motions[1:]:
        if m.skeleton.signature != sig or abs(float(m.fps) - fps) > 1e-9:
            raise FMDistanceError("join_motions needs takes of one skeleton and frame rate")
    skel = first.skeleton
    turn = 360.0 if skel.angle_unit != "rad" else 2 * np.pi
    rot = np.array([c.kind == "rotation" for c in skel.channels], dtype=bool)
    root = skel.joints[skel.root].name
    horiz = np.array([c.joint == root and c.kind == "translation" and c.axis != up_axis for c in skel.channels])
    f = max(1, round(fade * fps))
    out = np.asarray(first.channels, dtype=np.float64).copy()
    spans = [(0.0, (len(out) - 1) / fps)]
    w = 0.5 - 0.5 * np.cos(np.linspace(0.0, np.pi, f))[:, None]  # 0 -> 1
    for m in motions[1:]:
        x = np.asarray(m.channels, dtype=np.float64).copy()
        if len(x) <= f or len(out) <= f:
            raise FMDistanceError(f"a take of {len(x)} frames is shorter than the {fade:g} s cross-fade")
        tail = out[-f:]
        # whole turns so the next take starts near where the last ends; the root path continued
        x[:, rot] -= np.round((x[0, rot] - tail[0, rot]) / turn) * turn
        x[:, horiz] += tail[0, horiz] - x[0, horiz]
        blend = (1 - w) * tail + w * x[:f]
        start = (len(out) - f) / fps
        out = np.vstack([out[:-f], blend, x[f:]])
        # what follows moves on from the blend's end
        spans.append((start, (len(out) - 1) / fps))
    return dataclasses.replace(first, channels=out, path=None, quaternions=None), spans


def write_demo_session(
    path: str | os.PathLike, kinds: Sequence[str] | None = None, *, seed: int = 0, fade: float = 0.5
) -> tuple[Path, list[tuple[str, float, float]]]:
    """Writes a generated long take: one generated take of each of ``kinds`` (default: every class of
    :mod:`fmdistance.datasets.synthetic`, twice, shuffled) joined by :func:`join_motions`, as ``.bvh`` or
    ``.amc`` (with ``SS.asf`` beside it, as :func:`~fmdistance.datasets.synthetic.write_demo_take`).

    Returns
    -------
    path : Path
    segments : list of (kind, start_s, end_s)
        What the session holds where.
    """
    from ..datasets.synthetic import CLASSES, asf_text, make_motion  # lazy: loads email, http, urllib
    from ..io.writers import atomic_write, write_amc, write_bvh  # lazy: loads email, http, urllib

    rng = np.random.default_rng(seed)
    if kinds is None:
        kinds = [str(k) for k in rng.permutation(list(CLASSES) * 2)]
    motions = [make_motion(k, seed=seed * 1000 + 500 + i) for i, k in enumerate(kinds)]
    long, spans = join_motions(motions, fade=fade)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if path.suffix.lower() == ".bvh":
        write_bvh(path, long)
    elif path.suffix.lower() == ".amc":
        asf = path.parent / f"{path.stem.split('_')[0]}.asf"
        if not asf.exists():
            with atomic_write(asf) as f:
                f.write(asf_text(name="fmdistance-synthetic"))
        write_amc(path, long)
    else:
        raise FMDistanceError(f"a session is written as .bvh or .amc, got {path.name}")
    return path, [(k, a, b) for k, (a, b) in zip(kinds, spans, strict=True)]
