"""Rotation conversions, vectorised over any leading shape (no per-frame Python).

Quaternions are ``[w, x, y, z]`` (Hamilton product, as in the Rust core). Euler angles
follow the motion model's convention: an order such as ``"ZYX"`` is the composition
order, ``R = Rz(a) @ Ry(b) @ Rx(c)`` (BVH channel order), and the angles come back in
that order.

>>> import numpy as np
>>> q = axis_angle_to_quaternion(np.array([0.0, 0.0, np.pi / 2]))
>>> np.round(q, 6).tolist()
[0.707107, 0.0, 0.0, 0.707107]
>>> (np.round(quaternion_to_euler(q, "ZYX"), 6) + 0.0).tolist()
[90.0, 0.0, 0.0]
"""

from __future__ import annotations

import numpy as np

__all__ = ["axis_angle_to_quaternion", "quaternion_to_matrix", "matrix_to_euler", "quaternion_to_euler"]

_AXIS = {"x": 0, "y": 1, "z": 2}


def axis_angle_to_quaternion(rotvec: np.ndarray) -> np.ndarray:
    """Unit quaternions (..., 4) of rotation vectors (..., 3): axis times angle in radians."""
    v = np.asarray(rotvec, dtype=np.float64)
    angle = np.sqrt(np.einsum("...i,...i->...", v, v))
    half = 0.5 * angle
    # sin(angle / 2) / angle, with its series near 0 (no division by a tiny angle)
    small = angle < 1e-4
    safe = np.where(small, 1.0, angle)
    k = np.where(small, 0.5 - angle * angle / 48.0, np.sin(half) / safe)
    out = np.empty(v.shape[:-1] + (4,))
    out[..., 0] = np.cos(half)
    out[..., 1:] = v * k[..., None]
    return out


def quaternion_to_matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) of quaternions (..., 4), normalised first."""
    q = np.asarray(q, dtype=np.float64)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    w, x, y, z = np.moveaxis(q, -1, 0)
    out = np.empty(q.shape[:-1] + (3, 3))
    out[..., 0, 0] = 1 - 2 * (y * y + z * z)
    out[..., 0, 1] = 2 * (x * y - w * z)
    out[..., 0, 2] = 2 * (x * z + w * y)
    out[..., 1, 0] = 2 * (x * y + w * z)
    out[..., 1, 1] = 1 - 2 * (x * x + z * z)
    out[..., 1, 2] = 2 * (y * z - w * x)
    out[..., 2, 0] = 2 * (x * z - w * y)
    out[..., 2, 1] = 2 * (y * z + w * x)
    out[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return out


def matrix_to_euler(r: np.ndarray, order: str) -> np.ndarray:
    """Euler angles in degrees (..., 3) of rotation matrices (..., 3, 3), for a Tait-Bryan
    composition order (``"ZYX"``: ``R = Rz(a) Ry(b) Rx(c)``, angles ``[a, b, c]``).

    The middle angle is in [-90, 90] (the principal solution); at gimbal lock (middle
    angle +-90 degrees) the last angle is 0 and the first carries the rest.
    """
    order = order.lower()
    if len(order) != 3 or set(order) != set("xyz"):
        raise ValueError(f"a Tait-Bryan order names x, y and z once each, got {order!r}")
    i, j, k = (_AXIS[a] for a in order)
    # +1 for a cyclic order (xyz, yzx, zxy), -1 otherwise
    sign = 1.0 if (j - i) % 3 == 1 else -1.0
    r = np.asarray(r, dtype=np.float64)
    cb = np.hypot(r[..., k, k], r[..., j, k])
    b = np.arctan2(sign * r[..., i, k], cb)  # more accurate than arcsin near +-90
    locked = cb < 1e-12
    a = np.where(locked, np.arctan2(sign * r[..., k, j], r[..., j, j]), np.arctan2(-sign * r[..., j, k], r[..., k, k]))
    c = np.where(locked, 0.0, np.arctan2(-sign * r[..., i, j], r[..., i, i]))
    return np.degrees(np.stack([a, b, c], axis=-1))


def quaternion_to_euler(q: np.ndarray, order: str) -> np.ndarray:
    """Euler angles in degrees (..., 3) of quaternions (..., 4), see :func:`matrix_to_euler`."""
    return matrix_to_euler(quaternion_to_matrix(q), order)
