"""Feature values from the energies of a layout: sums, ratios and the group tables."""

from __future__ import annotations

from collections.abc import Iterable, Sequence

import numpy as np

from ..profile import EnergyProfile
from ..table import ProfileTable
from . import _plus
from ._layout import _AXES, _Plan
from ._names import FeatureSetError, FeatureSpec
from ._weights import BODY_MASS


def _take(a: np.ndarray, cols) -> np.ndarray:
    out = np.zeros((a.shape[0], len(cols)))
    for k, c in enumerate(cols):
        if c is not None:
            out[:, k] = a[:, c]
    return out


def _ratio(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return a / np.maximum(b, 1.0)


def _group_features(
    spec: FeatureSpec,
    plan: _Plan,
    euler: np.ndarray,
    quaternion: np.ndarray,
    mean_pose: np.ndarray,
    up: Sequence[str],
    weights: np.ndarray,
    root: np.ndarray | None = None,
    mean_rotation: np.ndarray | None = None,
    heading: np.ndarray | None = None,
) -> np.ndarray:
    """Features of n entries of one skeleton: (n, K) arrays and (n, R) or (R,) weights in, (n, F) out.

    ``root``: (n, 3) energies of the body root's world position (the profile's ``root_energy``); without
    it, the top node's translation channels."""
    n = euler.shape[0]
    if spec.kind == "marker":
        assert plan.point_cols is not None
        pc = plan.point_cols
        e = np.where(pc >= 0, euler[:, np.maximum(pc, 0)], 0.0)  # (n, P, 3)
        up_index = np.array([_AXES.index(u) for u in up], dtype=int)
        vertical = np.take_along_axis(e, up_index[:, None, None].repeat(e.shape[1], axis=1), axis=2)[..., 0]
        horizontal = e.sum(axis=2) - vertical
        x = np.stack([horizontal, vertical], axis=2).reshape(n, -1)
        return np.log1p(x) if spec.log else x
    if spec.kind == "plus":
        return _plus.features(spec, plan, euler, quaternion, weights, mean_rotation, heading)
    if spec.transform == "RPOS":
        if mean_rotation is None:
            raise FeatureSetError(
                f"{spec.name} needs each entry's mean rotation matrices (EnergyProfile.mean_rotation): profile the "
                "takes again, or index the library again (libraries written before fmdistance kept them lack them)"
            )
        return mean_rotation
    if spec.transform == "POS":
        return np.hstack([mean_pose[:, plan.rot_cols], _take(mean_pose, plan.trans_cols)])
    angles = (quaternion if spec.quaternion else euler)[:, plan.rot_cols] * weights
    root_e = root if root is not None and root.shape == (n, 3) else _take(euler, plan.trans_cols)
    trans = root_e * (BODY_MASS if spec.weights == "est" else 1.0)
    up_index = np.array([_AXES.index(u) for u in up], dtype=int) if n else np.zeros(0, dtype=int)
    vertical = trans[np.arange(n), up_index] if n else np.zeros(0)
    horizontal = trans.sum(axis=1) - vertical
    if spec.kind == "body_part":
        m = plan.group_masks
        assert m is not None
        e = {k: angles[:, mask].sum(axis=1) for k, mask in m.items()}
        if spec.log:
            cols = [
                np.log1p(e["total"]),
                np.log1p(e["upper"]) - np.log1p(e["lower"]),
                np.log1p(e["limbs"]) - np.log1p(e["trunk"]),
                np.log1p(e["right"]) - np.log1p(e["left"]),
            ]
        else:
            cols = [
                e["total"],
                _ratio(e["upper"], e["lower"]),
                _ratio(e["limbs"], e["trunk"]),
                _ratio(e["right"], e["left"]),
            ]
        return np.column_stack(cols[: spec.size]) if n else np.zeros((0, spec.size))
    if spec.kind == "per_joint":
        assert plan.joint_matrix is not None
        x = angles @ plan.joint_matrix
        if spec.size == 31:
            x = np.hstack([x, horizontal[:, None], vertical[:, None]])
    elif spec.size == 59:
        x = angles
    elif spec.size == 61:
        x = np.hstack([angles, horizontal[:, None], vertical[:, None]])
    else:
        x = np.hstack([angles, trans])
    return np.log1p(x) if spec.log else x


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
