"""The geometry glitch finding stands on: joint rotations as quaternions, their steps, and body reach."""

from __future__ import annotations

import math

import numpy as np

from .motion import Skeleton, per_skeleton

# ---------------------------------------------------------------- quaternions, as lists of (w, x, y, z) arrays


@per_skeleton
def _plan(skeleton: Skeleton, joints: tuple[int, ...]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per factor ``k`` of the rotation orders and joint: the channel column, whether the joint has a
    k-th factor, and a one-hot axis mask, as (depth, J), (depth, J) and (depth, 3, J) arrays."""
    depth = max((len(skeleton.joints[j].rotation_order) for j in joints), default=0)
    cols = np.zeros((depth, len(joints)), dtype=np.intp)
    used = np.zeros((depth, len(joints)), dtype=bool)
    axes = np.zeros((depth, 3, len(joints)))
    for i, j in enumerate(joints):
        jt = skeleton.joints[j]
        by_axis = {skeleton.channels[c].axis: c for c in jt.columns if skeleton.channels[c].kind == "rotation"}
        for k, a in enumerate(jt.rotation_order.lower()):
            cols[k, i], used[k, i], axes[k, "xyz".index(a), i] = by_axis[a], True, 1.0
    return cols, used, axes


def to_radians(skeleton: Skeleton) -> float:
    """The factor that turns the skeleton's angles into radians."""
    return 1.0 if skeleton.angle_unit == "rad" else math.pi / 180.0


def _joint_quaternions(channels: np.ndarray, skeleton: Skeleton, joints: list[int]) -> list[np.ndarray]:
    """Each joint's rotation per frame as (w, x, y, z) arrays of shape (N, J), composed in its rotation
    order (``"ZYX"``: Rz Ry Rx)."""
    to_rad = to_radians(skeleton)
    cols, used, axes = _plan(skeleton, tuple(joints))
    q: list[np.ndarray] = []
    for k in range(len(cols)):  # the k-th factor of every joint at once (identity where it has none)
        half = np.where(used[k], channels[:, cols[k]], 0.0) * (to_rad / 2)
        c, s = np.cos(half), np.sin(half)
        h = [c, s * axes[k, 0], s * axes[k, 1], s * axes[k, 2]]
        q = h if k == 0 else _qmul(q, h)
    if not q:
        n = (len(channels), len(joints))
        q = [np.ones(n), np.zeros(n), np.zeros(n), np.zeros(n)]
    return q


def _qmul(a: list[np.ndarray], b: list[np.ndarray]) -> list[np.ndarray]:
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return [
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    ]


def _step_vectors(q: list[np.ndarray]) -> list[np.ndarray]:
    """Chord vectors ``2 sin(angle / 2) axis`` of the rotations ``q_t* q_(t+1)``: three (N - 1, J) arrays.

    The length of a chord is how far a point at unit distance from the joint moves (about the angle
    in radians for small ones, 2 for a half turn).
    """
    aw, ax, ay, az = (c[:-1] for c in q)
    bw, bx, by, bz = (c[1:] for c in q)
    dw = aw * bw + ax * bx + ay * by + az * bz  # conj(a) (x) b
    sign = np.where(dw < 0, -2.0, 2.0)  # the short way round
    return [
        (aw * bx - ax * bw - ay * bz + az * by) * sign,
        (aw * by + ax * bz - ay * bw - az * bx) * sign,
        (aw * bz - ax * by + ay * bx - az * bw) * sign,
    ]


# ---------------------------------------------------------------- geometry


def body_reach(skeleton: Skeleton) -> np.ndarray:
    """Per joint, the distance from it to the farthest joint or end site below it in the rest pose.

    The rest pose puts every joint at the sum of the offsets above it (all rotations zero). The
    root's reach is the body size that glitch displacements are measured in.

    >>> from fmdistance.datasets import synthetic
    >>> s = synthetic.skeleton().skeleton
    >>> r = body_reach(s)
    >>> bool(r[s.root] >= r.max()), bool(r[s.joint_index("lfemur")] > r[s.joint_index("lfoot")] > 0)
    (True, True)
    """
    n = len(skeleton.joints)
    pos = np.zeros((n, 3))
    order = _topological(skeleton)
    for i in order:
        j = skeleton.joints[i]
        if j.parent is not None:
            pos[i] = pos[j.parent] + np.asarray(j.offset, dtype=float)
    # the points of each joint's subtree, pushed up the tree from the leaves
    points: list[list[np.ndarray]] = [[pos[i]] + [pos[i] + np.asarray(e, float) for e in j.end_sites]
                                      for i, j in enumerate(skeleton.joints)]  # fmt: skip
    for i in reversed(order):
        p = skeleton.joints[i].parent
        if p is not None:
            points[p].extend(points[i])
    return np.array([float(np.linalg.norm(np.asarray(points[i]) - pos[i], axis=1).max()) for i in range(n)])


@per_skeleton
def _cached_reach(skeleton: Skeleton) -> np.ndarray:
    return body_reach(skeleton)


def _topological(skeleton: Skeleton) -> list[int]:
    """Joint indices, every parent before its children."""
    children: dict[int | None, list[int]] = {}
    for i, j in enumerate(skeleton.joints):
        children.setdefault(j.parent, []).append(i)
    out, stack = [], list(reversed(children.get(None, [])))
    while stack:
        i = stack.pop()
        out.append(i)
        stack.extend(reversed(children.get(i, [])))
    return out
