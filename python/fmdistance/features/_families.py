"""The registry of feature-set families: the one list that name parsing, the lists of set names (CLI help,
error messages), the computation (:mod:`fmdistance.features._compute`) and the documentation's families
table read. A new family is one module that builds a :class:`~._family.FeatureFamily` and one line in
:data:`FAMILIES` (or a call of :func:`register`).
"""

from __future__ import annotations

import numpy as np

from . import _marker, _paper, _plus_family, _rot_pos
from ._family import FeatureFamily
from ._spec import FeatureSetError, FeatureSpec
from ._spread import normalisation

__all__ = [
    "FAMILIES", "register", "unregister", "families", "by_name", "family_of", "parse_feature_set", "set_names",
    "forms", "help_text", "fit_scaling",
]  # fmt: skip

#: The families, in the order names are parsed and listed.
FAMILIES: tuple[FeatureFamily, ...] = (
    _paper.FAMILY,
    _rot_pos.FAMILY,
    _plus_family.PLUS,
    _plus_family.POSE,
    _plus_family.MOVE,
    _marker.FAMILY,
)

_REGISTRY: dict[str, FeatureFamily] = {}


def register(family: FeatureFamily) -> FeatureFamily:
    """Adds a family (after those registered); its names then parse and compute everywhere.

    Raises
    ------
    FeatureSetError
        When a family of that name is registered, or one of its set names is another family's.
    """
    if family.name in _REGISTRY:
        raise FeatureSetError(f"a feature-set family named {family.name!r} is registered already")
    taken = {n for f in _REGISTRY.values() for n in f.names}
    clash = [n for n in family.names if n in taken]
    if clash:
        raise FeatureSetError(f"family {family.name!r}: set names of another family: {', '.join(clash[:5])}")
    _REGISTRY[family.name] = family
    return family


def unregister(name: str) -> None:
    """Removes a family that :func:`register` added (a test's, a plug-in's)."""
    if any(f.name == name for f in FAMILIES):
        raise FeatureSetError(f"{name!r} is one of fmdistance's own families; it cannot be removed")
    _REGISTRY.pop(name, None)


for _f in FAMILIES:
    register(_f)


def families() -> tuple[FeatureFamily, ...]:
    """Every registered family, in registry order."""
    return tuple(_REGISTRY.values())


def by_name(name: str) -> FeatureFamily | None:
    """The family named ``name``, else None."""
    return _REGISTRY.get(name)


def family_of(spec: FeatureSpec) -> FeatureFamily:
    """The family that computes ``spec``."""
    family = _REGISTRY.get(spec.family)
    if family is None:
        raise FeatureSetError(f"feature set {spec.name!r} is of family {spec.family!r}, which is not registered")
    return family


def set_names(*, rotations: bool | None = None) -> tuple[str, ...]:
    """Every set name of every registered family, in registry order.

    Parameters
    ----------
    rotations : bool or None, default None
        True: only the families that compare joint rotations (rigs); False: only those that do not
        (marker sets); None: all.

    Returns
    -------
    tuple of str

    Examples
    --------
    >>> from fmdistance.features import set_names
    >>> names = set_names(rotations=True)
    >>> "61-LOG-cons-nqua-norm" in names, "plus-LOG-cons-nqua-norm" in names, any(n.startswith("M-") for n in names)
    (True, True, False)
    >>> set(set_names()) - set(names) == set(set_names(rotations=False))
    True
    """
    return tuple(n for f in _REGISTRY.values() if rotations is None or f.needs_rotations == rotations for n in f.names)


def forms() -> str:
    """The valid name forms, for error messages."""
    return "valid forms: " + "; ".join(f.forms for f in _REGISTRY.values())


def help_text() -> str:
    """The CLI help of a feature-set option: each family, its count and an example."""
    parts = [f"{f.name} ({len(f.names)}, e.g. {f.docs[0][1] if f.docs else f.names[0]})" for f in _REGISTRY.values()]
    return "feature set name, of a family: " + ", ".join(parts) + "; see the feature-sets guide"


def parse_feature_set(name: str | FeatureSpec) -> FeatureSpec:
    """Parses a feature-set name into a :class:`FeatureSpec`, asking each registered family in turn.

    Parameters
    ----------
    name : str or FeatureSpec
        One of the registered families' names (:func:`set_names`; case matters for the parts:
        ``LOG``, ``cons``...), e.g. one of :data:`~fmdistance.features.FEATURE_SETS`.

    Returns
    -------
    FeatureSpec

    Raises
    ------
    FeatureSetError
        For a name that no family has, with the valid forms in the message.

    Examples
    --------
    >>> parse_feature_set("3-LOG-est-nqua-norm").kind
    'body_part'
    >>> try:
    ...     parse_feature_set("61-LOG-cons-nqua")
    ... except FeatureSetError as e:
    ...     print(e)  # doctest: +ELLIPSIS
    unknown feature set '61-LOG-cons-nqua': valid forms: '<3|4|29|31|59|61|62>-<LOG|LIN>-...
    """
    if isinstance(name, FeatureSpec):
        return name
    if not isinstance(name, str):
        raise FeatureSetError(f"a feature set is named by a string, got {type(name).__name__} {name!r}; {forms()}")
    for family in _REGISTRY.values():
        try:
            spec = family.parse(name.strip())
        except FeatureSetError as e:
            raise FeatureSetError(f"unknown feature set {name!r}: {e}; {forms()}") from None
        if spec is not None:
            return spec
    raise FeatureSetError(f"unknown feature set {name!r}: {forms()}")


def fit_scaling(spec: FeatureSpec, x: np.ndarray, columns) -> tuple[np.ndarray, np.ndarray]:
    """``(mean, scale)`` of a set fitted on feature rows ``x``: its family's own (the plus blocks balanced),
    else the z-scaling for ``norm`` and nothing (0, 1) for ``unnorm``; features are ``(x - mean) / scale``."""
    family = family_of(spec)
    if family.scaling is not None:
        return family.scaling(x, columns, spec.normalized)
    if spec.normalized:
        return normalisation(x)
    return np.zeros(x.shape[1]), np.ones(x.shape[1])
