"""Leading bind-pose frames: found on the take itself, dropped, and said (issue 7, section 1)."""

from __future__ import annotations

import dataclasses
import warnings

import fmdistance
import naive
import numpy as np
import pytest
from conftest import DATA, cmu_files, needs_cmu
from fmdistance import _core
from fmdistance.bindpose import HEAD, JUMP_RATIO, detect_bind_pose
from fmdistance.datasets.synthetic import CLASSES, make_motion
from fmdistance.motion import Motion
from fmdistance.profile import _drop_leading, min_frames, profile_spec
from fmdistance.rig import root_chain


def with_leading(m: Motion, pose: np.ndarray, count: int = 1) -> Motion:
    """The motion with ``count`` copies of ``pose`` in front."""
    data = np.vstack([np.repeat(pose[None, :], count, axis=0), m.channels])
    return dataclasses.replace(m, channels=data)


def tpose(m: Motion) -> np.ndarray:
    """All rotations zero (the rest pose of the rig), root where the take starts."""
    pose = m.channels[0].copy()
    rot = np.array([c.kind == "rotation" for c in m.skeleton.channels])
    pose[rot] = 0.0
    return pose


def core_result(m: Motion) -> dict:
    rotation, scale, joints = profile_spec(m.skeleton)
    spec = root_chain(m.skeleton).spec(m.skeleton)
    return _core.profile_array(np.ascontiguousarray(m.channels), rotation, scale, joints, 1 / m.fps, 0, True, spec)


@pytest.mark.parametrize("kind", CLASSES)
@pytest.mark.parametrize("count", [1, 3])
def test_leading_tpose_is_dropped_and_energies_match_the_take_without_it(kind, count):
    m = make_motion(kind, seed=3)
    p = fmdistance.profile(with_leading(m, tpose(m), count))
    ref = fmdistance.profile(m, skip_frames=0)
    assert p.skipped_frames == count
    assert p.bind_pose is not None and p.bind_pose.frames == count
    assert any("bind-pose" in w for w in p.warnings)
    np.testing.assert_allclose(p.euler, ref.euler, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(p.quaternion, ref.quaternion, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(p.mean_pose, ref.mean_pose, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(p.mean_rotation, ref.mean_rotation, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(p.root_energy, ref.root_energy, rtol=1e-9, atol=1e-12)
    assert p.n_frames == ref.n_frames


@pytest.mark.parametrize("kind", CLASSES)
def test_kept_when_asked_and_when_skip_frames_is_explicit(kind):
    m = make_motion(kind, seed=4)
    t = with_leading(m, tpose(m))
    kept = fmdistance.profile(t, keep_leading_frames=True)
    assert kept.skipped_frames == 0 and kept.bind_pose is None
    # the jump from the bind pose dominates some joint's energy when kept, with the paper's filter (the
    # seconds filter weighs the first frame with its kernel's tail: it moves energies far less)
    paper = fmdistance.profile(t, keep_leading_frames=True, time_base="paper").quaternion
    assert np.max(paper / np.maximum(fmdistance.profile(m, time_base="paper").quaternion, 1e-9)) > 2
    explicit = fmdistance.profile(t, skip_frames=0)
    np.testing.assert_array_equal(explicit.euler, kept.euler)
    two = fmdistance.profile(t, skip_frames=2)
    assert two.skipped_frames == 2 and two.bind_pose is None


@pytest.mark.parametrize("kind", CLASSES)
@pytest.mark.parametrize("seed", range(4))
def test_no_bind_pose_found_in_takes_without_one(kind, seed):
    p = fmdistance.profile(make_motion(kind, seed=seed))
    assert p.skipped_frames == 0, p.bind_pose


@pytest.mark.parametrize("frame", [1, 2, 5, 10])
def test_a_glitch_that_jumps_back_is_not_a_bind_pose(frame):
    m = make_motion("walk", seed=1)
    data = m.channels.copy()
    rot = np.array([c.kind == "rotation" for c in m.skeleton.channels])
    data[frame, rot] += 60.0  # one bad frame, the next one is back on the motion
    p = fmdistance.profile(dataclasses.replace(m, channels=data))
    assert p.skipped_frames == 0, p.bind_pose


@pytest.mark.parametrize("fps", [30.0, 60.0, 120.0, 240.0])
def test_the_rule_holds_at_any_frame_rate(fps):
    m = make_motion("walk", seed=2, fps=fps)
    assert fmdistance.profile(m).skipped_frames == 0
    assert fmdistance.profile(with_leading(m, tpose(m))).skipped_frames == 1


@pytest.mark.parametrize("time_base", ["paper", "seconds"])
def test_a_short_take_keeps_enough_frames(time_base):
    m = make_motion("run", seed=1)
    least = min_frames(m.fps, time_base)  # 6 with the paper's filter, 41 at 120 fps in seconds
    n = least + 2
    short = dataclasses.replace(m, channels=m.channels[:n])
    p = fmdistance.profile(with_leading(short, tpose(short), 3), time_base=time_base)
    assert p.n_frames >= least
    assert p.skipped_frames <= (n + 3) // 2


def test_the_jump_is_compared_with_the_steps_near_it():
    m = make_motion("walk", seed=0, fps=60.0)
    b = detect_bind_pose(core_result(with_leading(m, tpose(m))), 60.0, min_frames=6)
    assert b.frames == 1 and b.threshold >= JUMP_RATIO and b.gap > 4  # many typical steps, far above its neighbours
    assert detect_bind_pose(core_result(with_leading(m, tpose(m))), 5.0, min_frames=6).frames == 0


@pytest.mark.parametrize("seed", range(6))
def test_dropping_head_frames_after_the_pass_equals_profiling_without_them(seed):
    """The core keeps the first HEAD frames apart; combining them later is exact."""
    rng = np.random.default_rng(seed)
    m = make_motion(CLASSES[seed % len(CLASSES)], seed=seed)
    data = m.channels.copy()
    # wrap some angles across +-180 early on, so the unwrap offsets matter for the mean
    rot_cols = [i for i, c in enumerate(m.skeleton.channels) if c.kind == "rotation"]
    for c in rng.choice(rot_cols, 5, replace=False):
        data[:, c] = ((data[:, c] + 175.0 + 180.0) % 360.0) - 180.0
    m = dataclasses.replace(m, channels=data)
    res = core_result(m)
    k = len(m.skeleton.channels)
    for s in sorted({1, 2, int(rng.integers(3, HEAD)), HEAD - 1}):
        got = _drop_leading(res, s, k)
        want = core_result(dataclasses.replace(m, channels=data[s:]))
        for key in ("euler", "quaternion", "mean", "root_energy", "root_mean", "mean_rotation"):
            np.testing.assert_allclose(got[key], want[key], rtol=1e-9, atol=1e-9, err_msg=f"{key}, s={s}")
        np.testing.assert_allclose(got["curves_euler"], want["curves_euler"], rtol=1e-9, atol=1e-9)
        assert got["n_frames"] == want["n_frames"] and got["n_velocities"] == want["n_velocities"]


@needs_cmu
@pytest.mark.parametrize("path", cmu_files("bvh/*/*.bvh"), ids=lambda p: p.stem)
def test_every_cmu_bvh_has_its_tpose_dropped(path):
    p = fmdistance.profile(path)
    # 35_29 starts with steps of 12 typical steps after its T-pose jump of 36: kept (at least 120 of
    # the 126 are dropped: tests/test_invariance.py)
    if path.stem == "35_29":
        assert p.skipped_frames <= 2, p.bind_pose
    else:
        assert 1 <= p.skipped_frames <= 2, p.bind_pose


@needs_cmu
def test_no_cmu_amc_take_loses_a_frame():
    found = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for path in cmu_files("asfamc/*/*.amc"):
            try:
                p = fmdistance.profile(path, fps=120)
            except fmdistance.errors.TooFewFramesError:
                continue
            if p.skipped_frames:
                found[path.stem] = p.bind_pose
    assert len(cmu_files("asfamc/*/*.amc")) > 100
    assert found == {}


@needs_cmu
def test_same_trial_as_amc_and_bvh_agrees_once_the_tpose_is_dropped():
    amc = {p.stem: p for p in cmu_files("asfamc/*/*.amc")}
    pairs = [(amc[b.stem], b) for b in cmu_files("bvh/*/*.bvh") if b.stem in amc]
    assert len(pairs) >= 40, f"expected the shared AMC/BVH pairs under {DATA}"
    worst_before, worst_after = 0.0, 0.0
    for a, b in pairs[:12]:
        pa = fmdistance.profile(a, fps=120)
        for keep in (True, False):
            pb = fmdistance.profile(b, keep_leading_frames=keep)
            ja, jb = pa.joint_energies("quaternion"), pb.joint_energies("quaternion")
            # the 3-DOF joints of both files: femurs and humeri carry the same three angles
            names = [
                ("lfemur", "LeftUpLeg"), ("rfemur", "RightUpLeg"), ("lhumerus", "LeftArm"), ("rhumerus", "RightArm"),
            ]  # fmt: skip
            rel = max(abs(ja[x] - jb[y]) / max(jb[y], 1e-9) for x, y in names)
            if keep:
                worst_before = max(worst_before, rel)
            else:
                worst_after = max(worst_after, rel)
        # the root's world position moves the same in both (in file units: each in its own body heights)
        for axis in "xyz":
            ea, eb = pa.root_translation[axis] * pa.body_height**2, pb.root_translation[axis] * pb.body_height**2
            assert eb == pytest.approx(ea, rel=1e-3, abs=1e-6)
    assert worst_after < 1e-3 < worst_before


# ---------------------------------------------------------------- the native rule against its NumPy statement


def _both(res: dict, fps: float, least: int) -> tuple[tuple, tuple]:
    got = detect_bind_pose(res, fps, min_frames=least)
    return (got.frames, got.gap, got.threshold), naive.detect_bind_pose(res, fps, min_frames=least)


def test_core_rule_equals_numpy_on_generated_takes():
    """``_core.bind_pose`` (what ``detect_bind_pose`` runs) gives the NumPy rule's frames, gap and ratio
    exactly: takes with 0-3 bind frames, starting from rest, with a glitch frame, at 24-240 fps."""
    rng = np.random.default_rng(7)
    found = 0
    for i, kind in enumerate(CLASSES * 2):
        m = make_motion(kind, seed=i)
        for fps in (24.0, 30.0, 60.0, 120.0, 240.0):
            for count in (0, 1, 2, 3):
                t = with_leading(m, tpose(m), count) if count else m
                data = t.channels.copy()
                if rng.random() < 0.3:  # a glitch frame in the head
                    data[count + int(rng.integers(1, 12))] += rng.normal(0, 40, data.shape[1])
                t = dataclasses.replace(t, channels=data, fps=fps)
                got, want = _both(core_result(t), fps, min_frames(fps, "seconds"))
                assert got == want, (kind, fps, count)
                found += got[0] > 0
    assert found > 50
    # a still take (every step zero) and one shorter than the head
    still = dataclasses.replace(m, channels=np.repeat(m.channels[:1], 40, axis=0))
    assert _both(core_result(still), 120.0, 6)[0] == _both(core_result(still), 120.0, 6)[1] == (0, 0.0, 0.0)
    short = dataclasses.replace(m, channels=with_leading(m, tpose(m)).channels[:9])
    got, want = _both(core_result(short), 120.0, 6)
    assert got == want


@needs_cmu
@pytest.mark.parametrize("fmt", ["bvh", "amc"])
def test_core_rule_equals_numpy_on_cmu(fmt):
    from fmdistance.io import read

    paths = cmu_files("bvh/*/*.bvh" if fmt == "bvh" else "asfamc/*/*.amc")
    assert len(paths) > 100
    dropped = 0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for path in paths:
            m = read(path, fps=120) if fmt == "amc" else read(path)
            got, want = _both(core_result(m), m.fps, min_frames(m.fps, "seconds"))
            assert got == want, path.stem
            dropped += got[0] > 0
    assert dropped >= 120 if fmt == "bvh" else dropped == 0
