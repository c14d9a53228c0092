"""Feature sets from stored energy profiles (the paper's Figure 3), unnormalised.

What each set holds (CMU counts; ``E`` is a mean energy times its weight ``m``):

========  ====================================================================================
3         ``E_total``, upper vs lower body, limbs vs trunk, from joint-rotation energies
          grouped by the body map (equations 5 and 6).
4         3 plus right vs left body.
29        one energy per joint: the sum of its rotation channels, the root orientation
          counting as a joint; columns are the 29 CMU rotating joints (:data:`CMU_ROTATING_JOINTS`).
31        29 plus the root's horizontal and vertical translation energies.
59        one energy per rotation channel (56 joint angles + 3 root orientation angles).
61        59 plus root horizontal and vertical.
62        59 plus root x, y, z translation.
62-POS    the mean of the same 62 channels over time (angles in degrees, root position).
========  ====================================================================================

``LOG`` is ``log(x + 1)`` of every feature; for 3 and 4 it is exactly equation 6:
``e_all = log(E_total + 1)``, ``r_u/l = log((E_upper + 1) / (E_lower + 1))``,
``r_l/t = log((E_limbs + 1) / (E_trunk + 1))`` and (4) ``r_r/l = log((E_right + 1) / (E_left + 1))``.
``LIN`` for 3 and 4 is ``E_total``, ``E_upper / E_lower``, ``E_limbs / E_trunk``
(``E_right / E_left``) where a denominator below 1 is taken as 1 (``a / max(b, 1)``: the
same unit the LOG forms add, so a part that does not move gives a finite ratio instead
of inf or NaN; moving parts have energies of hundreds to millions of (deg/s)^2, where this
changes nothing). ``qua`` takes the angle channels from the quaternion energies,
``nqua`` from the Euler ones; translation energies are the same in both. ``est`` multiplies
every channel's energy by its joint's ``m_j`` (:func:`joint_weights`; the root translation by
the body mass, 1) before any sum or log; ``cons`` uses 1.

Root horizontal is the sum of the two root translation energies across the ground, vertical
the one along the entry's ``up_axis`` (the table's ``up_axis`` column), as in
:class:`~fmdistance.EnergyProfile`; a root translation axis the skeleton lacks counts as 0.

Other skeletons
---------------
Body-part sets (3, 4) group the joints of any skeleton through the body map. Per-joint sets
(29, 31) always have the 29 CMU joints as columns: each skeleton joint's rotation energy goes to
its canonical CMU joint (several joints on one are summed, e.g. twist bones); joints with no
canonical joint (extra fingers, end joints, a BVH ``LHipJoint``, whose CMU bone has no degrees
of freedom) are left out, which :func:`feature_coverage` lists. Both raise when a joint with
rotation channels is unplaced (29/31: when a CMU joint has no counterpart), unless
``unmapped="warn"``, which leaves unplaced joints out and fills missing CMU joints with 0, with an
:class:`~fmdistance.FMDistanceWarning` naming them. Per-channel sets (59, 61, 62, 62-POS) have one
column per rotation channel of the skeleton (59 on the CMU skeleton, 93 on a CMU BVH
conversion) plus the 2 or 3 root columns, so they compare entries of one skeleton signature
only; a library with several raises :class:`FeatureSetError` listing the groups. Length
channels and translations of joints other than the root are in no set.
"""

from __future__ import annotations

import warnings
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from functools import lru_cache
from typing import Literal

import numpy as np

from ..errors import FMDistanceWarning
from ..motion import Skeleton
from ..profile import EnergyProfile
from ..table import ProfileTable
from ._bodymap import CMU_ROTATING_JOINTS, Overrides, _cached, resolve_overrides
from ._names import FeatureSetError, FeatureSpec, parse_feature_set
from ._weights import BODY_MASS, _weights

__all__ = ["compute_features", "feature_coverage", "group_message", "as_table"]

Unmapped = Literal["raise", "warn"]
_AXES = "xyz"
HORIZONTAL, VERTICAL = "root_horizontal", "root_vertical"


@dataclass(frozen=True)
class _Plan:
    """What one skeleton contributes, for one feature set."""

    rot_cols: np.ndarray  # rotation channel columns
    rot_names: tuple[str, ...]
    rot_weights: np.ndarray  # m_j per rotation column
    trans_cols: tuple[int | None, int | None, int | None]  # root x, y, z columns
    trans_names: tuple[str, str, str]
    joint_matrix: np.ndarray | None  # (R, 29) per-joint sums, or None
    group_masks: dict[str, np.ndarray] | None  # body part -> (R,) bool
    notes: tuple[str, ...]  # what unmapped="warn" left out or filled


def normalisation(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(mean, scale)`` of the ``norm`` feature sets' z-normalisation, fitted on feature rows ``x``.

    The population standard deviation of each column; 1 for a column that is constant up to
    rounding (its spread at most 10 ulps of its mean), so that it neither blows up nor counts.
    The normalised features are ``(x - mean) / scale``.

    Examples
    --------
    >>> mean, scale = normalisation(np.array([[0.0, 1.0], [2.0, 1.0]]))
    >>> mean.tolist(), scale.tolist()
    ([1.0, 1.0], [1.0, 1.0])
    >>> normalisation(np.array([[0.0], [4.0]]))[1].tolist()
    [2.0]
    """
    x = np.asarray(x, dtype=float)
    mean = x.mean(axis=0)
    std = x.std(axis=0)
    tiny = 10 * np.finfo(float).eps * np.maximum(np.abs(mean), 1.0)
    return mean, np.where(std > tiny, std, 1.0)


def _check_unmapped(unmapped: str) -> Unmapped:
    if unmapped not in ("raise", "warn"):
        raise FeatureSetError(f"unmapped must be 'raise' or 'warn', got {unmapped!r}")
    return unmapped  # type: ignore[return-value]


@lru_cache(maxsize=512)
def _plan(skeleton: Skeleton, spec: FeatureSpec, overrides: tuple, unmapped: Unmapped) -> _Plan:
    chans = skeleton.channels
    rot_cols = np.array([i for i, c in enumerate(chans) if c.kind == "rotation"], dtype=int)
    rot_names = tuple(chans[i].name for i in rot_cols)
    root = skeleton.joints[skeleton.root].name
    tcols: dict[str, int] = {c.axis: i for i, c in enumerate(chans) if c.joint == root and c.kind == "translation"}
    trans_cols = tuple(tcols.get(a) for a in _AXES)
    trans_names = tuple(chans[tcols[a]].name if a in tcols else f"{root}.t{a}" for a in _AXES)
    if spec.weights == "est":
        w = dict(_weights(skeleton, overrides, True))
        rot_weights = np.array([w[chans[i].joint] for i in rot_cols], dtype=float)
    else:
        rot_weights = np.ones(len(rot_cols))
    joint_matrix = None
    masks = None
    notes: list[str] = []
    if spec.kind != "per_channel":
        bm = _cached(skeleton, overrides)
        rot_joints = [chans[i].joint for i in rot_cols]
        moving = list(dict.fromkeys(rot_joints))
        unplaced = [j for j in moving if j not in bm.placements]
        if unplaced:
            why = "; ".join(f"{j!r}: {bm.reasons.get(j, 'not recognised')}" for j in unplaced)
            msg = (
                f"skeleton {skeleton.signature}: {len(unplaced)} joint(s) with rotation channels the body map "
                f"cannot place ({why})"
            )
            if unmapped == "raise":
                raise FeatureSetError(
                    f"{msg}. Place them with a body-map overrides file (joint,upper_lower,limb_trunk,side"
                    "[,canonical]; see load_body_map_overrides) or pass unmapped='warn' to leave them out"
                )
            notes.append(msg + "; left out")
        if spec.kind == "body_part":
            masks = {}
            placed = np.array([j in bm.placements for j in rot_joints], dtype=bool)
            masks["total"] = placed
            for key, attr, value in (
                ("upper", "upper_lower", "upper"),
                ("lower", "upper_lower", "lower"),
                ("limbs", "limb_trunk", "limb"),
                ("trunk", "limb_trunk", "trunk"),
                ("right", "side", "right"),
                ("left", "side", "left"),
            ):
                masks[key] = np.array(
                    [j in bm.placements and getattr(bm.placements[j], attr) == value for j in rot_joints], dtype=bool
                )
        else:
            index = {c: k for k, c in enumerate(CMU_ROTATING_JOINTS)}
            joint_matrix = np.zeros((len(rot_cols), len(CMU_ROTATING_JOINTS)))
            covered = set()
            for r, j in enumerate(rot_joints):
                p = bm.placements.get(j)
                if p is not None and p.canonical in index:
                    joint_matrix[r, index[p.canonical]] = 1.0
                    covered.add(p.canonical)
            missing = [c for c in CMU_ROTATING_JOINTS if c not in covered]
            if missing:
                msg = (
                    f"skeleton {skeleton.signature} has no joint with rotation channels for the CMU joint(s) {missing}"
                )
                if unmapped == "raise":
                    raise FeatureSetError(
                        f"{msg}, which {spec.name} needs. Map joints to them with the 'canonical' column of a "
                        "body-map overrides file, use a body-part set (3 or 4), or pass unmapped='warn' to fill "
                        "them with 0"
                    )
                notes.append(msg + "; filled with 0")
    return _Plan(
        rot_cols,
        rot_names,
        rot_weights,
        trans_cols,
        trans_names,
        joint_matrix,
        masks,
        tuple(notes),  # type: ignore[arg-type]
    )


def _columns(spec: FeatureSpec, plan: _Plan) -> list[str]:
    if spec.kind == "body_part":
        if spec.log:
            cols = ["e_all", "r_u/l", "r_l/t", "r_r/l"]
        else:
            cols = ["E_total", "E_upper/E_lower", "E_limbs/E_trunk", "E_right/E_left"]
        return cols[: spec.size]
    if spec.kind == "per_joint":
        cols = list(CMU_ROTATING_JOINTS)
        return cols + [HORIZONTAL, VERTICAL] if spec.size == 31 else cols
    cols = list(plan.rot_names)
    if spec.size == 61:
        return cols + [HORIZONTAL, VERTICAL]
    if spec.size == 62:
        return cols + list(plan.trans_names)
    return cols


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
) -> np.ndarray:
    """Features of n entries of one skeleton: (n, K) arrays in, (n, F) out."""
    n = euler.shape[0]
    if spec.transform == "POS":
        return np.hstack([mean_pose[:, plan.rot_cols], _take(mean_pose, plan.trans_cols)])
    angles = (quaternion if spec.quaternion else euler)[:, plan.rot_cols] * plan.rot_weights
    trans = _take(euler, plan.trans_cols) * (BODY_MASS if spec.weights == "est" else 1.0)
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


def _up_axes(table: ProfileTable, idx: np.ndarray) -> list[str]:
    if "up_axis" not in table.meta:
        return ["y"] * len(idx)
    ups = [str(u).lower() for u in table.meta["up_axis"].iloc[idx]]
    bad = sorted({u for u in ups if u not in _AXES})
    if bad:
        raise FeatureSetError(f"up_axis must be 'x', 'y' or 'z'; the table has {bad}")
    return ups


def _validate_energies(sig: str, arrays: dict[str, np.ndarray], k: int) -> None:
    for key in ("euler", "quaternion", "mean_pose"):
        a = arrays[key]
        if a.shape[1] != k:
            raise FeatureSetError(f"skeleton {sig}: {key} has {a.shape[1]} values per entry, the skeleton {k} channels")
        if not np.all(np.isfinite(a)):
            raise FeatureSetError(f"skeleton {sig}: {key} holds NaN or infinite values")
    for key in ("euler", "quaternion"):
        if np.any(arrays[key] < 0):
            raise FeatureSetError(f"skeleton {sig}: {key} energies must be >= 0 (they are means of squares)")


def features_of(
    skeleton: Skeleton,
    spec: FeatureSpec,
    overrides: tuple,
    unmapped: Unmapped,
    arrays: dict[str, np.ndarray],
    up: Sequence[str],
) -> tuple[np.ndarray, list[str], _Plan]:
    """Features of entries of one skeleton from (n, K) ``euler``, ``quaternion``, ``mean_pose`` arrays."""
    plan = _plan(skeleton, spec, overrides, unmapped)
    _validate_energies(skeleton.signature, arrays, len(skeleton.channels))
    x = _group_features(spec, plan, arrays["euler"], arrays["quaternion"], arrays["mean_pose"], up)
    return x, _columns(spec, plan), plan


def warn_notes(plans: Iterable[_Plan], stacklevel: int = 3) -> None:
    for plan in plans:
        for note in plan.notes:
            warnings.warn(note, FMDistanceWarning, stacklevel=stacklevel + 1)


def _compute(
    table: ProfileTable, spec: FeatureSpec, overrides: tuple, unmapped: Unmapped
) -> tuple[np.ndarray, list[str], dict[str, _Plan]]:
    if len(table) == 0:
        raise FeatureSetError("the library is empty: features need at least one entry")
    groups = table.groups()
    if spec.kind == "per_channel" and len(groups) > 1:
        raise FeatureSetError(
            f"{spec.name} compares channel by channel, so all entries must share one skeleton signature; "
            f"this library has {len(groups)} skeleton groups:\n{group_message(table)}\n"
            "Compute it per group (ProfileTable.subset), or use a set that works across skeletons "
            "(3, 4, 29 or 31)."
        )
    n = len(table)
    out: np.ndarray | None = None
    columns: list[str] | None = None
    plans: dict[str, _Plan] = {}
    for sig, idx in groups.items():
        skel = table.skeletons.get(sig)
        if skel is None:
            raise FeatureSetError(f"the table has entries of skeleton {sig} but no such skeleton in .skeletons")
        x, cols, plan = features_of(skel, spec, overrides, unmapped, table.stacked(sig, idx), _up_axes(table, idx))
        plans[sig] = plan
        if out is None:
            out = np.zeros((n, x.shape[1]))
            columns = cols
        out[idx] = x
    warn_notes(plans.values(), stacklevel=4)
    assert columns is not None
    return out, columns, plans


def compute_features(
    table: ProfileTable | Iterable[EnergyProfile],
    feature_set: str | FeatureSpec,
    *,
    body_map: Overrides = None,
    unmapped: Unmapped = "raise",
) -> tuple[np.ndarray, list[str]]:
    """The features of every entry of a library, unnormalised (see the module documentation).

    Parameters
    ----------
    table : ProfileTable or iterable of EnergyProfile
        Stored energy profiles; nothing is re-read from files.
    feature_set : str or FeatureSpec
        One of :data:`~fmdistance.features.FEATURE_SETS`. The ``norm``/``unnorm`` part does not
        change the result: z-normalisation is fitted on a library by
        :class:`~fmdistance.features.FMDistance`.
    body_map : path or mapping, optional
        Body-map overrides (:func:`~fmdistance.features.load_body_map_overrides`).
    unmapped : {"raise", "warn"}
        What to do with unplaced joints and CMU joints a skeleton lacks (module documentation).

    Returns
    -------
    X : ndarray of shape (n_entries, n_features)
    columns : list of str
        Feature names: paper symbols for 3/4 (``e_all``, ``r_u/l``...), CMU joint names for 29/31,
        channel names for 59/61/62/62-POS, plus ``root_horizontal``/``root_vertical``.

    Raises
    ------
    FeatureSetError
        Unknown name; per-channel set on several skeletons; unplaced or missing joints with
        ``unmapped="raise"``; negative or non-finite energies.

    Examples
    --------
    >>> import fmdistance
    >>> from fmdistance.datasets.synthetic import make_motion
    >>> profiles = [fmdistance.profile(make_motion(k, seed=1)) for k in ("walk", "wave")]
    >>> X, cols = compute_features(profiles, "4-LOG-est-nqua-unnorm")
    >>> X.shape, cols
    ((2, 4), ['e_all', 'r_u/l', 'r_l/t', 'r_r/l'])
    >>> bool(X[0, 1] < X[1, 1])  # waving puts more energy in the upper body than walking
    True
    >>> compute_features(profiles, "61-LOG-cons-nqua-norm")[0].shape
    (2, 61)
    """
    spec = parse_feature_set(feature_set)
    x, cols, _ = _compute(as_table(table), spec, resolve_overrides(body_map), _check_unmapped(unmapped))
    return x, cols


def feature_coverage(skeleton: Skeleton, *, body_map: Overrides = None) -> dict[str, list[str]]:
    """How a skeleton's joints with rotation channels enter a body-part or per-joint set.

    Returns
    -------
    dict
        ``unplaced``: joints the body map cannot place; ``missing``: CMU rotating joints with no
        counterpart (29/31); ``left_out``: placed joints without a CMU slot, whose energy 29/31
        do not use; ``merged``: CMU joints that sum several of the skeleton's joints.

    Examples
    --------
    >>> from fmdistance.io.cmu import standard_skeleton
    >>> feature_coverage(standard_skeleton().skeleton)
    {'unplaced': [], 'missing': [], 'left_out': [], 'merged': []}
    """
    skeleton = getattr(skeleton, "skeleton", skeleton)
    bm = _cached(skeleton, resolve_overrides(body_map))
    moving = list(dict.fromkeys(c.joint for c in skeleton.channels if c.kind == "rotation"))
    unplaced = [j for j in moving if j not in bm.placements]
    canon = {j: bm.placements[j].canonical for j in moving if j in bm.placements}
    slots = set(CMU_ROTATING_JOINTS)
    covered: dict[str, list[str]] = {}
    for j, c in canon.items():
        if c in slots:
            covered.setdefault(c, []).append(j)
    return {
        "unplaced": unplaced,
        "missing": [c for c in CMU_ROTATING_JOINTS if c not in covered],
        "left_out": [j for j, c in canon.items() if c not in slots],
        "merged": [c for c in CMU_ROTATING_JOINTS if len(covered.get(c, [])) > 1],
    }
