"""Forward kinematics: world positions of every joint of a :class:`~fmdistance.Motion`, frame by frame.

Each joint's local rotation is the product of its rotation channels in composition order
(``"ZYX"``: ``R = Rz @ Ry @ Rx``, see :mod:`fmdistance.motion`); for an ASF bone, whose channels
turn about its own ``axis`` frame ``C``, the local rotation is ``C @ R @ C.T`` (the Acclaim
convention). World rotations and positions compose down the tree::

    W_j = W_parent @ L_j          P_j = P_parent + W_parent @ t_j

where ``t_j`` is the joint's offset (its rest position relative to its parent). Translation
channels give a joint's local position on their axes - they replace the offset there, as BVH
position channels and AMC root channels do - except on ASF bones below the root, where they move
the bone from its rest offset. End sites (BVH ``End Site``, the tip of an ASF leaf bone) become
extra points, so every bone of the figure can be drawn as a segment from a point to its parent.

Everything is NumPy and vectorised over frames (one pass per joint).

>>> from fmdistance.datasets import synthetic
>>> m = synthetic.make_motion("walk", seed=0, seconds=1.0)
>>> poses = forward_kinematics(m)
>>> poses.positions.shape == (m.n_frames, 31 + 7, 3), poses.names[:2], poses.names[-1]  # joints, then end sites
(True, ('root', 'lhipjoint'), 'rthumb.end')
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import FMDistanceError
from .motion import Motion, Skeleton

__all__ = ["Poses", "forward_kinematics", "rotation_matrices", "local_rotations"]

_AXES = "xyz"


# Matrices are kept as (3, 3, n) arrays inside this module: element-wise products over the
# frames are many times faster in NumPy than stacks of small (n, 3, 3) matrix products.


def _eye(n: int) -> np.ndarray:
    out = np.zeros((3, 3, n))
    out[0, 0] = out[1, 1] = out[2, 2] = 1.0
    return out


def _mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a @ b for (3, 3, n) or (3, 3) operands."""
    if a.ndim == 2 and b.ndim == 3:
        return np.tensordot(a, b, axes=(1, 0))
    if b.ndim == 2 and a.ndim == 3:
        return np.einsum("ikn,kj->ijn", a, b)
    out = np.empty_like(a)
    for i in range(3):
        for j in range(3):
            out[i, j] = a[i, 0] * b[0, j] + a[i, 1] * b[1, j] + a[i, 2] * b[2, j]
    return out


def _apply(m: np.ndarray, v: np.ndarray) -> np.ndarray:
    """m @ v for m (3, 3, n) and v (3, n) or (3,): (3, n)."""
    if v.ndim == 1:
        return m[:, 0] * v[0] + m[:, 1] * v[1] + m[:, 2] * v[2]
    return m[:, 0] * v[0] + m[:, 1] * v[1] + m[:, 2] * v[2]


def _rotate_right(m: np.ndarray, axis: int, angle: np.ndarray) -> np.ndarray:
    """m @ R_axis(angle) in place, touching only the two columns the rotation mixes."""
    i, j = (axis + 1) % 3, (axis + 2) % 3
    c, s = np.cos(angle), np.sin(angle)
    ci, cj = m[:, i].copy(), m[:, j]
    m[:, i] = ci * c + cj * s
    m[:, j] = cj * c - ci * s
    return m


def _euler(angles: np.ndarray, order: str, degrees: bool) -> np.ndarray:
    """(3, 3, n) rotations of (n, len(order)) angles in composition order."""
    a = np.radians(angles) if degrees else angles
    out = _eye(a.shape[0])
    for k, axis in enumerate(order.lower()):
        _rotate_right(out, _AXES.index(axis), a[:, k])
    return out


def rotation_matrices(angles: np.ndarray, order: str, *, degrees: bool = True) -> np.ndarray:
    """Rotation matrices of Euler angles in composition order.

    Parameters
    ----------
    angles : array of shape (n, len(order))
        Column ``i`` is the angle about axis ``order[i]``.
    order : str
        Axes in composition order, e.g. ``"ZYX"`` for ``R = Rz @ Ry @ Rx``; 1 to 3 letters.
    degrees : bool
        Angles in degrees (else radians).

    Returns
    -------
    ndarray of shape (n, 3, 3)

    Examples
    --------
    >>> r = rotation_matrices(np.array([[90.0]]), "Z")
    >>> np.round(r[0] @ [1.0, 0.0, 0.0], 6).tolist()
    [0.0, 1.0, 0.0]
    >>> a = np.array([[30.0, 40.0]])
    >>> zx = rotation_matrices(a[:, :1], "Z") @ rotation_matrices(a[:, 1:], "X")
    >>> bool(np.allclose(rotation_matrices(a, "ZX"), zx))
    True
    """
    a = np.asarray(angles, dtype=np.float64)
    if a.ndim != 2 or a.shape[1] != len(order) or any(c not in _AXES for c in order.lower()):
        raise ValueError(f"angles must be (n, {len(order)}) for an order of x, y, z such as 'ZYX', got {a.shape}")
    return np.moveaxis(_euler(a, order, degrees), 2, 0)


def _axis_frame(joint, degrees: bool) -> np.ndarray | None:
    """The ASF ``axis`` frame C of a joint (3 x 3), or None when there is none (BVH) or it is the identity."""
    if joint.axis is None:
        return None
    values, order = joint.axis
    values = np.asarray(values, dtype=np.float64)
    if not np.any(values):
        return None
    # the ASF lists axes in the order they are applied: composition order is the reverse
    by_axis = dict(zip(_AXES, values, strict=True))
    comp = order.upper()[::-1]
    return _euler(np.array([[by_axis[a.lower()] for a in comp]]), comp, degrees)[:, :, 0]


def _local(skeleton: Skeleton, x: np.ndarray, ji: int, degrees: bool) -> np.ndarray | None:
    """(3, 3, n) local rotation of joint ``ji``, or None for a joint without rotations."""
    j = skeleton.joints[ji]
    if not j.rotation_order:
        return None
    by_axis = {skeleton.channels[c].axis: c for c in j.columns if skeleton.channels[c].kind == "rotation"}
    cols = [by_axis[a.lower()] for a in j.rotation_order]
    r = _euler(x[:, cols], j.rotation_order, degrees)
    c = _axis_frame(j, degrees)
    return r if c is None else _mul(_mul(c, r), c.T)


def local_rotations(skeleton: Skeleton, channels: np.ndarray) -> np.ndarray:
    """Local rotation of every joint at every frame.

    Parameters
    ----------
    skeleton : Skeleton
    channels : array of shape (n, K)
        The motion's channel values (``Motion.channels``).

    Returns
    -------
    ndarray of shape (n, J, 3, 3)
        ``L_j`` of the module documentation (the identity for a joint without rotations).
    """
    x = np.asarray(channels, dtype=np.float64)
    degrees = skeleton.angle_unit != "rad"
    out = np.broadcast_to(np.eye(3), (x.shape[0], len(skeleton.joints), 3, 3)).copy()
    for ji in range(len(skeleton.joints)):
        r = _local(skeleton, x, ji, degrees)
        if r is not None:
            out[:, ji] = np.moveaxis(r, 2, 0)
    return out


@dataclass(frozen=True)
class Poses:
    """World positions of a skeleton's points over the frames of a motion.

    Attributes
    ----------
    positions : ndarray of shape (n_frames, n_points, 3)
        Joints first (skeleton order), then end sites.
    names : tuple of str
        One per point; an end site is named ``<joint>.end`` (``.end2`` ... for more than one).
    parents : tuple of int
        The parent point of each point, -1 for a top node: each other point and its parent are a bone.
    n_joints : int
        How many of the points are joints.
    fps : float
    up_axis : str
        The vertical axis (``"y"`` unless said otherwise).
    """

    positions: np.ndarray
    names: tuple[str, ...]
    parents: tuple[int, ...]
    n_joints: int
    fps: float
    up_axis: str = "y"

    @property
    def n_frames(self) -> int:
        return int(self.positions.shape[0])

    @property
    def bones(self) -> np.ndarray:
        """(n_bones, 2) point indices (parent, child) of every bone."""
        pairs = [(p, i) for i, p in enumerate(self.parents) if p >= 0]
        return np.array(pairs, dtype=np.int64).reshape(-1, 2)

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Lowest and highest x, y, z over all points and frames."""
        p = self.positions.reshape(-1, 3)
        return p.min(axis=0), p.max(axis=0)


def _tree_order(skel: Skeleton) -> list[int]:
    """Joint indices with every parent before its children (an ASF may list a child first)."""
    kids: dict[int | None, list[int]] = {}
    for i, j in enumerate(skel.joints):
        kids.setdefault(j.parent, []).append(i)
    order, todo = [], list(kids.get(None, []))
    while todo:
        i = todo.pop(0)
        order.append(i)
        todo.extend(kids.get(i, []))
    if len(order) != len(skel.joints):
        raise FMDistanceError("the skeleton's joints do not form a tree: cannot place them")
    return order


def forward_kinematics(motion: Motion, *, up_axis: str = "y") -> Poses:
    """World positions of every joint and end site at every frame of ``motion``.

    Parameters
    ----------
    motion : Motion
    up_axis : {"y", "z", "x"}
        Recorded on the result for viewers (positions are not rotated).

    Returns
    -------
    Poses

    Examples
    --------
    A two-joint arm turned by 90 degrees about z: the hand moves from x to y.

    >>> from fmdistance.motion import Channel, Joint, Skeleton
    >>> skel = Skeleton(
    ...     joints=(Joint("shoulder", None, (0.0, 0.0, 0.0), (0,), "Z"), Joint("hand", 0, (2.0, 0.0, 0.0))),
    ...     channels=(Channel("shoulder", "rotation", "z"),),
    ... )
    >>> m = Motion(channels=np.array([[0.0], [90.0]]), skeleton=skel, fps=30.0, fps_source="argument")
    >>> np.round(forward_kinematics(m).positions[:, 1], 6).tolist()
    [[2.0, 0.0, 0.0], [0.0, 2.0, 0.0]]
    """
    skel = motion.skeleton
    x = np.asarray(motion.channels, dtype=np.float64)
    if not np.all(np.isfinite(x)):
        raise FMDistanceError(f"{motion!r} has values that are not finite: cannot place its joints")
    n = x.shape[0]
    joints = skel.joints
    degrees = skel.angle_unit != "rad"
    world: list[np.ndarray | None] = [None] * len(joints)  # (3, 3, n); None: the identity
    pos = np.empty((len(joints), 3, n))
    ends: list[tuple[int, tuple[float, float, float]]] = []
    for ji in _tree_order(skel):
        j = joints[ji]
        local = np.asarray(j.offset, dtype=np.float64)
        moved = [c for c in j.columns if skel.channels[c].kind == "translation"]
        if moved:
            local = np.repeat(local[:, None], n, axis=1)
            additive = j.axis is not None and j.parent is not None  # ASF bones below the root
            for c in moved:
                k = _AXES.index(skel.channels[c].axis)
                local[k] = local[k] + x[:, c] if additive else x[:, c]
        r = _local(skel, x, ji, degrees)
        p = j.parent
        if p is None:
            world[ji] = r
            pos[ji] = local if local.ndim == 2 else local[:, None]
        else:
            wp = world[p]
            step = (local if local.ndim == 2 else local[:, None]) if wp is None else _apply(wp, local)
            pos[ji] = pos[p] + step
            world[ji] = r if wp is None else (wp if r is None else _mul(wp, r))
        ends.extend((ji, e) for e in j.end_sites)
    ends.sort(key=lambda e: e[0])
    end_pos = np.empty((len(ends), 3, n))
    names = [j.name for j in joints]
    parents = [-1 if j.parent is None else int(j.parent) for j in joints]
    count: dict[int, int] = {}
    for k, (ji, e) in enumerate(ends):
        off = np.asarray(e, dtype=np.float64)
        end_pos[k] = pos[ji] + (off[:, None] if world[ji] is None else _apply(world[ji], off))
        count[ji] = count.get(ji, 0) + 1
        names.append(f"{joints[ji].name}.end" + (str(count[ji]) if count[ji] > 1 else ""))
        parents.append(ji)
    positions = np.concatenate([pos, end_pos], axis=0).transpose(2, 0, 1)
    return Poses(
        positions=np.ascontiguousarray(positions),
        names=tuple(names),
        parents=tuple(parents),
        n_joints=len(joints),
        fps=float(motion.fps),
        up_axis=up_axis,
    )
