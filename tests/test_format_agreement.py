"""The same CMU trial as AMC and as BVH gives the same per-joint quaternion energies.

CMU's BVH conversions bake each bone's ASF axis into the joint rotation
(R_bvh = C R_amc C^-1), so Euler-angle energies differ but the angular speed
of a joint does not. For 1- and 3-DOF joints the projection on the DOF axes
keeps all of |w|^2 and the two formats agree to the precision of the BVH text
(4 decimals); for the AMC's 2-DOF joints the projection drops the off-axis part
of w, so the AMC energy is a little lower. The BVH's first frame is a T-pose
and is skipped.
"""

from __future__ import annotations

import warnings

import fmdistance
import numpy as np
import pytest
from conftest import DATA, needs_cmu

CMU_TO_BVH = {
    "root": "Hips", "lhipjoint": "LHipJoint", "lfemur": "LeftUpLeg", "ltibia": "LeftLeg", "lfoot": "LeftFoot",
    "ltoes": "LeftToeBase", "rhipjoint": "RHipJoint", "rfemur": "RightUpLeg", "rtibia": "RightLeg",
    "rfoot": "RightFoot", "rtoes": "RightToeBase", "lowerback": "LowerBack", "upperback": "Spine",
    "thorax": "Spine1", "lowerneck": "Neck", "upperneck": "Neck1", "head": "Head", "lclavicle": "LeftShoulder",
    "lhumerus": "LeftArm", "lradius": "LeftForeArm", "lwrist": "LeftHand", "lhand": "LeftFingerBase",
    "lfingers": "LeftHandIndex1", "lthumb": "LThumb", "rclavicle": "RightShoulder", "rhumerus": "RightArm",
    "rradius": "RightForeArm", "rwrist": "RightHand", "rhand": "RightFingerBase", "rfingers": "RightHandIndex1",
    "rthumb": "RThumb",
}  # fmt: skip


def _pairs():
    if not DATA.is_dir():
        return []
    out = []
    for amc in sorted(DATA.glob("asfamc/*/*.amc")):
        bvh = DATA / "bvh" / amc.parent.name / (amc.stem + ".bvh")
        if bvh.exists() and (amc.parent / f"{amc.parent.name}.asf").exists():
            out.append((amc, bvh))
    return out


def joint_agreement(amc, bvh):
    """Signed relative differences (AMC - BVH) / BVH per joint, split by the AMC joint's DOF count."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        a = fmdistance.profile(amc, fps=120)
    b = fmdistance.profile(bvh, skip_frames=1)
    assert a.n_frames == b.n_frames
    ja, jb = a.joint_energies("quaternion"), b.joint_energies("quaternion")
    dof = {}
    for c in a.channels:
        if c.kind == "rotation":
            dof[c.joint] = dof.get(c.joint, 0) + 1
    scale = max(jb.values())
    rel = {1: [], 2: [], 3: []}
    for joint, e in ja.items():
        other = jb[CMU_TO_BVH[joint]]
        rel[dof[joint]].append((e - other) / max(other, 1e-6 * scale))
    return a, b, rel


@needs_cmu
@pytest.mark.parametrize("amc,bvh", _pairs(), ids=lambda p: p.stem)
def test_amc_and_bvh_quaternion_energies_agree(amc, bvh):
    a, b, rel = joint_agreement(amc, bvh)
    assert max(abs(r) for r in rel[1] + rel[3]) < 2e-3, rel
    # 2-DOF joints lose the off-axis part of w: never more energy than the BVH (to its text precision),
    # and on a moving take some of them visibly less
    assert max(rel[2]) < 2e-3, rel[2]
    assert min(rel[2]) < -1e-3, rel[2]
    # root translation is the same data in both files
    np.testing.assert_allclose(
        [a.root_horizontal, a.root_vertical], [b.root_horizontal, b.root_vertical], rtol=1e-3, atol=1e-6
    )
