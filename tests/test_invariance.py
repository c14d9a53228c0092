"""One motion, one profile: the same take at other frame rates, in other units, from rest (issue 21).

* rate: the seconds time base gives the same energies at 120, 60 and 30 fps (every 2nd / 4th
  frame kept); the paper's 5-frame filter does not;
* units: one take written in metres, centimetres and inches gives the same root energies;
* bind pose: a take that starts still and raises both arms in 0.3 s keeps every frame; 1-3 bind
  frames are dropped at any rate; the CMU BVH T-pose frame is still found.
"""

from __future__ import annotations

import dataclasses

import fmdistance
import numpy as np
import pytest
from conftest import cmu_files, needs_cmu
from fmdistance.datasets.synthetic import make_motion
from fmdistance.io.writers import write_bvh
from fmdistance.motion import Motion

TOL = 0.05  # |log(E + 1)| difference allowed between rates


def smooth_take(seed: int, fps: float = 120.0, seconds: float = 4.0) -> Motion:
    """A random take of the synthetic skeleton with motion below 2.5 Hz on every channel."""
    rng = np.random.default_rng(seed)
    base = make_motion("walk", seed=seed, fps=fps, seconds=seconds, glitches=False)
    n = (int(seconds * fps) // 4) * 4 + 1  # 4 m + 1 frames: every copy spans the same time
    t = np.arange(n) / fps
    k = len(base.skeleton.channels)
    x = np.zeros((n, k))
    for c, ch in enumerate(base.skeleton.channels):
        amp = rng.uniform(5.0, 60.0) if ch.kind == "rotation" else rng.uniform(1.0, 20.0)
        for _ in range(3):
            f, ph = rng.uniform(0.1, 2.5), rng.uniform(0, 2 * np.pi)
            x[:, c] += amp / 3 * np.sin(2 * np.pi * f * t + ph)
        if ch.kind == "translation":
            x[:, c] += rng.uniform(-30, 30) * t  # the root travels
    return dataclasses.replace(base, channels=x)


def rates(m: Motion) -> list[Motion]:
    """The take at its rate, half and a quarter of it (every 2nd / 4th frame kept)."""
    return [dataclasses.replace(m, channels=np.ascontiguousarray(m.channels[::d]), fps=m.fps / d) for d in (1, 2, 4)]


def spread(values) -> np.ndarray:
    v = np.stack([np.log1p(np.asarray(a)) for a in values])
    return v.max(axis=0) - v.min(axis=0)


@pytest.mark.parametrize("seed", range(4))
def test_random_takes_have_one_profile_at_120_60_and_30_fps(seed):
    copies = rates(smooth_take(seed))
    ps = [fmdistance.profile(c, keep_leading_frames=True) for c in copies]
    assert [p.time_base for p in ps] == ["seconds"] * 3
    assert [p.filter_frames for p in ps] == [40, 20, 10]  # a third of a second at each rate
    for variant in ("euler", "quaternion"):
        d = spread([p.energies(variant) for p in ps])
        assert d.max() <= TOL, (variant, np.argmax(d), d.max())
    assert spread([p.root_energy for p in ps]).max() <= TOL
    assert spread([p.heading.velocity_sq for p in ps]).max() <= TOL
    # the paper's 5-frame filter is defined in frames: its energies move with the rate
    paper = [fmdistance.profile(c, keep_leading_frames=True, time_base="paper") for c in copies]
    assert spread([p.euler for p in paper]).max() > 5 * TOL


def test_the_paper_time_base_keeps_the_paper_numbers():
    m = make_motion("run", seed=2)
    p = fmdistance.profile(m, time_base="paper")
    assert p.time_base == "paper" and p.filter_frames == 5 and p.body_height is None
    x = m.channels[p.skipped_frames :]
    s = (x[0:-4] + x[1:-3] + x[2:-2] + x[3:-1] + x[4:]) / 5.0  # the paper's filter, written out
    v = np.diff(s, axis=0) * m.fps
    rot = np.array([c.kind == "rotation" for c in m.skeleton.channels])
    unwrapped = np.all(np.abs(np.diff(x[:, rot], axis=0)) < 180)
    assert unwrapped
    np.testing.assert_allclose(p.euler, (v**2).mean(axis=0), rtol=1e-9, atol=1e-12)
    with pytest.raises(fmdistance.FMDistanceError, match="time_base must be"):
        fmdistance.profile(m, time_base="frames")


def test_a_take_shorter_than_the_filter_says_how_long_it_must_be():
    m = smooth_take(0)
    short = dataclasses.replace(m, channels=m.channels[:30])
    with pytest.raises(fmdistance.errors.TooFewFramesError, match=r"at least 41 \(0.333 s of filter window at 120"):
        fmdistance.profile(short, keep_leading_frames=True)
    assert fmdistance.profile(short, keep_leading_frames=True, time_base="paper").n_frames == 30


def phase_copies(m: Motion, step: int) -> list[Motion]:
    """The ``step`` copies at 1/``step`` of the rate: every ``step``-th frame from frame p = 0 .. step - 1."""
    return [dataclasses.replace(m, channels=np.ascontiguousarray(m.channels[p::step]), fps=m.fps / step)
            for p in range(step)]  # fmt: skip


def test_a_take_energy_is_the_mean_over_the_phases_of_its_30_fps_copies():
    # jitter far above 15 Hz: each 30 fps copy aliases it, and the 120 fps take sees the mean of that
    m = smooth_take(5)
    rng = np.random.default_rng(5)
    m = dataclasses.replace(m, channels=m.channels + rng.normal(0.0, 0.5, m.channels.shape))
    full = fmdistance.profile(m, keep_leading_frames=True)
    ps = [fmdistance.profile(c, keep_leading_frames=True) for c in phase_copies(m, 4)]
    n = np.array([len(c.channels) - p.filter_frames for c, p in zip(phase_copies(m, 4), ps, strict=True)])
    assert n.sum() == len(m.channels) - full.filter_frames  # the phases share out the velocities
    for got, each in [(full.euler, [p.euler for p in ps]), (full.root_energy, [p.root_energy for p in ps])]:
        np.testing.assert_allclose(got, n @ np.stack(each) / n.sum(), rtol=1e-9)
    q = n @ np.stack([p.quaternion for p in ps]) / n.sum()  # the quaternion pass is not linear: nearly
    assert spread([full.quaternion, q]).max() <= 0.01


@needs_cmu
@pytest.mark.parametrize("path", cmu_files("bvh/*/*.bvh")[::14], ids=lambda p: p.stem)
def test_cmu_bvh_takes_at_120_60_and_30_fps(path):
    m = fmdistance.read(path)
    x = m.channels[1:]  # after the T-pose frame
    m = dataclasses.replace(m, channels=x[: (len(x) - 1) // 4 * 4 + 1])
    copies = rates(m)
    ps = [fmdistance.profile(c, keep_leading_frames=True) for c in copies]
    paper = [fmdistance.profile(c, keep_leading_frames=True, time_base="paper") for c in copies]
    phases = [fmdistance.profile(c, keep_leading_frames=True) for c in phase_copies(m, 2) + phase_copies(m, 4)]
    rot = np.array([c.kind == "rotation" for c in m.skeleton.channels])
    assert spread([p.root_energy for p in ps]).max() <= TOL
    for variant in ("euler", "quaternion"):
        d = spread([p.energies(variant)[rot] for p in ps])
        before = spread([p.energies(variant)[rot] for p in paper])
        # a channel that differs between rates is one whose 60 and 30 fps copies from other start
        # frames differ as much: noise and glitch frames above 15 Hz that a copy samples by chance
        own = spread([p.energies(variant)[rot] for p in phases])
        names = np.array(m.skeleton.channel_names)[rot]
        assert np.all((d <= TOL) | (own > TOL)), (variant, names[(d > TOL) & (own <= TOL)])
        assert np.median(d) <= 0.03 and np.mean(d <= TOL) >= 0.6, (variant, np.median(d), np.mean(d <= TOL))
        assert np.median(d) < np.median(before) / 5
    # Euler energies at 120 fps are the mean over the four 30 fps copies, wherever a copy unwraps
    # its angles as the take does (no step of 180 degrees or more between kept frames)
    full = np.unwrap(m.channels[:, rot], period=360.0, axis=0)
    offsets = [np.unwrap(m.channels[p::4, rot], period=360.0, axis=0) - full[p::4] for p in range(4)]
    same = np.all([np.all(np.abs(o - o[0]) < 1e-6, axis=0) for o in offsets], axis=0)
    n = np.array([len(m.channels[p::4]) - ps[2].filter_frames for p in range(4)])
    mean = n @ np.stack([p.euler[rot] for p in phases[2:]]) / n.sum()
    assert same.mean() > 0.9
    np.testing.assert_allclose(ps[0].euler[rot][same], mean[same], rtol=1e-8, atol=1e-9)


def scaled_take(m: Motion, factor: float) -> Motion:
    """The same take with every length (offsets, end sites, translations) times ``factor``."""
    skel = m.skeleton
    joints = tuple(
        dataclasses.replace(
            j,
            offset=tuple(float(v) * factor for v in j.offset),
            end_sites=tuple(tuple(float(v) * factor for v in e) for e in j.end_sites),
        )
        for j in skel.joints
    )
    x = m.channels.copy()
    trans = [i for i, c in enumerate(skel.channels) if c.kind == "translation"]
    x[:, trans] *= factor
    return dataclasses.replace(m, skeleton=dataclasses.replace(skel, joints=joints), channels=x)


def test_one_take_in_metres_centimetres_and_inches_has_one_root_energy(tmp_path):
    m = make_motion("walk", seed=5, glitches=False)
    size = fmdistance.rig.body_height(m.skeleton)
    metres = scaled_take(m, 1.7 / size)  # a body 1.7 m tall
    units = {"m": 1.0, "cm": 100.0, "in": 100.0 / 2.54}
    ps = {}
    for name, f in units.items():
        path = write_bvh(tmp_path / f"walk_{name}.bvh", scaled_take(metres, f), precision=9)
        ps[name] = fmdistance.profile(path)
    ref = ps["m"]
    assert ref.body_height == pytest.approx(1.7, rel=1e-5) and ref.length_unit == "body heights"
    for name, p in ps.items():
        assert p.body_height == pytest.approx(1.7 * units[name], rel=1e-5)
        np.testing.assert_allclose(p.root_energy, ref.root_energy, rtol=1e-5, atol=1e-12)
        np.testing.assert_allclose(p.euler, ref.euler, rtol=1e-5, atol=1e-9)
        np.testing.assert_allclose(p.heading.velocity, ref.heading.velocity, rtol=1e-4, atol=1e-9)
        assert "body heights" in p.describe_lengths()
    # in file units (the paper's time base) the root energies are the units' squares apart
    cm = fmdistance.profile(tmp_path / "walk_cm.bvh", time_base="paper")
    m_ = fmdistance.profile(tmp_path / "walk_m.bvh", time_base="paper")
    np.testing.assert_allclose(cm.root_energy, m_.root_energy * 1e4, rtol=1e-5)


# ---------------------------------------------------------------- bind pose by its nature


def rest_then_raise(fps: float = 30.0, seconds: float = 3.0, still: float = 1.0, raise_s: float = 0.3,
                    ease: bool = True, noise: float = 0.0, seed: int = 0) -> Motion:  # fmt: skip
    """Standing still, then both arms raised by 80 degrees in ``raise_s`` seconds, then held with a sway."""
    m = make_motion("wave", seed=seed, fps=fps, seconds=seconds, glitches=False)
    names = [c.name for c in m.skeleton.channels]
    n = m.n_frames
    t = np.arange(n) / fps
    x = np.tile(m.channels[0], (n, 1))
    u = np.clip((t - still) / raise_s, 0.0, 1.0)
    if ease:
        u = u * u * (3 - 2 * u)
    for side in ("l", "r"):
        x[:, names.index(f"{side}humerus.rz")] += (1 if side == "l" else -1) * 80.0 * u
        x[:, names.index(f"{side}radius.rx")] += 30.0 * u
    after = t > still + raise_s
    x[after, names.index("lowerback.rx")] += 3.0 * np.sin(2 * np.pi * 0.5 * (t[after] - still - raise_s))
    if noise:
        x += np.random.default_rng(seed).normal(0.0, noise, x.shape)
    return dataclasses.replace(m, channels=x)


@pytest.mark.parametrize("ease", [True, False])
@pytest.mark.parametrize("noise", [0.0, 0.05])
@pytest.mark.parametrize("fps", [30.0, 60.0])
def test_a_take_that_starts_from_rest_keeps_every_frame(ease, noise, fps):
    m = rest_then_raise(fps=fps, ease=ease, noise=noise)
    p = fmdistance.profile(m)
    assert p.skipped_frames == 0, p.bind_pose
    assert p.n_frames == m.n_frames


@pytest.mark.parametrize("still", [0.0, 0.1, 0.5])
def test_a_fast_raise_from_the_first_frames_keeps_them(still):
    p = fmdistance.profile(rest_then_raise(still=still, raise_s=0.2, ease=False))
    assert p.skipped_frames == 0, p.bind_pose


@pytest.mark.parametrize("count", [1, 2, 3])
@pytest.mark.parametrize("fps", [30.0, 60.0, 120.0])
def test_one_to_three_bind_frames_are_dropped_at_any_rate(count, fps):
    m = make_motion("walk", seed=7, fps=fps, glitches=False)
    pose = m.channels[0].copy()
    rot = np.array([c.kind == "rotation" for c in m.skeleton.channels])
    pose[rot] = 0.0  # the rig's rest pose: a T-pose
    data = np.vstack([np.repeat(pose[None, :], count, axis=0), m.channels])
    p = fmdistance.profile(dataclasses.replace(m, channels=data))
    assert p.skipped_frames == count, p.bind_pose
    assert "bind-pose" in p.bind_pose.message()
    # ... and a take starting from rest with the same bind frames loses those only
    r = rest_then_raise(fps=fps)
    pose = r.channels[0].copy()
    pose[rot] = 0.0
    data = np.vstack([np.repeat(pose[None, :], count, axis=0), r.channels])
    assert fmdistance.profile(dataclasses.replace(r, channels=data)).skipped_frames == count


@needs_cmu
def test_the_cmu_bvh_tpose_frame_is_still_dropped():
    files = cmu_files("bvh/*/*.bvh")
    skipped = [fmdistance.profile(f).skipped_frames for f in files]
    assert len(files) >= 120
    assert sum(s >= 1 for s in skipped) >= min(120, len(files) - 6), skipped
    assert max(skipped) <= 2


# ---------------------------------------------------------------- est weights from the body


def _weights_by_canonical(path) -> tuple[dict[str, float], dict[str, float]]:
    from fmdistance.features import joint_weights
    from fmdistance.rig import map_rig

    skel = fmdistance.read(path).skeleton
    w = joint_weights(skel)
    canon = {jm.joint: jm.canonical for jm in map_rig(skel).joints}
    by: dict[str, float] = {}
    for j, v in w.items():
        if canon.get(j) is not None and canon[j] != "root":
            by[canon[j]] = by.get(canon[j], 0.0) + v
    return w, by


def test_est_weights_ignore_floor_nodes_and_props(tmp_path):
    import rigs

    plain = rigs.MIXAMO
    # a studio rig: a top node at the floor above the hips, and a sword in the right hand
    studio = [rigs.RigJoint("joint_Root", "top", None, "ZXY")] + [
        rigs.RigJoint(j.name, j.role, j.parent or "joint_Root", j.channels) for j in plain
    ]
    sword = [rigs.RigJoint("Sword", "x", "mixamorig:RightHand", "ZXY"),
             rigs.RigJoint("SwordTip", "x", "Sword", "ZXY")]  # fmt: skip
    w0, by0 = _weights_by_canonical(rigs.write_rig(tmp_path / "plain.bvh", plain))
    w1, by1 = _weights_by_canonical(rigs.write_rig(tmp_path / "studio.bvh", studio + sword))
    assert w1["Sword"] == 0.0 and w1["SwordTip"] == 0.0
    # the body's joints weigh the same with and without the floor node and the prop
    assert by1.keys() == by0.keys()
    for c, v in by0.items():
        assert by1[c] == pytest.approx(v, rel=1e-9), c
    # the floor node turns the whole body about the pelvis: the pelvis's weight, never more
    assert w1["joint_Root"] == pytest.approx(w1["mixamorig:Hips"], rel=1e-9)
    assert w1["mixamorig:Hips"] == pytest.approx(w0["mixamorig:Hips"], rel=1e-9)


def test_est_weights_of_one_body_agree_across_conventions(tmp_path):
    import rigs

    ref = None
    for name in ("mixamo", "smpl", "unity", "biped"):
        _, by = _weights_by_canonical(rigs.write_rig(tmp_path / f"{name}.bvh", rigs.CONVENTIONS[name]))
        limbs = {c: by[c] for c in ("lfemur", "ltibia", "lhumerus", "lradius", "rfemur", "rhumerus")}
        # the paper's ordering among the limb joints on every rig
        assert limbs["lfemur"] > limbs["lhumerus"] > limbs["ltibia"] > limbs["lradius"], (name, limbs)
        if ref is None:
            ref = limbs
        for c in ("lfemur", "ltibia", "lhumerus", "rfemur", "rhumerus"):  # the forearm depends on the hand's map
            assert limbs[c] == pytest.approx(ref[c], rel=0.35), (name, c)


def test_est_weights_of_the_cmu_skeleton_are_unchanged():
    from fmdistance.features import joint_weights
    from fmdistance.io.cmu import standard_skeleton

    w = joint_weights(standard_skeleton().skeleton)
    # the rig has no node above its root and no prop: the values the paper's tables were reproduced with
    assert w["root"] == pytest.approx(11.19, abs=0.01) and w["lfemur"] == pytest.approx(1.87, abs=0.01)
    assert min(w.values()) >= 0.0


# ---------------------------------------------------------------- a library of several pipelines


def test_a_library_of_two_rates_says_so_and_mixed_filters_are_refused(tmp_path):
    from fmdistance.errors import FMDistanceError
    from fmdistance.features import compute_features
    from fmdistance.library import Library, index_library
    from fmdistance.table import ProfileTable

    m = smooth_take(3)
    (tmp_path / "takes").mkdir()
    for d in (1, 4):
        write_bvh(tmp_path / "takes" / f"take_{d}.bvh", rates(m)[{1: 0, 4: 2}[d]])
    report = index_library([tmp_path / "takes"], tmp_path / "lib.fmd")
    assert any("mixes frame rates (1 at 120 fps, 1 at 30 fps)" in n and "do not depend" in n for n in report.notes)
    lib = Library.open(tmp_path / "lib.fmd")
    meta = lib.table().meta
    assert set(meta["time_base"]) == {"seconds"} and meta["body_height"].notna().all()
    assert lib.settings["time_base"] == "seconds"
    again = index_library([tmp_path / "takes"], tmp_path / "lib.fmd", time_base="paper")
    assert again.indexed == 2  # another filter: every entry profiled again
    assert any("--time-base seconds" in n for n in again.notes)
    a = fmdistance.profile(rates(m)[0], time_base="paper")
    b = fmdistance.profile(rates(m)[2])
    with pytest.raises(FMDistanceError, match="mixes profiles made with different filters"):
        compute_features(ProfileTable.from_profiles([a, b]), "31-LOG-cons-qua-norm")
