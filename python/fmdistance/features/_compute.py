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
plus-*    beyond the paper: E (the joint-angle energies below the body root), RPOS (their joints'
          mean rotation matrices), ROOT (the root's signed motion in the heading frame); see
          :mod:`fmdistance.features._plus`.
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

Other rigs
----------
Per-channel sets (59, 61, 62, 62-POS) have one column per rotation channel of the skeleton (59
on the CMU skeleton, 93 on a CMU BVH conversion) plus the 2 or 3 root columns, so they compare
entries of one skeleton signature only; a library with several raises :class:`FeatureSetError`
listing the groups. The plus sets compare one rig channel by channel too; across humanoid rigs they
compare the canonical joints every rig has (:func:`fmdistance.features._plus.canonical_plan`), and
takes that are not humanoid are left out, as for the body-part and per-joint sets.

Body-part (3, 4) and per-joint (29, 31) sets work on any humanoid rig, through the rig layer's
joint map (:func:`fmdistance.rig.map_rig`: names, then the shape of the tree):

* In a library of **one rig**, 29/31 have one column per joint of that rig with rotation channels
  (the sum of its rotation energies; the 29 CMU joints on the CMU skeleton), and 3/4 sum every
  joint the body map places.
* Across **several rigs**, takes are compared on the canonical (CMU) joints every rig has: 29/31
  have one column per such joint (each rig's joints that play it summed, e.g. twist bones), 3/4
  sum only the joints that play one of them. A canonical joint a rig lacks drops out of every
  vector, with a note naming it and the rig.
* Joints with rotation channels that the map cannot place are left out of 3/4 (and of 29/31
  across rigs), with a note.

``unmapped`` says what to do with those drop-outs: ``"drop"`` (default) leaves them out and
records a note (:attr:`FMDistance.notes_`), ``"warn"`` also issues an
:class:`~fmdistance.FMDistanceWarning`, ``"error"`` raises :class:`FeatureSetError` naming them.

A rig that is not humanoid (:attr:`fmdistance.rig.RigMap.humanoid`: under half of the core joints
map, or legs that do not run opposite the spine) is never compared by body-part or per-joint
sets: computing them raises, naming the takes and why; :func:`select_entries` (which ``search``,
``evaluate``, ``sweep``, ``outliers`` and ``report`` use) leaves such takes out with a note.
Per-channel sets compare them within their own rig. Length channels and translations of joints
other than the root are in no set.

Markers
-------
A skeleton with no rotation channels (a C3D marker set) has none of the paper's sets; the
marker sets ``M-LOG-*`` / ``M-LIN-*`` take, for every joint with translation channels (every
marker), the energy of its horizontal speed (the two axes across the ground) and of its
vertical speed (along the entry's ``up_axis``), ``log(x + 1)`` for LOG. Columns are
``<marker>.horizontal`` and ``<marker>.vertical``; like the per-channel sets they compare
entries of one skeleton signature (one marker set, matched by label) only.
"""

from __future__ import annotations

import warnings
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, replace
from functools import lru_cache
from typing import Literal

import numpy as np

from ..errors import FMDistanceWarning
from ..motion import Skeleton
from ..profile import EnergyProfile
from ..rig import root_chain
from ..table import ProfileTable
from . import _plus
from ._bodymap import CMU_JOINTS, CMU_ROTATING_JOINTS, BodyMap, Overrides, _cached, resolve_overrides
from ._names import MARKER_SETS, FeatureSetError, FeatureSpec, parse_feature_set
from ._spread import constant_below, normalisation  # noqa: F401 (re-exported: features._compute.normalisation)
from ._weights import BODY_MASS, _weights

__all__ = ["compute_features", "feature_coverage", "group_message", "as_table", "select_entries", "UNMAPPED"]

Unmapped = Literal["drop", "warn", "error"]
#: The choices of ``unmapped`` (and of the CLI's ``--unmapped``).
UNMAPPED: tuple[str, ...] = ("drop", "warn", "error")
_AXES = "xyz"
HORIZONTAL, VERTICAL = "root_horizontal", "root_vertical"


@dataclass(frozen=True)
class Layout:
    """What a fitted feature set compares: one rig's channels or joints, or canonical joints of several.

    Attributes
    ----------
    mode : {"channels", "own", "canonical"}
        ``channels``: per-channel sets, one rig; ``own``: body-part and per-joint sets in a library of
        one rig (its own joints); ``canonical``: across rigs, the canonical joints in ``canonical``.
    signature : str or None
        The rig of ``channels`` and ``own``.
    canonical : tuple of str
        The canonical joints every rig has (``canonical`` mode), in CMU order.
    """

    mode: Literal["channels", "own", "canonical"]
    signature: str | None = None
    canonical: tuple[str, ...] = ()


@dataclass(frozen=True)
class _Plan:
    """What one skeleton contributes, for one feature set and layout."""

    rot_cols: np.ndarray  # rotation channel columns
    rot_names: tuple[str, ...]
    rot_joints: tuple[str, ...]  # the joint of each rotation column
    trans_cols: tuple[int | None, int | None, int | None]  # root x, y, z columns
    trans_names: tuple[str, str, str]
    joint_names: tuple[str, ...]  # per-joint columns
    joint_matrix: np.ndarray | None  # (R, J) per-joint sums, or None
    group_masks: dict[str, np.ndarray] | None  # body part -> (R,) bool
    notes: tuple[str, ...]  # what was left out
    point_cols: np.ndarray | None = None  # marker sets: (P, 3) x, y, z columns (-1: none) per point
    point_names: tuple[str, ...] = ()
    rpos_index: np.ndarray | None = None  # plus sets: the non-root joints' places in the mean_rotation rows
    rpos_names: tuple[str, ...] = ()
    pose: object | None = None  # pose sets: the rig's mean-pose skeleton (fmdistance.features._pose.PosePlan)
    pose_set: bool = False
    move: object | None = None  # move sets: each column's body part (fmdistance.features._move.MovePlan)


def _check_unmapped(unmapped: str) -> Unmapped:
    if unmapped == "raise":  # the name before 'error'
        return "error"
    if unmapped not in UNMAPPED:
        raise FeatureSetError(f"unmapped must be one of {list(UNMAPPED)}, got {unmapped!r}")
    return unmapped  # type: ignore[return-value]


def _rotating_joints(skeleton: Skeleton) -> list[str]:
    return list(dict.fromkeys(c.joint for c in skeleton.channels if c.kind == "rotation"))


def _rotating_canonical(skeleton: Skeleton, bm: BodyMap) -> set[str]:
    """The canonical joints that joints of this rig with rotation channels play."""
    return {p.canonical for j in _rotating_joints(skeleton) if (p := bm.placements.get(j)) and p.canonical}


_HOW_TO_MAP = (
    "map them in a mapping file (body_map=FILE; columns joint,canonical) or leave "
    "them out (unmapped='drop', the default)"
)


def _unplaced_note(skeleton: Skeleton, bm: BodyMap, joints: list[str]) -> str:
    why = "; ".join(f"{j!r}: {bm.reasons.get(j, 'not recognised')}" for j in joints)
    return (
        f"rig {skeleton.signature}: {len(joints)} joint(s) with rotation channels the body map cannot place, "
        f"left out ({why})"
    )


@lru_cache(maxsize=512)
def _plan(skeleton: Skeleton, spec: FeatureSpec, overrides: tuple, unmapped: Unmapped, layout: Layout) -> _Plan:
    chans = skeleton.channels
    if spec.kind == "marker":
        points: dict[str, dict[str, int]] = {}
        for i, c in enumerate(chans):
            if c.kind == "translation":
                points.setdefault(c.joint, {})[c.axis] = i
        if not points:
            raise FeatureSetError(
                f"{spec.name} needs joints with translation channels; skeleton {skeleton.signature} has none"
            )
        cols = np.array([[p.get(a, -1) for a in _AXES] for p in points.values()], dtype=int)
        empty = np.zeros(0, dtype=int)
        return _Plan(empty, (), (), (None, None, None), ("", "", ""), (), None, None, (), cols, tuple(points))
    rot_cols = np.array([i for i, c in enumerate(chans) if c.kind == "rotation"], dtype=int)
    if len(rot_cols) == 0:
        raise FeatureSetError(
            f"skeleton {skeleton.signature} has no rotation channels (a marker set, such as a C3D take), which "
            f"{spec.name} compares; use a marker set: {', '.join(MARKER_SETS)}"
        )
    if spec.kind == "plus":
        if layout.mode != "canonical":
            return _plus.plan(skeleton, rot_cols, _Plan, spec, overrides)
        bm = _cached(skeleton, overrides)

        chain = set(root_chain(skeleton).names)
        unplaced = [j for j in _rotating_joints(skeleton) if j not in bm.placements and j not in bm.ignored
                    and j not in chain]  # fmt: skip
        notes = [_unplaced_note(skeleton, bm, unplaced)] if unplaced else []
        if unplaced and unmapped == "error":
            raise FeatureSetError(f"{notes[0].replace(', left out', '')}: {spec.name} needs every one; {_HOW_TO_MAP}")
        return _plus.canonical_plan(skeleton, rot_cols, _Plan, bm, layout.canonical, notes, spec)
    rot_names = tuple(chans[i].name for i in rot_cols)
    rot_joints = tuple(chans[i].joint for i in rot_cols)
    root = skeleton.joints[skeleton.root].name
    tcols: dict[str, int] = {c.axis: i for i, c in enumerate(chans) if c.joint == root and c.kind == "translation"}
    trans_cols = tuple(tcols.get(a) for a in _AXES)
    trans_names = tuple(chans[tcols[a]].name if a in tcols else f"{root}.t{a}" for a in _AXES)
    joint_names: tuple[str, ...] = ()
    joint_matrix = None
    masks = None
    notes: list[str] = []
    if spec.cross_skeleton:
        bm = _cached(skeleton, overrides)
        own = layout.mode == "own"
        moving = list(dict.fromkeys(rot_joints))
        unplaced = [j for j in moving if j not in bm.placements and j not in bm.ignored]
        if unplaced and not (own and spec.kind == "per_joint"):
            note = _unplaced_note(skeleton, bm, unplaced)
            if unmapped == "error":
                raise FeatureSetError(f"{note.replace(', left out', '')}: {spec.name} needs every one; {_HOW_TO_MAP}")
            notes.append(note)
        common = set(layout.canonical)

        def counts(j: str) -> bool:
            p = bm.placements.get(j)
            return p is not None and (own or p.canonical in common)

        if spec.kind == "body_part":
            masks = {"total": np.array([counts(j) for j in rot_joints], dtype=bool)}
            for key, attr, value in (
                ("upper", "upper_lower", "upper"),
                ("lower", "upper_lower", "lower"),
                ("limbs", "limb_trunk", "limb"),
                ("trunk", "limb_trunk", "trunk"),
                ("right", "side", "right"),
                ("left", "side", "left"),
            ):
                masks[key] = np.array(
                    [counts(j) and getattr(bm.placements[j], attr) == value for j in rot_joints], dtype=bool
                )
        elif own:
            joint_names = tuple(moving)
            index = {j: k for k, j in enumerate(moving)}
            joint_matrix = np.zeros((len(rot_cols), len(moving)))
            for r, j in enumerate(rot_joints):
                joint_matrix[r, index[j]] = 1.0
        else:
            joint_names = tuple(c for c in CMU_JOINTS if c in common)
            index = {c: k for k, c in enumerate(joint_names)}
            joint_matrix = np.zeros((len(rot_cols), len(joint_names)))
            for r, j in enumerate(rot_joints):
                p = bm.placements.get(j)
                if p is not None and p.canonical in index:
                    joint_matrix[r, index[p.canonical]] = 1.0
            lacking = [c for c in joint_names if not joint_matrix[:, index[c]].any()]
            if lacking:
                raise FeatureSetError(
                    f"{spec.name} was fitted on canonical joints that rig {skeleton.signature} does not have "
                    f"({', '.join(lacking)}): fit on a table holding this rig too, to compare on the joints all have"
                )
    return _Plan(
        rot_cols,
        rot_names,
        rot_joints,
        trans_cols,  # type: ignore[arg-type]
        trans_names,  # type: ignore[arg-type]
        joint_names,
        joint_matrix,
        masks,
        tuple(notes),
    )


def _columns(spec: FeatureSpec, plan: _Plan) -> list[str]:
    if spec.kind == "marker":
        return [f"{p}.{part}" for p in plan.point_names for part in ("horizontal", "vertical")]
    if spec.kind == "body_part":
        if spec.log:
            cols = ["e_all", "r_u/l", "r_l/t", "r_r/l"]
        else:
            cols = ["E_total", "E_upper/E_lower", "E_limbs/E_trunk", "E_right/E_left"]
        return cols[: spec.size]
    if spec.kind == "per_joint":
        cols = list(plan.joint_names)
        return cols + [HORIZONTAL, VERTICAL] if spec.size == 31 else cols
    if spec.kind == "plus":
        return _plus.columns(plan)
    if spec.transform == "RPOS":
        joints = list(dict.fromkeys(plan.rot_joints))
        return [f"{j}.R{r}{c}" for j in joints for r in range(3) for c in range(3)]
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


def _weights_of(skeletons: Sequence[Skeleton], spec: FeatureSpec, plan: _Plan, overrides: tuple) -> np.ndarray:
    """(n, R) ``m_j`` of the rotation columns, from each entry's own body (``est``), or ones (R,)."""
    if spec.weights != "est":
        return np.ones(len(plan.rot_cols))
    rows: dict[int, np.ndarray] = {}
    out = np.empty((len(skeletons), len(plan.rot_cols)))
    for k, body in enumerate(skeletons):
        key = id(body)
        if key not in rows:
            w = dict(_weights(body, overrides, True))
            rows[key] = np.array([w[j] for j in plan.rot_joints], dtype=float)
        out[k] = rows[key]
    return out


def features_of(
    skeleton: Skeleton,
    spec: FeatureSpec,
    overrides: tuple,
    unmapped: Unmapped,
    arrays: dict[str, np.ndarray],
    up: Sequence[str],
    layout: Layout | None = None,
    bodies: Sequence[Skeleton] | None = None,
) -> tuple[np.ndarray, list[str], _Plan]:
    """Features of entries of one skeleton from (n, K) ``euler``, ``quaternion``, ``mean_pose`` arrays
    (``bodies``: each entry's own skeleton for ``est``, default ``skeleton``)."""
    if layout is None:
        layout = Layout("channels" if not spec.cross_skeleton else "own", skeleton.signature)
    if spec.cross_skeleton and (spec.kind != "plus" or layout.mode == "canonical"):
        bm = _cached(skeleton, overrides)
        if not bm.humanoid:
            raise FeatureSetError(_not_humanoid(spec, [(skeleton, bm, None, 0)]))
    plan = _plan(skeleton, spec, overrides, unmapped, layout)
    _validate_energies(skeleton.signature, arrays, len(skeleton.channels))
    n = arrays["euler"].shape[0]
    w = _weights_of(list(bodies) if bodies is not None else [skeleton] * n, spec, plan, overrides)
    x = _group_features(
        spec, plan, arrays["euler"], arrays["quaternion"], arrays["mean_pose"], up, w, arrays.get("root"),
        arrays.get("mean_rotation"), arrays.get("heading"),
    )
    if spec.kind == "plus" and arrays.get("heading") is None and n:
        plan = replace(plan, notes=(*plan.notes, _plus.no_heading_note(spec, skeleton)))
    if plan.pose_set and plan.pose is None and n:
        plan = replace(plan, notes=(*plan.notes, _plus.no_pose_note(spec, skeleton)))
    return x, _columns(spec, plan), plan


def warn_notes(notes: Iterable[str], stacklevel: int = 3) -> None:
    for note in notes:
        warnings.warn(note, FMDistanceWarning, stacklevel=stacklevel + 1)


def _example(table: ProfileTable | None, idx) -> str:
    """An example entry of a group: its file (folder and name: take names repeat across sources), else its name."""
    if table is None or idx is None or not len(idx):
        return ""
    path = table.meta["path"].iloc[int(idx[0])] if "path" in table.meta else None
    if isinstance(path, str) and path:
        parts = path.replace("\\", "/").rstrip("/").split("/")
        return f", e.g. {'/'.join(parts[-2:])}"
    return f", e.g. {table.meta['name'].iloc[int(idx[0])]!r}"


def _not_humanoid(spec: FeatureSpec, rigs) -> str:
    parts = []
    for skel, bm, table, idx in rigs:
        count = f"{len(idx)} entr{'y' if len(idx) == 1 else 'ies'}" if idx is not None else "it"
        parts.append(f"rig {skel.signature} ({count}{_example(table, idx)}): {bm.rig.reason}")
    return (
        f"{spec.name} compares body parts and joints of humans; not humanoid: " + "; ".join(parts) + ". Body-part "
        "and per-joint sets (3, 4, 29, 31) leave such takes out: search, evaluate, sweep, outliers and report do so; "
        "a per-channel set (59, 61, 62) compares them within their own rig "
        "(skeleton=SIG feature_set=61-LOG-cons-nqua-norm)"
    )


def _fit_layout(
    table: ProfileTable, spec: FeatureSpec, overrides: tuple, unmapped: Unmapped
) -> tuple[Layout, list[str]]:
    """The layout a library gives a feature set, and notes on the canonical joints left out."""
    groups = table.groups()
    if not spec.cross_skeleton:
        return Layout("channels", next(iter(groups))), []
    if len(groups) == 1:
        return Layout("own", next(iter(groups))), []
    have = {}
    for sig in groups:
        skel = table.skeletons[sig]
        bm = _cached(skel, overrides)
        have[sig] = _plus.canonical_joints(skel, bm) if spec.kind == "plus" else _rotating_canonical(skel, bm)
    common = set.intersection(*have.values())
    everywhere = set.union(*have.values())
    dropped = [c for c in CMU_JOINTS if c in everywhere and c not in common]
    notes = []
    if dropped:
        lacking = []
        for c in dropped:
            rigs = [f"{sig}{_example(table, groups[sig])}" for sig in groups if c not in have[sig]]
            lacking.append(f"{c} (not in rig {', '.join(rigs)})")
        notes.append(
            f"{spec.name}: the {len(groups)} rigs are compared on the {len(common)} canonical joints all of them "
            f"have; left out: " + "; ".join(lacking)
        )
        if unmapped == "error":
            raise FeatureSetError(
                f"{notes[0]}. With unmapped='error' every rig must have them: {_HOW_TO_MAP.replace('them', 'joints')}"
            )
    return Layout("canonical", None, tuple(c for c in CMU_JOINTS if c in common)), notes


def check_time_bases(table: ProfileTable) -> str:
    """The one time base of a table's profiles (:mod:`fmdistance.profile`); an error where they mix.

    Entries made before time bases were recorded (no value) used the paper's filter.
    """
    if "time_base" not in table.meta.columns:
        return "paper"
    bases = table.meta["time_base"].astype(object).where(table.meta["time_base"].notna(), "paper")
    counts = bases.value_counts()
    if len(counts) > 1:
        what = ", ".join(f"{n} with time base {b!r}" for b, n in counts.items())
        raise FeatureSetError(
            f"the library mixes profiles made with different filters ({what}): their energies are not "
            "comparable. Index it again with one time base (fmdistance index --time-base seconds --rebuild)"
        )
    return str(counts.index[0])


def _compute(
    table: ProfileTable, spec: FeatureSpec, overrides: tuple, unmapped: Unmapped, layout: Layout | None = None
) -> tuple[np.ndarray, list[str], dict[str, _Plan], Layout, list[str]]:
    """Features of a table: (X, columns, plan per rig, layout, notes). ``layout`` None: fit it on the table."""
    if len(table) == 0:
        raise FeatureSetError("the library is empty: features need at least one entry")
    check_time_bases(table)
    groups = table.groups()
    for sig in groups:
        if table.skeletons.get(sig) is None:
            raise FeatureSetError(f"the table has entries of skeleton {sig} but no such skeleton in .skeletons")
    if not spec.cross_skeleton and len(groups) > 1:
        raise FeatureSetError(
            f"{spec.name} compares channel by channel, so all entries must share one skeleton signature; "
            f"this library has {len(groups)} skeleton groups:\n{group_message(table)}\n"
            "Pick one rig (skeleton=SIG, also in the web app), or use a set that works "
            "across skeletons (3, 4, 29 or 31: feature_set=31-LOG-cons-qua-norm)."
        )
    if spec.cross_skeleton and (spec.kind != "plus" or len(groups) > 1 or (layout and layout.mode == "canonical")):
        bad = []
        for sig, idx in groups.items():
            bm = _cached(table.skeletons[sig], overrides)
            if not bm.humanoid:
                bad.append((table.skeletons[sig], bm, table, idx))
        if bad:
            raise FeatureSetError(_not_humanoid(spec, bad))
    notes: list[str] = []
    if layout is None:
        layout, notes = _fit_layout(table, spec, overrides, unmapped)
    elif layout.mode == "own" and set(groups) != {layout.signature}:
        other = sorted(set(groups) - {layout.signature})
        raise FeatureSetError(
            f"{spec.name} was fitted on a library of one rig ({layout.signature}), on that rig's own joints; "
            f"got rig {', '.join(other)}. Fit on a table holding both rigs to compare them on the joints both have"
        )
    n = len(table)
    out: np.ndarray | None = None
    columns: list[str] | None = None
    plans: dict[str, _Plan] = {}
    for sig, idx in groups.items():
        skel = table.skeletons[sig]
        bodies = table.bodies_of(idx) if spec.weights == "est" else None
        x, cols, plan = features_of(
            skel, spec, overrides, unmapped, table.stacked(sig, idx), _up_axes(table, idx), layout, bodies
        )
        plans[sig] = plan
        if out is None:
            out = np.zeros((n, x.shape[1]))
            columns = cols
        out[idx] = x
        notes.extend(plan.notes)
    if unmapped == "warn":
        warn_notes(notes, stacklevel=4)
    assert columns is not None and out is not None
    return out, columns, plans, layout, notes


def select_entries(
    table: ProfileTable | Iterable[EnergyProfile], feature_set: str | FeatureSpec, *, body_map: Overrides = None
) -> tuple[ProfileTable, np.ndarray, list[str]]:
    """The entries a feature set can compare: for body-part and per-joint sets, the humanoid ones.

    Parameters
    ----------
    table : ProfileTable or iterable of EnergyProfile
    feature_set : str or FeatureSpec
    body_map : path or mapping, optional
        The user's mapping (it can make a rig humanoid).

    Returns
    -------
    table : ProfileTable
        The entries kept (the input itself when all are).
    kept : ndarray of int
        Their indices in the input.
    notes : list of str
        A note naming the takes left out and why (empty when none is).

    Raises
    ------
    FeatureSetError
        When no entry is humanoid.

    Examples
    --------
    >>> import fmdistance
    >>> from fmdistance.datasets.synthetic import make_motion
    >>> t, kept, notes = select_entries([fmdistance.profile(make_motion("walk"))], "31-LOG-cons-qua-norm")
    >>> len(t), kept.tolist(), notes
    (1, [0], [])
    """
    spec = parse_feature_set(feature_set)
    table = as_table(table)
    everything = np.arange(len(table))
    if not spec.cross_skeleton or len(table) == 0 or (spec.kind == "plus" and len(table.groups()) == 1):
        return table, everything, []  # a plus set compares one rig's own channels, whatever its body
    overrides = resolve_overrides(body_map)
    out, left = [], []
    for sig, idx in table.groups().items():
        skel = table.skeletons.get(sig)
        bm = _cached(skel, overrides) if skel is not None else None
        (out if bm is None or bm.humanoid else left).append((sig, idx, bm))
    if not left:
        return table, everything, []
    parts = [
        f"{len(idx)} take(s) of rig {sig}{_example(table, idx)} (not humanoid: {bm.rig.reason})"
        for sig, idx, bm in left
    ]
    if not out:
        raise FeatureSetError(
            f"{spec.name} compares humans, and no entry is humanoid: " + "; ".join(parts) + ". Use a per-channel set "
            "(59, 61, 62), which compares takes within their own rig"
        )
    kept = np.sort(np.concatenate([idx for _, idx, _ in out]))
    note = f"{spec.name} leaves out " + "; ".join(parts) + ": body-part and per-joint sets compare humans only"
    return table.subset(kept), kept, [note]


def compute_features(
    table: ProfileTable | Iterable[EnergyProfile],
    feature_set: str | FeatureSpec,
    *,
    body_map: Overrides = None,
    unmapped: Unmapped = "drop",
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
        The user's mapping file or overrides (:func:`~fmdistance.features.load_body_map_overrides`).
    unmapped : {"drop", "warn", "error"}
        What to do with joints that cannot be placed and canonical joints a rig lacks (module
        documentation): leave them out, also warn, or raise.

    Returns
    -------
    X : ndarray of shape (n_entries, n_features)
    columns : list of str
        Feature names: paper symbols for 3/4 (``e_all``, ``r_u/l``...); for 29/31 the rig's joint
        names (one rig) or canonical CMU joint names (several); channel names for 59/61/62/62-POS;
        plus ``root_horizontal``/``root_vertical``.

    Raises
    ------
    FeatureSetError
        Unknown name; per-channel set on several skeletons; a rig that is not humanoid under a
        body-part or per-joint set (:func:`select_entries` leaves them out); unplaced or missing
        joints with ``unmapped="error"``; negative or non-finite energies.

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
    x, cols, *_ = _compute(as_table(table), spec, resolve_overrides(body_map), _check_unmapped(unmapped))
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
