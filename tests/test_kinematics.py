"""fmdistance.kinematics: rotation orders, ASF axis frames, bone lengths, AMC and BVH of one trial agreeing."""

from __future__ import annotations

import warnings

import fmdistance
import numpy as np
import pytest
from conftest import DATA, needs_cmu
from fmdistance.datasets import synthetic
from fmdistance.errors import FMDistanceError
from fmdistance.kinematics import forward_kinematics, local_rotations, rotation_matrices
from fmdistance.motion import Channel, Joint, Motion, Skeleton
from scipy.spatial.transform import Rotation


@pytest.mark.parametrize("order", ["XYZ", "ZYX", "YXZ", "ZXY", "XZY", "YZX", "ZX", "Y"])
def test_rotation_matrices_compose_in_the_given_order(order):
    rng = np.random.default_rng(len(order) * 7 + ord(order[0]))
    a = rng.uniform(-180, 180, size=(20, len(order)))
    # scipy's upper-case (intrinsic) sequence "ZYX" is Rz @ Ry @ Rx: composition order
    want = Rotation.from_euler(order, a, degrees=True).as_matrix()
    np.testing.assert_allclose(rotation_matrices(a, order), want, atol=1e-12)
    np.testing.assert_allclose(rotation_matrices(np.radians(a), order, degrees=False), want, atol=1e-12)


def test_rotation_matrices_reject_bad_shapes():
    with pytest.raises(ValueError, match="angles must be"):
        rotation_matrices(np.zeros((3, 2)), "XYZ")
    with pytest.raises(ValueError):
        rotation_matrices(np.zeros((3, 1)), "Q")


def _chain(order="ZYX", axis=None, unit="deg"):
    """root (translating, rotating) -> elbow (rotating) -> hand."""
    joints = (
        Joint("root", None, (0.0, 0.0, 0.0), (0, 1, 2, 3, 4, 5), order),
        Joint("elbow", 0, (1.0, 0.0, 0.0), (6, 7, 8), order, axis=axis),
        Joint("hand", 1, (0.0, 2.0, 0.0), end_sites=((0.0, 0.5, 0.0),)),
    )
    chans = [Channel("root", "translation", a) for a in "xyz"] + [Channel("root", "rotation", a.lower()) for a in order]
    chans += [Channel("elbow", "rotation", a.lower()) for a in order]
    return Skeleton(joints=joints, channels=tuple(chans), angle_unit=unit)


def _by_order(values: dict[str, float], order: str) -> list[float]:
    return [values[a] for a in order.lower()]


def test_positions_follow_the_tree():
    skel = _chain("ZYX")
    rng = np.random.default_rng(3)
    n = 25
    t = rng.normal(size=(n, 3)) * 10
    r_root = rng.uniform(-90, 90, size=(n, 3))
    r_elbow = rng.uniform(-90, 90, size=(n, 3))
    m = Motion(np.hstack([t, r_root, r_elbow]), skel, fps=30.0, fps_source="argument")
    p = forward_kinematics(m)
    assert p.names == ("root", "elbow", "hand", "hand.end")
    assert p.parents == (-1, 0, 1, 2)
    w_root = Rotation.from_euler("ZYX", r_root, degrees=True).as_matrix()
    w_elbow = w_root @ Rotation.from_euler("ZYX", r_elbow, degrees=True).as_matrix()
    elbow = t + w_root @ np.array([1.0, 0.0, 0.0])
    hand = elbow + w_elbow @ np.array([0.0, 2.0, 0.0])
    tip = hand + w_elbow @ np.array([0.0, 0.5, 0.0])
    np.testing.assert_allclose(p.positions[:, 0], t, atol=1e-12)
    np.testing.assert_allclose(p.positions[:, 1], elbow, atol=1e-12)
    np.testing.assert_allclose(p.positions[:, 2], hand, atol=1e-12)
    np.testing.assert_allclose(p.positions[:, 3], tip, atol=1e-12)
    assert p.bones.tolist() == [[0, 1], [1, 2], [2, 3]]


def test_radians_and_degrees_agree():
    rng = np.random.default_rng(4)
    x = np.hstack([rng.normal(size=(10, 3)), rng.uniform(-1.5, 1.5, size=(10, 6))])
    deg = x.copy()
    deg[:, 3:] = np.degrees(deg[:, 3:])
    p_rad = forward_kinematics(Motion(x, _chain(unit="rad"), fps=30.0, fps_source="argument")).positions
    p_deg = forward_kinematics(Motion(deg, _chain(unit="deg"), fps=30.0, fps_source="argument")).positions
    np.testing.assert_allclose(p_rad, p_deg, atol=1e-12)


def test_asf_axis_frame_conjugates_the_rotation():
    # an ASF bone turns about its own axis frame C: L = C R C^T (C from the axis angles, applied in order XYZ)
    axis = ((10.0, -30.0, 45.0), "XYZ")
    skel = _chain("XYZ", axis=axis)
    rng = np.random.default_rng(5)
    r = rng.uniform(-60, 60, size=(8, 3))
    x = np.hstack([np.zeros((8, 6)), r])
    p = forward_kinematics(Motion(x, skel, fps=30.0, fps_source="argument"))
    c = Rotation.from_euler("ZYX", [45.0, -30.0, 10.0], degrees=True).as_matrix()  # applied X, then Y, then Z
    local = c @ Rotation.from_euler("XYZ", r, degrees=True).as_matrix() @ c.T  # composition order XYZ
    np.testing.assert_allclose(local_rotations(skel, x)[:, 1], local, atol=1e-12)
    hand = np.array([1.0, 0.0, 0.0]) + local @ np.array([0.0, 2.0, 0.0])
    np.testing.assert_allclose(p.positions[:, 2], hand, atol=1e-12)


def test_bone_lengths_are_kept_on_a_generated_take():
    m = synthetic.make_motion("walk", seed=2)
    p = forward_kinematics(m)
    lengths = np.linalg.norm(p.positions - p.positions[:, list(p.parents)], axis=2)[:, 1:]
    np.testing.assert_allclose(lengths, np.broadcast_to(lengths[0], lengths.shape), atol=1e-9)
    assert np.ptp(p.positions[:, 0, 2]) > 1.0  # the body moves (root z)
    assert p.n_frames == m.n_frames and p.n_joints == len(m.skeleton.joints)


def test_joints_listed_before_their_parent_are_placed():
    joints = (Joint("hand", 1, (0.0, 1.0, 0.0)), Joint("root", None, (0.0, 0.0, 0.0), (0,), "Z"))
    skel = Skeleton(joints=joints, channels=(Channel("root", "rotation", "z"),))
    p = forward_kinematics(Motion(np.array([[90.0]]), skel, fps=30.0, fps_source="argument"))
    np.testing.assert_allclose(p.positions[0, 0], [-1.0, 0.0, 0.0], atol=1e-12)


def test_non_finite_values_are_refused():
    m = synthetic.make_motion("walk", seed=1, seconds=0.2)
    m.channels[3, 5] = np.nan
    with pytest.raises(FMDistanceError, match="not finite"):
        forward_kinematics(m)


@needs_cmu
def test_amc_and_bvh_of_one_trial_point_every_bone_the_same_way():
    # the BVH conversion has no ASF axis frames (and a T-pose first frame); its offsets differ from the
    # ASF in places, but every bone must point the same way at every frame
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        amc = fmdistance.read(DATA / "asfamc" / "02" / "02_01.amc")
        bvh = fmdistance.read(DATA / "bvh" / "02" / "02_01.bvh", skip_frames=1)
    pa, pb = forward_kinematics(amc), forward_kinematics(bvh)
    assert pa.parents == pb.parents
    n = min(pa.n_frames, pb.n_frames)
    va = pa.positions[:n] - pa.positions[:n, list(pa.parents)]
    vb = pb.positions[:n] - pb.positions[:n, list(pb.parents)]
    la, lb = np.linalg.norm(va, axis=2), np.linalg.norm(vb, axis=2)
    real = (la[0] > 0.1) & (lb[0] > 0.1)
    real[0] = False
    cos = (va * vb).sum(axis=2)[:, real] / (la[:, real] * lb[:, real])
    assert real.sum() >= 25
    assert cos.min() > 0.999
