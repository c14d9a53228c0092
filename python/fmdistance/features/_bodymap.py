"""Body map: which body part each joint of a skeleton belongs to.

Every joint is classified three ways, as the paper's body-part features (equations 5 and 6)
need: ``upper``/``lower`` body, ``limb``/``trunk``, ``right``/``left``/``centre``; and, where it
plays one, given the joint of the standard CMU skeleton it corresponds to (its *canonical*
name), which per-joint feature sets use to compare rigs.

The canonical joints, sides and parts come from the rig layer (:func:`fmdistance.rig.map_rig`:
names across the usual conventions, then the shape of the tree); this module turns them into the
paper's classes and reads the user's mapping file.

Classification
--------------
Legs (``lfemur`` ... ``ltoes``) are lower body, limbs; arms from the clavicle to the fingers are
upper body, limbs; the root/pelvis and the CMU ``lhipjoint``/``rhipjoint`` (pelvis halves) are
lower body, trunk; spine, neck, head (and face joints such as eyes and jaw) are upper body,
trunk. Trunk joints are ``centre`` unless their name has a side (``LeftEye``, ``lhipjoint``).
Joints without a canonical joint (extra fingers, end joints) are classified by their part.

A joint that no rule places (a name that names no known part, a limb joint without a side where
the tree does not tell, a name with both sides) is *unplaced*: it is listed in
:attr:`BodyMap.unplaced` with the reason, never guessed.

Mapping file
------------
A CSV with a ``joint`` column and a ``canonical`` column, the classes ``upper_lower``,
``limb_trunk``, ``side``, or both; or JSON (``{"joint": "canonical"}``, ``{"joint": {...}}`` or a
list of objects). ``joint`` may be a pattern with ``*`` and ``?`` (exact names win). A row with a
canonical joint and no classes takes that joint's classes; a row with classes and no canonical
joint places the joint in body-part sets only; a row with neither (an empty ``canonical``) leaves
the joint out on purpose (a prop, a camera), without a note. See :func:`load_body_map_overrides`.
"""

from __future__ import annotations

import fnmatch
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Literal

import pandas as pd

from ..motion import Joint, Skeleton
from ..rig import CMU_JOINTS, CMU_ROTATING_JOINTS, JointOverride, RigMap, canonical_class, map_rig, tree_order
from ..rig._mapfile import MappingFileError, MappingRow, mapping_row, read_mapping_file
from ..rig._names import ARM_PARTS, LEG_PARTS
from ._spec import FeatureSetError

__all__ = [
    "JointPlacement",
    "BodyMap",
    "body_map",
    "load_body_map_overrides",
    "CMU_JOINTS",
    "CMU_ROTATING_JOINTS",
    "tree_order",
]

UpperLower = Literal["upper", "lower"]
LimbTrunk = Literal["limb", "trunk"]
Side = Literal["right", "left", "centre"]
Source = Literal["override", "cmu", "rule", "root", "topology"]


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
    source : {"override", "cmu", "rule", "root", "topology"}
        How it was placed: a user override, a CMU bone name, a name rule, as the skeleton's root, or
        by its place in the tree.
    part : str
        The body part the name was read as (e.g. ``"thigh"``, ``"spine"``), for messages.

    Notes
    -----
    As an override (a row of a mapping file) the three classes may be None: with a ``canonical``
    joint they are that joint's; with neither, the joint is left out on purpose.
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
    #: The rig layer's map the placements come from (None only for a hand-made BodyMap).
    rig: RigMap | None = None
    #: Joints the mapping file leaves out on purpose (not in ``placements``, not in ``unplaced``).
    ignored: tuple[str, ...] = ()

    @property
    def humanoid(self) -> bool:
        """Whether the rig is a human body (:func:`fmdistance.rig.map_rig`); body-part and per-joint
        sets leave other rigs out."""
        return self.rig is None or self.rig.humanoid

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


_SOURCE = {"name": "rule", "cmu": "cmu", "root": "root", "topology": "topology", "override": "override"}


def _classify(part: str, canonical: str | None, side: str | None) -> tuple[UpperLower, LimbTrunk, Side]:
    if canonical is not None:
        ul, lt, cside = canonical_class(canonical)
        return ul, lt, cside if cside != "centre" else (side or "centre")  # type: ignore[return-value]
    if part == "hipjoint":
        return "lower", "trunk", side or "centre"  # type: ignore[return-value]
    if part in LEG_PARTS or part == "leg":
        return "lower", "limb", side or "centre"  # type: ignore[return-value]
    if part in ARM_PARTS:
        return "upper", "limb", side or "centre"  # type: ignore[return-value]
    if part in ("root", "pelvis"):
        return "lower", "trunk", side or "centre"  # type: ignore[return-value]
    return "upper", "trunk", side or "centre"  # type: ignore[return-value]


def rig_overrides(overrides: tuple[JointPlacement, ...]) -> tuple[JointOverride, ...]:
    """The part of the user's overrides the rig layer needs: canonical joints, sides, joints left out."""
    out = []
    for p in overrides:
        side = p.side if p.side in ("left", "right") else None
        placed = p.canonical is not None or p.upper_lower is not None
        out.append(JointOverride(p.joint, p.canonical, side, placed=placed))
    return tuple(out)


def _build(skeleton: Skeleton, overrides: tuple[JointPlacement, ...]) -> BodyMap:
    rig = map_rig(skeleton, rig_overrides(overrides))
    exact = {p.joint: p for p in overrides if not any(ch in p.joint for ch in "*?[")}
    patterns = [p for p in overrides if any(ch in p.joint for ch in "*?[")]
    placed: dict[str, JointPlacement] = {}
    unplaced: list[str] = []
    reasons: dict[str, str] = {}
    ignored: list[str] = []
    for m in rig.joints:
        o = exact.get(m.joint) or next((p for p in patterns if fnmatch.fnmatchcase(m.joint, p.joint)), None)
        if o is not None and o.upper_lower is not None:
            placed[m.joint] = JointPlacement(
                m.joint, o.upper_lower, o.limb_trunk, o.side, m.canonical, "override", o.part or "override"  # type: ignore[arg-type]
            )
        elif m.placed:
            ul, lt, side = _classify(m.part or "", m.canonical, m.side)
            placed[m.joint] = JointPlacement(m.joint, ul, lt, side, m.canonical, _SOURCE[m.source], m.part or "")  # type: ignore[arg-type]
        elif m.source == "override":
            ignored.append(m.joint)
        else:
            unplaced.append(m.joint)
            reasons[m.joint] = m.note or "not recognised"
    return BodyMap(
        signature=skeleton.signature,
        placements=placed,
        unplaced=tuple(unplaced),
        reasons=reasons,
        rig=rig,
        ignored=tuple(ignored),
    )


@lru_cache(maxsize=256)
def _cached(skeleton: Skeleton, overrides: tuple[JointPlacement, ...]) -> BodyMap:
    return _build(skeleton, overrides)


Overrides = str | os.PathLike | Mapping[str, "JointPlacement | Mapping[str, str]"] | None


def resolve_overrides(overrides: Overrides) -> tuple[JointPlacement, ...]:
    """Overrides (a path, a mapping, or None) as a tuple of :class:`JointPlacement`, in their order."""
    if overrides is None:
        return ()
    if isinstance(overrides, tuple) and all(isinstance(p, JointPlacement) for p in overrides):
        return overrides
    if isinstance(overrides, (str, os.PathLike)):
        overrides = load_body_map_overrides(overrides)
    if not isinstance(overrides, Mapping):
        raise FeatureSetError(
            f"body_map must be a path to a CSV/JSON mapping file or a mapping joint -> placement, "
            f"got {type(overrides).__name__}"
        )
    out = []
    for joint, value in overrides.items():
        where = f"override for {joint!r}"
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
            out.append(_placement_from_row({"joint": joint, **value}, where=where))
        elif value is None or isinstance(value, str):
            out.append(_placement_from_row({"joint": joint, "canonical": value}, where=where))
        else:
            raise FeatureSetError(
                f"{where} must be a canonical joint name, None, a JointPlacement or a mapping, got {value!r}"
            )
    return tuple(out)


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
    if parents is None:
        parents = [None] + list(range(len(names) - 1))
    joints = tuple(Joint(n, p, (0.0, 0.0, 0.0)) for n, p in zip(names, parents, strict=True))
    return body_map(Skeleton(joints=joints, channels=()))


def _placement_from_row(row: Mapping, *, where: str) -> JointPlacement:
    try:
        r = mapping_row(row, where=where)
    except MappingFileError as e:
        raise FeatureSetError(str(e)) from None
    return _placement(r)


def _placement(r: MappingRow) -> JointPlacement:
    return JointPlacement(r.joint, r.upper_lower, r.limb_trunk, r.side, r.canonical, "override", "override")  # type: ignore[arg-type]


def load_body_map_overrides(path: str | os.PathLike) -> dict[str, JointPlacement]:
    """Reads a mapping file (the module documentation; :func:`fmdistance.rig.read_mapping_file`).

    Parameters
    ----------
    path : path-like
        CSV with a header ``joint,canonical``, ``joint,upper_lower,limb_trunk,side`` or both; or
        JSON: an object ``{joint: canonical}`` (``null`` to leave a joint out), an object
        ``{joint: {canonical, upper_lower, limb_trunk, side}}`` or a list of such objects with a
        ``joint`` key. ``joint`` is a name or a pattern with ``*`` and ``?``; ``canonical`` a CMU joint
        name (:data:`CMU_JOINTS`) or empty; ``upper_lower`` is ``upper``/``lower``, ``limb_trunk``
        ``limb``/``trunk``, ``side`` ``right``/``left``/``centre``. A row with a canonical joint and no
        classes gets that joint's classes; with neither, the joint is left out on purpose.

    Returns
    -------
    dict
        Joint name (or pattern) -> :class:`JointPlacement` (``source == "override"``), in file order.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> f = pathlib.Path(tempfile.mkdtemp()) / "map.csv"
    >>> _ = f.write_text("joint,upper_lower,limb_trunk,side,canonical\\nWing,upper,limb,left,lhumerus\\n")
    >>> load_body_map_overrides(f)["Wing"].canonical
    'lhumerus'
    """
    try:
        rows = read_mapping_file(path)
    except MappingFileError as e:
        raise FeatureSetError(str(e)) from None
    return {r.joint: _placement(r) for r in rows}
