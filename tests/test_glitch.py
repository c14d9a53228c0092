"""fmdistance.glitch: frames whose pose jumps away and back, told apart from vigorous motion; the glitch
columns of a library, the third reason of ``outliers`` and the glitch marks of ``energy``."""

from __future__ import annotations

import io
import warnings

import fmdistance
import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest
from conftest import DATA, needs_cmu
from fmdistance import analysis
from fmdistance.cli import EXIT_OK, main
from fmdistance.datasets import synthetic
from fmdistance.errors import FMDistanceError, FMDistanceWarning
from fmdistance.glitch import GLITCH_COLUMNS, body_reach, find_glitches
from fmdistance.io.cmu import asf_text
from fmdistance.io.writers import write_amc, write_bvh
from fmdistance.library import Library, index_library
from fmdistance.motion import Motion, Skeleton
from fmdistance.table import ProfileTable
from glitchgen import MAJOR, inject, vigorous

RATES = (120.0, 60.0, 30.0)
VIGOROUS = ("run", "jump", "dance", "fight")


def _takes(fps: float, n: int):
    """``n`` clean takes at ``fps``: the generated classes and the vigorous motions, alternately."""
    for i in range(n):
        seed = 7000 + 101 * i + int(fps)
        if i % 2:
            yield vigorous(VIGOROUS[(i // 2) % len(VIGOROUS)], seed=seed, fps=fps, seconds=5.0), seed
        else:
            kind = synthetic.CLASSES[(i // 2) % 6]
            yield synthetic.make_motion(kind, seed=seed, fps=fps, seconds=5.0, glitches=False), seed


def _with(m: Motion, x: np.ndarray, **kw) -> Motion:
    return Motion(channels=x, skeleton=kw.get("skeleton", m.skeleton), fps=m.fps, fps_source=m.fps_source,
                  skipped_frames=kw.get("skipped", 0))  # fmt: skip


# ------------------------------------------------------------------------------------------------ the rule
def test_injected_glitches_are_found_and_nothing_else():
    """Known glitches injected into many generated takes (flips of 30-180 degrees, arm swaps, root
    leaps, 1-8 frames) at 120, 60 and 30 fps: precision and recall of frames and of events >= 0.9."""
    tp = fp = fn = 0
    found = hits = truths = good = 0
    per_rate = {}
    for fps in RATES:
        rate_tp = rate_truth = 0
        for m, seed in _takes(fps, 24):
            glitched, truth = inject(m, n=4, seed=seed)
            g = find_glitches(glitched)
            detected = set((g.frames - 1).tolist())  # 0-based, as the injected frames
            true = {f for a, b, _ in truth for f in range(a, b + 1)}
            tp, fp, fn = tp + len(detected & true), fp + len(detected - true), fn + len(true - detected)
            rate_tp, rate_truth = rate_tp + len(detected & true), rate_truth + len(true)
            truths += len(truth)
            hits += sum(any(a <= f <= b for f in detected) for a, b, _ in truth)
            found += len(g.rows)
            good += sum(any(r["first"] - 1 <= b and r["last"] - 1 >= a for a, b, _ in truth) for r in g.rows)
        per_rate[fps] = rate_tp / rate_truth
    print(f"\nframes: precision {tp / (tp + fp):.3f}, recall {tp / (tp + fn):.3f}; events: precision "
          f"{good / found:.3f}, recall {hits / truths:.3f} ({truths} injected); frame recall by rate "
          f"{per_rate}")  # fmt: skip
    assert tp / (tp + fp) >= 0.9 and tp / (tp + fn) >= 0.9
    assert good / found >= 0.9 and hits / truths >= 0.9
    assert per_rate[120.0] >= 0.95  # at capture rates they are plain


@pytest.mark.parametrize("fps", RATES)
def test_no_glitch_in_clean_vigorous_motion(fps):
    """Runs, jumps with hard landings, dances spinning through +-180 degrees and fights: energetic
    bursts that the energy-spike rule flags, but no glitch."""
    spiky = 0
    for m, _seed in _takes(fps, 24):
        g = find_glitches(m)
        assert g.n_frames == 0 and g.score == 0.0 and g.events.empty, g.events
        spiky += len(analysis.energy_spikes(fmdistance.profile(m, curves=True), 5.0)) > 0
    assert spiky >= 3  # the motions are vigorous: the spike rule, relative to each take, fires on them


def test_vigorous_motions_are_vigorous():
    """The clean test motions move at least as fast as a generated run, so that passing them means something."""
    run = fmdistance.profile(synthetic.make_motion("run", seed=1, seconds=5.0, glitches=False))
    for kind in VIGOROUS:
        p = fmdistance.profile(vigorous(kind, seed=3))
        assert p.euler.sum() > run.euler.sum(), kind


def test_one_frame_flip_marker_swap_and_root_leap():
    m = synthetic.make_motion("walk", seed=2, seconds=5.0, glitches=False)
    x = m.channels.copy()
    col = {c: i for i, c in enumerate(m.skeleton.channel_names)}
    x[99, col["ltibia.rx"]] += 80.0  # frame 100: a knee flips for one frame
    left, right = [col[f"lhumerus.r{a}"] for a in "xyz"], [col[f"rhumerus.r{a}"] for a in "xyz"]
    x[249:253, left + right] = x[249:253, right + left]  # frames 250-253: the arms swapped
    x[399:401, col["root.ty"]] += 6.0  # frames 400-401: the root leaps a third of the body's reach
    g = find_glitches(_with(m, x))
    assert g.events[["first", "last"]].values.tolist() == [[100, 100], [250, 253], [400, 401]]
    assert g.events["joints"].tolist() == ["ltibia", "rhumerus,lhumerus", "root"]
    assert g.frames.tolist() == [100, *range(250, 254), 400, 401]
    assert np.isnan(g.events["angle"].iloc[2]) and 75 < g.events["angle"].iloc[0] < 85
    reach = body_reach(m.skeleton)
    assert g.events["displacement"].iloc[2] == pytest.approx(6.0 / reach[m.skeleton.root], rel=0.1)
    assert g.n_events == 3 and g.columns() == {"glitch_frames": 7, "glitch_events": 3, "glitch_score": g.score}
    assert g.score == pytest.approx(np.log1p(g.strength.sum() / 0.1))


def test_what_is_no_glitch():
    """A lone jump (a leading bind pose, a pose that changes for good), angle wrap-around, an equivalent
    Euler triple for one frame, and small jerks of the wrist and head (too small to move the body) are no
    glitch."""
    m = synthetic.make_motion("wave", seed=4, seconds=4.0, glitches=False)
    x = m.channels.copy()
    col = {c: i for i, c in enumerate(m.skeleton.channel_names)}
    x[0, :] = 0.0  # a bind pose in frame 1
    x[0, col["root.ty"]] = m.channels[0, col["root.ty"]]
    x[200:, col["lfemur.rx"]] += 40.0  # from frame 201 on, the leg is held elsewhere
    x[300:, col["rhumerus.ry"]] += 360.0  # the same angle, written one turn on
    a, b, c = (col[f"lhumerus.r{k}"] for k in "xyz")  # frame 350: the same rotation as other Euler angles
    x[349, [a, b, c]] = x[349, [a, b, c]] + [180.0, 0.0, 180.0]
    x[349, b] = 180.0 - x[349, b]
    x[399, col["lwrist.ry"]] += 25.0  # a wrist and the head jerk: they move the body little
    x[449, col["head.rx"]] += 40.0
    g = find_glitches(_with(m, x))
    assert g.n_frames == 0, g.events
    # the Euler triple of frame 350 is the same rotation: the energy-spike rule does see it
    spikes = analysis.energy_spikes(fmdistance.profile(_with(m, x), curves=True))
    assert any(first <= 350 <= last for first, last in spikes[["first", "last"]].values)


def test_frames_are_frames_of_the_file(tmp_path):
    m = synthetic.make_motion("run", seed=5, seconds=4.0, glitches=False)
    m.channels[149:151, m.skeleton.channel_names.index("rfemur.ry")] += 50.0  # frames 150-151 of the file
    (tmp_path / "01.asf").write_text(asf_text(name="test"))
    path = write_amc(tmp_path / "01_01.amc", m)
    for skip in (0, 20):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            g = find_glitches(fmdistance.read(path, fps=120, skip_frames=skip))
        assert g.frames.tolist() == [150, 151] and g.first_frame == skip + 1


def test_any_rig_units_and_angle_unit():
    """The same motion on a rig 100 times larger (centimetres for metres), in radians, and on a rig
    whose joints have other names and a static top node: the same glitch frames."""
    m = synthetic.make_motion("punch", seed=6, seconds=4.0, glitches=False)
    col = {c: i for i, c in enumerate(m.skeleton.channel_names)}
    x = m.channels.copy()
    x[120:123, col["lradius.rx"]] -= 70.0
    x[300, col["root.tx"]] += 5.0
    base = find_glitches(_with(m, x))
    assert base.frames.tolist() == [121, 122, 123, 301]
    s = m.skeleton
    big = Skeleton(
        tuple(type(j)(j.name, j.parent, tuple(100 * v for v in j.offset), j.columns, j.rotation_order,
                      tuple(tuple(100 * v for v in e) for e in j.end_sites), j.axis) for j in s.joints),
        s.channels, s.angle_unit, "cm", s.length_scale, s.root,
    )  # fmt: skip
    xb = x.copy()
    xb[:, [col["root.tx"], col["root.ty"], col["root.tz"]]] *= 100
    assert find_glitches(_with(m, xb, skeleton=big)).frames.tolist() == base.frames.tolist()
    rad = Skeleton(s.joints, s.channels, "rad", s.length_unit, s.length_scale, s.root)
    xr = x.copy()
    rot = [i for i, c in enumerate(s.channels) if c.kind == "rotation"]
    xr[:, rot] = np.radians(xr[:, rot])
    assert find_glitches(_with(m, xr, skeleton=rad)).frames.tolist() == base.frames.tolist()


def test_bvh_of_the_same_motion(tmp_path):
    """The same motion written as BVH (joint offsets and end sites, its own channel layout) and read back
    gives the same frames."""
    m = synthetic.make_motion("kick", seed=8, seconds=4.0, glitches=False)
    col = {c: i for i, c in enumerate(m.skeleton.channel_names)}
    m.channels[200:202, col["rfemur.rx"]] += 90.0
    m.channels[330, col["lhumerus.rz"]] -= 120.0
    bvh = fmdistance.read(write_bvh(tmp_path / "kick.bvh", m))
    assert find_glitches(bvh).frames.tolist() == [201, 202, 331] == find_glitches(m).frames.tolist()


def test_bad_parameters_and_short_takes():
    m = synthetic.make_motion("walk", seed=1, seconds=1.0, glitches=False)
    with pytest.raises(FMDistanceError, match="min_displacement"):
        find_glitches(m, min_displacement=0)
    with pytest.raises(FMDistanceError, match="max_gap"):
        find_glitches(m, max_gap=float("nan"))
    x = m.channels.copy()
    x[5, 3] = np.inf
    with pytest.raises(FMDistanceError, match="frame 6"):
        find_glitches(_with(m, x))
    assert find_glitches(_with(m, m.channels[:3])).n_frames == 0


# ------------------------------------------------------------------------------------------------ library, outliers
@pytest.fixture(scope="module")
def glitch_library(tmp_path_factory):
    """Generated takes as AMC, one of them with a leg flipping for 14 frames."""
    d = tmp_path_factory.mktemp("glib")
    takes = synthetic.write_demo_library(d / "takes", per_class=4, formats=("amc",), glitches=False)
    bad = next(p for p, label in takes if label == "run")
    m = fmdistance.read(bad, fps=120)
    col = m.skeleton.channel_names.index("lfemur.rx")
    m.channels[100:104, col] += 120.0  # frames 101-104, 251 and 401-409 (1-based)
    m.channels[250, col] -= 120.0
    m.channels[400:409, col] += 120.0
    write_amc(bad, m)
    labels = {p.stem: label for p, label in takes}
    index_library([d / "takes"], d / "lib.fmd", labels=labels, fps=120)
    return d / "lib.fmd", bad


def test_library_stores_the_glitch_columns(glitch_library):
    lib_path, bad = glitch_library
    lib = Library.open(lib_path)
    e = lib.entries.set_index("name")
    assert set(GLITCH_COLUMNS) <= set(e.columns)
    assert str(e["glitch_frames"].dtype) == "Int64" and e["glitch_score"].dtype == float
    assert e.loc[bad.stem, "glitch_frames"] == 14 and e.loc[bad.stem, "glitch_events"] == 3
    others = e.drop(index=bad.stem)
    assert (others["glitch_frames"] == 0).all() and (others["glitch_score"] == 0).all()
    g = find_glitches(fmdistance.read(bad, fps=120))
    assert e.loc[bad.stem, "glitch_score"] == pytest.approx(g.score)


def test_outliers_third_reason_glitch(glitch_library):
    lib_path, bad = glitch_library
    table = Library.open(lib_path).table()
    scores = analysis.outlier_scores(table, k=3).set_index("name")
    row = scores.loc[bad.stem]
    assert row["reason"] == "glitch" and row["rank"] == 1 and row["glitch_rank"] == 1
    assert row["glitch_frames"] == 14 and row["score"] == row["glitch_score"] > 5
    glitchy = scores["glitch_score"].where(scores["glitch_score"] > 0)
    best = pd.concat([scores[["distance_z", "energy_z"]], glitchy], axis=1).max(axis=1)
    np.testing.assert_allclose(scores["score"], best)
    assert set(scores["reason"]) <= {"distance", "energy", "glitch"}
    assert (scores.drop(index=bad.stem)["reason"] != "glitch").all()
    without = analysis.outlier_scores(table, k=3, glitch=False).set_index("name")
    assert without["glitch_score"].isna().all() and "glitch" not in set(without["reason"])
    np.testing.assert_allclose(without["score"], without[["distance_z", "energy_z"]].max(axis=1))
    given = analysis.outlier_scores(table, k=3, glitch=np.zeros(len(table)))
    assert (given["reason"] != "glitch").all()
    with pytest.raises(FMDistanceError, match="one score per entry"):
        analysis.outlier_scores(table, glitch=[1.0, 2.0])


def test_library_indexed_before_glitch_scores(glitch_library):
    """A library file without the glitch columns opens (nulls); outliers reads the files instead, and
    warns, naming them, for files that are gone."""
    lib_path, bad = glitch_library
    new = pq.read_table(lib_path)
    old_path = lib_path.parent / "old.fmd"  # beside it: the stored paths are relative to the folder
    pq.write_table(new.drop_columns(list(GLITCH_COLUMNS)).replace_schema_metadata(new.schema.metadata), old_path)
    table = Library.open(old_path).table()
    assert table.meta["glitch_score"].isna().all() and table.meta["glitch_frames"].isna().all()
    g = analysis.glitch_scores(table).set_index(table.meta["name"])
    assert g.loc[bad.stem, "glitch_frames"] == 14 and (g.drop(index=bad.stem)["glitch_frames"] == 0).all()
    assert analysis.outliers(table, n=1, k=3)["name"].iloc[0] == bad.stem
    table.meta.loc[table.meta["name"] == bad.stem, "path"] = str(lib_path.parent / "gone.amc")
    with pytest.warns(FMDistanceWarning, match=r"no glitch score for 1 entry.*gone\.amc.*--rebuild"):
        g = analysis.glitch_scores(table)
    assert g["glitch_score"].isna().sum() == 1
    # profiles made in memory have no file: not known, and no warning
    p = fmdistance.profile(synthetic.make_motion("walk", seed=1, glitches=False))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert analysis.glitch_scores(ProfileTable.from_profiles([p, p]))["glitch_score"].isna().all()


# ------------------------------------------------------------------------------------------------ energy command
def test_energy_marks_glitches_apart_from_bursts(tmp_path):
    m = vigorous("jump", seed=11, seconds=5.0)
    col = m.skeleton.channel_names.index("rhumerus.rz")
    m.channels[300:302, col] += 100.0  # frames 301-302: an arm flips
    path = write_bvh(tmp_path / "jumps.bvh", m)
    out = io.StringIO()
    assert main(["energy", str(path), "-o", str(tmp_path / "e.png"), "--threshold", "5"], out=out) == EXIT_OK
    text = out.getvalue()
    assert "1 glitch(es), 2 frame(s) whose pose jumps away and back" in text
    glitch_lines = [ln.split() for ln in text.splitlines() if ln.strip().startswith("301")]
    assert glitch_lines and glitch_lines[0][:3] == ["301", "302", "2"] and glitch_lines[0][-1] == "rhumerus"
    spikes = [ln.split() for ln in text.splitlines() if ln.strip().split()[-2:-1] in (["glitch"], ["burst"])]
    kinds = {s[-2] for s in spikes}
    assert kinds == {"glitch", "burst"}  # the landings are bursts of motion, the flip a glitch
    assert all((int(s[1]) <= 302 + 3 and int(s[2]) >= 301 - 3) == (s[-2] == "glitch") for s in spikes)
    assert (tmp_path / "e.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # the figure: bursts and glitch spikes shaded apart, glitch frames as bars along the top
    p = fmdistance.profile(path, curves=True, time_base="paper")  # the energy command's filter
    g = find_glitches(fmdistance.read(path))
    s = analysis.label_spikes(analysis.energy_spikes(p, 5.0), g)
    fig = analysis.plot_energy_curves(analysis.energy_curves(p), spikes=s, glitches=g.events)
    labels = {patch.get_label() for patch in fig.axes[0].patches}
    assert {"energy burst (motion)", "energy spike from a glitch", "glitch frames (capture errors)"} <= labels


def test_outliers_command_lists_glitches(glitch_library):
    lib_path, bad = glitch_library
    out = io.StringIO()
    assert main(["outliers", "-l", str(lib_path), "-n", "3", "-k", "3"], out=out) == EXIT_OK
    text = out.getvalue()
    assert "glitch score" in text and "glitch_frames" in text
    first = [ln.split() for ln in text.splitlines() if ln.strip().startswith("1 ")][0]
    assert first[1] == bad.stem and "glitch" in first
    out = io.StringIO()
    assert main(["outliers", "-l", str(lib_path), "-n", "3", "-k", "3", "--no-glitch", "-O", "csv"], out=out) == 0
    assert "glitch" not in pd.read_csv(io.StringIO(out.getvalue())).columns.str.cat()


# ------------------------------------------------------------------------------------------------ real data
@needs_cmu
def test_cmu_noisy_ballet_takes_are_among_the_ten_most_unusual(tmp_path):
    """The paper's noisy ballet takes (CMU 05_06 and 05_08, bad frames around frame 150) are among the 10
    most unusual of the shared CMU AMC files, by a rule that knows nothing of them."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        index_library([DATA / "asfamc"], tmp_path / "cmu.fmd", fps_table=DATA / "index.csv")
    table = Library.open(tmp_path / "cmu.fmd").table()
    top = analysis.outliers(table, n=10)
    flagged = int((table.meta["glitch_frames"] > 0).sum())
    with pd.option_context("display.width", 200):
        print(f"\n{flagged} of {len(table)} takes have glitch frames; the 10 most unusual:")
        print(top[["rank", "name", "score", "reason", "distance_z", "energy_z", "glitch_score", "glitch_frames"]])
    assert {"05_06", "05_08"} <= set(top["name"])
    assert flagged < len(table) / 2  # unlike the energy-spike rule, it does not fire on most takes
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        g = find_glitches(fmdistance.read(DATA / "asfamc" / "05" / "05_06.amc", fps=120))
    print(g.events.to_string())
    assert any(first <= 150 + 30 and last >= 150 - 30 for first, last in g.events[["first", "last"]].values)
    assert "rfemur" in g.events["joints"].iloc[0]


def test_major_joints_exist():
    names = synthetic.skeleton().skeleton.joint_names
    assert set(MAJOR) <= set(names)
