"""The body's lateral axis (right hip to left hip) in the body root's own frame.

The profile reads the body's heading each frame from this axis turned by the body
root's world rotation and projected on the ground. Sides come from joint names in the
usual conventions (``LeftUpLeg``, ``lfemur``, ``left_hip``, ``Bip01 L Thigh``,
``thigh_l``, ``DEF-thigh.L``, ``UpperLeg_L``, ...); without names the two mirrored
subtrees under the root still give the axis, with its sign unknown.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..motion import Skeleton
from ._names import parse_name
from ._root import RootChain

__all__ = ["Lateral", "lateral_axis", "side_of"]

def side_of(name: str) -> int:
    """+1 for a left joint, -1 for a right one, 0 when the name does not say (:func:`parse_name`).

    Examples
    --------
    >>> [side_of(n) for n in ("LeftUpLeg", "rfemur", "Bip01 L Thigh", "thigh_r", "DEF-thigh.L", "Spine")]
    [1, -1, 1, -1, 1, 0]
    """
    return {"left": 1, "right": -1}.get(parse_name(name).side or "", 0)


@dataclass(frozen=True)
class Lateral:
    """The lateral axis and how it was found.

    Attributes
    ----------
    axis : ndarray of shape (3,)
        Unit vector in the body root's frame, pointing to the body's left.
    signed : bool
        Whether names told left from right (otherwise the sign is a guess).
    how : str
    """

    axis: np.ndarray
    signed: bool
    how: str


def _rest_positions(skeleton: Skeleton) -> np.ndarray:
    pos = np.zeros((len(skeleton.joints), 3))
    for i, j in enumerate(skeleton.joints):
        off = np.asarray((tuple(j.offset) + (0.0, 0.0, 0.0))[:3], dtype=float)
        pos[i] = off + (pos[j.parent] if j.parent is not None else 0.0)
    return pos


_CACHE: dict[tuple[int, tuple[int, ...], str], tuple[Skeleton, Lateral | None]] = {}


def lateral_axis(skeleton: Skeleton, chain: RootChain, up_axis: str = "y") -> Lateral | None:
    """The body's lateral axis under ``chain``'s body root, or None where no two mirrored sides exist.

    The rest positions of each child subtree of the body root are averaged; the left and
    right subtrees (by name) give ``mean(left) - mean(right)`` without its up component.
    """
    key = (id(skeleton), chain.joints, up_axis)
    hit = _CACHE.get(key)
    if hit is not None and hit[0] is skeleton:
        return hit[1]
    out = _lateral_axis(skeleton, chain, up_axis)
    if len(_CACHE) > 256:
        _CACHE.clear()
    _CACHE[key] = (skeleton, out)
    return out


def _lateral_axis(skeleton: Skeleton, chain: RootChain, up_axis: str) -> Lateral | None:
    if not chain.joints:
        return None
    root = chain.joints[-1]
    joints = skeleton.joints
    kids: dict[int, list[int]] = {}
    for i, j in enumerate(joints):
        if j.parent is not None:
            kids.setdefault(j.parent, []).append(i)
    pos = _rest_positions(skeleton)
    up = "xyz".index(up_axis)

    def subtree(i: int) -> list[int]:
        out, stack = [], [i]
        while stack:
            j = stack.pop()
            out.append(j)
            stack.extend(kids.get(j, []))
        return out

    def side(i: int) -> int:
        for j in subtree(i)[:3]:
            s = side_of(joints[j].name)
            if s:
                return s
        return 0

    # the legs are among the few largest branches under the body root (a flat tree of thousands of
    # end joints is not a body: look at a handful at most)
    sizes = {c: len(subtree(c)) for c in kids.get(root, [])}
    children = sorted((c for c in sizes if sizes[c] >= 2), key=lambda c: (-sizes[c], c))[:8]
    centre = {c: pos[subtree(c)].mean(axis=0) - pos[root] for c in children}
    left = [c for c in children if side(c) > 0]
    right = [c for c in children if side(c) < 0]
    # legs: the side subtrees that reach lowest
    pick = None
    if left and right:
        lo = min(left, key=lambda c: centre[c][up])
        ro = min(right, key=lambda c: centre[c][up])
        pick, signed = (lo, ro), True
    else:
        # two subtrees of one size whose centres mirror each other
        best = None
        for a in children:
            for b in children:
                if a < b and sizes[a] == sizes[b]:
                    d = centre[a] - centre[b]
                    d[up] = 0.0
                    spread = float(np.linalg.norm(d))
                    if best is None or spread > best[0]:
                        best = (spread, a, b)
        if best is not None and best[0] > 0:
            pick, signed = (best[1], best[2]), False
    if pick is None:
        return None
    d = centre[pick[0]] - centre[pick[1]]
    d[up] = 0.0
    norm = float(np.linalg.norm(d))
    if not np.isfinite(norm) or norm == 0.0:
        return None
    names = f"{joints[pick[0]].name} - {joints[pick[1]].name}"
    how = f"from the rest positions of {names}" + ("" if signed else " (sides not named: the sign is a guess)")
    return Lateral(d / norm, signed, how)
