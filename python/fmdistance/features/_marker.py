"""The marker sets (for C3D takes, beyond the paper): ``M-<LOG|LIN>-<norm|unnorm>``, the paper's method on
points. Per joint with translation channels (a C3D marker), the energy of its horizontal speed (the two
axes across the ground) and of its vertical speed (along the entry's ``up_axis``), ``log(x + 1)`` for
LOG. Columns are ``<marker>.horizontal`` and ``<marker>.vertical``; like the per-channel sets they compare
entries of one skeleton signature (one marker set, matched by label) only.
"""

from __future__ import annotations

import re

import numpy as np

from ..motion import Skeleton
from ._family import FeatureFamily, Inputs
from ._layout import _AXES, Layout, Unmapped, _Plan
from ._spec import FeatureSetError, FeatureSpec

__all__ = ["FAMILY", "MARKER_SETS"]

#: The marker sets: per joint with translation channels (a C3D marker), the energies of its
#: horizontal and vertical speed (log(x + 1) for LOG); entries of one marker set only.
MARKER_SETS: tuple[str, ...] = ("M-LOG-norm", "M-LOG-unnorm", "M-LIN-norm", "M-LIN-unnorm")
_MARKER = re.compile(r"^M-(?P<transform>LOG|LIN)-(?P<norm>norm|unnorm)$")


def parse(name: str) -> FeatureSpec | None:
    mk = _MARKER.match(name)
    if mk is None:
        return None
    return FeatureSpec(mk.group(0), 0, mk["transform"], None, None, mk["norm"] == "norm", "marker", "marker", False)


def plan(skeleton: Skeleton, spec: FeatureSpec, overrides: tuple, unmapped: Unmapped, layout: Layout) -> _Plan:
    points: dict[str, dict[str, int]] = {}
    for i, c in enumerate(skeleton.channels):
        if c.kind == "translation":
            points.setdefault(c.joint, {})[c.axis] = i
    if not points:
        raise FeatureSetError(
            f"{spec.name} needs joints with translation channels; skeleton {skeleton.signature} has none"
        )
    cols = np.array([[p.get(a, -1) for a in _AXES] for p in points.values()], dtype=int)
    empty = np.zeros(0, dtype=int)
    return _Plan(empty, (), (), (None, None, None), ("", "", ""), (), None, None, (), cols, tuple(points))


def columns(spec: FeatureSpec, plan: _Plan) -> list[str]:
    return [f"{p}.{part}" for p in plan.point_names for part in ("horizontal", "vertical")]


def features(spec: FeatureSpec, plan: _Plan, inputs: Inputs) -> np.ndarray:
    euler, n = inputs.euler, inputs.n
    assert plan.point_cols is not None
    pc = plan.point_cols
    e = np.where(pc >= 0, euler[:, np.maximum(pc, 0)], 0.0)  # (n, P, 3)
    up_index = np.array([_AXES.index(u) for u in inputs.up], dtype=int)
    vertical = np.take_along_axis(e, up_index[:, None, None].repeat(e.shape[1], axis=1), axis=2)[..., 0]
    horizontal = e.sum(axis=2) - vertical
    x = np.stack([horizontal, vertical], axis=2).reshape(n, -1)
    return np.log1p(x) if spec.log else x


FAMILY = FeatureFamily(
    name="marker",
    source="beyond the paper",
    forms="for markers 'M-<LOG|LIN>-<norm|unnorm>'",
    names=MARKER_SETS,
    parse=parse,
    plan=plan,
    columns=columns,
    features=features,
    needs=("euler",),
    needs_rotations=False,
    docs=(("M", "M-LOG-norm", "per marker (a joint with translation channels, such as a C3D point) the energy of "
           "its horizontal and of its vertical speed; on the CMU skeleton only the root has them"),),
)
