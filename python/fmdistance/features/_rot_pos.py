"""The ``ROT-POS`` sets (beyond the paper): ``ROT-POS-<norm|unnorm>``, the mean pose without wrap-around,
each rotating joint's mean rotation matrix (9 numbers per joint, from the profile's ``mean_rotation``).
Not in the paper, so not in :data:`~fmdistance.features.FEATURE_SETS` or the sweep; like the per-channel
sets, it compares one rig only.
"""

from __future__ import annotations

import numpy as np

from ..motion import Skeleton
from ._family import FeatureFamily, Inputs
from ._layout import Layout, Unmapped, _Plan, rotation_columns
from ._spec import FeatureSetError, FeatureSpec

__all__ = ["FAMILY", "ROT_POS_SETS"]

#: The mean pose without wrap-around: each joint's mean rotation matrix (9 numbers per joint, from
#: the profile's ``mean_rotation``); not in the paper, so not in :data:`FEATURE_SETS` or the sweep.
ROT_POS_SETS: tuple[str, ...] = ("ROT-POS-norm", "ROT-POS-unnorm")


def parse(name: str) -> FeatureSpec | None:
    if name not in ROT_POS_SETS:
        return None
    return FeatureSpec(name, 9, "RPOS", None, None, name.endswith("-norm"), "rot-pos", "per_channel", False)


def plan(skeleton: Skeleton, spec: FeatureSpec, overrides: tuple, unmapped: Unmapped, layout: Layout) -> _Plan:
    chans = skeleton.channels
    rot_cols = rotation_columns(skeleton)
    return _Plan(rot_cols, tuple(chans[i].name for i in rot_cols), tuple(chans[i].joint for i in rot_cols),
                 (None, None, None), ("", "", ""), (), None, None, ())  # fmt: skip


def columns(spec: FeatureSpec, plan: _Plan) -> list[str]:
    joints = list(dict.fromkeys(plan.rot_joints))
    return [f"{j}.R{r}{c}" for j in joints for r in range(3) for c in range(3)]


def features(spec: FeatureSpec, plan: _Plan, inputs: Inputs) -> np.ndarray:
    if inputs.mean_rotation is None:
        raise FeatureSetError(
            f"{spec.name} needs each entry's mean rotation matrices (EnergyProfile.mean_rotation): profile the "
            "takes again, or index the library again (libraries written before fmdistance kept them lack them)"
        )
    return inputs.mean_rotation


FAMILY = FeatureFamily(
    name="rot-pos",
    source="beyond the paper",
    forms="beyond the paper 'ROT-POS-<norm|unnorm>'",
    names=ROT_POS_SETS,
    parse=parse,
    plan=plan,
    columns=columns,
    features=features,
    needs=("mean_rotation",),
    docs=(("ROT-POS", "ROT-POS-norm", "each joint's mean rotation matrix (no wrap-around)"),),
)
