"""The layout of a feature set: which profile channels and joints its columns take, by the body map."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from ..motion import Skeleton
from ._bodymap import BodyMap
from ._spec import FeatureSetError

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


def rotation_columns(skeleton: Skeleton) -> np.ndarray:
    """The indices of a skeleton's rotation channels."""
    return np.array([i for i, c in enumerate(skeleton.channels) if c.kind == "rotation"], dtype=int)
