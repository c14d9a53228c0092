"""The root's motion in the body's heading frame, from the single pass (issue 10's ROOT block, core part)."""

from __future__ import annotations

import dataclasses

import fmdistance
import naive
import numpy as np
import pytest
from conftest import cmu_files, needs_cmu
from fmdistance.datasets.synthetic import CLASSES, make_motion
from fmdistance.rig import lateral_axis, root_chain, side_of


def check_against_reference(m, p, up="y"):
    chain = root_chain(m.skeleton)
    lat = lateral_axis(m.skeleton, chain, up)
    data = m.channels[p.skipped_frames :]
    vel, frame = naive.heading_stats(data, m.skeleton, chain.joints, lat.axis, "xyz".index(up), 1 / m.fps)
    vel = naive.heading_in_body_heights(vel, p.body_height)  # lengths in body heights
    np.testing.assert_allclose(p.heading.as_array()[:8], vel, rtol=1e-7, atol=1e-7)
    np.testing.assert_allclose(p.heading.as_array()[8:], frame, rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("kind", CLASSES)
def test_matches_the_reference_on_generated_takes(kind):
    m = make_motion(kind, seed=11)
    p = fmdistance.profile(m)
    assert p.heading is not None and p.heading.signed
    check_against_reference(m, p)


def turning_walk(sign: float, seed: int = 0):
    """A walk whose root turns steadily: yaw about y and a path that follows it."""
    m = make_motion("walk", seed=seed)
    skel, data = m.skeleton, m.channels.copy()
    root = skel.joints[skel.root]
    cols = {skel.channels[c].kind[0] + skel.channels[c].axis: c for c in root.columns}
    t = np.arange(m.n_frames) / m.fps
    yaw = sign * 30.0 * t  # degrees
    speed = 100.0
    dx = speed * np.sin(np.radians(yaw)) / m.fps
    dz = speed * np.cos(np.radians(yaw)) / m.fps
    data[:, cols["tx"]] = np.cumsum(dx)
    data[:, cols["tz"]] = np.cumsum(dz)
    data[:, cols["ry"]] = yaw
    return dataclasses.replace(m, channels=data)


def test_turning_left_and_right_have_opposite_yaw_rates():
    left = fmdistance.profile(turning_walk(+1.0))
    right = fmdistance.profile(turning_walk(-1.0))
    assert left.heading.yaw_rate == pytest.approx(30.0, rel=0.05)
    assert right.heading.yaw_rate == pytest.approx(-30.0, rel=0.05)
    # both walk forward at the same speed in their own heading frame
    h = left.body_height  # lengths in body heights
    assert h is not None and h == right.body_height
    np.testing.assert_allclose(left.heading.velocity, right.heading.velocity * [-1, 1, 1], atol=2.0 / h)
    assert left.heading.velocity[2] == pytest.approx(100.0 / h, rel=0.05)
    # energy alone cannot tell them apart
    np.testing.assert_allclose(left.euler, right.euler, rtol=0.2, atol=1.0)
    check_against_reference(turning_walk(+1.0), left)


def test_walking_backwards_is_negative_forward_velocity():
    m = turning_walk(0.0)
    back = m.channels.copy()
    skel = m.skeleton
    tz = [c for c in skel.joints[skel.root].columns if skel.channels[c].name.endswith("tz")][0]
    back[:, tz] = -back[:, tz]
    p = fmdistance.profile(m)
    fwd = p.heading.velocity[2]
    bwd = fmdistance.profile(dataclasses.replace(m, channels=back)).heading.velocity[2]
    assert fwd == pytest.approx(-bwd, rel=1e-6) and fwd * p.body_height > 50


def test_sides_by_name():
    assert [side_of(n) for n in ("mixamorig:LeftUpLeg", "left_hip", "Bip01 R Thigh", "UpperLeg_L", "lhumerus")] == [
        1, 1, -1, 1, 1,
    ]  # fmt: skip
    assert side_of("Hips") == 0 and side_of("Spine1") == 0


def test_no_heading_on_a_rig_without_sides(tmp_path):
    text = (
        "HIERARCHY\nROOT Body\n{\n\tOFFSET 0 0 0\n\tCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation"
        " Yrotation\n\tEnd Site\n\t{\n\t\tOFFSET 0 10 0\n\t}\n}\nMOTION\nFrames: 20\nFrame Time: 0.0333333\n"
        + "\n".join(" ".join(str(float(i + j)) for j in range(6)) for i in range(20))
        + "\n"
    )
    path = tmp_path / "stick.bvh"
    path.write_text(text)
    p = fmdistance.profile(path)
    assert p.heading is None and p.heading_source == ""


@needs_cmu
@pytest.mark.parametrize("stem", ["02_01", "05_02", "16_15"])
def test_amc_and_bvh_of_one_trial_give_one_heading(stem, cmu_data):
    amc = cmu_files(f"asfamc/*/{stem}.amc")
    bvh = cmu_files(f"bvh/*/{stem}.bvh")
    if not amc or not bvh:
        pytest.skip(f"{stem} is not here in both formats")
    a = fmdistance.profile(amc[0], fps=120)
    b = fmdistance.profile(bvh[0])
    np.testing.assert_allclose(a.heading.as_array(), b.heading.as_array(), rtol=2e-3, atol=2e-3)
    check_against_reference(fmdistance.read(amc[0], fps=120), a)
