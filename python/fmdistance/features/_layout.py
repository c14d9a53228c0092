"""The layout of a feature set: which profile channels and joints its columns take, by the body map."""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import Literal

import numpy as np

from ..motion import Skeleton
from ..rig import root_chain
from . import _plus
from ._bodymap import CMU_JOINTS, BodyMap, _cached
from ._names import MARKER_SETS, FeatureSetError, FeatureSpec

Unmapped = Literal["drop", "warn", "error"]
#: The choices of ``unmapped`` (and of the CLI's ``--unmapped``).
UNMAPPED: tuple[str, ...] = ("drop", "warn", "error")
_AXES = "xyz"
HORIZONTAL, VERTICAL = "root_horizontal", "root_vertical"


@dataclass(frozen=True)
class Layout:
    """What a fitted feature set compares: one rig's channels or joints, or canonical joints of several.

    Attributes
    ----------
    mode : {"channels", "own", "canonical"}
        ``channels``: per-channel sets, one rig; ``own``: body-part and per-joint sets in a library of
        one rig (its own joints); ``canonical``: across rigs, the canonical joints in ``canonical``.
    signature : str or None
        The rig of ``channels`` and ``own``.
    canonical : tuple of str
        The canonical joints every rig has (``canonical`` mode), in CMU order.
    """

    mode: Literal["channels", "own", "canonical"]
    signature: str | None = None
    canonical: tuple[str, ...] = ()


@dataclass(frozen=True)
class _Plan:
    """What one skeleton contributes, for one feature set and layout."""

    rot_cols: np.ndarray  # rotation channel columns
    rot_names: tuple[str, ...]
    rot_joints: tuple[str, ...]  # the joint of each rotation column
    trans_cols: tuple[int | None, int | None, int | None]  # root x, y, z columns
    trans_names: tuple[str, str, str]
    joint_names: tuple[str, ...]  # per-joint columns
    joint_matrix: np.ndarray | None  # (R, J) per-joint sums, or None
    group_masks: dict[str, np.ndarray] | None  # body part -> (R,) bool
    notes: tuple[str, ...]  # what was left out
    point_cols: np.ndarray | None = None  # marker sets: (P, 3) x, y, z columns (-1: none) per point
    point_names: tuple[str, ...] = ()
    rpos_index: np.ndarray | None = None  # plus sets: the non-root joints' places in the mean_rotation rows
    rpos_names: tuple[str, ...] = ()
    pose: object | None = None  # pose sets: the rig's mean-pose skeleton (fmdistance.features._pose.PosePlan)
    pose_set: bool = False
    move: object | None = None  # move sets: each column's body part (fmdistance.features._move.MovePlan)


def _check_unmapped(unmapped: str) -> Unmapped:
    if unmapped == "raise":  # the name before 'error'
        return "error"
    if unmapped not in UNMAPPED:
        raise FeatureSetError(f"unmapped must be one of {list(UNMAPPED)}, got {unmapped!r}")
    return unmapped  # type: ignore[return-value]


def _rotating_joints(skeleton: Skeleton) -> list[str]:
    return list(dict.fromkeys(c.joint for c in skeleton.channels if c.kind == "rotation"))


def _rotating_canonical(skeleton: Skeleton, bm: BodyMap) -> set[str]:
    """The canonical joints that joints of this rig with rotation channels play."""
    return {p.canonical for j in _rotating_joints(skeleton) if (p := bm.placements.get(j)) and p.canonical}


_HOW_TO_MAP = (
    "map them in a mapping file (body_map=FILE; columns joint,canonical) or leave "
    "them out (unmapped='drop', the default)"
)


def _unplaced_note(skeleton: Skeleton, bm: BodyMap, joints: list[str]) -> str:
    why = "; ".join(f"{j!r}: {bm.reasons.get(j, 'not recognised')}" for j in joints)
    return (
        f"rig {skeleton.signature}: {len(joints)} joint(s) with rotation channels the body map cannot place, "
        f"left out ({why})"
    )


@lru_cache(maxsize=512)
def _plan(skeleton: Skeleton, spec: FeatureSpec, overrides: tuple, unmapped: Unmapped, layout: Layout) -> _Plan:
    chans = skeleton.channels
    if spec.kind == "marker":
        points: dict[str, dict[str, int]] = {}
        for i, c in enumerate(chans):
            if c.kind == "translation":
                points.setdefault(c.joint, {})[c.axis] = i
        if not points:
            raise FeatureSetError(
                f"{spec.name} needs joints with translation channels; skeleton {skeleton.signature} has none"
            )
        cols = np.array([[p.get(a, -1) for a in _AXES] for p in points.values()], dtype=int)
        empty = np.zeros(0, dtype=int)
        return _Plan(empty, (), (), (None, None, None), ("", "", ""), (), None, None, (), cols, tuple(points))
    rot_cols = np.array([i for i, c in enumerate(chans) if c.kind == "rotation"], dtype=int)
    if len(rot_cols) == 0:
        raise FeatureSetError(
            f"skeleton {skeleton.signature} has no rotation channels (a marker set, such as a C3D take), which "
            f"{spec.name} compares; use a marker set: {', '.join(MARKER_SETS)}"
        )
    if spec.kind == "plus":
        if layout.mode != "canonical":
            return _plus.plan(skeleton, rot_cols, _Plan, spec, overrides)
        bm = _cached(skeleton, overrides)

        chain = set(root_chain(skeleton).names)
        unplaced = [j for j in _rotating_joints(skeleton) if j not in bm.placements and j not in bm.ignored
                    and j not in chain]  # fmt: skip
        notes = [_unplaced_note(skeleton, bm, unplaced)] if unplaced else []
        if unplaced and unmapped == "error":
            raise FeatureSetError(f"{notes[0].replace(', left out', '')}: {spec.name} needs every one; {_HOW_TO_MAP}")
        return _plus.canonical_plan(skeleton, rot_cols, _Plan, bm, layout.canonical, notes, spec)
    rot_names = tuple(chans[i].name for i in rot_cols)
    rot_joints = tuple(chans[i].joint for i in rot_cols)
    root = skeleton.joints[skeleton.root].name
    tcols: dict[str, int] = {c.axis: i for i, c in enumerate(chans) if c.joint == root and c.kind == "translation"}
    trans_cols = tuple(tcols.get(a) for a in _AXES)
    trans_names = tuple(chans[tcols[a]].name if a in tcols else f"{root}.t{a}" for a in _AXES)
    joint_names: tuple[str, ...] = ()
    joint_matrix = None
    masks = None
    notes: list[str] = []
    if spec.cross_skeleton:
        bm = _cached(skeleton, overrides)
        own = layout.mode == "own"
        moving = list(dict.fromkeys(rot_joints))
        unplaced = [j for j in moving if j not in bm.placements and j not in bm.ignored]
        if unplaced and not (own and spec.kind == "per_joint"):
            note = _unplaced_note(skeleton, bm, unplaced)
            if unmapped == "error":
                raise FeatureSetError(f"{note.replace(', left out', '')}: {spec.name} needs every one; {_HOW_TO_MAP}")
            notes.append(note)
        common = set(layout.canonical)

        def counts(j: str) -> bool:
            p = bm.placements.get(j)
            return p is not None and (own or p.canonical in common)

        if spec.kind == "body_part":
            masks = {"total": np.array([counts(j) for j in rot_joints], dtype=bool)}
            for key, attr, value in (
                ("upper", "upper_lower", "upper"),
                ("lower", "upper_lower", "lower"),
                ("limbs", "limb_trunk", "limb"),
                ("trunk", "limb_trunk", "trunk"),
                ("right", "side", "right"),
                ("left", "side", "left"),
            ):
                masks[key] = np.array(
                    [counts(j) and getattr(bm.placements[j], attr) == value for j in rot_joints], dtype=bool
                )
        elif own:
            joint_names = tuple(moving)
            index = {j: k for k, j in enumerate(moving)}
            joint_matrix = np.zeros((len(rot_cols), len(moving)))
            for r, j in enumerate(rot_joints):
                joint_matrix[r, index[j]] = 1.0
        else:
            joint_names = tuple(c for c in CMU_JOINTS if c in common)
            index = {c: k for k, c in enumerate(joint_names)}
            joint_matrix = np.zeros((len(rot_cols), len(joint_names)))
            for r, j in enumerate(rot_joints):
                p = bm.placements.get(j)
                if p is not None and p.canonical in index:
                    joint_matrix[r, index[p.canonical]] = 1.0
            lacking = [c for c in joint_names if not joint_matrix[:, index[c]].any()]
            if lacking:
                raise FeatureSetError(
                    f"{spec.name} was fitted on canonical joints that rig {skeleton.signature} does not have "
                    f"({', '.join(lacking)}): fit on a table holding this rig too, to compare on the joints all have"
                )
    return _Plan(
        rot_cols,
        rot_names,
        rot_joints,
        trans_cols,  # type: ignore[arg-type]
        trans_names,  # type: ignore[arg-type]
        joint_names,
        joint_matrix,
        masks,
        tuple(notes),
    )


def _columns(spec: FeatureSpec, plan: _Plan) -> list[str]:
    if spec.kind == "marker":
        return [f"{p}.{part}" for p in plan.point_names for part in ("horizontal", "vertical")]
    if spec.kind == "body_part":
        if spec.log:
            cols = ["e_all", "r_u/l", "r_l/t", "r_r/l"]
        else:
            cols = ["E_total", "E_upper/E_lower", "E_limbs/E_trunk", "E_right/E_left"]
        return cols[: spec.size]
    if spec.kind == "per_joint":
        cols = list(plan.joint_names)
        return cols + [HORIZONTAL, VERTICAL] if spec.size == 31 else cols
    if spec.kind == "plus":
        return _plus.columns(plan)
    if spec.transform == "RPOS":
        joints = list(dict.fromkeys(plan.rot_joints))
        return [f"{j}.R{r}{c}" for j in joints for r in range(3) for c in range(3)]
    cols = list(plan.rot_names)
    if spec.size == 61:
        return cols + [HORIZONTAL, VERTICAL]
    if spec.size == 62:
        return cols + list(plan.trans_names)
    return cols
