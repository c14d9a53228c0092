"""Bone lengths that do not depend on the file format: the rest pose with lost bones put back.

Converters drop bone lengths: the CMU BVH files give the thorax (``Spine1`` -> ``Neck``) and the
wrist (``LeftHand`` -> ``LeftFingerBase``) zero offsets, although the same subject's ASF has
them, so the same body looks shorter. The rule:

1. A joint's bone is the longest offset leaving it (to a child, or an end site). The **rig's
   scale** is the median, over the joints that play a canonical joint with a bone on the standard
   body (:data:`~fmdistance.rig.STANDARD_LENGTHS`; the most proximal joint of each), of their
   bone length divided by the standard one: body proportions, measured robustly on the whole rig
   (one lost or odd bone does not move a median).
2. A joint that plays such a canonical joint but whose bone has zero length (under 1e-6 of the
   rig's size) gets a length from body proportions: the standard body's ratio of that bone to
   its neighbour, times the neighbour's length in the rig. The neighbour is the bone just above
   it in the chain (the one that ends at the joint), else the next non-zero bone down the chain;
   when neither plays a canonical joint with a standard length, the rig's scale is used. The new
   bone points along the next non-zero bone down its chain (on the trunk, the chain that
   continues the trunk; on a limb, its longest chain; for an end joint, its own offset's
   direction, or, when it sits at its parent's place with no end site as glTF and FBX write it, the
   direction of the nearest non-zero bone above it), and everything below it moves out by it, as
   it sits in the original body.

With fewer than three measurable bones there is no scale and nothing is repaired.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from ..io.cmu import standard_skeleton
from ..motion import Skeleton, per_skeleton
from ._canonical import STANDARD_LENGTHS, canonical_class
from ._geometry import tree
from ._map import RigMap, map_rig

__all__ = ["RestPose", "rest_pose", "ZERO_BONE", "body_height"]

#: A bone shorter than this share of the rig's size counts as lost.
ZERO_BONE = 1e-6


@dataclass(frozen=True)
class RestPose:
    """The rest pose of a rig with its lost bones put back.

    Attributes
    ----------
    positions : ndarray of shape (n, 3)
        Joint positions (top node at the origin).
    tips : list of ndarray
        Per joint, the absolute positions of its end sites (a repaired end joint gets one).
    bones : ndarray of shape (n,)
        Each joint's bone length as the file has it (the longest offset leaving it).
    scale : float or None
        The rig's size relative to the standard body (None when it cannot be measured).
    repaired : tuple of (str, str, float)
        (joint, canonical joint, length given) for every bone put back.
    """

    positions: np.ndarray
    tips: list[np.ndarray]
    bones: np.ndarray
    scale: float | None
    repaired: tuple[tuple[str, str, float], ...]


def _trunk(canonical: str | None) -> bool:
    return canonical is not None and canonical_class(canonical)[1] == "trunk"


@lru_cache(maxsize=256)
def _rest_pose(skeleton: Skeleton, rig: RigMap) -> RestPose:
    t = tree(skeleton)
    n = len(skeleton.joints)
    canon = [m.canonical for m in rig.joints]
    bones = np.array([t.bone(i) for i in range(n)])
    eps = ZERO_BONE * t.size
    first: dict[str, int] = {}
    for i in t.order:
        c = canon[i]
        if c is not None and c not in first:
            first[c] = i
    ratios = [bones[i] / STANDARD_LENGTHS[c] for c, i in first.items() if STANDARD_LENGTHS[c] > 0 and bones[i] > eps]
    scale = float(np.median(ratios)) if len(ratios) >= 3 else None
    pos = t.positions.copy()
    tips = [tp.copy() for tp in t.tips]
    repaired: list[tuple[str, str, float]] = []
    if scale is None or t.size <= 0:
        return RestPose(pos, tips, bones, scale, ())
    for c, i in sorted(first.items(), key=lambda ci: t.order.index(ci[1])):
        if STANDARD_LENGTHS[c] <= 0 or bones[i] > eps:
            continue
        found = _direction(t, canon, i, eps)
        if found is None:
            continue
        direction, below = found
        length = STANDARD_LENGTHS[c] * _local_scale(t, canon, i, below, eps, scale)
        v = direction * length
        if t.children[i]:
            for k in t.children[i]:
                for d in t.subtree(k):
                    pos[d] += v
                    if len(tips[d]):
                        tips[d] = tips[d] + v
        else:
            tips[i] = np.vstack([tips[i].reshape(-1, 3), pos[i] + v]) if len(tips[i]) else (pos[i] + v)[None, :]
        repaired.append((skeleton.joints[i].name, c, float(length)))
    return RestPose(pos, tips, bones, scale, tuple(repaired))


def _local_scale(t, canon: list[str | None], i: int, below: int | None, eps: float, scale: float) -> float:
    """Measured / standard length of the bone above joint ``i`` (ending at it), else of the next one below."""
    p = t.parents[i]
    if p is not None and canon[p] is not None and STANDARD_LENGTHS[canon[p]] > 0 and t.link(i) > eps:
        return t.link(i) / STANDARD_LENGTHS[canon[p]]
    if below is not None and canon[below] is not None and STANDARD_LENGTHS[canon[below]] > 0:
        return t.bone(below) / STANDARD_LENGTHS[canon[below]]
    return scale


def _direction(t, canon: list[str | None], i: int, eps: float) -> tuple[np.ndarray, int | None] | None:
    """The direction of the next non-zero bone down the chain of joint ``i``, and the joint it leaves."""
    j = i
    for _ in range(len(canon)):
        kids = t.children[j]
        if not kids:
            off = t.positions[j] - t.positions[t.parents[j]] if t.parents[j] is not None else np.zeros(3)
            if j == i and np.linalg.norm(off) > eps:
                return off / np.linalg.norm(off), None
            if len(t.tips[j]):
                d = t.tips[j][0] - t.positions[j]
                if np.linalg.norm(d) > eps:
                    return d / np.linalg.norm(d), j
            if j == i:
                # an end joint at its parent's place with no end site (glTF and FBX write none):
                # along the nearest non-zero bone above it
                a = i
                while t.parents[a] is not None:
                    if t.link(a) > eps:
                        d = t.positions[a] - t.positions[t.parents[a]]
                        return d / np.linalg.norm(d), None
                    a = t.parents[a]
            return None
        if j != i:
            far = [k for k in kids if t.link(k) > eps]
            if far:
                k = max(far, key=t.branch)
                d = t.positions[k] - t.positions[j]
                return d / np.linalg.norm(d), j
        # continue along the trunk from a trunk joint, else along the longest chain
        same = [k for k in kids if _trunk(canon[k]) == _trunk(canon[i]) and canon[k] is not None] or kids
        j = max(same, key=t.branch)
    return None


def rest_pose(skeleton: Skeleton, rig: RigMap) -> RestPose:
    """The rest pose of ``skeleton`` with its lost bones put back (module documentation).

    Parameters
    ----------
    skeleton : Skeleton
    rig : RigMap
        Its joint map (:func:`~fmdistance.rig.map_rig`), which says which bones exist on a body.

    Returns
    -------
    RestPose

    Examples
    --------
    >>> from fmdistance.io.cmu import standard_skeleton
    >>> from fmdistance.rig import map_rig
    >>> skel = standard_skeleton().skeleton
    >>> rp = rest_pose(skel, map_rig(skel))
    >>> round(rp.scale, 3), rp.repaired
    (1.0, ())
    """
    skeleton = getattr(skeleton, "skeleton", skeleton)
    return _rest_pose(skeleton, rig)


@lru_cache(maxsize=1)
def _standard_height() -> float:
    skel = standard_skeleton().skeleton
    rp = rest_pose(skel, map_rig(skel))
    pts = np.vstack([rp.positions, *[t.reshape(-1, 3) for t in rp.tips if len(t)]])
    return float(np.ptp(pts[:, 1]))  # the ASF's rest pose stands along y


#: Thigh and leg (shank) lengths as shares of the standing height: Winter 2009, *Biomechanics and Motor
#: Control of Human Movement*, 4th ed., Figure 4.1 (Drillis and Contini): 0.245 H and 0.246 H.
LEG_SHARE_OF_HEIGHT = 0.245 + 0.246


@lru_cache(maxsize=256)
def _body_height(skeleton: Skeleton) -> float | None:
    rig = map_rig(skeleton)
    if not rig.humanoid:
        return None
    rp = rest_pose(skeleton, rig)
    first: dict[str, int] = {}
    for i in tree(skeleton).order:
        c = rig.joints[i].canonical
        if c is not None and c not in first:
            first[c] = i
    legs = []
    for s in ("l", "r"):
        hip, knee, ankle = (first.get(f"{s}{b}") for b in ("femur", "tibia", "foot"))
        if hip is not None and knee is not None and ankle is not None:
            p = rp.positions
            legs.append(float(np.linalg.norm(p[knee] - p[hip]) + np.linalg.norm(p[ankle] - p[knee])))
    if legs and max(legs) > 0:
        return float(np.mean([v for v in legs if v > 0])) / LEG_SHARE_OF_HEIGHT
    scale = rp.scale
    if scale is None or not np.isfinite(scale) or scale <= 0:
        return None
    return float(scale * _standard_height())


def body_height(skeleton: Skeleton) -> float | None:
    """The standing height of a humanoid rig's body, in the file's length unit, from its rest pose.

    From the legs, the landmarks every humanoid rig places alike: the mean over both sides of the
    hip-knee plus knee-ankle distances of the rest pose (the first joint that plays ``lfemur``,
    ``ltibia``, ``lfoot``: twist bones, static roots, floor nodes and props do not move them), over
    their share of the height (Winter 2009: thigh 0.245 H + leg 0.246 H). Without mapped legs, the
    rig's scale (:func:`rest_pose`, the median ratio of its bones to the standard body's) times the
    standard body's height. The same body gives the same height from any rig convention, in its own
    unit: the ratio of two files' heights is the ratio of their units. None for a rig that is not
    humanoid or that cannot be measured.

    Examples
    --------
    >>> from fmdistance.io.cmu import standard_skeleton
    >>> round(body_height(standard_skeleton().skeleton), 2)
    30.33
    """
    return _height_of(getattr(skeleton, "skeleton", skeleton))


@per_skeleton
def _height_of(skeleton: Skeleton) -> float | None:
    return _body_height(skeleton)
