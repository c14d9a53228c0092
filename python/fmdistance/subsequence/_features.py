"""Window energies and features from stored blocks: prefix sums, differences, the take features.

A window of ``n`` blocks starting at block ``j`` has the mean energies
``(C[j + n] - C[j]) / (n * hop_frames)`` with ``C`` the prefix sums of the blocks (float64), exactly
the profile of those frames; the paper's feature sets are then computed from them as from whole
takes (:func:`fmdistance.features._compute.features_of`): per-joint weights, the body root's
horizontal and vertical energy, ``log(x + 1)``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..errors import FMDistanceError
from ..features._compute import Layout, features_of
from ..features._names import FeatureSpec
from ..motion import Skeleton
from ._windows import WindowBlocks

__all__ = ["WindowEnergies", "window_energies", "energy_features", "check_energy_set"]


@dataclass
class WindowEnergies:
    """Mean energies of every window of ``n_blocks`` blocks of some takes (one skeleton signature).

    Attributes
    ----------
    euler, quaternion : ndarray of shape (n, K), float64
    root : ndarray of shape (n, 3)
    take : ndarray of int, shape (n,)
        Which of the takes given each window is of.
    start : ndarray of int, shape (n,)
        The window's first block in its take.
    """

    euler: np.ndarray
    quaternion: np.ndarray
    root: np.ndarray
    take: np.ndarray
    start: np.ndarray


def window_energies(
    blocks: Sequence[WindowBlocks],
    n_blocks: int,
    *,
    need: Sequence[str] = ("euler", "quaternion", "root"),
    prefix: dict | None = None,
) -> WindowEnergies:
    """Every window of ``n_blocks`` consecutive blocks of each take (hop: one block), vectorised.

    Takes shorter than ``n_blocks`` blocks give none. All takes must have the same channel count.
    Only the arrays in ``need`` are computed (the others are empty); ``prefix`` (a dict) keeps the
    prefix sums between calls on the same ``blocks``, so another length costs a gather only.
    """
    n = int(n_blocks)
    if n < 1:
        raise FMDistanceError(f"a window needs at least one block, got {n_blocks}")
    sizes = np.array([b.n_blocks for b in blocks], dtype=np.int64)
    k = blocks[0].euler.shape[1] if len(blocks) else 0
    counts = np.maximum(sizes - n + 1, 0)
    total = int(counts.sum())
    take = np.repeat(np.arange(len(blocks)), counts)
    first = np.concatenate([[0], np.cumsum(sizes)])[:-1]  # global first block of each take
    start = np.arange(total) - np.repeat(np.concatenate([[0], np.cumsum(counts)])[:-1], counts)
    g = first[take] + start  # global block of each window's start
    hop = np.array([b.hop_frames for b in blocks], dtype=np.float64)
    velocities = (n * hop)[take][:, None]

    def windows(what: str, width: int) -> np.ndarray:
        if not total or what not in need:
            return np.zeros((0 if what not in need else total, width))
        cum = prefix.get(what) if prefix is not None else None
        if cum is None:
            cum = np.zeros((int(sizes.sum()) + 1, width))
            cum[1:] = np.concatenate([getattr(b, what) for b in blocks], axis=0)
            np.cumsum(cum, axis=0, out=cum)
            if prefix is not None:
                prefix[what] = cum
        out = cum[g + n] - cum[g]
        out /= velocities
        np.maximum(out, 0.0, out=out)  # float32 blocks: never a negative mean of squares
        return out

    return WindowEnergies(windows("euler", k), windows("quaternion", k), windows("root", 3), take, start)


def check_energy_set(spec: FeatureSpec) -> None:
    """Windows have energies only: the mean-pose sets (POS, ROT-POS) cannot be made from them."""
    if spec.transform in ("POS", "RPOS") or spec.kind == "marker":
        raise FMDistanceError(
            f"{spec.name} is not made of energies, and window profiles store energies only: use an energy set "
            "such as 61-LOG-cons-nqua-norm, 31-LOG-cons-qua-norm or 4-LOG-est-nqua-unnorm"
        )


def energy_features(
    skeleton: Skeleton,
    spec: FeatureSpec,
    overrides: tuple,
    unmapped: str,
    euler: np.ndarray,
    quaternion: np.ndarray,
    root: np.ndarray,
    up: Sequence[str],
    layout: Layout,
    bodies: Sequence[Skeleton] | None = None,
) -> np.ndarray:
    """The (unnormalised) features of energies of one skeleton (windows or whole takes), shape (n, d)."""
    arrays = {"euler": euler, "quaternion": quaternion, "mean_pose": np.zeros_like(euler), "root": root}
    x, _cols, _plan = features_of(skeleton, spec, overrides, unmapped, arrays, up, layout, bodies)  # type: ignore[arg-type]
    return x
