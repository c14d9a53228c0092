"""Estimated moments of inertia ``m_j`` (the paper's ``est`` weights, its Figure 2).

The paper gives ``m_j`` only as a heuristic ordering ("hip joints get high values,
shoulders get a bit smaller, knees are next, elbows are next, etc."). Here each
``m_j`` is estimated from the skeleton itself:

1. Body segments and their masses, as fractions of the body mass ``M``, are those
   of Dempster (1955) as tabulated by D. A. Winter, *Biomechanics and Motor Control
   of Human Movement*, 4th ed., Wiley 2009, Table 4.1 (:data:`SEGMENTS`): hand
   0.006, forearm 0.016, upper arm 0.028, foot 0.0145, leg (shank) 0.0465, thigh
   0.100, head and neck 0.081, thorax 0.216, abdomen 0.139, pelvis 0.142 (they sum
   to 1 over the body).
2. Each segment is the set of CMU bones that make it up (forearm = ``lradius`` +
   ``lwrist``, hand = ``lhand`` + ``lfingers`` + ``lthumb``, thorax = ``upperback`` +
   ``thorax`` + both clavicles, ...); a skeleton's joints take
   part through their canonical joint (:func:`fmdistance.rig.map_rig`). A joint without a
   canonical joint (a finger joint, an end joint, an unplaced joint) belongs to the segment
   of its nearest ancestor that has one (the pelvis if none).
3. Lengths come from the rest pose with lost bones put back (:func:`fmdistance.rig.rest_pose`):
   a bone a converter wrote with zero length (the CMU BVH thorax and wrists) gets the standard
   body's length for its canonical joint, scaled to the rig (the median ratio of its other
   bones to the standard body's), so that the same body gives the same weights in ASF/AMC and
   BVH. A joint's bone runs from the joint to its children in the same segment (or to all its
   children, or to its end sites). A segment's mass is split over its bones in proportion to
   their lengths; each piece is a point mass at Winter's centre-of-mass fraction along the bone
   when the segment is a single bone (upper arm 0.436, thigh 0.433, leg 0.433),
   and at the bone's middle otherwise.
4. ``m_j`` is the moment of inertia, about joint ``j``, of the point masses on the
   bones the joint moves (its own bone and everything below it in the tree):
   ``sum(mass * distance**2)``, in ``M * (skeleton length unit)**2``. The root
   orientation moves the whole body, so the root gets the whole-body inertia.
5. Nodes that carry no body part carry no mass. On a humanoid rig, every joint whose whole subtree
   the rig map places on no body part (props, tails, unknown attachments:
   :attr:`fmdistance.rig.JointMapping.placed`) weighs 0. The nodes above the pelvis (the deepest
   joint that plays the canonical ``root``: reference, floor and static top nodes) hold no bone of
   the body; turning one turns the whole body about the pelvis, so each gets the pelvis's
   whole-body weight (measured about the pelvis, never about a point on the floor), and a static
   one, whose energy is 0, adds nothing. Neither kind enters the normalisation below. End joints
   and finger joints belong to their limb's segment as above. So the same body gets the same
   weights whatever its rig's convention adds around it.
6. Normalisation: weights are divided by their mean over the joints with rotation
   channels that play one of the 29 CMU rotating joints (over all joints with
   rotation channels when none does), so the mean is 1, as for ``cons``, and the
   result does not depend on the length unit or the body size. The root
   translation energies are weighted by the body mass, which in these units is
   :data:`BODY_MASS` (= 1).

On the standard CMU skeleton this gives hips (``lfemur``) > shoulders (``lhumerus``) >
knees (``ltibia``) > elbows (``lradius``) > wrists, the paper's ordering among the limb
joints; the trunk joints (root, lower back), which carry the whole body or the upper body,
come out higher than the hips. Shoulders and knees are close (on the ASF files of 16 CMU
subjects the shoulder is 0.92 to 1.36 times the knee), so a skeleton with short arms can swap
them: subjects 05 (left side) and 12 do.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from ..motion import Skeleton
from ..rig import rest_pose
from ._bodymap import CMU_ROTATING_JOINTS, BodyMap, JointPlacement, Overrides, _cached, resolve_overrides, tree_order

__all__ = ["SEGMENTS", "BODY_MASS", "joint_weights", "segment_masses"]

#: Weight of the root translation energies under ``est``: the body mass, in body masses.
BODY_MASS = 1.0

#: (segment, mass / body mass, centre of mass from the proximal end / segment length, CMU bones);
#: Winter 2009, Table 4.1 (Dempster 1955). ``{s}`` is ``l`` and ``r``. Trunk fractions are not
#: used (their landmarks are not skeleton joints): their pieces sit at the middle of their bones.
SEGMENTS: tuple[tuple[str, float, float, tuple[str, ...]], ...] = (
    ("hand", 0.006, 0.506, ("{s}hand", "{s}fingers", "{s}thumb")),
    ("forearm", 0.016, 0.430, ("{s}radius", "{s}wrist")),
    ("upper arm", 0.028, 0.436, ("{s}humerus",)),
    ("foot", 0.0145, 0.50, ("{s}foot", "{s}toes")),
    ("leg", 0.0465, 0.433, ("{s}tibia",)),
    ("thigh", 0.100, 0.433, ("{s}femur",)),
    ("head and neck", 0.081, 0.5, ("lowerneck", "upperneck", "head")),
    ("thorax", 0.216, 0.5, ("upperback", "thorax", "lclavicle", "rclavicle")),
    ("abdomen", 0.139, 0.5, ("lowerback",)),
    ("pelvis", 0.142, 0.5, ("root", "lhipjoint", "rhipjoint")),
)


def _segment_of_canonical() -> dict[str, tuple[str, float, float]]:
    out = {}
    for name, mass, com, bones in SEGMENTS:
        sides = ("l", "r") if any("{s}" in b for b in bones) else ("",)
        for s in sides:
            seg = f"{s} {name}".strip() if s else name
            for b in bones:
                out[b.format(s=s)] = (seg, mass, com)
    return out


_SEGMENT_OF = _segment_of_canonical()


def _pose(skeleton: Skeleton, bm: BodyMap) -> tuple[np.ndarray, list[np.ndarray]]:
    """Joint positions and end-site points of the rest pose, lost bones put back (when the map has a rig)."""
    if bm.rig is not None:
        rp = rest_pose(skeleton, bm.rig)
        return rp.positions, rp.tips
    pos = np.zeros((len(skeleton.joints), 3))
    for i in tree_order(skeleton):
        j = skeleton.joints[i]
        if j.parent is not None:
            pos[i] = pos[j.parent] + np.asarray(j.offset, dtype=float)
    return pos, [np.array([pos[i] + np.asarray(e, dtype=float) for e in j.end_sites]).reshape(-1, 3)
                 for i, j in enumerate(skeleton.joints)]  # fmt: skip


def _above_pelvis(skeleton: Skeleton, bm: BodyMap) -> tuple[int | None, frozenset[int]]:
    """(pelvis, its ancestors) on a humanoid rig: the deepest joint playing ``root`` and the nodes above it."""
    rig = bm.rig
    if rig is None or not rig.humanoid:
        return None, frozenset()
    joints = skeleton.joints
    roots = [i for i, j in enumerate(joints) if rig[j.name].canonical == "root"]
    if not roots:
        return None, frozenset()

    def ancestors(i: int) -> list[int]:
        out = []
        while joints[i].parent is not None:
            i = int(joints[i].parent)
            out.append(i)
        return out

    pelvis = max(roots, key=lambda i: len(ancestors(i)))
    return pelvis, frozenset(ancestors(pelvis))


def massless(skeleton: Skeleton, bm: BodyMap) -> frozenset[int]:
    """Joints that carry no body mass on a humanoid rig (step 5 of the module doc): the nodes above the
    pelvis and the props (joints whose whole subtree is on no body part)."""
    rig = bm.rig
    if rig is None or not rig.humanoid:
        return frozenset()
    return _above_pelvis(skeleton, bm)[1] | _props(skeleton, bm)


def _props(skeleton: Skeleton, bm: BodyMap) -> frozenset[int]:
    rig = bm.rig
    if rig is None or not rig.humanoid:
        return frozenset()
    joints = skeleton.joints
    carries = [rig[j.name].placed for j in joints]
    for i in reversed(tree_order(skeleton)):
        p = joints[i].parent
        if p is not None and carries[i]:
            carries[p] = True
    return frozenset(i for i in range(len(joints)) if not carries[i])


def segment_masses(skeleton: Skeleton, bm: BodyMap) -> list[tuple[int, float, np.ndarray]]:
    """The point masses of the model: (joint index whose bone carries it, mass / body mass, position)."""
    joints = skeleton.joints
    n = len(joints)
    pos, tips = _pose(skeleton, bm)
    none = massless(skeleton, bm)
    children: list[list[int]] = [[] for _ in range(n)]
    for i, j in enumerate(joints):
        if j.parent is not None and i not in none:
            children[j.parent].append(i)
    seg: list[str] = [""] * n
    info: dict[str, tuple[float, float]] = {}
    for i in tree_order(skeleton):
        j = joints[i]
        if i in none:
            continue
        p: JointPlacement | None = bm.placements.get(j.name)
        c = p.canonical if p is not None else None
        if c is not None and c in _SEGMENT_OF:
            name, mass, com = _SEGMENT_OF[c]
            seg[i] = name
            info[name] = (mass, com)
        else:
            seg[i] = seg[j.parent] if j.parent is not None and seg[j.parent] else "pelvis"
            info.setdefault("pelvis", (0.142, 0.5))
    ends = np.zeros((n, 3))
    for i in range(n):
        same = [c for c in children[i] if seg[c] == seg[i]]
        pts = [pos[c] for c in (same or children[i])] or list(tips[i])
        ends[i] = np.mean(pts, axis=0) if pts else pos[i]
    lengths = np.linalg.norm(ends - pos, axis=1)
    masses: list[tuple[int, float, np.ndarray]] = []
    for name, (mass, com) in info.items():
        members = [i for i in range(n) if seg[i] == name and i not in none]
        total = float(lengths[members].sum())
        with_length = [i for i in members if lengths[i] > 0]
        frac = com if len(with_length) == 1 else 0.5
        for i in members:
            share = lengths[i] / total if total > 0 else 1.0 / len(members)
            if share > 0:
                masses.append((i, mass * share, pos[i] + frac * (ends[i] - pos[i])))
    return masses


def _canonical(bm: BodyMap, joint: str) -> str | None:
    p = bm.placements.get(joint)
    return p.canonical if p is not None else None


@lru_cache(maxsize=256)
def _weights(skeleton: Skeleton, overrides, normalize: bool) -> tuple[tuple[str, float], ...]:
    bm = _cached(skeleton, overrides)
    joints = skeleton.joints
    n = len(joints)
    pos, _ = _pose(skeleton, bm)
    below = [set([i]) for i in range(n)]
    for i in reversed(tree_order(skeleton)):
        p = joints[i].parent
        if p is not None:
            below[p] |= below[i]
    masses = segment_masses(skeleton, bm)
    none = massless(skeleton, bm)
    pelvis, above = _above_pelvis(skeleton, bm)
    raw = np.zeros(n)
    for i in range(n):
        if i not in none:
            raw[i] = sum(m * float(np.sum((x - pos[i]) ** 2)) for k, m, x in masses if k in below[i])
    if pelvis is not None:
        raw[list(above)] = raw[pelvis]  # they turn the whole body about the pelvis
    if normalize:
        rotating = [i for i, j in enumerate(joints) if j.rotation_order and i not in none]
        in_cmu = [i for i in rotating if _canonical(bm, joints[i].name) in CMU_ROTATING_JOINTS]
        ref = in_cmu or rotating or list(range(n))
        scale = float(np.mean(raw[ref])) if ref else 0.0
        if scale > 0:
            raw = raw / scale
    return tuple((j.name, float(w)) for j, w in zip(joints, raw, strict=True))


def joint_weights(skeleton: Skeleton, *, body_map: Overrides = None, normalize: bool = True) -> dict[str, float]:
    """The ``est`` moment-of-inertia weight ``m_j`` of every joint of ``skeleton``.

    Parameters
    ----------
    skeleton : Skeleton
        Bone lengths and the tree come from it (an AsfSkeleton is accepted too).
    body_map : path or mapping, optional
        Body-map overrides (see :func:`~fmdistance.features.body_map`).
    normalize : bool
        Divide by the mean over the joints with rotation channels (module documentation);
        False gives the raw inertia in body mass x (skeleton length unit)^2.

    Returns
    -------
    dict
        Joint name -> ``m_j``, for every joint (joints without rotation channels included).

    Examples
    --------
    >>> from fmdistance.io.cmu import standard_skeleton
    >>> w = joint_weights(standard_skeleton().skeleton)
    >>> w["lfemur"] > w["lhumerus"] > w["ltibia"] > w["lradius"] > w["lwrist"]
    True
    >>> import numpy as np
    >>> round(float(np.mean([w[j] for j in w if j not in ("lhipjoint", "rhipjoint")])), 6)
    1.0
    """
    skeleton = getattr(skeleton, "skeleton", skeleton)
    return dict(_weights(skeleton, resolve_overrides(body_map), bool(normalize)))
