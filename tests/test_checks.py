"""Checks of frame rates and keyframe-only files (issue 16): on files written here, on the
CLI and the library, and no false alarm on real captures or generated takes."""

from __future__ import annotations

import io
import pickle
import warnings
from pathlib import Path

import fmdistance
import naive
import numpy as np
import pytest
from conftest import cmu_files, needs_cmu
from fmdistance import _core, checks
from fmdistance.checks import FrameFacts, Note
from fmdistance.cli import main
from fmdistance.datasets import synthetic
from fmdistance.io.cmu import asf_text
from fmdistance.io.writers import write_amc
from fmdistance.library import Library, index_library
from fmdistance.profile import profile_spec

HEADER = """HIERARCHY
ROOT Hips
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  JOINT LeftUpLeg
  {
    OFFSET 1 -1 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    JOINT LeftLeg
    {
      OFFSET 0 -4 0
      CHANNELS 3 Zrotation Xrotation Yrotation
      End Site
      {
        OFFSET 0 -4 0
      }
    }
  }
}
MOTION
"""


def write_bvh_text(path: Path, frames: np.ndarray, frame_time: str) -> Path:
    """A BVH file of 12 channels, written as text here (not by the package's writer)."""
    body = "\n".join(" ".join(f"{v:.4f}" for v in row) for row in frames)
    path.write_text(HEADER + f"Frames: {len(frames)}\nFrame Time: {frame_time}\n{body}\n")
    return path


def sampled(n: int, fps: float, seed: int = 0) -> np.ndarray:
    """n frames of smooth motion sampled at fps, with capture noise."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) / fps
    cols = [20 * t, 90 + 2 * np.sin(2 * np.pi * t), 0 * t]
    cols += [25 * np.sin(2 * np.pi * (0.4 + 0.15 * j) * t + j) for j in range(9)]
    return np.column_stack(cols) + rng.normal(0, 0.02, (n, 12))


def kinds(notes) -> list[str]:
    return [checks.kind_of(n) for n in notes if checks.kind_of(n) in checks.KINDS]


@pytest.fixture
def keyframes_bvh(tmp_path: Path) -> Path:
    """21 keyframes 1 s apart (Frame Time 1.0): poses far apart from one to the next."""
    rng = np.random.default_rng(1)
    keys = rng.uniform(-60, 60, (21, 12))
    keys[:, 1] += 90
    return write_bvh_text(tmp_path / "keys.bvh", keys, "1.00000000")


@pytest.fixture
def mislabelled_bvh(tmp_path: Path) -> Path:
    """Five seconds of 120 fps motion whose Frame Time says 1.0."""
    return write_bvh_text(tmp_path / "dense.bvh", sampled(600, 120.0), "1.00000000")


@pytest.fixture
def held_bvh(tmp_path: Path) -> Path:
    """30 fps, each frame held for 10 frames between changes."""
    x = sampled(300, 30.0)
    return write_bvh_text(tmp_path / "held.bvh", x[(np.arange(300) // 10) * 10], "0.0333333")


# ---------------------------------------------------------------- the rules


def test_rate_thresholds() -> None:
    for fps in (9.99, 1.0, 0.5, 1000.5, 1e4):
        assert kinds(checks.check_rate(fps, "file")) == ["fps_out_of_range"], fps
    for fps in (10.0, 24.0, 120.0, 480.0, 1000.0):
        assert checks.check_rate(fps, "file") == [], fps
    low = checks.check_rate(1.0, "file", frame_time_text="1.00000000")[0]
    assert "Frame Time 1.00000000" in low and "below 10 fps" in low and "--fps" in low and "--override-bvh-fps" in low
    assert "14,400 times too small" in low
    high = checks.check_rate(8000.0, "file")[0]
    assert "above 1,000 fps" in high and "4,444 times too large" in high
    given = checks.check_rate(5.0, "argument")[0]
    assert "(given)" in given and "check the rate given" in given


def test_note_is_a_string_with_a_kind() -> None:
    n = Note("held", kind="held_frames")
    assert n == "held" and "el" in n and n.kind == "held_frames" and n.message == "held"
    back = pickle.loads(pickle.dumps(n))
    assert back.kind == "held_frames" and back == "held"
    assert checks.kind_of("plain text") == "note"
    stored = checks.encode(n)
    assert stored == "[held_frames] held"
    assert checks.decode(stored).kind == "held_frames" and checks.decode(stored) == "held"
    assert checks.decode("[not a kind] x").kind == "note" and checks.encode("plain") == "plain"
    assert checks.count_kinds([[n, "x"], [stored], ["[keyframes] k", n], None]) == {"held_frames": 3, "keyframes": 1}


def facts(counts: dict[int, int], n: int, step: float | None = 1.0) -> FrameFacts:
    cap = _core.HOLD_CAP
    h = [0] * (cap + 1)
    for r, c in counts.items():
        h[min(r, cap)] += c
    long_frames = sum(r * c for r, c in counts.items() if r >= cap)
    return FrameFacts(n, step, tuple(h), long_frames, max(counts))


def test_hold_rule_thresholds() -> None:
    # 30 holds of 10 frames: fires; holds of 4 frames (under the filter's width): not
    assert kinds(checks.check_holds(facts({10: 30}, 300))) == ["held_frames"]
    assert checks.check_holds(facts({4: 75}, 300)) == []
    # two long holds (a held start and end pose) around motion: not, however long they are
    assert checks.check_holds(facts({100: 2, 1: 50}, 250)) == []
    # three holds of 50 frames with 100 moving frames between them: pauses in an animation, not keys
    assert checks.check_holds(facts({50: 3, 1: 100}, 250)) == []
    # holds of 5..10 frames among some single-frame changes: still mostly jumps between holds
    assert kinds(checks.check_holds(facts({5: 10, 10: 10, 1: 15}, 165))) == ["held_frames"]


def test_keyframe_rule_thresholds() -> None:
    f = facts({1: 21}, 21, step=checks.KEYFRAME_STEP_MIN)
    assert kinds(checks.check_keyframes(1.0, f)) == ["keyframes"]
    assert checks.check_keyframes(10.0, f) == []  # a normal rate: never
    assert checks.check_keyframes(1.0, facts({1: 21}, 21, step=0.5)) == []  # small steps: a wrong rate, not keys
    assert checks.check_keyframes(1.0, facts({1: 21}, 21, step=None)) == []


# ---------------------------------------------------------------- files written here


def test_sparse_keyframes(keyframes_bvh: Path) -> None:
    p = fmdistance.profile(keyframes_bvh)
    m = fmdistance.read(keyframes_bvh)
    assert p.fps == 1.0 and p.fps_source == "file"
    assert kinds(p.warnings) == kinds(m.warnings) == ["fps_out_of_range", "keyframes"]
    key = next(w for w in p.warnings if checks.kind_of(w) == "keyframes")
    assert "21 frames over 20 s" in key and "keyframes, not the motion" in key.replace("describe the ", "")
    # the rate given: no rate warning, and no keyframes one (the frames are 1/30 s apart now)
    p30 = fmdistance.profile(keyframes_bvh, fps=30)
    assert p30.fps_source == "argument" and kinds(p30.warnings) == []


def test_frame_time_one_on_120_fps_data(mislabelled_bvh: Path) -> None:
    p = fmdistance.profile(mislabelled_bvh)
    assert kinds(p.warnings) == ["fps_out_of_range"]  # not keyframes: the frames change little
    assert "most likely wrong" in p.warnings[-1] and "Frame Time 1.00000000" in p.warnings[-1]
    fixed = fmdistance.profile(mislabelled_bvh, fps=120)
    assert kinds(fixed.warnings) == [] and fixed.fps_source == "argument"
    # with the paper's filter (defined in frames) the energies scale exactly with the rate squared
    wrong, right = (fmdistance.profile(mislabelled_bvh, fps=f, time_base="paper") for f in (None, 120))
    assert np.allclose(wrong.euler * 120**2, right.euler)


def test_held_frames_bvh_and_amc(held_bvh: Path, tmp_path: Path) -> None:
    p = fmdistance.profile(held_bvh)
    assert p.fps == 30 and kinds(p.warnings) == ["held_frames"]
    assert "30 holds of 5 to 10" in next(w for w in p.warnings if checks.kind_of(w) == "held_frames")
    assert kinds(fmdistance.read(held_bvh).warnings) == ["held_frames"]
    # the same as ASF/AMC (written by the package's writers), at the assumed 120 fps
    m = synthetic.make_motion("walk", seed=2, fps=30.0)
    held = fmdistance.Motion(m.channels[(np.arange(m.n_frames) // 10) * 10], m.skeleton, 30.0, "argument")
    (tmp_path / "01.asf").write_text(asf_text(name="held"))
    amc = write_amc(tmp_path / "01_01.amc", held)
    assert kinds(fmdistance.profile(amc).warnings) == ["held_frames"]
    assert kinds(fmdistance.read(amc, fps=30).warnings) == ["held_frames"]
    # and as a Motion in memory
    assert kinds(fmdistance.profile(held).warnings) == ["held_frames"]


def test_pauses_and_a_held_start_are_not_keyframes(tmp_path: Path) -> None:
    x = sampled(600, 60.0)
    x[:120] = x[120]  # 2 s held start pose
    for a in (250, 350, 450):
        x[a : a + 40] = x[a]  # three exact pauses between smooth moves
    path = write_bvh_text(tmp_path / "pauses.bvh", x, "0.0166667")
    assert kinds(fmdistance.profile(path).warnings) == []
    assert kinds(fmdistance.read(path).warnings) == []


def test_too_fast(tmp_path: Path) -> None:
    path = write_bvh_text(tmp_path / "fast.bvh", sampled(100, 120.0), "0.0001")
    # 100 frames at 10000 fps last 0.01 s, shorter than the seconds filter: the error says the rate
    with pytest.raises(fmdistance.errors.TooFewFramesError, match="10000 fps.*rate looks wrong"):
        fmdistance.profile(path)
    p = fmdistance.profile(path, time_base="paper")
    assert p.fps == 10000 and kinds(p.warnings) == ["fps_out_of_range"] and "above 1,000" in p.warnings[-1]


def test_amc_rate_given_out_of_range(tmp_path: Path) -> None:
    path = synthetic.write_demo_take(tmp_path / "01_01.amc", "run", seed=3)
    assert kinds(fmdistance.profile(path).warnings) == []  # 120 fps assumed
    p = fmdistance.profile(path, fps=5)
    assert p.fps_source == "argument" and kinds(p.warnings) == ["fps_out_of_range"]
    assert "(given)" in p.warnings[-1]


def test_profile_of_a_motion_checks_again(keyframes_bvh: Path) -> None:
    m = fmdistance.read(keyframes_bvh)
    assert kinds(fmdistance.profile(m).warnings) == ["fps_out_of_range", "keyframes"]  # not twice
    fixed = fmdistance.Motion(m.channels, m.skeleton, 30.0, "argument", warnings=list(m.warnings))
    assert kinds(fmdistance.profile(fixed).warnings) == []


def naive_facts(m: fmdistance.Motion) -> FrameFacts:
    rot, scale, _joints = profile_spec(m.skeleton)
    return FrameFacts.from_core(naive.frame_facts(m.channels, np.array(rot), np.array(scale)), m.skeleton)


def assert_same_facts(a: FrameFacts, b: FrameFacts) -> None:
    assert (a.n_frames, a.hold_counts, a.hold_long_frames, a.hold_longest) == (
        b.n_frames, b.hold_counts, b.hold_long_frames, b.hold_longest
    )  # fmt: skip
    assert a.mean_step == pytest.approx(b.mean_step, rel=1e-9)


def test_core_facts_match_the_numpy_reference(held_bvh: Path) -> None:
    rng = np.random.default_rng(4)
    m0 = synthetic.make_motion("kick", seed=5)
    x = m0.channels.copy()
    x[:, 5] = ((x[:, 5] + 170 + np.arange(len(x)) * 3.0) % 360) - 180  # wraps around
    x[100:180] = x[100]  # a hold longer than the histogram's last bucket
    x[300:303] = x[300]
    x[400:410] = rng.normal(size=(10, x.shape[1]))
    sk = m0.skeleton
    rad = fmdistance.Skeleton(sk.joints, sk.channels, "rad")
    xr = x.copy()
    rot = np.array([c.kind == "rotation" for c in sk.channels])
    xr[:, rot] = np.radians(xr[:, rot])
    motions = [
        fmdistance.Motion(x, sk, 120.0, "argument"),
        fmdistance.Motion(xr, rad, 120.0, "argument"),
        fmdistance.read(held_bvh),
    ]
    for m in motions:
        want = naive_facts(m)
        rot_, scale, joints = profile_spec(m.skeleton)
        res = _core.profile_array(np.ascontiguousarray(m.channels), rot_, scale, joints, 1 / m.fps, 0, False)
        assert_same_facts(FrameFacts.from_core(res, m.skeleton), want)  # gathered by the profile
        assert_same_facts(FrameFacts.from_channels(m.channels, m.skeleton), want)  # alone
    f = FrameFacts.from_channels(x, sk)
    assert f.hold_longest == 80 and f.hold_long_frames == 80 and f.hold_counts[3] == 1
    assert f.holds(5) == (80, 1) and f.n_runs == len(x) - 79 - 2
    assert FrameFacts.from_channels(x, sk).mean_step == pytest.approx(FrameFacts.from_channels(xr, rad).mean_step)


# ---------------------------------------------------------------- CLI and library


def test_info_and_profile_say_it(keyframes_bvh: Path, mislabelled_bvh: Path) -> None:
    out = io.StringIO()
    assert main(["info", str(keyframes_bvh)], out=out) == 0
    text = out.getvalue()
    assert "warning: frame rate 1 fps" in text and "--fps" in text and "warning: 21 frames over 20 s" in text
    out = io.StringIO()
    assert main(["profile", str(mislabelled_bvh), "--top", "2"], out=out) == 0
    assert "warning: frame rate 1 fps" in out.getvalue() and "most likely wrong" in out.getvalue()
    out = io.StringIO()
    assert main(["profile", str(mislabelled_bvh), "--fps", "120", "-O", "json"], out=out) == 0
    import json

    (data,) = json.loads(out.getvalue())  # one shape always: a list
    assert data["fps"] == 120 and data["fps_source"] == "argument" and "fps_out_of_range" not in data["warning_kinds"]
    out = io.StringIO()
    assert main(["info", str(mislabelled_bvh), "--fps", "120"], out=out) == 0
    assert "120 fps (argument" in out.getvalue() and "warning:" not in out.getvalue()


def test_index_records_lists_and_overrides(
    keyframes_bvh: Path, mislabelled_bvh: Path, held_bvh: Path, tmp_path: Path
) -> None:
    synthetic.write_demo_take(tmp_path / "walk_01.bvh", "walk", seed=1)
    lib_path = tmp_path / "lib.fmd"
    report = index_library([tmp_path], lib_path)
    flagged = dict(report.flagged)
    assert sorted(Path(p).name for p in flagged) == ["dense.bvh", "held.bvh", "keys.bvh"]
    assert checks.count_kinds(flagged.values()) == {"fps_out_of_range": 2, "held_frames": 1, "keyframes": 1}
    text = report.summary()
    assert "flagged 3 take(s)" in text and "fps_out_of_range 2, held_frames 1, keyframes 1" in text
    assert "keys.bvh: fps_out_of_range, keyframes" in text
    lib = Library.open(lib_path)
    e = lib.entries.set_index("name")
    assert len(e) == 4 and set(e.status) == {"ok"}  # recorded, not failed
    assert any(w.startswith("[keyframes] ") for w in e.loc["keys", "warnings"])
    i = int(np.flatnonzero(lib.entries.name == "keys")[0])
    assert kinds(lib.profile(i).warnings) == ["fps_out_of_range", "keyframes"]
    # a rerun keeps the entries and lists them again
    again = index_library([tmp_path], lib_path)
    assert again.indexed == 0 and len(again.flagged) == 3
    # the CLI: --fps with --override-bvh-fps sets the rate of the BVH files
    out = io.StringIO()
    code = main(["index", str(tmp_path), "-o", str(lib_path), "--no-progress", "--fps", "120",
                 "--override-bvh-fps"], out=out)  # fmt: skip
    assert code == 0
    e = Library.open(lib_path).entries.set_index("name")
    assert set(e.fps) == {120.0} and set(e.fps_source) == {"argument"}
    assert "flagged 1 take(s)" in out.getvalue() and "held.bvh: held_frames" in out.getvalue()
    assert Library.open(lib_path).settings["override_bvh_fps"] is True
    # without --override-bvh-fps, --fps leaves BVH files at their Frame Time
    main(["index", str(tmp_path), "-o", str(lib_path), "--no-progress", "--fps", "120"], out=io.StringIO())
    assert Library.open(lib_path).entries.set_index("name").loc["keys", "fps"] == 1.0


# ---------------------------------------------------------------- no false alarms


def test_no_flags_on_generated_takes(tmp_path: Path) -> None:
    takes = synthetic.write_demo_library(tmp_path, per_class=3)
    for path, _label in takes:
        assert kinds(fmdistance.profile(path).warnings) == [], path
        assert kinds(fmdistance.read(path).warnings) == [], path
    for fps in (24.0, 30.0, 60.0):
        assert kinds(fmdistance.profile(synthetic.make_motion("wave", seed=7, fps=fps)).warnings) == []


@needs_cmu
def test_no_flags_on_cmu_captures() -> None:
    files = cmu_files("asfamc/*/*.amc") + cmu_files("bvh/*/*.bvh")
    assert files
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for path in files:
            p = fmdistance.profile(path)
            m = fmdistance.read(path)
            assert kinds(p.warnings) == [] and kinds(m.warnings) == [], (path, p.warnings)
            want = naive_facts(m)
            assert_same_facts(FrameFacts.from_channels(m.channels, m.skeleton), want)
            assert want.mean_step < checks.KEYFRAME_STEP_MIN / 2  # a wide margin on real captures
