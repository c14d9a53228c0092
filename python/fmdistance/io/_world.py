"""World transforms of a node tree, frame by frame, into a :class:`~fmdistance.Motion`.

FBX and glTF give every node a local transform; after their own evaluation (ufbx for FBX,
the samplers for glTF) the readers hand this module each joint's world rotation and
position per frame and at rest. Rotations are then taken relative to the rest pose, as a
BVH has them: at rest every joint's rotation is the identity and its offset is the rest
bone vector in world axes. So a joint's world rotation is ``G_j = W_j W_j,rest^T`` and its
local one ``L_j = G_parent^T G_j``; its offset is ``G_parent^T (P_j - P_parent)``, kept as a
fixed offset when it does not change over the frames (bones of fixed length) and as
translation channels otherwise. The top joint has translation channels (its world position).

World positions are therefore kept exactly (forward kinematics of the Motion gives back the
file's world joint positions), whatever the file's pre/post rotations, pivots, bone
orientations or scale inheritance.
"""

from __future__ import annotations

import numpy as np

from ..errors import NonFiniteError
from ..motion import Channel, Joint, Motion, Note, Skeleton
from ..rotations import matrix_to_euler

__all__ = ["motion_from_world", "matrix_to_quaternion", "orthonormal", "trailing_held"]

#: An offset that moves less than this (relative to the figure's size) is a fixed bone length.
FIXED_OFFSET_TOL = 1e-6
#: Frames whose every joint is within this (relative) of the last frame's pose are "held".
HELD_TOL = 1e-9


def orthonormal(m: np.ndarray) -> np.ndarray:
    """The nearest rotation matrices (..., 3, 3) to (..., 3, 3) matrices (scale and shear removed)."""
    u, _, vt = np.linalg.svd(m)
    r = u @ vt
    flip = np.linalg.det(r) < 0  # a mirrored node: keep a rotation, the mirror is the scale's
    if np.any(flip):
        u = u.copy()
        u[flip, :, 2] *= -1
        r = np.where(flip[..., None, None], u @ vt, r)
    return r


def matrix_to_quaternion(r: np.ndarray) -> np.ndarray:
    """Unit quaternions (..., 4), ``[w, x, y, z]``, of rotation matrices (..., 3, 3)."""
    r = np.asarray(r, dtype=np.float64)
    t = np.stack(
        [
            1 + r[..., 0, 0] + r[..., 1, 1] + r[..., 2, 2],
            1 + r[..., 0, 0] - r[..., 1, 1] - r[..., 2, 2],
            1 - r[..., 0, 0] + r[..., 1, 1] - r[..., 2, 2],
            1 - r[..., 0, 0] - r[..., 1, 1] + r[..., 2, 2],
        ],
        axis=-1,
    )
    k = np.argmax(t, axis=-1)
    q = np.empty(r.shape[:-2] + (4,))
    s = np.sqrt(np.maximum(np.take_along_axis(t, k[..., None], -1)[..., 0], 1e-300)) * 2  # 4 |q_k|
    r01, r02, r12 = r[..., 0, 1], r[..., 0, 2], r[..., 1, 2]
    r10, r20, r21 = r[..., 1, 0], r[..., 2, 0], r[..., 2, 1]
    q4 = s / 4
    cands = [
        np.stack([q4, (r21 - r12) / s, (r02 - r20) / s, (r10 - r01) / s], -1),
        np.stack([(r21 - r12) / s, q4, (r01 + r10) / s, (r02 + r20) / s], -1),
        np.stack([(r02 - r20) / s, (r01 + r10) / s, q4, (r12 + r21) / s], -1),
        np.stack([(r10 - r01) / s, (r02 + r20) / s, (r12 + r21) / s, q4], -1),
    ]
    for i, c in enumerate(cands):
        q = np.where((k == i)[..., None], c, q)
    q = q * np.where(q[..., :1] < 0, -1.0, 1.0)
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def _continuous(q: np.ndarray) -> np.ndarray:
    """Quaternions (n, J, 4) with signs chosen so consecutive frames lie in one hemisphere."""
    if len(q) < 2:
        return q
    dots = np.einsum("nji,nji->nj", q[1:], q[:-1])
    flips = np.cumprod(np.where(dots < 0, -1.0, 1.0), axis=0)
    out = q.copy()
    out[1:] *= flips[..., None]
    return out


def trailing_held(rot: np.ndarray, pos: np.ndarray, scale: float) -> int:
    """How many frames at the end repeat the pose before them exactly (a baked range longer than
    the motion: exporters bake a scene's frame range and hold the last pose past the take's end)."""
    n = len(pos)
    if n < 3:
        return 0
    dp = np.abs(pos - pos[-1]).reshape(n, -1).max(axis=1) / max(scale, 1e-12)
    dr = np.abs(rot - rot[-1]).reshape(n, -1).max(axis=1)
    moving = np.nonzero((dp > HELD_TOL) | (dr > HELD_TOL))[0]
    last = int(moving[-1]) + 1 if len(moving) else 0  # the first frame of the held run
    return n - 1 - last


def motion_from_world(
    *,
    names: list[str],
    parents: list[int | None],
    rot: np.ndarray,
    pos: np.ndarray,
    rest_rot: np.ndarray,
    rest_pos: np.ndarray,
    fps: float,
    fps_source: str,
    fps_detail: str | None,
    path,
    fmt: str,
    euler_orders: list[str],
    length_unit: str,
    metadata: dict,
    warnings: list,
    skip_frames: int = 0,
    keep_held: bool = False,
) -> Motion:
    """A Motion of joints ``names`` (``parents`` index into them, None at a top joint, parents first)
    from world rotations ``rot`` (n, J, 3, 3), positions ``pos`` (n, J, 3) and the rest pose."""
    n, nj = pos.shape[:2]
    bad = ~(np.isfinite(pos).all(axis=2) & np.isfinite(rot).all(axis=(2, 3)))
    if bad.any():
        f, j = (int(v[0]) for v in np.nonzero(bad))
        raise NonFiniteError(f"joint {names[j]!r} has a non-finite (NaN or inf) transform at frame {f}", path=path)
    scale = float(np.ptp(rest_pos.reshape(-1, 3), axis=0).max()) if nj > 1 else 1.0
    scale = scale if scale > 0 else max(float(np.abs(pos).max()), 1.0)
    held = 0 if keep_held else trailing_held(rot, pos, scale)
    if held >= 1:
        rot, pos, n = rot[: n - held], pos[: n - held], n - held
        warnings.append(
            Note(
                f"the last {held} frames hold the pose of frame {n - 1} (a baked range longer than the motion): "
                "dropped",
                kind="held_tail",
            )
        )
    if skip_frames:
        rot, pos, n = rot[skip_frames:], pos[skip_frames:], max(n - skip_frames, 0)
    g = rot @ np.swapaxes(rest_rot, -1, -2)[None]  # rest-relative world rotations
    local = np.empty_like(g)
    offs = np.empty_like(pos)
    for j, p in enumerate(parents):
        if p is None:
            local[:, j] = g[:, j]
            offs[:, j] = pos[:, j]
        else:
            gp = np.swapaxes(g[:, p], -1, -2)
            local[:, j] = gp @ g[:, j]
            offs[:, j] = np.einsum("nij,nj->ni", gp, pos[:, j] - pos[:, p])
    cols: list[np.ndarray] = []
    channels: list[Channel] = []
    joints: list[Joint] = []
    quats = _continuous(matrix_to_quaternion(local))
    for j, name in enumerate(names):
        p = parents[j]
        mine: list[int] = []
        rest_off = rest_pos[j] - (rest_pos[p] if p is not None else 0.0)
        moving = p is None or (n > 0 and np.abs(offs[:, j] - offs[:1, j]).max() > FIXED_OFFSET_TOL * scale)
        offset = tuple(
            float(v)
            for v in (rest_off if p is None or n == 0 else (offs[:, j].mean(axis=0) if not moving else rest_off))
        )
        if moving:
            for a, axis in enumerate("xyz"):
                mine.append(len(channels))
                channels.append(Channel(name, "translation", axis))
                cols.append(offs[:, j, a])
        order = euler_orders[j]
        eul = matrix_to_euler(local[:, j], order)
        for a, axis in enumerate(order.lower()):
            mine.append(len(channels))
            channels.append(Channel(name, "rotation", axis))  # type: ignore[arg-type]
            cols.append(eul[:, a])
        joints.append(Joint(name, p, offset, tuple(mine), order))  # type: ignore[arg-type]
    data = np.stack(cols, axis=1) if cols else np.zeros((n, 0))
    skel = Skeleton(tuple(joints), tuple(channels), "deg", length_unit, 1.0, 0)
    m = Motion(
        data, skel, fps, fps_source, path=path, format=fmt, warnings=warnings,  # type: ignore[arg-type]
        skipped_frames=skip_frames, up_axis="y", fps_detail=fps_detail, metadata=metadata, quaternions=quats,
    )  # fmt: skip
    return m
