"""The copies in a library: candidates from the energy features, confirmed frame by frame.

Stages (each one a general rule from the motion, none tuned to a library):

1. **Candidates.** Entries whose stored energy profiles are identical (a hash of the profile arrays)
   are candidates for exact copies. The other candidates come from the nearest-neighbour search
   (:func:`~fmdistance.search.nearest`, never all pairs): an entry's ``k`` nearest neighbours under the
   feature set, kept when their distance is below ``candidate_ratio`` times the library's *typical*
   neighbour distance (the median over entries of the distance to the ``k``-th neighbour; a copy is
   far closer than that). Mirrored copies are found the same way with each entry's left and right
   channels swapped (a mirror image has the energies of the other side). Trimmed copies come from
   the subsequence search (:class:`~fmdistance.subsequence.WindowSearch`, where the library has its
   window profiles): an entry's best windows of other, longer takes, kept under the same ratio of the
   typical best-window distance.
2. **Confirmation.** Both takes are read again and compared frame by frame
   (:mod:`fmdistance.duplicates._frames`): the frame error at the best offset, as they are and
   mirrored. A pair is a copy when its frame error is at most ``copy_tolerance``, a near duplicate
   when at most ``near_tolerance``, within ``copy_tolerance`` once re-timed (dynamic time warping
   within 0.1 s, :func:`~fmdistance.duplicates._frames.warped_error`: other performances of one action
   by one actor drift further) and the two cover one another (a short piece may resemble a stretch
   of any long take of the same action: a piece must be a copy); otherwise it is no copy, however
   close its energies.
3. **Kind.** ``exact`` (the decoded motions hash the same), else ``mirror`` (the mirror image matches
   better), ``trim`` (one take is a piece of the other: the shorter covers less than
   ``1 - trim_fraction`` of the longer; with its offset), ``rate`` (other frame rates), ``format``
   (other file formats), ``rig`` (another skeleton: other joints, names or bone lengths), else
   ``near``. Copies are grouped by connected pairs.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd

from ..errors import FMDistanceError
from ._candidates import _fit, candidate_pairs, count_copies, mirror_table, profile_hashes, with_copy_groups  # noqa: F401
from ._confirm import _components, _confirm, _confirm_pair, _group, _kind, _row, _Tracks, _window_candidates  # noqa: F401
from ._report import DEFAULTS, KINDS, MAX_CLOSURE, NEAR_ZERO, RETIMED, WINDOW_LIMIT, DuplicateReport, Progress  # noqa: F401

__all__ = ["KINDS", "DEFAULTS", "DuplicateReport", "find_duplicates", "profile_hashes", "count_copies",
           "mirror_table", "candidate_pairs", "with_copy_groups"]  # fmt: skip


def find_duplicates(
    library,
    *,
    kinds=KINDS,
    feature_set: str | None = None,
    k: int = DEFAULTS["k"],
    candidate_ratio: float = DEFAULTS["candidate_ratio"],
    copy_tolerance: float = DEFAULTS["copy_tolerance"],
    near_tolerance: float = DEFAULTS["near_tolerance"],
    trim_fraction: float = DEFAULTS["trim_fraction"],
    windows: bool | None = None,
    body_map=None,
    progress: Progress | None = None,
) -> DuplicateReport:
    """The copies of a library, grouped, each pair with its kind and evidence.

    Parameters
    ----------
    library : path-like or Library
    kinds : iterable of str
        The kinds to report (:data:`KINDS`).
    feature_set : str, optional
        The feature space of the candidate search (default: the library's default set, as ``search``'s).
    k : int
        Neighbours per entry in the candidate search (and the neighbour of the typical distance).
    candidate_ratio : float
        Candidates are nearer than this times the typical neighbour distance.
    copy_tolerance, near_tolerance : float
        Largest frame error of a copy, and of a near duplicate (module documentation).
    trim_fraction : float
        A pair is a trimmed copy when the shorter take covers less than ``1 - trim_fraction`` of the longer.
    windows : bool, optional
        Also look for trimmed copies with the subsequence search (where the library has windows); default:
        up to :data:`WINDOW_LIMIT` entries.
    body_map
        As for :class:`~fmdistance.search.MotionSearch`.
    progress : callable, optional
        ``progress(stage, done, total)``.

    Returns
    -------
    DuplicateReport
    """
    from ..library import Library  # lazy: loads pyarrow

    kinds = tuple(kinds)
    bad = [x for x in kinds if x not in KINDS]
    if bad:
        raise FMDistanceError(f"unknown kind(s) {', '.join(bad)}: choose among {', '.join(KINDS)}")
    for name, v in (("candidate_ratio", candidate_ratio), ("copy_tolerance", copy_tolerance),
                    ("near_tolerance", near_tolerance)):  # fmt: skip
        if not (isinstance(v, int | float) and np.isfinite(v) and v > 0):
            raise FMDistanceError(f"{name} must be a positive number, got {v!r}")
    if near_tolerance < copy_tolerance:
        raise FMDistanceError(
            f"near_tolerance ({near_tolerance:g}) must be at least copy_tolerance ({copy_tolerance:g})"
        )
    if not 0 <= trim_fraction < 1:
        raise FMDistanceError(f"trim_fraction must be in [0, 1), got {trim_fraction!r}")
    say = progress or (lambda *a: None)
    lib = library if isinstance(library, Library) else Library.open(library)
    table = lib.table()
    meta = table.meta.reset_index(drop=True)
    notes: list[str] = []
    if len(table) < 2:
        raise FMDistanceError(f"{lib.path}: {len(table)} entries; duplicates need at least 2")

    from ..features import default_feature_set  # lazy: 14 more modules at import

    feature_set = feature_set or default_feature_set(table)
    say("candidates: identical profiles", 0, None)
    h = profile_hashes(table)
    cand: dict[tuple[int, int], dict[str, Any]] = {}
    first: dict[str, int] = {}
    for i, v in enumerate(h):
        if v in first:
            cand[(first[v], i)] = {"distance": 0.0, "mirrored": False, "source": "profile hash"}
        else:
            first[v] = i
    say("candidates: nearest neighbours", 0, None)
    pairs, typical, n_notes = candidate_pairs(table, feature_set=feature_set, k=k, candidate_ratio=candidate_ratio,
                                              mirror=True, body_map=body_map)  # fmt: skip
    notes += n_notes
    for a, b, d, mir in pairs[["a", "b", "distance", "mirrored"]].itertuples(index=False):
        cand.setdefault((int(a), int(b)), {"distance": float(d), "mirrored": bool(mir), "source": "neighbours"})
    if windows is None and len(table) > WINDOW_LIMIT:
        notes.append(f"{len(table)} entries: no subsequence search for trimmed copies (more than {WINDOW_LIMIT}; "
                     "--windows runs it): trimmed copies only among the nearest neighbours")  # fmt: skip
        windows = False
    if (windows is None or windows) and "trim" in kinds:
        for key, v in _window_candidates(lib, table, feature_set, k, candidate_ratio, trim_fraction, say,
                                         notes).items():  # fmt: skip
            cand.setdefault(key, v)

    tracks = _Tracks(meta, body_map)
    tol = {"copy": copy_tolerance, "near": near_tolerance, "trim": trim_fraction}
    rows: dict[tuple[int, int], dict[str, Any]] = {}
    seen: list[dict] = []
    keys = sorted(cand)
    for n_done, key in enumerate(keys):
        say("confirming frame by frame", n_done, len(keys))
        r = _confirm(key, cand[key], tracks, meta, typical, tol, notes, seen)
        if r is not None:
            rows[key] = r
    say("confirming frame by frame", len(keys), len(keys))
    # copies of one take are copies of one another: every other pair of a group is checked too
    checked = set(keys)
    more = []
    for members in _components(list(rows)).values():
        if len(members) > MAX_CLOSURE:
            notes.append(f"a group of {len(members)} copies: only its candidate pairs were checked")
            continue
        more += [(a, b) for i, a in enumerate(members) for b in members[i + 1 :] if (a, b) not in checked]
    for n_done, key in enumerate(more):
        say("checking the rest of each group", n_done, len(more))
        r = _confirm(key, {"distance": np.nan, "mirrored": False, "source": "group"}, tracks, meta, typical, tol,
                     notes, seen)  # fmt: skip
        if r is not None:
            rows[key] = r
    rows = [rows[k] for k in sorted(rows)]
    n_checked = len(keys) + len(more)
    cols = ["kind", "a", "b", "name_a", "name_b", "path_a", "path_b", "distance", "frame_error", "offset_s",
            "mirrored", "evidence"]  # fmt: skip
    out = pd.DataFrame(rows, columns=cols)
    out = out[out["kind"].isin(kinds)].reset_index(drop=True)
    out, groups = _group(out, meta)
    thresholds = {"feature_set": feature_set, "k": int(k), "candidate_ratio": float(candidate_ratio),
                  "typical_distance": typical, "copy_tolerance": float(copy_tolerance),
                  "near_tolerance": float(near_tolerance), "trim_fraction": float(trim_fraction)}  # fmt: skip
    return DuplicateReport(pairs=out, groups=groups, thresholds=thresholds, checked=n_checked, notes=notes,
                           candidates=pd.DataFrame(seen, columns=["a", "b", "source", "distance", "frame_error",
                                                                  "kind"]))  # fmt: skip


