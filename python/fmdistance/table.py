"""ProfileTable: many energy profiles side by side, grouped by skeleton.

This is what the library stores and what feature sets read: per entry the
Euler and quaternion energies and the mean pose (one value per channel of that
entry's skeleton), plus a metadata frame. Entries of one skeleton signature
share a channel layout, so their arrays stack.
"""

from __future__ import annotations

import hashlib
from collections.abc import Iterable
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from .errors import FMDistanceError
from .motion import Skeleton
from .profile import EnergyProfile, total_energy

__all__ = ["ProfileTable", "UNLABELLED", "has_label"]

#: How an entry without a label is shown (tables, figures, reports, the command line).
UNLABELLED = "(unlabelled)"


def has_label(labels) -> np.ndarray:
    """Boolean mask of the entries that have a label (not missing, not empty).

    >>> has_label(["walk", None, "", float("nan"), "run"]).tolist()
    [True, False, False, False, True]
    """
    s = pd.Series(list(labels) if not isinstance(labels, pd.Series) else labels, dtype=object)
    return (s.notna() & (s.astype(str) != "")).to_numpy(dtype=bool)


#: Meta columns with the energy of the body root's world position along x, y, z.
ROOT_COLUMNS = ("root_energy_x", "root_energy_y", "root_energy_z")


def heading_column(p: EnergyProfile) -> np.ndarray | None:
    """The 20 raw heading numbers of a profile (:meth:`~fmdistance.profile.HeadingStats.as_array`), or None
    where the rig has no sides."""
    h = getattr(p, "heading", None)
    return None if h is None else np.asarray(h.as_array(), dtype=float)


def root_columns(p: EnergyProfile) -> dict[str, float | None]:
    """The body root's world-position energies of a profile as meta columns (None where not known)."""
    e = getattr(p, "root_energy", None)
    if e is None:
        return dict.fromkeys(ROOT_COLUMNS)
    return {c: float(v) for c, v in zip(ROOT_COLUMNS, e, strict=True)}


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
        Skeleton signature -> :class:`~fmdistance.Skeleton` (one per channel layout).
    bodies : dict
        ``meta.skeleton_key`` -> the entry's own :class:`~fmdistance.Skeleton`, bone lengths included
        (entries of one signature can be different bodies, e.g. CMU subjects); ``est`` weights use
        it. Entries whose key is missing use their signature's skeleton.
    """

    meta: pd.DataFrame
    euler: list[np.ndarray]
    quaternion: list[np.ndarray]
    mean_pose: list[np.ndarray]
    skeletons: dict[str, Skeleton]
    bodies: dict[str, Skeleton] = field(default_factory=dict)

    def __post_init__(self) -> None:
        n = len(self.meta)
        if not (len(self.euler) == len(self.quaternion) == len(self.mean_pose) == n):
            raise ValueError("meta and the per-entry arrays must have the same length")
        self.meta = self.meta.reset_index(drop=True)

    def __len__(self) -> int:
        return len(self.meta)

    @property
    def shape(self) -> tuple[int]:
        """``(n_entries,)``: a table is a 1-D collection of profiles. With it, scikit-learn indexes a table
        as it indexes an array (``table[indices]``), so ``cross_val_score``, ``GridSearchCV`` and
        ``train_test_split`` split tables."""
        return (len(self),)

    def __repr__(self) -> str:
        """One line: entries, labels, skeletons, frame rate (never the arrays)."""
        n = len(self)
        if n == 0:
            return "ProfileTable(0 entries)"
        mask = has_label(self.meta["label"]) if "label" in self.meta else np.zeros(n, dtype=bool)
        n_lab = int(mask.sum())
        classes = self.meta["label"][mask].astype(str).nunique() if n_lab else 0
        labels = f"{n_lab} labelled in {classes} class{'es' if classes != 1 else ''}" if n_lab else "no labels"
        if 0 < n_lab < n:
            labels += f" ({n - n_lab} unlabelled)"
        sigs = self.meta["skeleton"].astype(str).value_counts()
        if len(sigs) == 1:
            skel = f"skeleton {sigs.index[0]}"
        else:
            skel = f"{len(sigs)} skeletons (" + ", ".join(f"{s}: {c}" for s, c in sigs.head(3).items())
            skel += ", ...)" if len(sigs) > 3 else ")"
        fps = sorted(self.meta["fps"].dropna().unique()) if "fps" in self.meta else []
        rate = "" if not fps else (f", {fps[0]:g} fps" if len(fps) == 1 else f", {fps[0]:g}-{fps[-1]:g} fps")
        return f"ProfileTable({n} entries, {labels}, {skel}{rate})"

    def __getitem__(self, indices) -> ProfileTable:
        """Rows by index (an int, a slice, integers or a boolean mask): a new table, so scikit-learn's
        splitters (``cross_val_score``) can split a table like an array."""
        if isinstance(indices, tuple):  # scikit-learn's array indexing asks for table[rows, ...]
            if len(indices) == 2 and indices[1] is Ellipsis:
                indices = indices[0]
            else:
                raise IndexError("a ProfileTable has one axis: index it by rows only")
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
        cls,
        profiles: Iterable[EnergyProfile],
        *,
        labels: Iterable | None = None,
        names: Iterable[str] | None = None,
        columns: dict[str, Iterable] | None = None,
    ) -> ProfileTable:
        """A table from :class:`~fmdistance.EnergyProfile` objects (labels and names optional; ``columns``:
        more meta columns, e.g. ``{"style": [...], "subject": [...]}``, one value per profile)."""
        profiles = list(profiles)
        labels = list(labels) if labels is not None else [None] * len(profiles)
        if names is None:
            names = [str(p.path.stem) if p.path is not None else f"motion{i}" for i, p in enumerate(profiles)]
        names = list(names)
        if len(labels) != len(profiles) or len(names) != len(profiles):
            raise FMDistanceError("labels and names must have one entry per profile")
        skeletons: dict[str, Skeleton] = {}
        bodies: dict[str, Skeleton] = {}
        rows = []
        for p, label, name in zip(profiles, labels, names, strict=True):
            sig = p.skeleton.signature
            skeletons.setdefault(sig, p.skeleton)
            key = body_key(p.skeleton)
            bodies.setdefault(key, p.skeleton)
            rows.append(
                {
                    "name": name,
                    "path": str(p.path) if p.path is not None else None,
                    "format": p.format,
                    "label": label,
                    "skeleton": sig,
                    "skeleton_key": key,
                    "up_axis": p.up_axis,
                    "fps": p.fps,
                    "fps_source": p.fps_source,
                    "n_frames": p.n_frames,
                    "duration": p.duration,
                    **root_columns(p),
                    "mean_rotation": np.asarray(p.mean_rotation, dtype=float).ravel()
                    if getattr(p, "mean_rotation", None) is not None
                    else None,
                    "heading": heading_column(p),
                    "time_base": getattr(p, "time_base", None),
                    "body_height": getattr(p, "body_height", None),
                }
            )
        meta = pd.DataFrame(rows)
        for col, values in (columns or {}).items():
            values = list(values)
            if len(values) != len(profiles):
                raise FMDistanceError(f"column {col!r} has {len(values)} values for {len(profiles)} profiles")
            if col in meta.columns:
                raise FMDistanceError(f"column {col!r} is a built-in meta column; name it otherwise")
            meta[col] = values
        return cls(
            meta=meta,
            euler=[np.asarray(p.euler, dtype=float) for p in profiles],
            quaternion=[np.asarray(p.quaternion, dtype=float) for p in profiles],
            mean_pose=[np.asarray(p.mean_pose, dtype=float) for p in profiles],
            skeletons=skeletons,
            bodies=bodies,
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
        key = (signature, np.asarray(idx, dtype=np.int64).tobytes())
        memo = self.__dict__.setdefault("_stacked_memo", {})
        if key in memo:  # feature sets of one table share it (a sweep asks for it once per set)
            return dict(memo[key])
        out = self._stack(idx)
        for a in out.values():
            a.setflags(write=False)  # shared between calls: read-only
        memo.clear()  # one entry: enough for a sweep, and no table's arrays kept twice over
        memo[key] = out
        return dict(out)

    def _stack(self, idx) -> dict[str, np.ndarray]:
        out = {
            "euler": np.vstack([self.euler[i] for i in idx]) if len(idx) else np.zeros((0, 0)),
            "quaternion": np.vstack([self.quaternion[i] for i in idx]) if len(idx) else np.zeros((0, 0)),
            "mean_pose": np.vstack([self.mean_pose[i] for i in idx]) if len(idx) else np.zeros((0, 0)),
        }
        if "mean_rotation" in self.meta and len(idx):
            col = self.meta["mean_rotation"].to_numpy()  # one pass through pandas, not one per entry
            rots = [col[int(i)] for i in idx]
            if all(r is not None and not (isinstance(r, float) and np.isnan(r)) for r in rots):
                sizes = {len(r) for r in rots}
                if len(sizes) == 1:
                    out["mean_rotation"] = np.vstack([np.asarray(r, dtype=float) for r in rots])
        if "heading" in self.meta and len(idx):
            col = self.meta["heading"].to_numpy()
            hs = [col[int(i)] for i in idx]
            have = [h is not None and not (isinstance(h, float) and np.isnan(h)) for h in hs]
            if any(have):  # rows without one (a library indexed before they were kept) are NaN
                out["heading"] = np.vstack(
                    [np.asarray(h, dtype=float) if ok else np.full(20, np.nan) for h, ok in zip(hs, have, strict=True)]
                )
        # the body root's world position (fmdistance.rig.root_chain), where every entry has it
        if all(c in self.meta for c in ROOT_COLUMNS) and len(idx):
            at = np.asarray(idx, dtype=int)
            root = np.column_stack([self.meta[c].to_numpy(dtype=float)[at] for c in ROOT_COLUMNS])
            if np.all(np.isfinite(root)):
                out["root"] = root
        return out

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
            bodies=self._bodies_of(meta),
        )

    def _bodies_of(self, meta: pd.DataFrame) -> dict[str, Skeleton]:
        if "skeleton_key" not in meta or not self.bodies:
            return {}
        keys = set(meta["skeleton_key"].dropna().astype(str))
        return {k: b for k, b in self.bodies.items() if k in keys}

    def body(self, i: int) -> Skeleton:
        """Entry ``i``'s own skeleton (bone lengths included), else its signature's."""
        return self.bodies_of([i])[0]

    def bodies_of(self, indices) -> list[Skeleton]:
        """:meth:`body` of several entries."""
        idx = np.asarray(indices, dtype=int)
        sigs = self.meta["skeleton"].to_numpy()[idx]
        keys = self.meta["skeleton_key"].to_numpy()[idx] if "skeleton_key" in self.meta else [None] * len(idx)
        out = []
        for sig, key in zip(sigs, keys, strict=True):
            body = self.bodies.get(str(key)) if key is not None and not pd.isna(key) else None
            out.append(body if body is not None else self.skeletons[str(sig)])
        return out

    def concat(self, other: ProfileTable) -> ProfileTable:
        """The entries of this table followed by those of ``other``."""
        return ProfileTable(
            meta=pd.concat([self.meta, other.meta], ignore_index=True),
            euler=self.euler + other.euler,
            quaternion=self.quaternion + other.quaternion,
            mean_pose=self.mean_pose + other.mean_pose,
            skeletons={**self.skeletons, **{s: k for s, k in other.skeletons.items() if s not in self.skeletons}},
            bodies={**self.bodies, **other.bodies},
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
        """The label of every entry (``None`` or NaN where there is none; see :meth:`labelled`)."""
        return self.meta["label"].to_numpy()

    @property
    def n_labelled(self) -> int:
        """Entries with a label."""
        return int(has_label(self.meta["label"]).sum()) if "label" in self.meta else 0

    def labelled(self) -> ProfileTable:
        """The entries that have a label, in table order: what a classifier can be fitted on.

        >>> import fmdistance
        >>> from fmdistance.datasets import synthetic
        >>> ps = [fmdistance.profile(synthetic.make_motion(k, seed=i)) for i, k in enumerate(["walk", "run", "wave"])]
        >>> t = ProfileTable.from_profiles(ps, labels=["walk", None, "wave"])
        >>> t.labelled().labels.tolist(), t.n_labelled
        (['walk', 'wave'], 2)
        """
        if "label" not in self.meta:
            return self.subset([])
        return self.subset(np.flatnonzero(has_label(self.meta["label"])))

def body_key(skeleton: Skeleton) -> str:
    """A short hash of a skeleton's layout and bone lengths: equal for the same body on the same rig."""
    h = hashlib.sha1(skeleton.signature.encode())
    for j in skeleton.joints:
        h.update(repr((j.offset, j.end_sites)).encode())
    h.update(repr(skeleton.length_scale).encode())
    return "b" + h.hexdigest()[:15]
