"""Joint names -> canonical joints: the naming conventions of the usual rigs.

A name is cut into words: a namespace (``mixamorig:``, anything up to the last ``:`` or ``|``)
and rig prefixes (``Bip01``/``Bip001``, ``ValveBiped.``, ``CC_Base_``, ``DEF-``/``ORG-``/``MCH-``,
``mixamorig_``) are dropped; camel case and ``_ . - space`` separate words; digits are kept apart.
The side is a word ``Left``/``L``/``Lt`` or ``Right``/``R``/``Rt`` anywhere (``LeftUpLeg``,
``Bip01 L Thigh``, ``L_Hip``, ``thigh.L``, ``upperarm_l``, ``ShoulderLeft``), or a leading
``l``/``r``/``left``/``right`` glued to a known limb word (``lhip``, ``rknee``, ``leftfoot``). The
remaining words must name a known part exactly (``UpLeg``, ``Thigh``, ``Knee``, ``Calf``,
``ForeArm``, ``LowerArm``, ``Collar``, ``Spine2``, ``Chest``, ...). ``End``/``Nub``/``Tip``/``Top``/
``Site`` mark an end joint (placed, no canonical joint); ``Twist``/``Roll`` bones take their limb's
canonical joint (their energy is summed with it).

Names that depend on the rest of the rig are resolved per side: ``Shoulder`` is the clavicle
when that side also has an upper-arm joint (``LeftShoulder`` + ``LeftArm``: Mixamo, CMU BVH) and
the humerus otherwise (SMPL ``L_Shoulder`` after ``L_Collar``); ``Hand`` is ``lhand`` when the
side has a ``Wrist`` and ``lwrist`` otherwise; ``Foot`` is ``ltoes`` when the side has an
``Ankle`` (SMPL) and ``lfoot`` otherwise; a sided ``Hip`` is ``lhipjoint`` next to a thigh joint
and ``lfemur`` otherwise; ``Leg`` is ``ltibia`` (``lfemur`` when the side has a knee joint but no
thigh joint). Generic spine joints (``Spine``, ``Spine1``, ``Chest``...) fill the CMU slots
``lowerback``, ``upperback``, ``thorax`` not taken by name, from the root upwards, spread evenly
when there are more or fewer of them than free slots (several joints on one slot are summed);
generic neck joints fill ``lowerneck``, ``upperneck`` the same way. The most proximal thumb and
index-finger joints of a side are ``lthumb`` and ``lfingers`` (Biped ``Finger0``/``Finger1``);
other finger joints have no canonical joint.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from ..motion import Skeleton

__all__ = ["parse_name", "ParsedName", "map_by_name", "NameHit", "tree_order", "depths"]

_NAMESPACE = re.compile(r"^.*[:|]")
_PREFIX = re.compile(r"^(?:mixamorig\d*|bip0*\d+|valvebiped|cc_base|def|org|mch)(?:[\s_.\-]+|$)", re.IGNORECASE)
_WORD = re.compile(r"[A-Z]+(?=[A-Z][a-z])|[A-Z]?[a-z]+|[A-Z]+|\d+")
_LEFT = {"left", "l", "lt", "lft"}
_RIGHT = {"right", "r", "rt", "rgt"}
_END_WORDS = {"end", "nub", "tip", "top", "site", "effector"}
_TWIST_WORDS = {"twist", "roll"}
_FILLER_WORDS = {"joint", "jnt", "bone", "bn", "smplhf"}  # smplhf: SMPL-X's eye joints (left_eye_smplhf)
_SEGMENT_WORDS = {"proximal", "intermediate", "distal", "prox", "inter", "dist"}  # Unity's finger segments

# body-part words: the whole remaining core (words joined, lower case, no digits) must match one of these
_LIMB_PARTS: tuple[tuple[str, str], ...] = (
    ("hipjoint", r"hipjoint"),
    ("thumb", r"(?:hand)?thumb"),
    ("palm", r"(?:hand)?(?:fingerbase|palm|metacarpals?|carpals?)"),
    ("finger", r"(?:hand|inhand|f)?(?:index|middle|ring|pinky|little|fingers?|digit)(?:finger)?"),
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
LEG_PARTS = frozenset({"hipjoint", "toe", "ankle", "foot", "thigh", "knee", "hip", "leg"})
ARM_PARTS = frozenset(
    {"thumb", "palm", "finger", "wrist", "hand", "forearm", "upperarm", "clavicle", "shoulder", "arm"}
)


def _match(core: str, table) -> str | None:
    for part, rx in table:
        if rx.fullmatch(core):
            return part
    return None


@dataclass
class ParsedName:
    """What a joint name says: its side, body part, whether it is an end joint."""

    name: str
    side: str | None = None
    part: str | None = None
    end: bool = False
    digits: str | None = None
    biped: bool = False
    problem: str | None = None


_SEPARATORS = "_:|.- "


def common_prefix(names: list[str]) -> str:
    """A prefix every name shares up to a separator that names no body part (``Character1_``,
    ``Armature_``, ``SMPL-``), or ''. Joints whose names are that prefix alone do not count."""
    names = [n for n in names if n]
    if len(names) < 3:
        return ""
    first, last = min(names), max(names)
    k = 0
    while k < min(len(first), len(last)) and first[k] == last[k]:
        k += 1
    cut = max((i for i in range(k) if first[i] in _SEPARATORS), default=-1)
    if cut < 1:
        return ""
    prefix = first[: cut + 1]
    if _NAMESPACE.match(prefix) or _PREFIX.match(prefix):
        return ""  # a namespace or a known rig prefix: parse_name drops it (and reads Biped's finger numbers)
    p = parse_name(prefix)
    return prefix if p.part is None and p.side is None else ""


def parse_name(name: str) -> ParsedName:
    """Reads the side and body part from one joint name (module documentation).

    >>> p = parse_name("mixamorig:LeftUpLeg")
    >>> p.side, p.part
    ('left', 'thigh')
    >>> parse_name("Bip01 R Forearm").part, parse_name("DEF-upper_arm.L").side
    ('forearm', 'left')
    >>> parse_name("Tail").problem
    "'tail' is not a body part the map knows"
    """
    out = ParsedName(name)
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
    rest = [w for w in rest if w not in _END_WORDS and w not in _TWIST_WORDS and w not in _SEGMENT_WORDS]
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
    elif out.part in LEG_PARTS | ARM_PARTS and out.side is None:
        out.problem = f"a limb joint ('{out.part}') without a side in its name"
        out.part = None
    return out


# ---------------------------------------------------------------------------------------------------------------
# the tree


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


def depths(skeleton: Skeleton) -> list[int]:
    """Each joint's depth below the top node (0 for the top node)."""
    depth = [0] * len(skeleton.joints)
    for i in tree_order(skeleton):
        p = skeleton.joints[i].parent
        depth[i] = 0 if p is None else depth[p] + 1
    return depth


# ---------------------------------------------------------------------------------------------------------------
# names -> canonical joints


@dataclass(frozen=True)
class NameHit:
    """What the name rules made of one joint: its part and side, and its canonical joint (or None)."""

    part: str | None
    side: str | None
    canonical: str | None
    end: bool = False
    problem: str | None = None


def _spread(joints: list[int], slots: list[str]) -> dict[int, str]:
    """Assigns joints (root upwards) to free slots, evenly."""
    n, s = len(joints), len(slots)
    if not n or not s:
        return {}
    if n == 1:
        return {joints[0]: slots[0]}
    return {j: slots[int(round(i * (s - 1) / (n - 1)))] for i, j in enumerate(joints)}


def _sided(side: str, base: str) -> str:
    return ("l" if side == "left" else "r") + base


def map_by_name(skeleton: Skeleton, parsed: dict[int, ParsedName], taken: set[str]) -> dict[int, NameHit]:
    """Canonical joints of the joints in ``parsed`` (module documentation); ``taken`` canonical joints
    (by overrides, CMU names or the root rule) are not given again by position."""
    depth = depths(skeleton)
    parts_by_side: dict[str, set[str]] = {"left": set(), "right": set()}
    for p in parsed.values():
        if p.part and p.side in parts_by_side:
            parts_by_side[p.side].add(p.part)
    canon: dict[int, str | None] = {}
    fingers: dict[tuple[str, str], list[int]] = {}
    spine: list[int] = []
    neck: list[int] = []
    heads: list[int] = []
    out: dict[int, NameHit] = {}
    for i, p in parsed.items():
        if p.part is None:
            out[i] = NameHit(None, p.side, None, p.end, p.problem or "not recognised")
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
                fingers.setdefault((side, kind), []).append(i)  # type: ignore[arg-type]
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
    taken = set(taken) | {c for c in canon.values() if c is not None}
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
        if i not in out:
            out[i] = NameHit(p.part, p.side, canon.get(i), p.end)
    return out
