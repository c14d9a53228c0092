"""Helpers of feature values (columns taken, ratios) and the group tables."""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np

from ..profile import EnergyProfile
from ..table import ProfileTable
from ._spec import FeatureSetError


def _take(a: np.ndarray, cols) -> np.ndarray:
    out = np.zeros((a.shape[0], len(cols)))
    for k, c in enumerate(cols):
        if c is not None:
            out[:, k] = a[:, c]
    return out


def _ratio(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return a / np.maximum(b, 1.0)


def as_table(data: ProfileTable | Iterable[EnergyProfile]) -> ProfileTable:
    """A :class:`~fmdistance.table.ProfileTable` from a table or an iterable of energy profiles."""
    if isinstance(data, ProfileTable):
        return data
    if isinstance(data, EnergyProfile):
        data = [data]
    try:
        profiles = list(data)
    except TypeError:
        raise FeatureSetError(
            f"expected a ProfileTable or a list of EnergyProfile, got {type(data).__name__}"
        ) from None
    bad = [type(p).__name__ for p in profiles if not isinstance(p, EnergyProfile)]
    if bad:
        raise FeatureSetError(f"expected a ProfileTable or a list of EnergyProfile; got items of type {bad[0]}")
    return ProfileTable.from_profiles(profiles)


def group_message(table: ProfileTable) -> str:
    """One line per skeleton signature: how many entries, an example name, the channel count."""
    lines = []
    for sig, idx in table.groups().items():
        skel = table.skeletons.get(sig)
        k = len(skel.channels) if skel is not None else "?"
        example = table.meta["name"].iloc[int(idx[0])]
        count = f"{len(idx)} entr{'y' if len(idx) == 1 else 'ies'}"
        lines.append(f"  skeleton {sig}: {count}, {k} channels, e.g. {example!r}")
    return "\n".join(lines)
