"""The paper's feature sets (Figure 3, Tables 1-4): ``<size>-<LOG|LIN>-<cons|est>-<qua|nqua>-<norm|unnorm>``
with size 3, 4, 29, 31, 59, 61 or 62 (112 names), and ``62-POS-<norm|unnorm>`` (2 more).

Body-part sets (3, 4) sum joint-rotation energies by the body map, per-joint sets (29, 31) sum each
joint's channels, per-channel sets (59, 61, 62) keep every rotation channel; 31, 61 and 62 add the
root's translation energies; 62-POS is the mean of the 62 channels over time
(:mod:`fmdistance.features._compute` says what each holds).
"""

from __future__ import annotations

import re

import numpy as np

from ..motion import Skeleton
from ._bodymap import CMU_JOINTS, _cached
from ._family import FeatureFamily, Inputs
from ._groups import _ratio, _take
from ._layout import (
    _AXES,
    _HOW_TO_MAP,
    HORIZONTAL,
    VERTICAL,
    Layout,
    Unmapped,
    _Plan,
    _rotating_canonical,
    _unplaced_note,
    rotation_columns,
)
from ._spec import FeatureSetError, FeatureSpec
from ._weights import BODY_MASS

__all__ = ["FAMILY", "FEATURE_SETS", "SIZES"]

#: The feature-set sizes (the CMU counts) in the paper's table order.
SIZES: tuple[int, ...] = (3, 4, 29, 31, 59, 61, 62)


def _table_order() -> tuple[str, ...]:
    names = []
    for size in SIZES:
        for norm in ("norm", "unnorm"):
            for qua in ("nqua", "qua"):
                for transform, weights in (("LOG", "cons"), ("LOG", "est"), ("LIN", "cons"), ("LIN", "est")):
                    names.append(f"{size}-{transform}-{weights}-{qua}-{norm}")
    return (*names, "62-POS-norm", "62-POS-unnorm")


#: All 114 feature-set names, in the order of the paper's Tables 1-4.
FEATURE_SETS: tuple[str, ...] = _table_order()

_PATTERN = re.compile(
    r"^(?P<size>\d+)-(?:(?P<transform>LOG|LIN)-(?P<weights>cons|est)-(?P<qua>qua|nqua)|(?P<pos>POS))-(?P<norm>norm|unnorm)$"
)


def _kind(size: int) -> str:
    if size in (3, 4):
        return "body_part"
    if size in (29, 31):
        return "per_joint"
    return "per_channel"


def parse(name: str) -> FeatureSpec | None:
    m = _PATTERN.match(name)
    if m is None:
        return None
    size = int(m["size"])
    if m["pos"]:
        if size != 62:
            raise FeatureSetError("POS exists only as 62-POS")
        return FeatureSpec(m.group(0), 62, "POS", None, None, m["norm"] == "norm", "paper", "per_channel", False)
    if size not in SIZES:
        raise FeatureSetError(f"size {size} is not one of {list(SIZES)}")
    kind = _kind(size)
    return FeatureSpec(m.group(0), size, m["transform"], m["weights"], m["qua"] == "qua", m["norm"] == "norm",  # type: ignore[arg-type]
                       "paper", kind, kind != "per_channel")  # fmt: skip


def plan(skeleton: Skeleton, spec: FeatureSpec, overrides: tuple, unmapped: Unmapped, layout: Layout) -> _Plan:
    chans = skeleton.channels
    rot_cols = rotation_columns(skeleton)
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


def columns(spec: FeatureSpec, plan: _Plan) -> list[str]:
    if spec.kind == "body_part":
        if spec.log:
            cols = ["e_all", "r_u/l", "r_l/t", "r_r/l"]
        else:
            cols = ["E_total", "E_upper/E_lower", "E_limbs/E_trunk", "E_right/E_left"]
        return cols[: spec.size]
    if spec.kind == "per_joint":
        cols = list(plan.joint_names)
        return cols + [HORIZONTAL, VERTICAL] if spec.size == 31 else cols
    cols = list(plan.rot_names)
    if spec.size == 61:
        return cols + [HORIZONTAL, VERTICAL]
    if spec.size == 62:
        return cols + list(plan.trans_names)
    return cols


def features(spec: FeatureSpec, plan: _Plan, inputs: Inputs) -> np.ndarray:
    """Features of n entries of one skeleton: (n, K) arrays and (n, R) or (R,) weights in, (n, F) out.

    ``inputs.root``: (n, 3) energies of the body root's world position (the profile's ``root_energy``);
    without it, the top node's translation channels."""
    euler, quaternion, mean_pose, up, weights, root = (
        inputs.euler, inputs.quaternion, inputs.mean_pose, inputs.up, inputs.weights, inputs.root,
    )  # fmt: skip
    n = euler.shape[0]
    if spec.transform == "POS":
        return np.hstack([mean_pose[:, plan.rot_cols], _take(mean_pose, plan.trans_cols)])
    angles = (quaternion if spec.quaternion else euler)[:, plan.rot_cols] * weights
    root_e = root if root is not None and root.shape == (n, 3) else _take(euler, plan.trans_cols)
    trans = root_e * (BODY_MASS if spec.weights == "est" else 1.0)
    up_index = np.array([_AXES.index(u) for u in up], dtype=int) if n else np.zeros(0, dtype=int)
    vertical = trans[np.arange(n), up_index] if n else np.zeros(0)
    horizontal = trans.sum(axis=1) - vertical
    if spec.kind == "body_part":
        m = plan.group_masks
        assert m is not None
        e = {k: angles[:, mask].sum(axis=1) for k, mask in m.items()}
        if spec.log:
            cols = [
                np.log1p(e["total"]),
                np.log1p(e["upper"]) - np.log1p(e["lower"]),
                np.log1p(e["limbs"]) - np.log1p(e["trunk"]),
                np.log1p(e["right"]) - np.log1p(e["left"]),
            ]
        else:
            cols = [
                e["total"],
                _ratio(e["upper"], e["lower"]),
                _ratio(e["limbs"], e["trunk"]),
                _ratio(e["right"], e["left"]),
            ]
        return np.column_stack(cols[: spec.size]) if n else np.zeros((0, spec.size))
    if spec.kind == "per_joint":
        assert plan.joint_matrix is not None
        x = angles @ plan.joint_matrix
        if spec.size == 31:
            x = np.hstack([x, horizontal[:, None], vertical[:, None]])
    elif spec.size == 59:
        x = angles
    elif spec.size == 61:
        x = np.hstack([angles, horizontal[:, None], vertical[:, None]])
    else:
        x = np.hstack([angles, trans])
    return np.log1p(x) if spec.log else x


FAMILY = FeatureFamily(
    name="paper",
    source="paper",
    forms="'<3|4|29|31|59|61|62>-<LOG|LIN>-<cons|est>-<qua|nqua>-<norm|unnorm>' (e.g. '61-LOG-cons-nqua-norm'), "
    "'62-POS-<norm|unnorm>'",
    names=FEATURE_SETS,
    parse=parse,
    plan=plan,
    columns=columns,
    features=features,
    needs=("euler", "quaternion", "mean_pose", "root"),
    canonical_joints=_rotating_canonical,
    docs=(
        ("3", "3-LOG-cons-nqua-norm", "the mean total energy and the ratios upper/lower body and limbs/trunk "
         "(equation 6; LOG takes the log of each)"),
        ("4", "4-LOG-cons-nqua-norm", "3 plus the ratio right/left body"),
        ("29", "29-LOG-cons-nqua-norm", "the mean energy of each joint (its channels summed)"),
        ("31", "31-LOG-cons-nqua-norm", "29 plus the root's horizontal and vertical energy"),
        ("59", "59-LOG-cons-nqua-norm", "the mean energy of each joint angle, root orientation included, "
         "no root position"),
        ("61", "61-LOG-cons-nqua-norm", "59 plus the root's horizontal and vertical energy (equation 4)"),
        ("62", "62-LOG-cons-nqua-norm", "59 plus the root's energy along x, y and z"),
        ("62-POS", "62-POS-norm", "the mean of each channel over time (the mean pose)"),
    ),
)  # fmt: skip
