"""The default feature set of a library: one rule for every command, the web app and the API.

* A library of **one rig** (one skeleton signature): :data:`DEFAULT_FEATURE_SET`, the paper's best
  (61-LOG-cons-nqua-norm), which compares channel by channel.
* A library of **several rigs**: :data:`MIXED_RIG_FEATURE_SET`, the per-joint set 31-LOG-est-qua-norm
  (3.98% in the paper's Table 2, against 3.10% for its best per-joint set 31-LOG-cons-qua-norm), which
  compares the canonical joints every humanoid rig has through the body map. Its quaternion energies do
  not depend on a rig's Euler rotation order, and its ``est`` weights come from the body segments each
  joint moves, so near-still joints (fingers, toes, the neck), whose energies depend most on the
  pipeline (rate, noise, fit), weigh least: the same trial from CMU's AMC, its BVH and a 30 fps copy
  in metres finds its counterpart first in 97.6-100% of cases, against 95.1-100% under cons
  (``bench/bench_pipelines.py``). Takes
  that are not humanoid are left out of it, with a note
  (:func:`~fmdistance.features.select_entries`); a per-channel set still compares them within their
  own rig.
"""

from __future__ import annotations

from collections.abc import Iterable

__all__ = ["DEFAULT_FEATURE_SET", "MIXED_RIG_FEATURE_SET", "default_feature_set", "default_note"]

#: The paper's best feature set: the default for a library of one rig.
DEFAULT_FEATURE_SET = "61-LOG-cons-nqua-norm"
#: The default for a library of several rigs (a per-joint set with body weights: module doc).
MIXED_RIG_FEATURE_SET = "31-LOG-est-qua-norm"


def _signatures(data) -> list[str]:
    meta = getattr(data, "meta", None)
    if meta is not None:
        return [str(s) for s in meta["skeleton"].unique()] if "skeleton" in meta else []
    return list(dict.fromkeys(str(s) for s in data))


def default_feature_set(data: Iterable[str] | object) -> str:
    """The default feature set of a library (module documentation).

    Parameters
    ----------
    data : ProfileTable or iterable of str
        The library's table, or its entries' skeleton signatures.

    Examples
    --------
    >>> default_feature_set(["a1", "a1"]), default_feature_set(["a1", "b2"])
    ('61-LOG-cons-nqua-norm', '31-LOG-est-qua-norm')
    """
    return DEFAULT_FEATURE_SET if len(_signatures(data)) <= 1 else MIXED_RIG_FEATURE_SET


def default_note(data) -> str | None:
    """What the default chose and why, for a library of several rigs (None for one rig).

    >>> default_note(["a1", "b2"])[:60]
    'the library holds 2 rigs (skeleton signatures): compared und'
    """
    n = len(_signatures(data))
    if n <= 1:
        return None
    return (
        f"the library holds {n} rigs (skeleton signatures): compared under {MIXED_RIG_FEATURE_SET}, the default "
        "for several rigs (canonical joints through the body map); per-channel sets such as "
        f"{DEFAULT_FEATURE_SET} compare one rig: pick it with --skeleton SIGNATURE"
    )
