"""The canonical joints every rig is mapped to: the 31 bones of the standard CMU skeleton.

Also the core joints that decide whether a rig is humanoid, and the standard body's bone
lengths (the generic adult of :mod:`fmdistance.io.cmu`), used to estimate bones a rig lacks.
"""

from __future__ import annotations

from functools import cache
from typing import Literal

from ..io.cmu import BONES, standard_skeleton

__all__ = [
    "CMU_JOINTS",
    "CMU_ROTATING_JOINTS",
    "CORE_GROUPS",
    "STANDARD_LENGTHS",
    "canonical_class",
]

UpperLower = Literal["upper", "lower"]
LimbTrunk = Literal["limb", "trunk"]
Side = Literal["right", "left", "centre"]


@cache
def _cmu_joint_names() -> tuple[tuple[str, ...], tuple[str, ...]]:
    skel = standard_skeleton().skeleton
    names = tuple(j.name for j in skel.joints)
    rotating = tuple(j.name for j in skel.joints if j.rotation_order)
    return names, rotating


#: The 31 joints of the standard CMU skeleton, in ASF order: the canonical names.
CMU_JOINTS: tuple[str, ...] = _cmu_joint_names()[0]
#: The 29 CMU joints with rotation channels (the root orientation and 28 bones): the columns of 29 and 31.
CMU_ROTATING_JOINTS: tuple[str, ...] = _cmu_joint_names()[1]

_CLASS: dict[str, tuple[UpperLower, LimbTrunk, Side]] = {"root": ("lower", "trunk", "centre")}
for _s, _side in (("l", "left"), ("r", "right")):
    _CLASS[f"{_s}hipjoint"] = ("lower", "trunk", _side)
    for _b in ("femur", "tibia", "foot", "toes"):
        _CLASS[f"{_s}{_b}"] = ("lower", "limb", _side)
    for _b in ("clavicle", "humerus", "radius", "wrist", "hand", "fingers", "thumb"):
        _CLASS[f"{_s}{_b}"] = ("upper", "limb", _side)
for _b in ("lowerback", "upperback", "thorax", "lowerneck", "upperneck", "head"):
    _CLASS[_b] = ("upper", "trunk", "centre")
assert set(_CLASS) == set(CMU_JOINTS)


def canonical_class(canonical: str) -> tuple[UpperLower, LimbTrunk, Side]:
    """``(upper_lower, limb_trunk, side)`` of a canonical joint (the paper's body parts).

    >>> canonical_class("lfemur"), canonical_class("thorax")
    (('lower', 'limb', 'left'), ('upper', 'trunk', 'centre'))
    """
    return _CLASS[canonical]


#: The core of a human body: a rig is humanoid when at least half of these groups' joints map
#: (hips, spine, head, and the upper and lower bone of each arm and leg: 11 in all). The spine
#: counts once, for any of its three joints.
CORE_GROUPS: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("hips", ("root",)),
    ("spine", ("lowerback", "upperback", "thorax")),
    ("head", ("head",)),
    ("left upper arm", ("lhumerus",)),
    ("left forearm", ("lradius",)),
    ("right upper arm", ("rhumerus",)),
    ("right forearm", ("rradius",)),
    ("left thigh", ("lfemur",)),
    ("left shin", ("ltibia",)),
    ("right thigh", ("rfemur",)),
    ("right shin", ("rtibia",)),
)

#: Bone length of each canonical joint on the standard body (ASF units of the generic adult of
#: :data:`fmdistance.io.cmu.BONES`; 0 for the root, which has no bone). Only ratios are used.
STANDARD_LENGTHS: dict[str, float] = {"root": 0.0} | {name: float(length) for name, _p, _d, length, _dof in BONES}
assert set(STANDARD_LENGTHS) == set(CMU_JOINTS)
