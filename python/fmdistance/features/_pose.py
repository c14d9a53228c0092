"""The ``pose`` feature sets (beyond the paper): ``pose-<LOG|LIN>-<cons|est>-<qua|nqua>-<norm|unnorm>``.

The three ``plus`` blocks (:mod:`fmdistance.features._plus`: E, RPOS, ROOT) and two blocks of where the
hands, feet and head are, in the spirit of relational features (Mueller et al., HDM05), all from what
the library already stores (each joint's mean rotation matrix): no frame is read again.

The *mean-pose skeleton* of a take is the rig's rest offsets turned by each non-root joint's mean
rotation, made a rotation again (the nearest one: the polar factor ``U V^T`` of ``M = U S V^T``);
an ASF bone's rotation is taken in its ``axis`` frame ``C`` (``C R C^T``), as the kinematics do. The
body root and the joints above it are not turned, so positions are in the **body root's own frame**
(the same axes on every take of a rig, whatever the heading in the world), relative to the body
root, and divided by the rig's **body height**: the largest rest distance from the head to either
foot (so a tall and a short subject standing alike give the same numbers).

``PM``
    15 numbers: the mean-pose position of the head, left hand, right hand, left foot and right foot
    (x, y, z in the body root's frame), in body heights: hands above the head, crouched, feet apart.
``CT``
    8 distances in body heights between end effectors of the mean pose: feet, hands, each hand to
    the head, each hand to its foot, the head to each foot (contact and reach).

End effectors are found through the rig layer's joint map (:func:`fmdistance.rig.map_rig`): the joint
that plays ``head`` (else ``upperneck``, ``lowerneck``), ``lhand`` (else ``lwrist``, ``lradius``),
``lfoot`` (else ``ltoes``, ``ltibia``) and the same on the right. A rig where one cannot be found
leaves both blocks all zeros (they do not count), with a note.

Each block is balanced like the plus blocks (:func:`fmdistance.features._plus.scaling`): ``norm``
z-normalises every column and divides the block by the square root of its varying columns;
``unnorm`` divides the centred block by the square root of its total variance.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from ..kinematics import _axis_frame, _tree_order
from ..motion import Skeleton
from ..rig import map_rig, root_chain

__all__ = ["EFFECTORS", "CONTACTS", "PM_NAMES", "CT_NAMES", "PosePlan", "pose_plan", "mean_pose_positions",
           "pose_blocks", "nearest_rotation"]  # fmt: skip

#: The end effectors of PM, in column order, and the joints that stand in for each.
EFFECTORS: dict[str, tuple[str, ...]] = {
    "head": ("head", "upperneck", "lowerneck"),
    "lhand": ("lhand", "lwrist", "lradius"),
    "rhand": ("rhand", "rwrist", "rradius"),
    "lfoot": ("lfoot", "ltoes", "ltibia"),
    "rfoot": ("rfoot", "rtoes", "rtibia"),
}
#: The pairs of end effectors whose distance CT holds.
CONTACTS: tuple[tuple[str, str], ...] = (
    ("lfoot", "rfoot"), ("lhand", "rhand"), ("lhand", "head"), ("rhand", "head"),
    ("lhand", "lfoot"), ("rhand", "rfoot"), ("head", "lfoot"), ("head", "rfoot"),
)  # fmt: skip
PM_NAMES: tuple[str, ...] = tuple(f"{e}.{a}" for e in EFFECTORS for a in "xyz")
CT_NAMES: tuple[str, ...] = tuple(f"{a}-{b}" for a, b in CONTACTS)


@dataclass(frozen=True)
class PosePlan:
    """How to build one rig's mean-pose skeleton (:func:`pose_plan`).

    Attributes
    ----------
    order : ndarray of int
        Joint indices, parents first.
    parent : ndarray of int
        Each joint's parent (-1 for a top node).
    offsets : ndarray of shape (J, 3)
    frames : ndarray of shape (J, 3, 3)
        Each joint's ASF ``axis`` frame ``C`` (the identity where there is none).
    slot : ndarray of int
        Each joint's row in the profile's ``mean_rotation`` (-1: not turned: no rotation channels, or
        the body root and the joints above it).
    effectors : ndarray of int
        The joints standing for :data:`EFFECTORS`, in order.
    height : float
        The body height: the largest rest distance from the head to a foot (rig units).
    n_rotating : int
        Rows of ``mean_rotation`` (joints with rotation channels).
    root : int
        The body root (:func:`fmdistance.rig.root_chain`): positions are relative to it.
    """

    order: np.ndarray
    parent: np.ndarray
    offsets: np.ndarray
    frames: np.ndarray
    slot: np.ndarray
    effectors: np.ndarray
    height: float
    n_rotating: int
    root: int


def nearest_rotation(m: np.ndarray) -> np.ndarray:
    """The rotation nearest each (..., 3, 3) matrix (Frobenius norm): the polar factor ``U V^T``.

    >>> r = nearest_rotation(np.diag([2.0, 0.5, 1.0]))
    >>> r.round(6).tolist()
    [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
    """
    u, _, vt = np.linalg.svd(np.asarray(m, dtype=float))
    r = u @ vt
    flip = np.linalg.det(r) < 0  # a reflection: turn the smallest singular direction round
    if np.any(flip):
        u = u.copy()
        u[..., :, 2] = np.where(flip[..., None], -u[..., :, 2], u[..., :, 2])
        r = u @ vt
    return r


@lru_cache(maxsize=256)
def pose_plan(skeleton: Skeleton) -> PosePlan | None:
    """The :class:`PosePlan` of a rig, or None where an end effector cannot be found (module documentation)."""

    joints = skeleton.joints
    names = [j.name for j in joints]
    canon = map_rig(skeleton).canonical_map()
    eff = []
    for stand_ins in EFFECTORS.values():
        found = next((canon[c][0] for c in stand_ins if c in canon), None)
        if found is None:
            return None
        eff.append(names.index(found))
    rc = root_chain(skeleton)
    chain = set(rc.names)
    rotating = [k for k, j in enumerate(joints) if j.rotation_order]
    slot = np.full(len(joints), -1, dtype=int)
    for row, k in enumerate(rotating):
        if joints[k].name not in chain:
            slot[k] = row
    degrees = skeleton.angle_unit != "rad"
    frames = np.array([(_axis_frame(j, degrees) if j.axis is not None else None) for j in joints], dtype=object)
    frames = np.stack([np.eye(3) if f is None else np.asarray(f, dtype=float) for f in frames])
    order = np.array(_tree_order(skeleton), dtype=int)
    parent = np.array([-1 if j.parent is None else int(j.parent) for j in joints], dtype=int)
    offsets = np.array([j.offset for j in joints], dtype=float)
    rest = np.zeros((len(joints), 3))
    for k in order:
        if parent[k] >= 0:
            rest[k] = rest[parent[k]] + offsets[k]
    head = rest[eff[0]]
    height = max(float(np.linalg.norm(head - rest[eff[3]])), float(np.linalg.norm(head - rest[eff[4]])))
    if not height > 0:
        return None
    return PosePlan(
        order,
        parent,
        offsets,
        frames,
        slot,
        np.array(eff, dtype=int),
        height,
        len(rotating),
        names.index(rc.names[-1]) if rc.names else int(skeleton.root),
    )


def mean_pose_positions(plan: PosePlan, mean_rotation: np.ndarray) -> np.ndarray:
    """(n, J, 3) joint positions of the mean-pose skeletons of ``n`` takes, relative to the body root, in its
    frame, in body heights; ``mean_rotation``: (n, n_rotating * 9) rows, as stored."""
    mr = np.asarray(mean_rotation, dtype=float)
    n = mr.shape[0]
    rot = nearest_rotation(mr.reshape(n, plan.n_rotating, 3, 3))
    J = len(plan.parent)
    world = np.zeros((n, J, 3, 3))
    pos = np.zeros((n, J, 3))
    eye = np.broadcast_to(np.eye(3), (n, 3, 3))
    for k in plan.order:
        s = plan.slot[k]
        local = plan.frames[k] @ rot[:, s] @ plan.frames[k].T if s >= 0 else eye
        p = plan.parent[k]
        if p < 0:
            world[:, k] = local
            continue
        world[:, k] = world[:, p] @ local
        pos[:, k] = pos[:, p] + world[:, p] @ plan.offsets[k]
    return (pos - pos[:, plan.root : plan.root + 1]) / plan.height


def pose_blocks(plan: PosePlan | None, mean_rotation: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(PM, CT)``: (n, 15) and (n, 8) (module documentation); zeros where ``plan`` is None."""
    n = np.asarray(mean_rotation).shape[0]
    if plan is None:
        return np.zeros((n, len(PM_NAMES))), np.zeros((n, len(CT_NAMES)))
    pos = mean_pose_positions(plan, mean_rotation)[:, plan.effectors]  # (n, 5, 3)
    at = {e: k for k, e in enumerate(EFFECTORS)}
    ct = np.column_stack([np.linalg.norm(pos[:, at[a]] - pos[:, at[b]], axis=1) for a, b in CONTACTS])
    return pos.reshape(n, -1), ct
