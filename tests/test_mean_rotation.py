"""The mean rotation matrix per joint: a mean pose without wrap-around (issue 7, section 5)."""

from __future__ import annotations

import dataclasses

import fmdistance
import numpy as np
import pytest
from conftest import cmu_files, needs_cmu
from fmdistance.datasets.synthetic import CLASSES, make_motion
from scipy.spatial.transform import Rotation


def reference_mean_rotation(m) -> np.ndarray:
    """scipy's rotation matrices of each joint's Euler angles (intrinsic, composition order), averaged."""
    skel = m.skeleton
    out = []
    for j in skel.joints:
        if not j.rotation_order:
            continue
        by_axis = {skel.channels[c].axis: c for c in j.columns if skel.channels[c].kind == "rotation"}
        cols = [by_axis[a.lower()] for a in j.rotation_order]
        angles = m.channels[:, cols]
        if skel.angle_unit == "rad":
            angles = np.degrees(angles)
        out.append(Rotation.from_euler(j.rotation_order.upper(), angles, degrees=True).as_matrix().mean(axis=0))
    return np.array(out)


@pytest.mark.parametrize("kind", CLASSES)
def test_matches_scipy_on_generated_takes(kind):
    m = make_motion(kind, seed=2)
    p = fmdistance.profile(m, skip_frames=0)
    np.testing.assert_allclose(p.mean_rotation, reference_mean_rotation(m), atol=1e-12)
    assert p.mean_rotation.shape == (len(p.rotation_joints), 3, 3)


def test_random_orders_and_large_angles():
    rng = np.random.default_rng(7)
    m = make_motion("walk", seed=1)
    data = m.channels.copy()
    rot = [i for i, c in enumerate(m.skeleton.channels) if c.kind == "rotation"]
    data[:, rot] = rng.uniform(-720, 720, size=(len(data), len(rot)))
    m = dataclasses.replace(m, channels=data)
    p = fmdistance.profile(m, skip_frames=0)
    np.testing.assert_allclose(p.mean_rotation, reference_mean_rotation(m), atol=1e-12)


def test_no_wrap_around_near_180_degrees():
    """The same physical angle written as +179 or -179 gives the same mean rotation."""
    m = make_motion("walk", seed=0)
    root = m.skeleton.joints[m.skeleton.root]
    col = [c for c in root.columns if m.skeleton.channels[c].kind == "rotation"][0]
    wobble = 3 * np.sin(np.arange(m.n_frames) / 7)
    a, b = m.channels.copy(), m.channels.copy()
    a[:, col] = 178 + wobble  # crosses 180
    b[:, col] = np.where(a[:, col] > 180, a[:, col] - 360, a[:, col])
    pa = fmdistance.profile(dataclasses.replace(m, channels=a), skip_frames=0)
    pb = fmdistance.profile(dataclasses.replace(m, channels=b), skip_frames=0)
    np.testing.assert_allclose(pa.mean_rotation, pb.mean_rotation, atol=1e-12)
    # starting on either side of the seam shifts the Euler mean by a full turn; the matrix does not care
    c = b.copy()
    c[:, col] = np.where(b[:, col] > 0, b[:, col] - 360, b[:, col])
    pc = fmdistance.profile(dataclasses.replace(m, channels=c), skip_frames=0)
    assert abs(pc.mean_pose[col] - pa.mean_pose[col]) == pytest.approx(360, abs=1e-6)
    np.testing.assert_allclose(pc.mean_rotation, pa.mean_rotation, atol=1e-12)


@needs_cmu
@pytest.mark.parametrize("path", cmu_files("asfamc/0[25]/*.amc")[:6], ids=lambda p: p.stem)
def test_streaming_file_matches_scipy_on_cmu(path):
    m = fmdistance.read(path, fps=120)
    p = fmdistance.profile(path, fps=120, skip_frames=0)
    np.testing.assert_allclose(p.mean_rotation, reference_mean_rotation(m), atol=1e-9)
