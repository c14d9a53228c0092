"""The joint map of a rig: which canonical (CMU) joint each of its joints plays, and whether it is a human.

Joints are mapped in this order; the first rule that applies wins:

1. an override from the user's mapping file (``--body-map``), by exact name or ``*``/``?`` pattern;
2. a CMU ASF bone name (``lfemur``, ``lowerback``, ...) is itself, in a skeleton that has a name
   only CMU uses (``lfemur``, ``ltibia``, ``lhumerus``, ``lradius``, ``lhipjoint``, their right twins,
   ``lowerback``, ``upperback``, ``lowerneck``, ``upperneck``);
3. the name rules of :mod:`fmdistance.rig._names` (Mixamo, Biped, SMPL/AMASS, HumanIK, Unreal,
   Unity, Rigify, ``UpperArm_L`` suffixes...); the top node is the body's root (``root``) unless
   its name says it is something else, and so is a joint named ``Hips``/``Pelvis``;
4. where names leave a core joint (below) or a limb's side unknown, the topology rule of
   :mod:`fmdistance.rig._topology` maps the joints the names could not (chains from the hips to
   the feet, from the chest to the hands and the head; left and right by the side of the offsets).

A joint none of them places is *unmapped*, with the reason.

Humanoid or not
---------------
The core of a body is 11 joints: the hips, the spine (any of its three CMU joints), the head,
and the upper and lower bone of each arm and leg (:data:`~fmdistance.rig.CORE_GROUPS`). A rig is
**not humanoid** when fewer than half of them map, or when its legs do not run opposite its spine
in the rest pose (within 60 degrees: a quadruped's legs hang at right angles to its spine); a rest
pose whose legs run along the spine (under 45 degrees) is no body at all, and is not held against it.
Body-part and per-joint feature sets (3, 4, 29, 31) leave non-humanoid takes out; per-channel
sets (59, 61, 62) compare them within their own rig.
"""

from __future__ import annotations

import fnmatch
from dataclasses import dataclass
from functools import lru_cache
from typing import Literal

import numpy as np

from ..motion import Skeleton
from ._canonical import CMU_JOINTS, CORE_GROUPS, canonical_class
from ._geometry import tree
from ._names import ParsedName, common_prefix, depths, map_by_name, parse_name
from ._topology import map_by_topology

__all__ = ["JointOverride", "JointMapping", "RigMap", "map_rig", "MIN_CORE_SHARE", "MAX_LEG_SPINE_ANGLE"]

Source = Literal["override", "cmu", "name", "root", "topology", "none"]

#: A rig is humanoid when at least this share of the core joints map.
MIN_CORE_SHARE = 0.5
#: ... and its legs run opposite its spine in the rest pose: at least this angle (degrees) between them.
MAX_LEG_SPINE_ANGLE = 120.0
#: Below this angle the legs run along the spine: the rest pose is not a body at all (offsets written
#: along each bone's own axis, say), so it says nothing and names decide.
MIN_BODY_ANGLE = 45.0

_CMU_ONLY = {f"{s}{b}" for s in "lr" for b in ("hipjoint", "femur", "tibia", "humerus", "radius")} | {
    "lowerback",
    "upperback",
    "lowerneck",
    "upperneck",
}


@dataclass(frozen=True)
class JointOverride:
    """One row of a user's mapping file, as the rig layer sees it.

    Attributes
    ----------
    joint : str
        A joint name, or a pattern with ``*`` and ``?`` (exact names win over patterns).
    canonical : str or None
        The CMU joint it plays, or None.
    side : {"left", "right", None}
        Its side, when ``canonical`` does not say.
    placed : bool
        False: the joint is left out of every body-part and per-joint set on purpose (a prop).
    """

    joint: str
    canonical: str | None = None
    side: str | None = None
    placed: bool = True

    @property
    def is_pattern(self) -> bool:
        return any(ch in self.joint for ch in "*?[")


@dataclass(frozen=True)
class JointMapping:
    """How one joint of a rig maps.

    Attributes
    ----------
    joint : str
    canonical : str or None
        The CMU joint (one of :data:`~fmdistance.rig.CMU_JOINTS`) it plays; several joints may play one
        (their energies are summed), e.g. twist bones.
    side : {"left", "right", None}
    part : str or None
        The body part it was read as (``"thigh"``, ``"spine"``, ``"finger"``, ...); None when unmapped.
    source : {"override", "cmu", "name", "root", "topology", "none"}
        Which rule placed it (``"none"``: unmapped).
    note : str
        Why it is unmapped, or how it was placed.
    """

    joint: str
    canonical: str | None
    side: str | None
    part: str | None
    source: Source
    note: str = ""

    @property
    def placed(self) -> bool:
        """Whether the joint belongs to a known body part (with or without a canonical joint)."""
        return self.part is not None


@dataclass(frozen=True)
class RigMap:
    """The joint map of one rig (:func:`map_rig`).

    Attributes
    ----------
    signature : str
        The skeleton's signature.
    joints : tuple of JointMapping
        One per joint, in skeleton order.
    humanoid : bool
    reason : str
        Why it is (or is not) humanoid, in words.
    core : tuple of (str, str or None)
        Each core group (:data:`~fmdistance.rig.CORE_GROUPS`) and the joint that plays it, or None.
    topology : str
        What the topology rule found or why it failed; empty when names sufficed.
    """

    signature: str
    joints: tuple[JointMapping, ...]
    humanoid: bool
    reason: str
    core: tuple[tuple[str, str | None], ...]
    topology: str = ""

    def __getitem__(self, joint: str) -> JointMapping:
        for m in self.joints:
            if m.joint == joint:
                return m
        raise KeyError(joint)

    def canonical_map(self) -> dict[str, list[str]]:
        """Canonical joint -> the joints of this rig that play it (skeleton order)."""
        out: dict[str, list[str]] = {}
        for m in self.joints:
            if m.canonical is not None:
                out.setdefault(m.canonical, []).append(m.joint)
        return out

    @property
    def unmapped(self) -> tuple[str, ...]:
        """Joints no rule placed (props, tails, unknown names); not those the mapping file leaves out."""
        return tuple(m.joint for m in self.joints if not m.placed and m.source != "override")

    @property
    def ignored(self) -> tuple[str, ...]:
        """Joints the mapping file leaves out on purpose."""
        return tuple(m.joint for m in self.joints if not m.placed and m.source == "override")

    @property
    def missing_core(self) -> tuple[str, ...]:
        """Core groups no joint plays."""
        return tuple(g for g, j in self.core if j is None)

    def to_frame(self):
        """A pandas DataFrame: joint, canonical, side, part, source, note."""
        import pandas as pd  # lazy: loads pandas, pyarrow

        return pd.DataFrame(
            [
                {"joint": m.joint, "canonical": m.canonical, "side": m.side, "part": m.part,
                 "source": m.source, "note": m.note}
                for m in self.joints
            ]
        )  # fmt: skip

    def summary(self) -> str:
        """One line: humanoid or not, and why."""
        if self.humanoid:
            return f"humanoid: {self.reason}"
        return (
            f"not humanoid: {self.reason}; body-part and per-joint sets (3, 4, 29, 31) leave it out, "
            "per-channel sets (59, 61, 62) compare it within its own rig"
        )


_TRUNK_SLOTS = ("lowerback", "upperback", "thorax", "lowerneck", "upperneck", "head")


def _override_for(name: str, overrides: tuple[JointOverride, ...]) -> JointOverride | None:
    for o in overrides:
        if not o.is_pattern and o.joint == name:
            return o
    for o in overrides:
        if o.is_pattern and fnmatch.fnmatchcase(name, o.joint):
            return o
    return None


def _part_of(canonical: str) -> str:
    if canonical == "root":
        return "pelvis"
    return canonical[1:] if canonical_class(canonical)[2] != "centre" else canonical


def _side_of(canonical: str | None) -> str | None:
    if canonical is None:
        return None
    side = canonical_class(canonical)[2]
    return None if side == "centre" else side


def _core(by_canonical: dict[str, list[int]], names: tuple[str, ...]) -> tuple[tuple[str, str | None], ...]:
    out = []
    for group, canon in CORE_GROUPS:
        hit = next((by_canonical[c][0] for c in canon if c in by_canonical), None)
        out.append((group, names[hit] if hit is not None else None))
    return tuple(out)


def _leg_spine_angle(skeleton: Skeleton, by_canonical: dict[str, list[int]]) -> float | None:
    """Angle (degrees) at the hips between the spine's top and the feet (knees) in the rest pose."""
    t = tree(skeleton)
    depth = depths(skeleton)
    if "root" not in by_canonical:
        return None
    hips = max(by_canonical["root"], key=lambda i: depth[i])
    top = [i for c in ("head", "lowerneck", "thorax", "upperback") for i in by_canonical.get(c, [])[:1]]
    feet = [by_canonical[c][0] for c in ("lfoot", "rfoot") if c in by_canonical]
    feet = feet or [by_canonical[c][0] for c in ("ltibia", "rtibia") if c in by_canonical]
    if not top or not feet:
        return None
    up = t.positions[top[0]] - t.positions[hips]
    down = np.mean([t.positions[i] for i in feet], axis=0) - t.positions[hips]
    nu, nd = float(np.linalg.norm(up)), float(np.linalg.norm(down))
    if nu <= 1e-9 * max(t.size, 1e-300) or nd <= 1e-9 * max(t.size, 1e-300):
        return None
    return float(np.degrees(np.arccos(np.clip(up @ down / (nu * nd), -1.0, 1.0))))


def _build(skeleton: Skeleton, overrides: tuple[JointOverride, ...]) -> RigMap:
    joints = skeleton.joints
    names = tuple(j.name for j in joints)
    cmu = set(CMU_JOINTS)
    # CMU bone names are taken as such only in a skeleton that has names only CMU uses: elsewhere
    # 'lfoot' or 'head' follow that skeleton's own convention (an SMPL-like 'lfoot' is the toes)
    cmu_names = any(n.lower() in _CMU_ONLY for n in names)
    decided: dict[int, JointMapping] = {}
    parsed: dict[int, ParsedName] = {}
    # a prefix shared by every joint but the top node (MotionBuilder's 'Character1_') is no part of the names
    prefix = common_prefix([n for i, n in enumerate(names) if i != skeleton.root])
    for i, name in enumerate(names):
        o = _override_for(name, overrides)
        if o is not None:
            if not o.placed:
                decided[i] = JointMapping(name, None, None, None, "override", "left out by the mapping file")
            else:
                side = _side_of(o.canonical) or o.side
                part = _part_of(o.canonical) if o.canonical else "override"
                decided[i] = JointMapping(name, o.canonical, side, part, "override", "from the mapping file")
        elif cmu_names and name.lower() in cmu:
            c = name.lower()
            decided[i] = JointMapping(name, c, _side_of(c), _part_of(c), "cmu", "a CMU bone name")
        else:
            parsed[i] = parse_name(name[len(prefix) :] if prefix and name.startswith(prefix) else name)
            parsed[i].name = name
    root = skeleton.root
    if root in parsed and (parsed[root].part is None or parsed[root].part in ("spine", "pelvis", "root")):
        decided[root] = JointMapping(names[root], "root", None, "pelvis", "root", "the top node")
        del parsed[root]
    taken = {m.canonical for m in decided.values() if m.canonical is not None}
    problems: dict[int, str] = {}
    for i, h in map_by_name(skeleton, parsed, taken).items():
        if h.part is None:
            problems[i] = h.problem or "not recognised"
        else:
            how = "an end joint" if h.end else f"read as {h.part}"
            decided[i] = JointMapping(names[i], h.canonical, h.side, h.part, "name", how)

    def by_canonical() -> dict[str, list[int]]:
        out: dict[str, list[int]] = {}
        for i in sorted(decided):
            c = decided[i].canonical
            if c is not None:
                out.setdefault(c, []).append(i)
        return out

    topology = ""
    core = _core(by_canonical(), names)
    if problems and any(j is None for _, j in core):
        hints = {
            i: m.side
            for i, m in decided.items()
            if m.side in ("left", "right") and m.source in ("name", "cmu", "override")
        }
        topo = map_by_topology(skeleton, hints)  # type: ignore[arg-type]
        topology = topo.reason if topo.ok else f"failed: {topo.reason}"
        if topo.ok:
            # names that only say 'spine' or 'neck' were placed by counting: the tree knows better which
            # of them are the neck and the head (Rigify's spine.004-.006)
            for i, m in list(decided.items()):
                c = topo.canonical.get(i)
                if m.source == "name" and m.part in ("spine", "neck") and c in _TRUNK_SLOTS and c != m.canonical:
                    decided[i] = JointMapping(names[i], c, None, _part_of(c), "topology",
                                              f"by its place in the tree (name: read as {m.part})")  # fmt: skip
            fixed = {c for i, m in decided.items() if (c := m.canonical) is not None and c != "root"}
            for i in sorted(problems):
                c = topo.canonical.get(i)
                region = topo.region.get(i)
                if c is not None and c not in fixed:
                    decided[i] = JointMapping(names[i], c, _side_of(c), _part_of(c), "topology",
                                              f"by its place in the tree (name: {problems[i]})")  # fmt: skip
                elif region is not None:
                    part, side = region
                    decided[i] = JointMapping(names[i], None, side, part, "topology",
                                              f"below the {part} in the tree (name: {problems[i]})")  # fmt: skip
                else:
                    continue
                del problems[i]
            core = _core(by_canonical(), names)
    mapped = [
        decided[i] if i in decided else JointMapping(names[i], None, None, None, "none", problems.get(i, ""))
        for i in range(len(joints))
    ]
    n_core = sum(j is not None for _, j in core)
    found_how = sorted({decided[names.index(j)].source for _, j in core if j is not None})
    missing = [g for g, j in core if j is None]
    counted = f"{n_core} of the {len(core)} core joints map" + (f" (by {', '.join(found_how)})" if found_how else "")
    counted += f"; missing: {', '.join(missing)}" if missing else " (hips, spine, head, arms and legs)"
    humanoid = n_core >= MIN_CORE_SHARE * len(core)
    reason = counted if humanoid else f"only {counted}"
    if humanoid:
        angle = _leg_spine_angle(skeleton, by_canonical())
        if angle is not None and angle < MIN_BODY_ANGLE:
            reason += f"; the rest pose is not upright (legs at {angle:.0f} degrees to the spine), so only names count"
        elif angle is not None and angle < MAX_LEG_SPINE_ANGLE:
            humanoid = False
            reason = (
                f"{counted}, but its legs run at {angle:.0f} degrees to its spine in the rest pose (a human's are "
                f"opposite, at least {MAX_LEG_SPINE_ANGLE:.0f}): a quadruped?"
            )
    return RigMap(skeleton.signature, tuple(mapped), humanoid, reason, core, topology)


@lru_cache(maxsize=512)
def _cached(skeleton: Skeleton, overrides: tuple[JointOverride, ...]) -> RigMap:
    return _build(skeleton, overrides)


def map_rig(skeleton: Skeleton, overrides: tuple[JointOverride, ...] | list[JointOverride] = ()) -> RigMap:
    """Maps every joint of a rig to a canonical joint (module documentation).

    Parameters
    ----------
    skeleton : Skeleton
        Any rig (an :class:`~fmdistance.io.asf.AsfSkeleton` is accepted too).
    overrides : sequence of JointOverride
        The user's mapping (see :func:`fmdistance.features.load_body_map_overrides`); they win.

    Returns
    -------
    RigMap

    Examples
    --------
    >>> from fmdistance.io.cmu import standard_skeleton
    >>> rm = map_rig(standard_skeleton())
    >>> rm.humanoid, rm["lfemur"].canonical, rm["lfemur"].source
    (True, 'lfemur', 'cmu')
    """
    skeleton = getattr(skeleton, "skeleton", skeleton)
    if not isinstance(skeleton, Skeleton):
        raise TypeError(f"map_rig needs a Skeleton, got {type(skeleton).__name__}")
    return _cached(skeleton, tuple(overrides))
