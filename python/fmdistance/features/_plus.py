"""The ``plus`` feature sets (beyond the paper): ``plus-<LOG|LIN>-<cons|est>-<qua|nqua>-<norm|unnorm>``.

Three blocks, all from the single pass that profiles a file (nothing re-read, no frames kept):

``E``
    The paper's per-channel energies of the joint-angle channels of every non-root joint (the 59
    set without the body root's orientation), times ``m_j`` for ``est``, ``log(x + 1)`` for ``LOG``.
    "Root" is the chain from the top node down to the body's root (:func:`fmdistance.rig.root_chain`:
    a static top node above ``Hips`` is part of it).
``RPOS``
    The mean over frames of each non-root joint's rotation matrix (9 numbers per joint,
    :attr:`~fmdistance.EnergyProfile.mean_rotation`): a mean pose without wrap-around.
``ROOT``
    20 signed numbers in the body's heading frame (:class:`~fmdistance.profile.HeadingStats`): the
    mean root velocity (3, signed: forward, left, up), the mean squared velocity (3), the mean yaw
    rate (signed: turning left is positive) and its mean square, the mean of the body's up and
    lateral axes in the heading frame (3 + 3) and their standard deviations (3 + 3). ``LOG`` takes
    ``log(x + 1)`` of the mean squares and standard deviations; ``LIN`` keeps them. A rig whose
    sides cannot be found has no heading: its ROOT block is all zeros (so it does not count), with
    a note.

Each block is balanced on the library it is fitted on, so no block wins by its unit or its size:

``norm``
    every column z-normalised (population std; a constant column has scale 1) and each block
    divided by the square root of its dimension, counting the columns that vary on the library
    (a knee's rotation matrix has constant entries: they neither count nor dilute the block);
``unnorm``
    each block centred and divided by the square root of its total variance (the sum of its
    columns' variances): the columns keep their own relative scales inside a block, as in the
    paper's ``unnorm`` sets, while the three blocks still weigh the same.

Either way each block's total variance over the library is 1 (0 for a constant block).
"""

from __future__ import annotations

import numpy as np

from ..motion import Skeleton
from ..rig import canonical_class, root_chain
from ._bodymap import _cached
from ._move import CAD_NAMES, move_blocks, move_plan, part_of
from ._pose import CT_NAMES, PM_NAMES, pose_blocks, pose_plan
from ._spec import FeatureSetError, FeatureSpec
from ._spread import constant_below, normalisation

__all__ = ["BLOCKS", "ROOT_NAMES", "plan", "columns", "features", "scaling", "blocks_of"]

#: The block names, in column order (PM and CT: the pose and move sets only, :mod:`fmdistance.features._pose`;
#: ROM and CAD: the move sets only, :mod:`fmdistance.features._move`).
BLOCKS: tuple[str, ...] = ("E", "RPOS", "ROOT", "PM", "CT", "ROM", "CAD")
_XYZ = "xyz"
#: The ROOT block's columns.
ROOT_NAMES: tuple[str, ...] = (
    *(f"velocity_{a}" for a in _XYZ),
    *(f"velocity_sq_{a}" for a in _XYZ),
    "yaw_rate",
    "yaw_rate_sq",
    *(f"up_{a}" for a in _XYZ),
    *(f"lateral_{a}" for a in _XYZ),
    *(f"up_sd_{a}" for a in _XYZ),
    *(f"lateral_sd_{a}" for a in _XYZ),
)


def _pose_fields(skeleton: Skeleton, spec: FeatureSpec | None, move=None) -> dict:
    """A pose or move set's plan fields: its mean-pose skeleton (:func:`fmdistance.features._pose.pose_plan`);
    a move set: and ``move()``, its :class:`~fmdistance.features._move.MovePlan`."""
    pose_set = spec is not None and spec.family in ("pose", "move")
    fields = {"pose": pose_plan(skeleton) if pose_set else None, "pose_set": pose_set}
    if spec is not None and spec.family == "move":
        fields["move"] = move()
    return fields


def _placed_part(bm, joint: str) -> str | None:
    p = bm.placements.get(joint)
    return None if p is None else part_of(p.upper_lower, p.limb_trunk, p.side)


def _canonical_part(canonical: str) -> str | None:
    try:
        return part_of(*canonical_class(canonical))
    except KeyError:
        return None


def plan(skeleton: Skeleton, rot_cols: np.ndarray, plan_type, spec: FeatureSpec | None = None, overrides=()):
    """The plan of a plus set on one rig: the non-root rotation channels and joints (a pose set: and its
    mean-pose skeleton, :func:`fmdistance.features._pose.pose_plan`; a move set: the body part of each
    joint, from the body map with ``overrides``)."""

    chain = set(root_chain(skeleton).names)
    chans = skeleton.channels
    cols = np.array([c for c in rot_cols if chans[c].joint not in chain], dtype=int)
    rotating = [j.name for j in skeleton.joints if j.rotation_order]
    keep = [k for k, name in enumerate(rotating) if name not in chain]

    def move():
        bm = _cached(skeleton, tuple(overrides))
        rows = [_placed_part(bm, chans[i].joint) for i in cols]
        return move_plan(rows, [_placed_part(bm, rotating[k]) for k in keep])

    return plan_type(
        cols,
        tuple(chans[i].name for i in cols),
        tuple(chans[i].joint for i in cols),
        (None, None, None),
        ("", "", ""),
        (),
        None,
        None,
        (),
        rpos_index=np.array(keep, dtype=int),
        rpos_names=tuple(rotating[k] for k in keep),
        **_pose_fields(skeleton, spec, move),
    )


def canonical_joints(skeleton: Skeleton, bm) -> set[str]:
    """The canonical joints below the body root that joints of this rig with rotation channels play."""
    chain = set(root_chain(skeleton).names)
    rotating = [j.name for j in skeleton.joints if j.rotation_order and j.name not in chain]
    return {p.canonical for j in rotating if (p := bm.placements.get(j)) is not None and p.canonical}


def canonical_plan(skeleton: Skeleton, rot_cols: np.ndarray, plan_type, bm, canonical, notes=(),
                   spec: FeatureSpec | None = None):
    """The plan of a plus set across humanoid rigs: the canonical joints below the body root that every
    rig has (``canonical``, CMU order), through the body map. E holds one energy per canonical joint
    (the sum of the rotation channels of the rig's joints that play it: twist bones add to their
    limb); RPOS the mean rotation of the first joint (nearest the root) that plays it."""

    chain = set(root_chain(skeleton).names)
    chans = skeleton.channels
    rotating = [j.name for j in skeleton.joints if j.rotation_order]
    wanted = [c for c in canonical if c != "root"]
    players: dict[str, list[str]] = {c: [] for c in wanted}
    for j in rotating:
        p = bm.placements.get(j)
        if j not in chain and p is not None and p.canonical in players:
            players[p.canonical].append(j)
    lacking = [c for c in wanted if not players[c]]
    if lacking:
        raise FeatureSetError(
            f"the plus set was fitted on canonical joints that rig {skeleton.signature} does not have "
            f"({', '.join(lacking)}): fit on a library holding this rig too, to compare on the joints all have"
        )
    of = {j: c for c, js in players.items() for j in js}
    cols = np.array([c for c in rot_cols if chans[c].joint in of], dtype=int)
    index = {c: k for k, c in enumerate(wanted)}
    parts = [_canonical_part(c) for c in wanted]  # a move set's body parts (E and RPOS: the same joints)
    matrix = np.zeros((len(cols), len(wanted)))
    for r, c in enumerate(cols):
        matrix[r, index[of[chans[c].joint]]] = 1.0
    return plan_type(
        cols,
        tuple(chans[i].name for i in cols),
        tuple(chans[i].joint for i in cols),
        (None, None, None),
        ("", "", ""),
        tuple(wanted),
        matrix,
        None,
        tuple(notes),
        rpos_index=np.array([rotating.index(players[c][0]) for c in wanted], dtype=int),
        rpos_names=tuple(wanted),
        **_pose_fields(skeleton, spec, lambda: move_plan(parts, parts)),
    )


def columns(p) -> list[str]:
    """``E/<channel>`` (``E/<canonical joint>`` across rigs), ``RPOS/<joint>.R<row><col>``, ``ROOT/<name>``
    (a pose set: and ``PM/<name>``, ``CT/<name>``; a move set: and ``ROM/<joint>``, ``CAD/<part>``)."""

    e = [f"E/{c}" for c in (p.joint_names if p.joint_matrix is not None else p.rot_names)]
    r = [f"RPOS/{j}.R{a}{b}" for j in p.rpos_names for a in range(3) for b in range(3)]
    out = e + r + [f"ROOT/{n}" for n in ROOT_NAMES]
    if p.pose_set:
        out += [f"PM/{n}" for n in PM_NAMES] + [f"CT/{n}" for n in CT_NAMES]
    if p.move is not None:
        out += [f"ROM/{j}" for j in p.rpos_names] + [f"CAD/{n}" for n in CAD_NAMES]
    return out


def root_block(heading: np.ndarray, log: bool) -> np.ndarray:
    """The ROOT block from (n, 20) raw heading numbers (:meth:`HeadingStats.as_array`)."""
    h = np.asarray(heading, dtype=float)
    vel, vel_sq, yaw, yaw_sq = h[:, 0:3], h[:, 3:6], h[:, 6:7], h[:, 7:8]
    up, lat, up_sq, lat_sq = h[:, 8:11], h[:, 11:14], h[:, 14:17], h[:, 17:20]
    up_sd = np.sqrt(np.maximum(up_sq - up * up, 0.0))
    lat_sd = np.sqrt(np.maximum(lat_sq - lat * lat, 0.0))
    f = np.log1p if log else (lambda a: a)
    return np.hstack([vel, f(vel_sq), yaw, f(yaw_sq), up, lat, f(up_sd), f(lat_sd)])


def features(
    spec: FeatureSpec,
    p,
    euler: np.ndarray,
    quaternion: np.ndarray,
    weights: np.ndarray,
    mean_rotation: np.ndarray | None,
    heading: np.ndarray | None,
) -> np.ndarray:
    """The three blocks side by side, unnormalised (:func:`scaling` balances them)."""
    n = euler.shape[0]
    raw = (quaternion if spec.quaternion else euler)[:, p.rot_cols]
    e = raw * weights
    if p.joint_matrix is not None:  # across rigs: one energy per canonical joint
        e = e @ p.joint_matrix
        raw = raw @ p.joint_matrix
    if spec.log:
        e = np.log1p(e)
    if mean_rotation is None:
        raise FeatureSetError(
            f"{spec.name} needs each entry's mean rotation matrices (EnergyProfile.mean_rotation): profile the takes "
            "again, or index the library again (libraries written before fmdistance kept them lack them)"
        )
    rot = np.asarray(mean_rotation, dtype=float).reshape(n, -1, 9)[:, p.rpos_index].reshape(n, -1)
    if heading is None:
        root = np.zeros((n, len(ROOT_NAMES)))
    else:
        heading = np.asarray(heading, dtype=float)
        missing = ~np.all(np.isfinite(heading), axis=1)
        if missing.any():
            raise FeatureSetError(
                f"{spec.name}: {int(missing.sum())} of {n} entries of one rig have no heading numbers (a library "
                "indexed before fmdistance kept them): index the library again with rebuild=True"
            )
        root = root_block(heading, spec.log)
    if p.pose_set:
        pm, ct = pose_blocks(p.pose, mean_rotation)
        if p.move is not None:
            rom, cad = move_blocks(p.move, raw, rot.reshape(n, -1, 3, 3), spec.log)
            return np.hstack([e, rot, root, pm, ct, rom, cad])
        return np.hstack([e, rot, root, pm, ct])
    return np.hstack([e, rot, root])


def no_heading_note(spec: FeatureSpec, skeleton: Skeleton) -> str:
    return (
        f"{spec.name}: rig {skeleton.signature} has no left and right sides that the heading can be read from, "
        "so its ROOT block (the root's motion in the heading frame) is left empty"
    )


def no_pose_note(spec: FeatureSpec, skeleton: Skeleton) -> str:
    return (
        f"{spec.name}: rig {skeleton.signature} has no head, hands or feet that the joint map can find, so its PM "
        "and CT blocks (where they are in the mean pose) are left empty"
    )


def blocks_of(cols) -> dict[str, np.ndarray]:
    """Block name -> its column indices, from ``E/``, ``RPOS/``, ``ROOT/``, ``PM/``, ``CT/`` column names."""
    names = np.array([str(c).split("/", 1)[0] for c in cols])
    return {b: np.flatnonzero(names == b) for b in BLOCKS if (names == b).any()}


def scaling(x: np.ndarray, cols, normalized: bool) -> tuple[np.ndarray, np.ndarray]:
    """``(mean, scale)`` of a plus set fitted on rows ``x``: features are ``(x - mean) / scale``
    (module documentation: ``norm`` and ``unnorm``).

    Examples
    --------
    >>> x = np.array([[0.0, 0.0, 10.0], [2.0, 4.0, 10.0]])
    >>> mean, scale = scaling(x, ["E/a", "E/b", "ROOT/c"], True)
    >>> round(float((((x - mean) / scale) ** 2).mean(axis=0)[:2].sum()), 9)  # the E block: total variance 1
    1.0
    >>> scaling(x, ["E/a", "E/b", "ROOT/c"], False)[1].round(4).tolist()  # E: sqrt(1 + 4); ROOT: constant
    [2.2361, 2.2361, 1.0]
    """
    x = np.asarray(x, dtype=float)
    mean, col_scale = normalisation(x)
    scale = np.ones(x.shape[1])
    for idx in blocks_of(cols).values():
        if normalized:
            tiny = constant_below(mean[idx])  # normalisation()'s rule
            dim = int((x[:, idx].std(axis=0) > tiny).sum())  # the columns that vary on the library
            scale[idx] = col_scale[idx] * np.sqrt(max(dim, 1))
        else:
            part = x[:, idx]
            tiny = constant_below(mean[idx])  # normalisation()'s rule
            std = part.std(axis=0)
            total = float(np.sum(np.where(std > tiny, std, 0.0) ** 2))
            scale[idx] = np.sqrt(total) if total > 0 else 1.0
    return mean, scale
