"""AMASS / SMPL-family ``.npz``: reading, quaternion energies straight from axis-angle, and the
same motion written as BVH giving the same energies. Every file is made here with NumPy."""

from __future__ import annotations

import subprocess
import sys
import zipfile
from pathlib import Path

import fmdistance
import naive
import numpy as np
import pytest
from fmdistance import _core
from fmdistance import errors as E
from fmdistance.cli import main
from fmdistance.features import compute_features, feature_coverage
from fmdistance.io import npz as npz_io
from fmdistance.io.writers import write_bvh
from fmdistance.profile import profile_spec
from fmdistance.rotations import axis_angle_to_quaternion

REPO = Path(__file__).resolve().parents[1]


def quat_to_rotvec(q: np.ndarray) -> np.ndarray:
    q = q * np.where(q[..., :1] < 0, -1.0, 1.0)
    s = np.linalg.norm(q[..., 1:], axis=-1, keepdims=True)
    angle = 2 * np.arctan2(s, q[..., :1])
    return np.where(s > 1e-15, q[..., 1:] / np.maximum(s, 1e-300) * angle, 2 * q[..., 1:])


def smpl_take(n_joints: int, n: int = 240, fps: float = 120.0, seed: int = 0):
    """Smooth axis-angle poses (frames, 3 J) and a walking root: AMASS-like (z-up, the root's
    rotation turns the body's y-up frame to z-up and turns about z over time)."""
    rng = np.random.default_rng(seed)
    t = np.arange(n)[:, None] / fps
    freq = rng.uniform(0.3, 2.0, (1, n_joints, 3))
    amp = rng.uniform(0.05, 0.9, (1, n_joints, 3))
    phase = rng.uniform(0, 2 * np.pi, (1, n_joints, 3))
    poses = amp * np.sin(2 * np.pi * freq * t[:, :, None] + phase)
    # a shoulder swinging through the Euler (ZYX) gimbal point: 90 degrees about y
    poses[:, 16] = np.c_[np.zeros(n), np.radians(90 + 20 * np.sin(2 * np.pi * t[:, 0])), np.zeros(n)]
    heading = naive.axis_quat(2, 0.8 * t[:, 0])
    upright = naive.axis_quat(0, np.full(n, np.pi / 2))
    local = naive.axis_angle_quat(poses[:, 0])
    poses[:, 0] = quat_to_rotvec(naive.qmul(naive.qmul(heading, upright), local))
    trans = np.c_[1.2 * t[:, 0], 0.1 * np.sin(3 * t[:, 0]), 0.9 + 0.03 * np.sin(11 * t[:, 0])]
    return poses.reshape(n, -1), trans


def write_amass(path: Path, n_joints: int, *, rate_key: str | None = "mocap_framerate", fps=120.0, seed=0, **extra):
    poses, trans = smpl_take(n_joints, fps=fps, seed=seed)
    arrays = {"poses": poses, "trans": trans, "betas": np.linspace(-1, 1, 16), "gender": np.array("female")}
    if rate_key:
        arrays[rate_key] = np.array(fps)
    arrays.update(extra)
    np.savez(path, **arrays)
    return path


def by_name(p, names):
    index = {c: i for i, c in enumerate(p.channel_names)}
    return [index[c] for c in names]


@pytest.mark.parametrize(
    ("n_joints", "model", "rate_key"),
    [(52, "SMPL-H", "mocap_framerate"), (55, "SMPL-X", "mocap_frame_rate"), (24, "SMPL", "mocap_framerate")],
)
def test_read_smpl_family(tmp_path, n_joints, model, rate_key):
    path = write_amass(tmp_path / "take_poses.npz", n_joints, rate_key=rate_key, fps=60.0)
    m = fmdistance.read(path)
    assert m.format == "npz" and m.metadata["model"] == model
    assert (m.fps, m.fps_source, m.fps_detail) == (60.0, "file", rate_key)
    assert m.up_axis == "z" and m.compression is None
    assert m.metadata["gender"] == "female" and m.metadata["betas"] == pytest.approx(np.linspace(-1, 1, 16))
    names = m.skeleton.joint_names
    assert len(names) == n_joints
    assert names[:6] == ["pelvis", "left_hip", "right_hip", "spine1", "left_knee", "right_knee"]
    assert m.skeleton.joints[m.skeleton.joint_index("left_elbow")].parent == m.skeleton.joint_index("left_shoulder")
    if n_joints == 55:
        assert names[22:25] == ["jaw", "left_eye_smplhf", "right_eye_smplhf"] and names[25] == "left_index1"
    if n_joints == 52:
        assert names[22] == "left_index1" and names[37] == "right_index1"
    assert m.channels.shape == (240, 3 + 3 * n_joints)
    assert m.skeleton.channel_names[:6] == [f"pelvis.{c}" for c in ("tx", "ty", "tz", "rz", "ry", "rx")]
    assert m.quaternions.shape == (240, n_joints, 4)
    # the body map places every joint of the family (body-part sets need no overrides)
    assert feature_coverage(m.skeleton)["unplaced"] == []


def test_euler_channels_are_zyx_of_the_axis_angle(tmp_path):
    poses, _ = smpl_take(52)
    m = npz_io.read_npz(write_amass(tmp_path / "a.npz", 52))
    euler = m.channels[:, 3:].reshape(len(m.channels), 52, 3)
    for j in (0, 1, 16, 40):
        q_euler = naive.euler_to_quat(euler[:, j], [2, 1, 0])  # R = Rz Ry Rx
        q_aa = naive.axis_angle_quat(poses.reshape(-1, 52, 3)[:, j])
        np.testing.assert_allclose(np.abs(np.sum(q_euler * q_aa, axis=1)), 1.0, atol=1e-12)
    # the middle angle of the principal solution stays within +-90 degrees
    assert np.all(np.abs(euler[:, :, 1]) <= 90 + 1e-9)


@pytest.mark.parametrize(("n_joints", "rate_key"), [(52, "mocap_framerate"), (55, "mocap_frame_rate")])
def test_energies_match_the_same_motion_as_bvh(tmp_path, n_joints, rate_key):
    path = write_amass(tmp_path / "take.npz", n_joints, rate_key=rate_key)
    m = fmdistance.read(path)
    bvh = write_bvh(tmp_path / "take.bvh", m, precision=10)
    a = fmdistance.profile(path, keep_leading_frames=True)
    b = fmdistance.profile(bvh, keep_leading_frames=True, up_axis="z")
    cols = by_name(b, a.channel_names)
    np.testing.assert_allclose(a.euler, b.euler[cols], rtol=1e-7, atol=1e-9)
    # quaternions from axis-angle here, composed from the BVH's Euler channels there
    np.testing.assert_allclose(a.quaternion, b.quaternion[cols], rtol=1e-7, atol=1e-9)
    np.testing.assert_allclose(a.mean_pose, b.mean_pose[cols], rtol=1e-7, atol=1e-8)
    np.testing.assert_allclose(a.root_energy, b.root_energy, rtol=1e-8)
    assert a.root_vertical == pytest.approx(b.root_vertical, rel=1e-8)
    assert a.up_axis == "z" and a.fps_detail == rate_key
    rot = [b.rotation_joints.index(j) for j in a.rotation_joints]
    np.testing.assert_allclose(a.mean_rotation, b.mean_rotation[rot], atol=1e-9)
    # the Motion and the streaming path agree exactly
    c = fmdistance.profile(m, keep_leading_frames=True)
    np.testing.assert_array_equal(a.euler, c.euler)
    np.testing.assert_array_equal(a.quaternion, c.quaternion)


def test_quaternion_energies_match_the_reference_from_axis_angle(tmp_path):
    path = write_amass(tmp_path / "take.npz", 24, seed=3)
    m = fmdistance.read(path)
    poses = np.load(path)["poses"].reshape(-1, 24, 3)
    rotation, scale, joints = profile_spec(m.skeleton)
    # the reference takes each joint's rotation straight from its axis-angle (no Euler detour)
    quats = [naive.axis_angle_quat(poses[:, j]) for j in range(24)]
    ref = naive.profile(m.channels, rotation, scale, joints, 1 / 120, quats=quats)
    p = fmdistance.profile(path, keep_leading_frames=True, curves=True)
    trans = ~np.asarray(rotation, dtype=bool)  # translations in body heights
    for key, got in (("euler", p.euler), ("quaternion", p.quaternion)):
        np.testing.assert_allclose(got, naive.in_body_heights(ref[key], trans, p.body_height), rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(
        p.curves_quaternion, naive.in_body_heights(ref["curves_quaternion"], trans, p.body_height), rtol=1e-8, atol=1e-7
    )


@pytest.mark.parametrize("seed", range(3))
def test_core_quaternion_input_matches_reference(seed):
    """The core's quaternion input on random layouts, against tests/naive.py."""
    rng = np.random.default_rng(seed)
    n, nj = int(rng.integers(6, 300)), int(rng.integers(1, 9))
    joints = []
    for j in range(nj):
        axes = list(rng.permutation(3)[: int(rng.integers(1, 4))])
        joints.append([(int(a), 3 + 3 * j + t) for t, a in enumerate(axes)])
    k = 3 + 3 * nj
    rotation = [False] * 3 + [True] * (3 * nj)
    x = rng.normal(0, 40, (n, k)).cumsum(axis=0) * 0.1
    # rotations unrelated to the Euler channels, unnormalised and with random signs
    quats = rng.normal(0, 1, (n, nj, 4)).cumsum(axis=0) + 3
    quats *= rng.choice([-2.0, 0.5], (n, nj, 1))
    dt = 1 / 60
    prof = _core.ArrayProfiler(rotation, [1.0] * k, joints, dt, True, [], True)
    for a in range(0, n, 17):  # in blocks: one pass whatever the block size
        prof.feed(np.ascontiguousarray(x[a : a + 17]), np.ascontiguousarray(quats[a : a + 17]))
    fast = prof.finish()
    ref = naive.profile(x, rotation, [1.0] * k, joints, dt, quats=[quats[:, j] for j in range(nj)])
    for key in ("euler", "quaternion", "mean", "curves_quaternion"):
        np.testing.assert_allclose(fast[key], ref[key], rtol=1e-9, atol=1e-9 * np.abs(ref[key]).max(), err_msg=key)
    with pytest.raises(ValueError, match="finished"):
        prof.feed(np.ascontiguousarray(x[:2]), np.ascontiguousarray(quats[:2]))
    bad = _core.ArrayProfiler(rotation, [1.0] * k, joints, dt, False, [], True)
    with pytest.raises(ValueError, match="quaternions must be"):
        bad.feed(np.ascontiguousarray(x[:5]), np.ascontiguousarray(quats[:5, :1]))
    with pytest.raises(ValueError, match="needs the joints"):
        bad.feed(np.ascontiguousarray(x[:5]))


def test_block_size_does_not_change_the_profile(tmp_path, monkeypatch):
    path = write_amass(tmp_path / "take.npz", 52)
    whole = fmdistance.profile(path, keep_leading_frames=True)
    monkeypatch.setattr(npz_io, "BLOCK", 7)
    blocks = fmdistance.profile(path, keep_leading_frames=True)
    np.testing.assert_array_equal(whole.euler, blocks.euler)
    np.testing.assert_array_equal(whole.quaternion, blocks.quaternion)
    np.testing.assert_array_equal(whole.mean_pose, blocks.mean_pose)


def test_frame_rate_keys_and_a_file_without_one(tmp_path):
    a = fmdistance.profile(write_amass(tmp_path / "a.npz", 52, rate_key="mocap_framerate", fps=100.0))
    b = fmdistance.profile(write_amass(tmp_path / "b.npz", 52, rate_key="mocap_frame_rate", fps=100.0))
    assert (a.fps, a.fps_detail, b.fps, b.fps_detail) == (100.0, "mocap_framerate", 100.0, "mocap_frame_rate")
    none = write_amass(tmp_path / "none.npz", 52, rate_key=None)
    for call in (fmdistance.read, fmdistance.profile):
        with pytest.raises(E.MotionFileError) as exc:
            call(none)
        assert str(exc.value).startswith(f"{none}: no frame rate")
        assert "mocap_framerate" in str(exc.value) and "mocap_frame_rate" in str(exc.value) and "fps" in str(exc.value)
    m = fmdistance.read(none, fps=50)
    assert (m.fps, m.fps_source, m.fps_detail) == (50.0, "argument", None)
    over = fmdistance.read(tmp_path / "a.npz", fps=50)
    assert over.fps == 50 and any("overrides the file's 100" in w for w in over.warnings)


def test_split_keys_read_like_poses(tmp_path):
    poses, trans = smpl_take(55)
    whole = np.savez(tmp_path / "whole.npz", poses=poses, trans=trans, mocap_frame_rate=120.0)
    del whole
    np.savez(
        tmp_path / "split.npz", root_orient=poses[:, :3], pose_body=poses[:, 3:66], pose_hand=poses[:, 75:165],
        pose_jaw=poses[:, 66:69], pose_eye=poses[:, 69:75], trans=trans, mocap_frame_rate=120.0,
    )  # fmt: skip
    # SMPL-X order is body, jaw, eyes, hands: the split keys in file order put the hands first, so
    # compare with a file whose poses are laid out the same way
    np.savez(
        tmp_path / "ordered.npz",
        poses=np.hstack([poses[:, :66], poses[:, 75:165], poses[:, 66:75]]),
        trans=trans,
        mocap_frame_rate=120.0,
    )
    a, b = fmdistance.read(tmp_path / "split.npz"), fmdistance.read(tmp_path / "ordered.npz")
    np.testing.assert_array_equal(a.channels, b.channels)
    assert a.metadata["poses_key"].startswith("root_orient + pose_body")
    np.savez(tmp_path / "body.npz", root_orient=poses[:, :3], pose_body=poses[:, 3:66], mocap_framerate=30.0)
    body = fmdistance.read(tmp_path / "body.npz")
    assert body.metadata["model"] == "SMPL body (22 joints)" and any("no 'trans'" in w for w in body.warnings)


def test_index_finds_npz_and_skips_shape_files(tmp_path):
    from fmdistance.library import Library, index_library

    root = tmp_path / "amass" / "subject1"
    root.mkdir(parents=True)
    write_amass(root / "walk_poses.npz", 52)
    write_amass(root / "run_poses.npz", 52, seed=4)
    np.savez(root / "shape.npz", betas=np.zeros(16), gender=np.array("male"))
    report = index_library([tmp_path / "amass"], tmp_path / "lib.fmd", up_axis="y")
    assert report.indexed == 2 and not report.failed, report.summary()
    assert any("shape.npz: skipped, not a motion (an AMASS shape.npz)" in n for n in report.notes), report.notes
    table = Library.open(tmp_path / "lib.fmd").table()
    assert set(table.meta["format"]) == {"npz"} and set(table.meta["up_axis"]) == {"z"}
    assert set(table.meta["fps_source"]) == {"file"}
    again = index_library([tmp_path / "amass"], tmp_path / "lib.fmd", up_axis="y")
    assert again.unchanged == 2 and again.indexed == 0
    x, cols = compute_features(table, "4-LOG-est-qua-norm")
    assert x.shape == (2, 4) and np.isfinite(x).all()


def _corrupt_cases(tmp_path: Path) -> dict[str, tuple[Path, type, str]]:
    good = write_amass(tmp_path / "good.npz", 52)
    cases: dict[str, tuple[Path, type, str]] = {}
    p = tmp_path / "text.npz"
    p.write_text("HIERARCHY\nnot an npz\n")
    cases["text"] = (p, E.ParseError, "not a NumPy .npz archive")
    p = tmp_path / "empty.npz"
    p.write_bytes(b"")
    cases["empty"] = (p, E.ParseError, "empty")
    p = tmp_path / "truncated.npz"
    p.write_bytes(good.read_bytes()[:5000])
    cases["truncated"] = (p, E.ParseError, "not a readable .npz")
    poses, trans = smpl_take(52)
    p = tmp_path / "width.npz"
    np.savez(p, poses=poses[:, :90], trans=trans, mocap_framerate=120.0)
    cases["width"] = (p, E.ParseError, "not an SMPL-family width (66 SMPL body")
    p = tmp_path / "nan.npz"
    bad = poses.copy()
    bad[10, 3 * 18 + 1] = np.nan
    np.savez(p, poses=bad, trans=trans, mocap_framerate=120.0)
    cases["nan"] = (p, E.NonFiniteError, "the first at frame 11, joint left_elbow")
    p = tmp_path / "trans.npz"
    np.savez(p, poses=poses, trans=trans[:-1], mocap_framerate=120.0)
    cases["trans"] = (p, E.ParseError, "'trans' has shape")
    p = tmp_path / "rate.npz"
    np.savez(p, poses=poses, trans=trans, mocap_framerate=-3.0)
    cases["rate"] = (p, E.ParseError, "not a positive frame rate")
    p = tmp_path / "pickled.npz"
    np.savez(p, poses=np.array([{"a": 1}], dtype=object), mocap_framerate=120.0)
    cases["pickled"] = (p, E.ParseError, "pickled object array")
    p = tmp_path / "shape.npz"
    np.savez(p, betas=np.zeros(10), gender=np.array("male"))
    cases["shape"] = (p, E.NotMotionError, "holds no motion: no 'poses' array")
    # a damaged member: flip bytes inside the stored 'poses' data
    p = tmp_path / "crc.npz"
    np.savez_compressed(p, poses=poses, trans=trans, mocap_framerate=120.0)
    raw = bytearray(p.read_bytes())
    with zipfile.ZipFile(p) as zf:
        info = zf.getinfo("poses.npy")
    mid = info.header_offset + 200
    raw[mid : mid + 50] = bytes(50)
    p.write_bytes(bytes(raw))
    cases["crc"] = (p, E.ParseError, "damaged")
    return cases


def test_bad_files_give_clear_errors(tmp_path):
    for name, (path, cls, text) in _corrupt_cases(tmp_path).items():
        for call in (fmdistance.read, fmdistance.profile):
            with pytest.raises(cls) as exc:
                call(path)
            assert str(exc.value).startswith(f"{path}: "), (name, str(exc.value))
            assert text in str(exc.value), (name, str(exc.value))


def test_cli_info_on_npz_and_bad_npz(tmp_path, capsys):
    path = write_amass(tmp_path / "take.npz", 55, rate_key="mocap_frame_rate")
    assert main(["info", str(path)]) == 0
    out = capsys.readouterr().out
    assert "NPZ (SMPL-X), 240 frames" in out and "from mocap_frame_rate" in out
    assert "up axis: z" in out and "gender female" in out and "left_eye_smplhf" in out
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"\x00" * 64)
    assert main(["info", str(bad)]) == 1
    err = capsys.readouterr().err
    assert err.startswith(f"fmdistance: error: {bad}: not a NumPy .npz archive") and "Traceback" not in err
    # and through the console script, as a user runs it
    r = subprocess.run(
        [sys.executable, "-m", "fmdistance", "info", str(bad)], capture_output=True, text=True,
        env={"PYTHONPATH": str(REPO / "python"), "PATH": "/usr/bin:/bin"},
    )  # fmt: skip
    assert r.returncode == 1 and "Traceback" not in r.stderr and f"{bad}: not a NumPy .npz archive" in r.stderr
    none = write_amass(tmp_path / "none.npz", 52, rate_key=None)
    assert main(["info", str(none)]) == 1
    assert "no frame rate" in capsys.readouterr().err
    assert main(["info", "--fps", "30", str(none)]) == 0
    assert "30 fps (argument)" in capsys.readouterr().out


def test_axis_angle_conversion_is_exact_near_zero():
    v = np.array([[0.0, 0.0, 0.0], [1e-9, -2e-9, 3e-9], [1e-3, 0.0, 0.0], [0.0, np.pi, 0.0]])
    np.testing.assert_allclose(axis_angle_to_quaternion(v), naive.axis_angle_quat(v), atol=1e-15)
