"""Feature sets from stored energy profiles (the paper's Figure 3), unnormalised.

Each set is computed by its family (:mod:`fmdistance.features._families`, one module per family): the
code here checks the library, fits the layout across rigs and asks the family for its plan, columns,
features and notes; it branches on no family.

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
from dataclasses import replace
from functools import lru_cache

import numpy as np

from ..errors import FMDistanceWarning
from ..motion import Skeleton
from ..profile import EnergyProfile
from ..table import ProfileTable
from ._bodymap import CMU_JOINTS, CMU_ROTATING_JOINTS, Overrides, _cached, resolve_overrides
from ._families import families, family_of, fit_scaling  # noqa: F401 (fit_scaling: re-exported)
from ._family import FeatureFamily, Inputs
from ._groups import _ratio, _take, as_table, group_message  # noqa: F401
from ._layout import (  # noqa: F401
    _AXES,
    _HOW_TO_MAP,
    UNMAPPED,
    Layout,
    Unmapped,
    _check_unmapped,
    _Plan,
    _rotating_canonical,
    _rotating_joints,
    _unplaced_note,
)
from ._names import FeatureSetError, FeatureSpec, parse_feature_set
from ._spread import constant_below, normalisation  # noqa: F401 (re-exported: features._compute.normalisation)
from ._weights import _weights

__all__ = ["compute_features", "feature_coverage", "group_message", "as_table", "select_entries", "UNMAPPED"]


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


@lru_cache(maxsize=512)
def _family_plan(
    family: FeatureFamily, skeleton: Skeleton, spec: FeatureSpec, overrides: tuple, unmapped: Unmapped, layout: Layout
) -> _Plan:
    if family.needs_rotations and not any(c.kind == "rotation" for c in skeleton.channels):
        others = [n for f in families() if not f.needs_rotations for n in f.names]
        raise FeatureSetError(
            f"skeleton {skeleton.signature} has no rotation channels (a marker set, such as a C3D take), which "
            f"{spec.name} compares; use a marker set: {', '.join(others)}"
        )
    return family.plan(skeleton, spec, overrides, unmapped, layout)


def _plan(skeleton: Skeleton, spec: FeatureSpec, overrides: tuple, unmapped: Unmapped, layout: Layout) -> _Plan:
    """What one rig contributes to a feature set under a layout (its family's plan, cached)."""
    return _family_plan(family_of(spec), skeleton, spec, overrides, unmapped, layout)


def _columns(spec: FeatureSpec, plan: _Plan) -> list[str]:
    """A feature set's column names under a plan (its family's)."""
    return family_of(spec).columns(spec, plan)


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
    (``bodies``: each entry's own skeleton for ``est``, default ``skeleton``), by the set's family."""
    family = family_of(spec)
    if layout is None:
        layout = Layout("channels" if not spec.cross_skeleton else "own", skeleton.signature)
    if spec.cross_skeleton and (family.humanoid_one_rig or layout.mode == "canonical"):
        bm = _cached(skeleton, overrides)
        if not bm.humanoid:
            raise FeatureSetError(_not_humanoid(spec, [(skeleton, bm, None, 0)]))
    plan = _family_plan(family, skeleton, spec, overrides, unmapped, layout)
    _validate_energies(skeleton.signature, arrays, len(skeleton.channels))
    n = arrays["euler"].shape[0]
    w = _weights_of(list(bodies) if bodies is not None else [skeleton] * n, spec, plan, overrides)
    inputs = Inputs(
        arrays["euler"], arrays["quaternion"], arrays["mean_pose"], up, w, arrays.get("root"),
        arrays.get("mean_rotation"), arrays.get("heading"),
    )  # fmt: skip
    x = family.features(spec, plan, inputs)
    if family.notes is not None and n:
        extra = family.notes(spec, skeleton, plan, inputs)
        if extra:
            plan = replace(plan, notes=(*plan.notes, *extra))
    return x, family.columns(spec, plan), plan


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
    offered = family_of(spec).canonical_joints
    assert offered is not None, f"family {spec.family!r} has cross-skeleton sets but no canonical_joints"
    have = {}
    for sig in groups:
        skel = table.skeletons[sig]
        have[sig] = offered(skel, _cached(skel, overrides))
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
    one_rig = family_of(spec).humanoid_one_rig
    if spec.cross_skeleton and (one_rig or len(groups) > 1 or (layout and layout.mode == "canonical")):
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
    if not spec.cross_skeleton or len(table) == 0 or (
        not family_of(spec).humanoid_one_rig and len(table.groups()) == 1
    ):
        return table, everything, []  # e.g. a plus set compares one rig's own channels, whatever its body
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
