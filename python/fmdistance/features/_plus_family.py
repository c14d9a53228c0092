"""The ``plus``, ``pose`` and ``move`` families (beyond the paper): ``<plus|pose|move>-<LOG|LIN>-<cons|est>-
<qua|nqua>-<norm|unnorm>``. One pipeline (:mod:`fmdistance.features._plus`) makes their blocks: plus has
E, RPOS and ROOT; pose adds PM and CT (:mod:`fmdistance.features._pose`); move adds ROM and CAD
(:mod:`fmdistance.features._move`). Each block is balanced on the library (:func:`._plus.scaling`).

One rig: its own channels below the body root, whatever its body; several humanoid rigs: the canonical
joints every rig has (:func:`._plus.canonical_plan`).
"""

from __future__ import annotations

import re

import numpy as np

from ..motion import Skeleton
from ..rig import root_chain
from . import _plus
from ._bodymap import _cached
from ._family import DocRow, FeatureFamily, Inputs
from ._layout import _HOW_TO_MAP, Layout, Unmapped, _Plan, _rotating_joints, _unplaced_note, rotation_columns
from ._spec import FeatureSetError, FeatureSpec

__all__ = ["PLUS", "POSE", "MOVE", "PLUS_SETS", "POSE_SETS", "MOVE_SETS"]


def _names(family: str) -> tuple[str, ...]:
    return tuple(
        f"{family}-{t}-{w}-{q}-{n}"
        for n in ("norm", "unnorm")
        for q in ("nqua", "qua")
        for t, w in (("LOG", "cons"), ("LOG", "est"), ("LIN", "cons"), ("LIN", "est"))
    )


#: The ``plus`` family (not in the paper): E (non-root joint-angle energies), RPOS (mean rotation matrix of each
#: non-root joint) and ROOT (the root's signed motion in the heading frame), each block balanced on the library.
PLUS_SETS: tuple[str, ...] = _names("plus")
#: The ``pose`` family (not in the paper): the plus blocks and PM, CT (where the hands, feet and head are in the
#: mean pose, in body heights, in the body root's frame), see :mod:`fmdistance.features._pose`.
POSE_SETS: tuple[str, ...] = _names("pose")
#: The ``move`` family (not in the paper): the pose blocks and ROM, CAD (how the range of motion is shared over
#: the body, and each body part's angular frequency), see :mod:`fmdistance.features._move`.
MOVE_SETS: tuple[str, ...] = _names("move")


def _parser(family: str):
    pattern = re.compile(
        rf"^{family}-(?P<transform>LOG|LIN)-(?P<weights>cons|est)-(?P<qua>qua|nqua)-(?P<norm>norm|unnorm)$"
    )

    def parse(name: str) -> FeatureSpec | None:
        pl = pattern.match(name)
        if pl is None:
            return None
        return FeatureSpec(pl.group(0), 0, pl["transform"], pl["weights"], pl["qua"] == "qua",  # type: ignore[arg-type]
                           pl["norm"] == "norm", family, "plus", True)  # fmt: skip

    return parse


def plan(skeleton: Skeleton, spec: FeatureSpec, overrides: tuple, unmapped: Unmapped, layout: Layout) -> _Plan:
    rot_cols = rotation_columns(skeleton)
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


def columns(spec: FeatureSpec, plan: _Plan) -> list[str]:
    return _plus.columns(plan)


def features(spec: FeatureSpec, plan: _Plan, inputs: Inputs) -> np.ndarray:
    return _plus.features(spec, plan, inputs.euler, inputs.quaternion, inputs.weights, inputs.mean_rotation,
                          inputs.heading)  # fmt: skip


def notes(spec: FeatureSpec, skeleton: Skeleton, plan: _Plan, inputs: Inputs) -> tuple[str, ...]:
    """What a rig left empty: no heading (ROOT), no end effectors (PM, CT)."""
    out = []
    if inputs.heading is None:
        out.append(_plus.no_heading_note(spec, skeleton))
    if plan.pose_set and plan.pose is None:
        out.append(_plus.no_pose_note(spec, skeleton))
    return tuple(out)


def _family(name: str, names: tuple[str, ...], forms: str, needs: tuple[str, ...], doc: DocRow) -> FeatureFamily:
    return FeatureFamily(
        name=name,
        source="beyond the paper",
        forms=forms,
        names=names,
        parse=_parser(name),
        plan=plan,
        columns=columns,
        features=features,
        needs=needs,
        docs=(doc,),
        canonical_joints=_plus.canonical_joints,
        humanoid_one_rig=False,
        notes=notes,
        scaling=_plus.scaling,
    )


_NEEDS = ("euler", "quaternion", "mean_rotation", "heading")
PLUS = _family("plus", PLUS_SETS, "'plus-<LOG|LIN>-<cons|est>-<qua|nqua>-<norm|unnorm>'", _NEEDS,
               ("plus", "plus-LOG-cons-nqua-norm", "E (joint-angle energies below the body root), RPOS (their mean "
                "rotations) and ROOT (the root's motion in the heading frame), each block balanced"))  # fmt: skip
POSE = _family("pose", POSE_SETS, "'pose-...' (the plus parts)", _NEEDS,
               ("pose", "pose-LOG-cons-nqua-norm", "plus, and PM (effector positions in the mean pose) and CT "
                "(distances between effectors)"))  # fmt: skip
MOVE = _family("move", MOVE_SETS, "'move-...' (the plus parts)", _NEEDS,
               ("move", "move-LOG-cons-nqua-norm", "pose, and ROM (how the range of motion is shared over the body) "
                "and CAD (each body part's angular frequency)"))  # fmt: skip
