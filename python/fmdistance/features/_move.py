"""The ``move`` feature sets (beyond the paper): ``move-<LOG|LIN>-<cons|est>-<qua|nqua>-<norm|unnorm>``.

The five pose blocks (:mod:`fmdistance.features._pose`: E, RPOS, ROOT, PM, CT) and two blocks of *how
far* and *how fast* each part of the body moves, all from what the library already stores (each
joint's mean rotation matrix and its angular energies): no frame is read again.

The *angular spread* of a joint is read off its mean rotation matrix ``M = mean_t R_t``: with
``Q`` the rotation nearest ``M`` (the polar factor) and ``phi_t`` the angle of ``Q^T R_t``, the
singular values of ``M`` sum to ``trace(Q^T M) = 1 + 2 mean_t cos(phi_t)``, so

    ``s^2 = 3 - (sigma_1 + sigma_2 + sigma_3) = 2 mean_t (1 - cos phi_t)``,

the joint's mean squared angle from its mean orientation (``mean_t phi_t^2`` for small angles; 0 for a
joint that does not move), here in degrees squared.

``ROM``
    One column per joint of RPOS (the non-root joints with rotation channels; across rigs, the
    canonical joints): ``f(s^2_j) - mean_k f(s^2_k)``, ``f = log(x + 1)`` for ``LOG`` and the identity
    for ``LIN``, ``s^2`` in degrees squared. The take's mean over the joints is taken out: the block is
    how the range of motion is shared over the body (the legs, the right arm), not its amount, which
    the style moves (a tired take moves everything less).
``CAD``
    5 columns, one per body part (trunk, left arm, right arm, left leg, right leg, from the body map):
    the part's characteristic angular frequency ``w = sqrt(sum_j e_j / sum_j s^2_j)`` in rad/s, with
    ``e_j`` the joint's angular energy (the sum of its channels' mean squared angular velocities,
    (deg/s)^2, of the set's Euler or quaternion variant, without ``est`` weights) and ``s^2_j`` its
    angular spread, over the part's joints. For a joint swinging as ``A sin(2 pi f t)``, ``w = 2 pi f``:
    the cadence of the limbs, whatever their amplitude. ``LOG`` takes ``log(w + 1)``. A part that does
    not move (``sum s^2 < 1e-9``), or has no joint in the body map, is 0.

Both blocks are balanced like the other plus blocks (:func:`fmdistance.features._plus.scaling`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["PARTS", "CAD_NAMES", "MovePlan", "move_plan", "part_of", "angular_spread", "move_blocks"]

#: The body parts of CAD, in column order.
PARTS: tuple[str, ...] = ("trunk", "larm", "rarm", "lleg", "rleg")
CAD_NAMES: tuple[str, ...] = PARTS
_DEG = np.pi / 180.0
_STILL = 1e-9  # deg^2: a part whose joints' spreads sum to less does not move


@dataclass(frozen=True)
class MovePlan:
    """Which body part each column of E and each joint of RPOS belongs to (:func:`move_plan`).

    Attributes
    ----------
    e_parts : ndarray of shape (E, 5)
        1 where column ``i`` of the E block (a channel, or a canonical joint across rigs) is in part ``k``.
    r_parts : ndarray of shape (J, 5)
        1 where joint ``j`` of RPOS is in part ``k``.
    """

    e_parts: np.ndarray
    r_parts: np.ndarray


def part_of(upper_lower: str, limb_trunk: str, side: str) -> str | None:
    """The CAD part of a body-map class, or None (a limb without a side).

    >>> part_of("upper", "limb", "left"), part_of("lower", "trunk", "centre"), part_of("lower", "limb", "centre")
    ('larm', 'trunk', None)
    """
    if limb_trunk == "trunk":
        return "trunk"
    if side not in ("left", "right"):
        return None
    return f"{side[0]}{'arm' if upper_lower == 'upper' else 'leg'}"


def move_plan(e_part: list[str | None], r_part: list[str | None]) -> MovePlan:
    """A :class:`MovePlan` from the part of each E column and of each RPOS joint (None: in no part)."""

    def onehot(parts: list[str | None]) -> np.ndarray:
        return np.array([[p == q for q in PARTS] for p in parts], dtype=float).reshape(len(parts), len(PARTS))

    return MovePlan(onehot(e_part), onehot(r_part))


def angular_spread(mean_rotation: np.ndarray) -> np.ndarray:
    """``s^2`` in degrees squared (module documentation) of (..., 3, 3) mean rotation matrices.

    >>> a = np.radians(30.0)  # a joint that spends half the take at +30 degrees about x, half at -30
    >>> r = lambda t: np.array([[1, 0, 0], [0, np.cos(t), -np.sin(t)], [0, np.sin(t), np.cos(t)]])
    >>> bool(np.isclose(angular_spread((r(a) + r(-a)) / 2), 2 * (1 - np.cos(a)) / np.radians(1) ** 2))  # 2 (1 - cos a)
    True
    """
    sv = np.linalg.svd(np.asarray(mean_rotation, dtype=float), compute_uv=False).sum(axis=-1)
    return np.maximum(3.0 - sv, 0.0) / _DEG**2


def move_blocks(
    plan: MovePlan, energies: np.ndarray, mean_rotation: np.ndarray, log: bool
) -> tuple[np.ndarray, np.ndarray]:
    """``(ROM, CAD)``: (n, J) and (n, 5) (module documentation).

    ``energies``: (n, E) the E block's energies, (deg/s)^2, before weights and logs; ``mean_rotation``:
    (n, J, 3, 3) the RPOS joints' mean rotation matrices."""
    s2 = angular_spread(mean_rotation)  # (n, J) deg^2
    f = np.log1p(s2) if log else s2
    rom = f - f.mean(axis=1, keepdims=True) if f.shape[1] else f
    e = np.asarray(energies, dtype=float) @ plan.e_parts  # (n, 5) (deg/s)^2
    s = s2 @ plan.r_parts  # (n, 5) deg^2
    moving = s > _STILL
    w = np.where(moving, np.sqrt(np.maximum(e, 0.0) / np.where(moving, s, 1.0)), 0.0)  # rad/s (deg cancels)
    return rom, (np.log1p(w) if log else w)
