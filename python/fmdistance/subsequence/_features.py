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
from ..library._windows import WindowBlocks
from ..motion import Skeleton

__all__ = ["WindowEnergies", "window_energies", "extent_energies", "energy_features", "check_energy_set"]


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
        cum = _prefix_sums(blocks, what, width, prefix)
        out = cum[g + n] - cum[g]
        out /= velocities
        np.maximum(out, 0.0, out=out)  # float32 blocks: never a negative mean of squares
        return out

    return WindowEnergies(windows("euler", k), windows("quaternion", k), windows("root", 3), take, start)


def _prefix_sums(blocks: Sequence[WindowBlocks], what: str, width: int, prefix: dict | None) -> np.ndarray:
    """Prefix sums (float64) of the blocks of all ``blocks`` one after another, kept in ``prefix``."""
    cum = prefix.get(what) if prefix is not None else None
    if cum is None:
        sizes = [b.n_blocks for b in blocks]
        cum = np.zeros((int(sum(sizes)) + 1, width))
        if sum(sizes):
            cum[1:] = np.concatenate([getattr(b, what) for b in blocks], axis=0)
        np.cumsum(cum, axis=0, out=cum)
        if prefix is not None:
            prefix[what] = cum
    return cum


def extent_energies(
    blocks: Sequence[WindowBlocks],
    take: np.ndarray,
    start: np.ndarray,
    length: np.ndarray,
    *,
    need: Sequence[str] = ("euler", "quaternion", "root"),
    prefix: dict | None = None,
) -> WindowEnergies:
    """Mean energies of windows of any lengths: ``length[i]`` blocks from block ``start[i]`` of ``blocks[take[i]]``.

    The same prefix sums as :func:`window_energies` (shared through ``prefix``); every window must lie
    inside its take.
    """
    take = np.asarray(take, dtype=np.int64)
    start = np.asarray(start, dtype=np.int64)
    length = np.asarray(length, dtype=np.int64)
    sizes = np.array([b.n_blocks for b in blocks], dtype=np.int64)
    if len(take) and (np.any(length < 1) or np.any(start < 0) or np.any(start + length > sizes[take])):
        raise FMDistanceError("a window must lie inside its take and hold at least one block")
    k = blocks[0].euler.shape[1] if len(blocks) else 0
    g = np.concatenate([[0], np.cumsum(sizes)])[:-1][take] + start
    hop = np.array([b.hop_frames for b in blocks], dtype=np.float64)
    velocities = (length * hop[take])[:, None] if len(take) else np.ones((0, 1))

    def windows(what: str, width: int) -> np.ndarray:
        if what not in need:
            return np.zeros((0, width))
        cum = _prefix_sums(blocks, what, width, prefix)
        out = (cum[g + length] - cum[g]) / velocities
        np.maximum(out, 0.0, out=out)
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
