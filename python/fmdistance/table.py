"""ProfileTable: many energy profiles side by side, grouped by skeleton.

This is what the library stores and what feature sets read: per entry the
Euler and quaternion energies and the mean pose (one value per channel of that
entry's skeleton), plus a metadata frame. Entries of one skeleton signature
share a channel layout, so their arrays stack.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
import pandas as pd

from .errors import FMDistanceError
from .motion import Skeleton
from .profile import EnergyProfile, total_energy

__all__ = ["ProfileTable"]


@dataclass
class ProfileTable:
    """N profiles: ``meta`` (one row each) and per-entry arrays.

    Attributes
    ----------
    meta : DataFrame
        One row per entry; at least the columns ``name``, ``label``,
        ``skeleton`` (signature), ``up_axis``, ``fps``, ``n_frames``.
    euler, quaternion, mean_pose : list of ndarray
        Entry i's arrays have one value per channel of ``skeletons[meta.skeleton[i]]``.
    skeletons : dict
        Skeleton signature -> :class:`~fmdistance.Skeleton`.
    """

    meta: pd.DataFrame
    euler: list[np.ndarray]
    quaternion: list[np.ndarray]
    mean_pose: list[np.ndarray]
    skeletons: dict[str, Skeleton]

    def __post_init__(self) -> None:
        n = len(self.meta)
        if not (len(self.euler) == len(self.quaternion) == len(self.mean_pose) == n):
            raise ValueError("meta and the per-entry arrays must have the same length")
        self.meta = self.meta.reset_index(drop=True)

    def __len__(self) -> int:
        return len(self.meta)

    def __getitem__(self, indices) -> ProfileTable:
        """Rows by index (an int, a slice, integers or a boolean mask): a new table, so scikit-learn's
        splitters (``cross_val_score``) can split a table like an array."""
        if isinstance(indices, int | np.integer):
            indices = [int(indices)]
        elif isinstance(indices, slice):
            indices = range(len(self))[indices]
        idx = np.asarray(indices)
        if idx.dtype == bool:
            idx = np.flatnonzero(idx)
        return self.subset(idx)

    @classmethod
    def from_profiles(
        cls, profiles: Iterable[EnergyProfile], *, labels: Iterable | None = None, names: Iterable[str] | None = None
    ) -> ProfileTable:
        """A table from :class:`~fmdistance.EnergyProfile` objects (labels and names optional)."""
        profiles = list(profiles)
        labels = list(labels) if labels is not None else [None] * len(profiles)
        if names is None:
            names = [str(p.path.stem) if p.path is not None else f"motion{i}" for i, p in enumerate(profiles)]
        names = list(names)
        if len(labels) != len(profiles) or len(names) != len(profiles):
            raise FMDistanceError("labels and names must have one entry per profile")
        skeletons: dict[str, Skeleton] = {}
        rows = []
        for p, label, name in zip(profiles, labels, names, strict=True):
            sig = p.skeleton.signature
            skeletons.setdefault(sig, p.skeleton)
            rows.append(
                {
                    "name": name,
                    "path": str(p.path) if p.path is not None else None,
                    "format": p.format,
                    "label": label,
                    "skeleton": sig,
                    "up_axis": p.up_axis,
                    "fps": p.fps,
                    "fps_source": p.fps_source,
                    "n_frames": p.n_frames,
                    "duration": p.duration,
                }
            )
        return cls(
            meta=pd.DataFrame(rows),
            euler=[np.asarray(p.euler, dtype=float) for p in profiles],
            quaternion=[np.asarray(p.quaternion, dtype=float) for p in profiles],
            mean_pose=[np.asarray(p.mean_pose, dtype=float) for p in profiles],
            skeletons=skeletons,
        )

    def groups(self) -> dict[str, np.ndarray]:
        """Skeleton signature -> indices of its entries (in table order)."""
        out: dict[str, np.ndarray] = {}
        for sig, idx in self.meta.groupby("skeleton", sort=False).indices.items():
            out[str(sig)] = np.asarray(idx)
        return out

    def stacked(self, signature: str, indices: np.ndarray | None = None) -> dict[str, np.ndarray]:
        """(n, K) arrays ``euler``, ``quaternion``, ``mean_pose`` of one skeleton's entries."""
        idx = self.groups()[signature] if indices is None else indices
        return {
            "euler": np.vstack([self.euler[i] for i in idx]) if len(idx) else np.zeros((0, 0)),
            "quaternion": np.vstack([self.quaternion[i] for i in idx]) if len(idx) else np.zeros((0, 0)),
            "mean_pose": np.vstack([self.mean_pose[i] for i in idx]) if len(idx) else np.zeros((0, 0)),
        }

    def subset(self, indices) -> ProfileTable:
        idx = list(np.asarray(indices, dtype=int))
        meta = self.meta.iloc[idx].reset_index(drop=True)
        sigs = set(meta["skeleton"])
        return ProfileTable(
            meta=meta,
            euler=[self.euler[i] for i in idx],
            quaternion=[self.quaternion[i] for i in idx],
            mean_pose=[self.mean_pose[i] for i in idx],
            skeletons={s: k for s, k in self.skeletons.items() if s in sigs},
        )

    def total_energy(self, variant: str = "euler") -> np.ndarray:
        """``E_total`` of every entry, shape (n,) (:func:`~fmdistance.profile.total_energy`: rotation
        channels only, (deg/s)^2)."""
        arrays = {"euler": self.euler, "quaternion": self.quaternion}
        if variant not in arrays:
            raise FMDistanceError(f"variant must be 'euler' or 'quaternion', got {variant!r}")
        out = np.zeros(len(self))
        for sig, idx in self.groups().items():
            out[idx] = total_energy(np.vstack([arrays[variant][i] for i in idx]), self.skeletons[sig])
        return out

    @property
    def labels(self) -> np.ndarray:
        return self.meta["label"].to_numpy()
