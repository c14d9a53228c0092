"""The Rust profile agrees with the NumPy reference (tests/naive.py) on random and real motions.

On the CMU files the reference takes its channel layout and rotation orders from the file text
itself (naive.bvh_layout, naive.asf_layout), not from the product's skeleton, so an axis-order
bug in the readers cannot be copied into the reference.
"""

from __future__ import annotations

import math
import warnings

import fmdistance
import naive
import numpy as np
import pytest
from conftest import cmu_files, needs_cmu
from fmdistance import _core

RTOL = 1e-9


def assert_close(fast, ref, *, what=""):
    """Relative 1e-9 per value; values far below the vector's scale get an absolute floor
    of 1e-12 of it (an energy of 1e-20 next to 1e4 has no meaningful relative error)."""
    fast = np.asarray(fast, dtype=float)
    ref = np.asarray(ref, dtype=float)
    scale = np.max(np.abs(ref)) if ref.size else 0.0
    np.testing.assert_allclose(fast, ref, rtol=RTOL, atol=1e-12 * scale, err_msg=what)


def in_body_heights(ref: dict, rotation, fast) -> dict:
    """The reference's translation channels in the profile's body heights (energies / h^2, means / h)."""
    trans = ~np.asarray(rotation, dtype=bool)
    out = dict(ref)
    for key in ("euler", "quaternion"):
        out[key] = naive.in_body_heights(ref[key], trans, fast.body_height)
    out["mean"] = naive.in_body_heights(ref["mean"], trans, fast.body_height, power=1)
    return out


def random_case(rng, n_frames, k_joints):
    """A random skeleton layout: root translation + joints with 1-3 axes in random orders."""
    cols = []  # (rotation?, scale)
    joints = []
    for _ in range(3):
        cols.append((False, 1.0))
    for _ in range(k_joints):
        n_axes = int(rng.integers(1, 4))
        axes = list(rng.permutation(3)[:n_axes])
        rad = rng.random() < 0.3
        spec = []
        for a in axes:
            spec.append((int(a), len(cols)))
            cols.append((True, math.degrees(1.0) if rad else 1.0))
        joints.append(spec)
    rotation = [c[0] for c in cols]
    scale = [c[1] for c in cols]
    k = len(cols)
    t = np.arange(n_frames)[:, None]
    x = rng.normal(0, 30, size=(1, k)) + rng.normal(0, 3, size=(n_frames, k)).cumsum(axis=0) * 0.3
    x += 20 * np.sin(t * rng.uniform(0.01, 0.3, size=(1, k)))
    # some channels constant, some wrapping around +-180 (in their own unit)
    x[:, rng.integers(0, k)] = rng.normal()
    w = [i for i in range(k) if rotation[i]]
    if w:
        c = int(rng.choice(w))
        deg = (170 + 7.0 * np.arange(n_frames) + 180) % 360 - 180
        x[:, c] = deg / scale[c]
    for i in range(k):
        if rotation[i] and scale[i] != 1.0:
            x[:, i] = np.radians(x[:, i])
    return x, rotation, scale, joints


@pytest.mark.parametrize("time_base", ["seconds", "paper"])
@pytest.mark.parametrize("n_frames", [6, 7, 8, 13, 26, 200, 2000])
@pytest.mark.parametrize("seed", range(4))
def test_random_motions_match_reference(n_frames, seed, time_base):
    rng = np.random.default_rng(seed * 1000 + n_frames)
    x, rotation, scale, joints = random_case(rng, n_frames, int(rng.integers(1, 8)))
    dt = 1.0 / float(rng.choice([24, 30, 60, 120]))
    fast = _core.profile_array(np.ascontiguousarray(x), rotation, scale, joints, dt, 0, True, time_base=time_base)
    ref = naive.profile(x, rotation, scale, joints, dt, time_base=time_base)
    assert fast["n_frames"] == n_frames
    assert fast["window"] == len(naive.smoothing_kernel(dt, time_base))
    assert fast["n_velocities"] == max(n_frames - fast["window"], 0)
    for key in ("euler", "quaternion", "mean", "curves_euler", "curves_quaternion"):
        assert_close(fast[key], ref[key], what=key)


def test_skip_frames_equals_slicing():
    rng = np.random.default_rng(5)
    x, rotation, scale, joints = random_case(rng, 50, 4)
    a = _core.profile_array(np.ascontiguousarray(x), rotation, scale, joints, 0.01, 7, False)
    b = _core.profile_array(np.ascontiguousarray(x[7:]), rotation, scale, joints, 0.01, 0, False)
    for key in ("euler", "quaternion", "mean"):
        np.testing.assert_array_equal(a[key], b[key])


def test_least_squares_equals_closed_form():
    """The paper's least-squares angular velocity equals 2 vec(dq q*) for unit quaternions."""
    rng = np.random.default_rng(0)
    q = rng.normal(size=(500, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    q2 = q + 0.01 * rng.normal(size=q.shape)
    q2 /= np.linalg.norm(q2, axis=1, keepdims=True)
    dq = (q2 - q) * 120
    np.testing.assert_allclose(naive.omega_least_squares(q, dq), naive.omega_closed_form(q, dq), rtol=1e-10, atol=1e-10)


def test_single_axis_rotation_quaternion_equals_euler():
    t = np.arange(400)
    x = np.c_[40 * np.sin(t / 30.0)]
    r = _core.profile_array(x, [True], [1.0], [[(0, 0)]], 1 / 120, 0, False)
    assert r["quaternion"][0] == pytest.approx(r["euler"][0], rel=1e-3)


@pytest.mark.parametrize("time_base", ["seconds", "paper"])
def test_constant_motion_has_zero_energy(time_base):
    x = np.tile(np.array([1.0, -170.0, 179.9, 0.0]), (40, 1))
    spec = ([False, True, True, True], [1.0] * 4, [[(0, 1), (1, 2), (2, 3)]], 0.01, 0, False)
    r = _core.profile_array(x, *spec, time_base=time_base)
    assert r["n_velocities"] > 0
    assert np.all(r["euler"] == 0) and np.all(r["quaternion"] == 0)


@needs_cmu
@pytest.mark.parametrize("path", cmu_files("bvh/*/*.bvh"), ids=lambda p: p.name)
def test_cmu_bvh_matches_reference(path):
    m = fmdistance.read(path)
    data = naive.read_bvh_data(path)
    np.testing.assert_array_equal(m.channels, data)
    rotation, scale, joints = naive.bvh_layout(path)
    fast = fmdistance.profile(path)  # streaming from the file, the leading T-pose dropped
    assert fast.skipped_frames >= (0 if path.stem == "35_29" else 1)  # 35_29: see tests/test_bindpose.py
    ref = naive.profile(data[fast.skipped_frames :], rotation, scale, joints, 1 / m.fps)
    ref = in_body_heights(ref, rotation, fast)
    assert_close(fast.euler, ref["euler"], what="euler")
    assert_close(fast.quaternion, ref["quaternion"], what="quaternion")
    assert_close(fast.mean_pose, ref["mean"], what="mean")


@needs_cmu
@pytest.mark.parametrize("path", cmu_files("asfamc/*/*.amc"), ids=lambda p: p.name)
def test_cmu_amc_matches_reference(path):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        m = fmdistance.read(path, fps=120)
        fast = fmdistance.profile(path, fps=120)
    asf = path.parent / f"{path.stem.split('_')[0]}.asf"
    if not asf.is_file():  # read with the standard CMU layout, which every subject's ASF has
        asf = sorted(path.parents[1].glob("*/*.asf"))[0]
    layout, rotation, scale, joints = naive.asf_layout(asf)
    data = naive.read_amc_data(path, layout)
    np.testing.assert_array_equal(m.channels, data)
    ref = in_body_heights(naive.profile(data, rotation, scale, joints, 1 / 120), rotation, fast)
    assert_close(fast.euler, ref["euler"], what="euler")
    assert_close(fast.quaternion, ref["quaternion"], what="quaternion")
    assert_close(fast.mean_pose, ref["mean"], what="mean")
