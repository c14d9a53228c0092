"""Body map: which body part each joint of a skeleton belongs to, from its name.

Every joint is classified three ways, as the paper's body-part features
(equations 5 and 6) need: ``upper``/``lower`` body, ``limb``/``trunk``,
``right``/``left``/``centre``; and, where it corresponds to one, given the name of
the joint of the standard CMU skeleton it plays the part of (its *canonical*
name), which the per-joint feature sets 29 and 31 use to compare skeletons.

Placement rules (in order)
--------------------------
1. A user override (:func:`load_body_map_overrides`) for the exact joint name wins.
2. A CMU ASF bone name (``root``, ``lfemur``, ``lowerback``, ...) is itself, in a skeleton
   that has a name only CMU uses (``lfemur``, ``ltibia``, ``lhumerus``, ``lradius``,
   ``lhipjoint``, their right twins, ``lowerback``, ``upperback``, ``lowerneck``,
   ``upperneck``); elsewhere names such as ``lfoot`` or ``head`` go through the rules.
3. Otherwise the name is cut into words: a namespace (``mixamorig:``, anything up
   to the last ``:`` or ``|``) and rig prefixes (``Bip01``/``Bip001``,
   ``ValveBiped.``, ``CC_Base_``, ``DEF-``/``ORG-``/``MCH-``, ``mixamorig_``) are
   dropped, camel case and ``_ . - space`` separate words, digits are kept apart.
   The side is a word ``Left``/``L``/``Lt`` or ``Right``/``R``/``Rt`` anywhere
   (``LeftUpLeg``, ``Bip01 L Thigh``, ``L_Hip``, ``thigh.L``, ``upperarm_l``,
   ``ShoulderLeft``), or a leading ``l``/``r``/``left``/``right`` glued to a
   known limb word (``lhip``, ``rknee``, ``lshoulder``, ``leftfoot``). The
   remaining words must name a known part exactly (``UpLeg``, ``Thigh``, ``Knee``,
   ``Calf``, ``ForeArm``, ``LowerArm``, ``Collar``, ``Spine2``, ``Chest``, ...).
   Words ``End``/``Nub``/``Tip``/``Top``/``Site`` mark an end joint (classified,
   no canonical name); ``Twist``/``Roll`` bones take their limb's canonical name.
4. The skeleton's root joint is the body's root (pelvis: lower body, trunk,
   centre; canonical ``root``) unless its name says it is something else; a
   joint named ``Hips``/``Pelvis``/``Hip`` (without a side) also has canonical
   ``root``.

Names that depend on the rest of the skeleton are resolved per side: ``Shoulder``
is the clavicle when that side also has an upper-arm joint (``LeftShoulder`` +
``LeftArm``: mixamo, CMU BVH) and the humerus otherwise (SMPL ``L_Shoulder``
after ``L_Collar``); ``Hand`` is ``lhand`` when the side has a ``Wrist`` and
``lwrist`` otherwise; ``Foot`` is ``ltoes`` when the side has an ``Ankle`` (SMPL)
and ``lfoot`` otherwise; a sided ``Hip`` is ``lhipjoint`` next to a thigh joint
and ``lfemur`` otherwise; ``Leg`` is ``ltibia`` (``lfemur`` when the side has a
knee joint but no thigh joint). Generic spine joints (``Spine``, ``Spine1``,
``Chest``...) fill the CMU slots ``lowerback``, ``upperback``, ``thorax`` not
taken by name, from the root upwards, spread evenly when there are more or fewer
of them than free slots (several joints on one slot are summed); generic neck
joints fill ``lowerneck``, ``upperneck`` the same way. The most proximal thumb
and index-finger joints of a side are ``lthumb`` and ``lfingers`` (Biped
``Finger0``/``Finger1``); other finger joints have no canonical name.

Classification
--------------
Legs (``lfemur`` ... ``ltoes``) are lower body, limbs; arms from the clavicle to
the fingers are upper body, limbs; the root/pelvis and the CMU ``lhipjoint``/
``rhipjoint`` (pelvis halves) are lower body, trunk; spine, neck, head (and face
joints such as eyes and jaw) are upper body, trunk. Trunk joints are ``centre``
unless their name has a side (``LeftEye``, ``lhipjoint``).

A joint whose name names no known part, a limb joint without a side, or a name
with both sides is *unplaced*: it is listed in :attr:`BodyMap.unplaced` with the
reason, never guessed.
"""

from __future__ import annotations

import csv
import json
import os
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import cache, lru_cache
from pathlib import Path
from typing import Literal

from ..io.cmu import standard_skeleton
from ..motion import Skeleton
from ._names import FeatureSetError

__all__ = [
    "JointPlacement",
    "BodyMap",
    "body_map",
    "load_body_map_overrides",
    "CMU_JOINTS",
    "CMU_ROTATING_JOINTS",
]

UpperLower = Literal["upper", "lower"]
LimbTrunk = Literal["limb", "trunk"]
Side = Literal["right", "left", "centre"]
Source = Literal["override", "cmu", "rule", "root"]


@cache
def _cmu_joint_names() -> tuple[tuple[str, ...], tuple[str, ...]]:
    skel = standard_skeleton().skeleton
    names = tuple(j.name for j in skel.joints)
    rotating = tuple(j.name for j in skel.joints if j.rotation_order)
    return names, rotating


#: The 31 joints of the standard CMU skeleton, in ASF order.
CMU_JOINTS: tuple[str, ...] = _cmu_joint_names()[0]
#: The 29 CMU joints with rotation channels (the root orientation and 28 bones): the columns of 29 and 31.
CMU_ROTATING_JOINTS: tuple[str, ...] = _cmu_joint_names()[1]

_CMU_CLASS: dict[str, tuple[UpperLower, LimbTrunk, Side]] = {"root": ("lower", "trunk", "centre")}
for _s, _side in (("l", "left"), ("r", "right")):
    _CMU_CLASS[f"{_s}hipjoint"] = ("lower", "trunk", _side)
    for _b in ("femur", "tibia", "foot", "toes"):
        _CMU_CLASS[f"{_s}{_b}"] = ("lower", "limb", _side)
    for _b in ("clavicle", "humerus", "radius", "wrist", "hand", "fingers", "thumb"):
        _CMU_CLASS[f"{_s}{_b}"] = ("upper", "limb", _side)
for _b in ("lowerback", "upperback", "thorax", "lowerneck", "upperneck", "head"):
    _CMU_CLASS[_b] = ("upper", "trunk", "centre")
assert set(_CMU_CLASS) == set(CMU_JOINTS)


_CMU_ONLY = {f"{s}{b}" for s in "lr" for b in ("hipjoint", "femur", "tibia", "humerus", "radius")} | {
    "lowerback",
    "upperback",
    "lowerneck",
    "upperneck",
}


@dataclass(frozen=True)
class JointPlacement:
    """Where one joint belongs.

    Attributes
    ----------
    joint : str
        The joint's name in its skeleton.
    upper_lower : {"upper", "lower"}
    limb_trunk : {"limb", "trunk"}
    side : {"right", "left", "centre"}
    canonical : str or None
        The CMU joint (one of :data:`CMU_JOINTS`) it corresponds to, or None.
    source : {"override", "cmu", "rule", "root"}
        How it was placed: a user override, a CMU bone name, a name rule, or as the skeleton's root.
    part : str
        The body part the name was read as (e.g. ``"thigh"``, ``"spine"``), for messages.
    """

    joint: str
    upper_lower: UpperLower
    limb_trunk: LimbTrunk
    side: Side
    canonical: str | None = None
    source: Source = "rule"
    part: str = ""


@dataclass(frozen=True)
class BodyMap:
    """The placement of every joint of one skeleton.

    Attributes
    ----------
    signature : str
        The skeleton's signature.
    placements : dict
        Joint name -> :class:`JointPlacement`, for every joint that could be placed.
    unplaced : tuple of str
        Joints that could not be placed (see :attr:`reasons`), in skeleton order.
    reasons : dict
        Unplaced joint name -> why.
    """

    signature: str
    placements: dict[str, JointPlacement]
    unplaced: tuple[str, ...] = ()
    reasons: dict[str, str] = field(default_factory=dict)

    def __getitem__(self, joint: str) -> JointPlacement:
        return self.placements[joint]

    def __contains__(self, joint: object) -> bool:
        return joint in self.placements

    def canonical_map(self) -> dict[str, list[str]]:
        """Canonical CMU joint -> the joints of this skeleton that play its part (in skeleton order)."""
        out: dict[str, list[str]] = {}
        for p in self.placements.values():
            if p.canonical is not None:
                out.setdefault(p.canonical, []).append(p.joint)
        return out

    def to_frame(self):
        """A pandas DataFrame, one row per joint (unplaced ones with empty classes and their reason)."""
        import pandas as pd

        rows = [
            {
                "joint": p.joint,
                "upper_lower": p.upper_lower,
                "limb_trunk": p.limb_trunk,
                "side": p.side,
                "canonical": p.canonical,
                "source": p.source,
                "part": p.part,
                "reason": "",
            }
            for p in self.placements.values()
        ]
        rows += [{"joint": j, "reason": self.reasons.get(j, "")} for j in self.unplaced]
        return pd.DataFrame(rows)


# ----------------------------------------------------------------------------------------------------------------
# name parsing

_NAMESPACE = re.compile(r"^.*[:|]")
_PREFIX = re.compile(r"^(?:mixamorig\d*|bip0*\d+|valvebiped|cc_base|def|org|mch)(?:[\s_.\-]+|$)", re.IGNORECASE)
_WORD = re.compile(r"[A-Z]+(?=[A-Z][a-z])|[A-Z]?[a-z]+|[A-Z]+|\d+")
_LEFT = {"left", "l", "lt", "lft"}
_RIGHT = {"right", "r", "rt", "rgt"}
_END_WORDS = {"end", "nub", "tip", "top", "site", "effector"}
_TWIST_WORDS = {"twist", "roll"}
_FILLER_WORDS = {"joint", "jnt", "bone", "bn", "smplhf"}  # smplhf: SMPL-X's eye joints (left_eye_smplhf)

# body-part words: the whole remaining core (words joined, lower case, no digits) must match one of these
_LIMB_PARTS: tuple[tuple[str, str], ...] = (
    ("hipjoint", r"hipjoint"),
    ("thumb", r"(?:hand)?thumb"),
    ("palm", r"(?:hand)?(?:fingerbase|palm|metacarpals?|carpals?)"),
    ("finger", r"(?:hand|inhand)?(?:index|middle|ring|pinky|little|fingers?|digit)(?:finger)?"),
    ("wrist", r"wrist"),
    ("hand", r"hand"),
    ("forearm", r"forearm|forarm|lowerarm|lowarm|loarm|elbow|radius|ulna"),
    ("upperarm", r"upperarm|uparm|humerus|bicep"),
    ("clavicle", r"clavicle|clav|collar|collarbone|scapula"),
    ("shoulder", r"shoulder|shldr"),
    ("arm", r"arm"),
    ("toe", r"toes?|toebase|ball|bigtoe|foottoe"),
    ("ankle", r"ankle"),
    ("foot", r"foot|heel"),
    ("thigh", r"upleg|upperleg|thigh|femur"),
    ("knee", r"knee|lowerleg|loleg|shin|calf|tibia|shank|crus"),
    ("hip", r"hip"),
    ("leg", r"leg"),
)
_TRUNK_PARTS: tuple[tuple[str, str], ...] = (
    ("root", r"root"),
    ("pelvis", r"hips?|pelvis"),
    ("lowerback", r"lowerback"),
    ("upperback", r"upperback"),
    ("thorax", r"thorax"),
    (
        "spine",
        r"(?:lower|upper|mid|middle)?(?:spine|chest|back|torso|abdomen|lumbar|thoracic|waist)"
        r"(?:base|mid|middle|shoulder|lower|upper)?",
    ),
    ("lowerneck", r"lowerneck"),
    ("upperneck", r"upperneck"),
    ("neck", r"neck|cervical"),
    ("head", r"head|skull|cranium"),
    ("face", r"eyes?|eyeball|jaw|ears?|nose|mouth|chin|brow|eyebrow|eyelid|tongue|teeth|lips?|face"),
)
_LIMB_RE = [(p, re.compile(rx)) for p, rx in _LIMB_PARTS]
_TRUNK_RE = [(p, re.compile(rx)) for p, rx in _TRUNK_PARTS]
_LEG_PARTS = {"hipjoint", "toe", "ankle", "foot", "thigh", "knee", "hip", "leg"}
_ARM_PARTS = {"thumb", "palm", "finger", "wrist", "hand", "forearm", "upperarm", "clavicle", "shoulder", "arm"}


def _match(core: str, table) -> str | None:
    for part, rx in table:
        if rx.fullmatch(core):
            return part
    return None


@dataclass
class _Parsed:
    name: str
    side: Side | None = None
    part: str | None = None
    end: bool = False
    digits: str | None = None
    biped: bool = False
    problem: str | None = None


def _parse(name: str) -> _Parsed:
    out = _Parsed(name)
    text = _NAMESPACE.sub("", name.strip())
    while True:
        m = _PREFIX.match(text)
        if not m:
            break
        out.biped = out.biped or m.group(0).lower().startswith("bip")
        text = text[m.end() :]
    words = [w for chunk in re.split(r"[^A-Za-z0-9]+", text) for w in _WORD.findall(chunk)]
    low = [w.lower() for w in words]
    sides = set()
    rest: list[str] = []
    for w in low:
        if w in _LEFT:
            sides.add("left")
        elif w in _RIGHT:
            sides.add("right")
        else:
            rest.append(w)
    digits = [w for w in rest if w.isdigit()]
    out.digits = digits[0] if digits else None
    rest = [w for w in rest if not w.isdigit()]
    if any(w in _END_WORDS for w in rest):
        out.end = True
    rest = [w for w in rest if w not in _END_WORDS and w not in _TWIST_WORDS]
    if "".join(rest) != "hipjoint":
        rest = [w for w in rest if w not in _FILLER_WORDS]
    core = "".join(rest)
    if not sides and len(rest) == 1:
        # a side glued to a limb word: lhip, rknee, lshoulder, leftfoot, lhipjoint
        for prefix, side in (("left", "left"), ("right", "right"), ("l", "left"), ("r", "right")):
            if core.startswith(prefix) and len(core) - len(prefix) >= 3 and _match(core[len(prefix) :], _LIMB_RE):
                sides.add(side)
                core = core[len(prefix) :]
                break
    if len(sides) > 1:
        out.problem = "its name has both a left and a right"
        return out
    out.side = next(iter(sides)) if sides else None
    if out.side is not None:
        out.part = _match(core, _LIMB_RE) or _match(core, _TRUNK_RE)
    else:
        out.part = _match(core, _TRUNK_RE) or _match(core, _LIMB_RE)
    if out.part is None:
        if core == "":
            out.problem = "its name has no word for a body part"
        else:
            out.problem = f"'{core}' is not a body part the map knows"
    elif out.part in _LEG_PARTS | _ARM_PARTS and out.side is None:
        out.problem = f"a limb joint ('{out.part}') without a side in its name"
        out.part = None
    return out


# ----------------------------------------------------------------------------------------------------------------
# placement


def tree_order(skeleton: Skeleton) -> list[int]:
    """Joint indices with every parent before its children (readers already write them so)."""
    joints = skeleton.joints
    done: set[int] = set()
    order: list[int] = []
    for i in range(len(joints)):
        chain = []
        j: int | None = i
        while j is not None and j not in done and j not in chain:
            chain.append(j)
            j = joints[j].parent
        for k in reversed(chain):
            done.add(k)
            order.append(k)
    return order


def _depths(skeleton: Skeleton) -> list[int]:
    depth = [0] * len(skeleton.joints)
    for i in tree_order(skeleton):
        p = skeleton.joints[i].parent
        depth[i] = 0 if p is None else depth[p] + 1
    return depth


def _spread(joints: list[int], slots: list[str]) -> dict[int, str]:
    """Assigns joints (root upwards) to free slots, evenly."""
    n, s = len(joints), len(slots)
    if not n or not s:
        return {}
    if n == 1:
        return {joints[0]: slots[0]}
    return {j: slots[int(round(i * (s - 1) / (n - 1)))] for i, j in enumerate(joints)}


def _classify(part: str, canonical: str | None, side: Side | None) -> tuple[UpperLower, LimbTrunk, Side]:
    if canonical is not None:
        ul, lt, cside = _CMU_CLASS[canonical]
        return ul, lt, cside if cside != "centre" else (side or "centre")
    if part == "hipjoint":
        return "lower", "trunk", side or "centre"
    if part in _LEG_PARTS:
        return "lower", "limb", side or "centre"
    if part in _ARM_PARTS:
        return "upper", "limb", side or "centre"
    if part in ("root", "pelvis"):
        return "lower", "trunk", side or "centre"
    return "upper", "trunk", side or "centre"


def _sided(side: str, base: str) -> str:
    return ("l" if side == "left" else "r") + base


def _build(skeleton: Skeleton, overrides: tuple[JointPlacement, ...]) -> BodyMap:
    joints = skeleton.joints
    by_override = {p.joint: p for p in overrides}
    depth = _depths(skeleton)
    cmu = set(CMU_JOINTS)
    # CMU bone names are taken as such only in a skeleton that has names only CMU uses: elsewhere
    # 'lfoot' or 'head' follow that skeleton's own convention (an SMPL-like 'lfoot' is the toes)
    cmu_names = any(j.name.lower() in _CMU_ONLY for j in joints)
    placed: dict[int, JointPlacement] = {}
    parsed: dict[int, _Parsed] = {}
    reasons: dict[int, str] = {}
    for i, j in enumerate(joints):
        if j.name in by_override:
            p = by_override[j.name]
            placed[i] = JointPlacement(j.name, p.upper_lower, p.limb_trunk, p.side, p.canonical, "override", p.part)
        elif cmu_names and j.name.lower() in cmu:
            c = j.name.lower()
            ul, lt, side = _CMU_CLASS[c]
            placed[i] = JointPlacement(j.name, ul, lt, side, c, "cmu", c)
        else:
            parsed[i] = _parse(j.name)
    root = skeleton.root
    if root in parsed and (parsed[root].part is None or parsed[root].part in ("spine", "pelvis", "root")):
        placed[root] = JointPlacement(joints[root].name, "lower", "trunk", "centre", "root", "root", "root")
        del parsed[root]

    taken = {p.canonical for p in placed.values() if p.canonical is not None}
    # parts present per side decide the context-dependent names
    parts_by_side: dict[str, set[str]] = {"left": set(), "right": set()}
    for p in parsed.values():
        if p.part and p.side in parts_by_side:
            parts_by_side[p.side].add(p.part)
    canon: dict[int, str | None] = {}
    fingers: dict[tuple[str, str], list[int]] = {}
    spine: list[int] = []
    neck: list[int] = []
    heads: list[int] = []
    for i, p in parsed.items():
        if p.part is None:
            reasons[i] = p.problem or "not recognised"
            continue
        side = p.side
        have = parts_by_side.get(side or "", set())
        part = p.part
        c: str | None = None
        if part in ("root", "pelvis"):
            c = "root"
        elif part in ("lowerback", "upperback", "thorax", "lowerneck", "upperneck"):
            c = part
        elif part == "spine":
            if not p.end:
                spine.append(i)
        elif part == "neck":
            if not p.end:
                neck.append(i)
        elif part == "head":
            if not p.end:
                heads.append(i)
        elif part == "face":
            c = None
        elif part in ("thumb", "finger"):
            kind = "thumb" if part == "thumb" else "index"
            if part == "finger":
                if p.biped and p.digits:
                    kind = {"0": "thumb", "1": "index"}.get(p.digits[0], "other")
                elif not re.search(r"index|finger", p.name.lower()):
                    kind = "other"
            if kind != "other" and not p.end:
                fingers.setdefault((side, kind), []).append(i)
        elif side is not None:
            base = {
                "hipjoint": "hipjoint",
                "palm": "hand",
                "wrist": "wrist",
                "hand": "hand" if "wrist" in have else "wrist",
                "forearm": "radius",
                "upperarm": "humerus",
                "clavicle": "clavicle",
                "shoulder": "clavicle" if have & {"arm", "upperarm"} else "humerus",
                "arm": "humerus",
                "toe": "toes",
                "ankle": "foot",
                "foot": "toes" if "ankle" in have else "foot",
                "thigh": "femur",
                "knee": "tibia",
                "hip": "hipjoint" if "thigh" in have else "femur",
                "leg": "femur" if ("knee" in have and "thigh" not in have) else "tibia",
            }[part]
            c = None if p.end else _sided(side, base)
        canon[i] = c
    taken |= {c for c in canon.values() if c is not None}
    # positional slots
    for group, slots in ((spine, ["lowerback", "upperback", "thorax"]), (neck, ["lowerneck", "upperneck"])):
        free = [s for s in slots if s not in taken]
        group.sort(key=lambda i: (depth[i], i))
        canon.update(_spread(group, free))
        for i in group:
            canon.setdefault(i, None)
    for group, name in [(heads, "head")] + [
        (idx, _sided(side, "thumb" if kind == "thumb" else "fingers")) for (side, kind), idx in fingers.items()
    ]:
        group.sort(key=lambda i: (depth[i], i))
        for k, i in enumerate(group):
            canon[i] = name if (k == 0 and name not in taken) else None
    for i, p in parsed.items():
        if i in reasons:
            continue
        c = canon.get(i)
        ul, lt, side = _classify(p.part, c, p.side)
        placed[i] = JointPlacement(joints[i].name, ul, lt, side, c, "rule", p.part)
    order = sorted(placed)
    return BodyMap(
        signature=skeleton.signature,
        placements={placed[i].joint: placed[i] for i in order},
        unplaced=tuple(joints[i].name for i in sorted(reasons)),
        reasons={joints[i].name: reasons[i] for i in sorted(reasons)},
    )


@lru_cache(maxsize=256)
def _cached(skeleton: Skeleton, overrides: tuple[JointPlacement, ...]) -> BodyMap:
    return _build(skeleton, overrides)


Overrides = str | os.PathLike | Mapping[str, "JointPlacement | Mapping[str, str]"] | None


def resolve_overrides(overrides: Overrides) -> tuple[JointPlacement, ...]:
    """Overrides (a path, a mapping, or None) as a sorted tuple of :class:`JointPlacement`."""
    if overrides is None:
        return ()
    if isinstance(overrides, (str, os.PathLike)):
        overrides = load_body_map_overrides(overrides)
    if not isinstance(overrides, Mapping):
        raise FeatureSetError(
            f"body_map must be a path to a CSV/JSON overrides file or a mapping joint -> placement, "
            f"got {type(overrides).__name__}"
        )
    out = []
    for joint, value in overrides.items():
        if isinstance(value, JointPlacement):
            out.append(
                JointPlacement(
                    str(joint),
                    value.upper_lower,
                    value.limb_trunk,
                    value.side,
                    value.canonical,
                    "override",
                    value.part or "override",
                )
            )
        elif isinstance(value, Mapping):
            out.append(_placement_from_row({"joint": joint, **value}, where=f"override for {joint!r}"))
        else:
            raise FeatureSetError(f"override for {joint!r} must be a JointPlacement or a mapping, got {value!r}")
    return tuple(sorted(out, key=lambda p: p.joint))


def body_map(skeleton: Skeleton, overrides: Overrides = None) -> BodyMap:
    """Places every joint of ``skeleton`` (see the module documentation for the rules).

    Parameters
    ----------
    skeleton : Skeleton
        Any skeleton (an :class:`~fmdistance.io.asf.AsfSkeleton` is accepted too).
    overrides : path or mapping, optional
        A CSV/JSON file for :func:`load_body_map_overrides`, or a mapping joint name ->
        :class:`JointPlacement` (or a dict with ``upper_lower``, ``limb_trunk``, ``side``
        and optionally ``canonical``). Overrides win over every rule.

    Returns
    -------
    BodyMap
        ``placements`` for the joints it could place, ``unplaced`` (with ``reasons``) for the rest.

    Examples
    --------
    >>> from fmdistance.io.cmu import standard_skeleton
    >>> bm = body_map(standard_skeleton().skeleton)
    >>> bm["lfemur"].upper_lower, bm["lfemur"].limb_trunk, bm["lfemur"].side, bm.unplaced
    ('lower', 'limb', 'left', ())
    >>> bm["thorax"].limb_trunk, bm["thorax"].side, bm["root"].upper_lower
    ('trunk', 'centre', 'lower')
    """
    skeleton = getattr(skeleton, "skeleton", skeleton)
    if not isinstance(skeleton, Skeleton):
        raise FeatureSetError(f"body_map needs a Skeleton, got {type(skeleton).__name__}")
    return _cached(skeleton, resolve_overrides(overrides))


def placement_for_names(names: list[str], parents: list[int | None] | None = None) -> BodyMap:
    """The body map of a bare list of joint names (a chain below the first unless ``parents`` says otherwise).

    Handy to check how names will be read without a motion file.

    Examples
    --------
    >>> bm = placement_for_names(["Hips", "LeftUpLeg", "LeftLeg", "Wing"], [None, 0, 1, 0])
    >>> bm["LeftUpLeg"].canonical, bm["LeftLeg"].canonical, bm.unplaced
    ('lfemur', 'ltibia', ('Wing',))
    """
    from ..motion import Joint

    if parents is None:
        parents = [None] + list(range(len(names) - 1))
    joints = tuple(Joint(n, p, (0.0, 0.0, 0.0)) for n, p in zip(names, parents, strict=True))
    return body_map(Skeleton(joints=joints, channels=()))


_VALUES = {
    "upper_lower": {"upper": "upper", "lower": "lower"},
    "limb_trunk": {"limb": "limb", "limbs": "limb", "trunk": "trunk"},
    "side": {
        "right": "right",
        "r": "right",
        "left": "left",
        "l": "left",
        "centre": "centre",
        "center": "centre",
        "c": "centre",
        "middle": "centre",
        "none": "centre",
    },
}


def _placement_from_row(row: Mapping, *, where: str) -> JointPlacement:
    def get(key: str) -> str:
        v = row.get(key)
        if v is None or str(v).strip() == "":
            raise FeatureSetError(f"{where}: '{key}' is missing (need joint, upper_lower, limb_trunk, side)")
        return str(v).strip()

    joint = get("joint")
    vals = {}
    for key, allowed in _VALUES.items():
        v = get(key).lower()
        if v not in allowed:
            raise FeatureSetError(f"{where}: {key} {v!r} is not one of {sorted(set(allowed.values()))}")
        vals[key] = allowed[v]
    canonical = row.get("canonical")
    canonical = None if canonical is None or str(canonical).strip() in ("", "-", "none", "None") else str(canonical)
    if canonical is not None:
        canonical = canonical.strip()
        if canonical not in CMU_JOINTS:
            raise FeatureSetError(f"{where}: canonical {canonical!r} is not a CMU joint; one of {list(CMU_JOINTS)}")
    return JointPlacement(
        joint, vals["upper_lower"], vals["limb_trunk"], vals["side"], canonical, "override", "override"
    )


def load_body_map_overrides(path: str | os.PathLike) -> dict[str, JointPlacement]:
    """Reads a body-map overrides file.

    Parameters
    ----------
    path : path-like
        CSV with a header ``joint,upper_lower,limb_trunk,side[,canonical]``, or JSON: a list of
        such objects or an object ``{joint: {upper_lower, limb_trunk, side[, canonical]}}``.
        ``upper_lower`` is ``upper``/``lower``, ``limb_trunk`` ``limb``/``trunk``, ``side``
        ``right``/``left``/``centre``; ``canonical`` (optional, may be empty) a CMU joint name.

    Returns
    -------
    dict
        Joint name -> :class:`JointPlacement` (``source == "override"``).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> f = pathlib.Path(tempfile.mkdtemp()) / "map.csv"
    >>> _ = f.write_text("joint,upper_lower,limb_trunk,side,canonical\\nWing,upper,limb,left,lhumerus\\n")
    >>> load_body_map_overrides(f)["Wing"].canonical
    'lhumerus'
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8-sig")
    except OSError as e:
        raise FeatureSetError(f"cannot read body-map overrides {path}: {e.strerror or e}") from None
    rows: list[Mapping]
    if path.suffix.lower() == ".json":
        try:
            data = json.loads(text)
        except json.JSONDecodeError as e:
            raise FeatureSetError(f"{path}:{e.lineno}:{e.colno}: not valid JSON: {e.msg}") from None
        if isinstance(data, Mapping):
            rows = [{"joint": k, **v} if isinstance(v, Mapping) else {"joint": k, "bad": v} for k, v in data.items()]
        elif isinstance(data, list):
            rows = data
        else:
            raise FeatureSetError(f"{path}: JSON overrides must be a list or an object")
        wheres = [f"{path}: entry {i + 1}" for i in range(len(rows))]
    else:
        reader = csv.DictReader(text.splitlines())
        fields = [f.strip() for f in (reader.fieldnames or [])]
        missing = {"joint", "upper_lower", "limb_trunk", "side"} - set(fields)
        if missing:
            raise FeatureSetError(
                f"{path}: the CSV header must have joint,upper_lower,limb_trunk,side[,canonical]; "
                f"missing {sorted(missing)}"
            )
        rows = [{(k or "").strip(): v for k, v in r.items()} for r in reader]
        wheres = [f"{path}:{i + 2}" for i in range(len(rows))]
    out: dict[str, JointPlacement] = {}
    for row, where in zip(rows, wheres, strict=True):
        if not isinstance(row, Mapping):
            raise FeatureSetError(f"{where}: expected an object with joint, upper_lower, limb_trunk, side")
        p = _placement_from_row(row, where=where)
        if p.joint in out:
            raise FeatureSetError(f"{where}: joint {p.joint!r} is listed twice")
        out[p.joint] = p
    return out
