"""``find`` against the brute-force reference of tests/naive.py (issue 23): the same hits, distances and order.

Libraries of generated takes at random frame rates and lengths (some shorter than the query), indexed
with window blocks of 1 to 5 frames; queries are pieces of a take with ends off any grid, or files of
their own. The reference searches every start frame on the blocks' step from the raw frames of the
files (naive.read_bvh_data, naive.profile), so it shares nothing with the fast path but the files.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import naive
import numpy as np
import pytest
from fmdistance.datasets.synthetic import make_motion
from fmdistance.io.writers import write_bvh
from fmdistance.library import index_library
from fmdistance.subsequence import WindowSearch, read_windows
from hypothesis import HealthCheck, Phase, example, given, settings
from hypothesis import strategies as st

KINDS = ["walk", "kick", "wave", "run", "punch", "jump"]
#: FMD_QUICK_HYPOTHESIS=1 (bench/mutation.py): a failing example is reported as found, not shrunk
QUICK = {"phases": [Phase.explicit, Phase.reuse, Phase.generate]} if os.environ.get("FMD_QUICK_HYPOTHESIS") else {}


def _library(d: Path, fps: float, step: int, seconds: list[float], kinds: list[str]) -> tuple[WindowSearch, list]:
    (d / "takes").mkdir(parents=True)
    for i, (kind, sec) in enumerate(zip(kinds, seconds, strict=True)):
        write_bvh(d / "takes" / f"t{i:02d}.bvh", make_motion(kind, seed=i, fps=fps, seconds=sec, glitches=False))
    out = d / "lib.fmd"
    index_library([d / "takes"], out, skip_frames=0, window_hop=step / fps, progress=False)
    assert all(b.start_frame == 0 and b.hop_frames == step for b in read_windows(out)[0].values())
    s = WindowSearch(refine=False).fit(out)
    return s, [_frames(p) for p in map(str, s.table_.meta["path"])]


def _frames(path) -> tuple:
    """(frames, rotation, scale, dt, body height) of a file, as naive.subsequence_search takes them. The body
    height (a measure of the rig's rest pose, not of the motion or the search) is the profile's."""
    rotation, scale, _joints = naive.bvh_layout(path)
    height = fmdistance_profile(path).body_height
    return naive.read_bvh_data(path), rotation, scale, 1.0 / naive.bvh_frame_rate(path), height


def _same(hits, ref, fps: float) -> None:
    """The fast hits are the reference's: take, start frame, velocities, distance (1e-6), order."""
    got = [(int(r.index), int(r.start_frame), round(r.length_s * fps), float(r.distance)) for r in hits.itertuples()]
    assert len(got) == len(ref), (got, ref)
    np.testing.assert_allclose([g[3] for g in got], [r[3] for r in ref], rtol=1e-6, atol=1e-6)
    assert [g[:3] for g in got] == [r[:3] for r in ref], (got, ref)
    assert (hits["distance"].diff().dropna() >= 0).all()


@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.too_slow], **QUICK)
@given(
    fps=st.one_of(st.sampled_from([24.0, 30.0, 50.0, 60.0]), st.floats(20.0, 64.0).map(lambda f: round(f, 3))),
    step=st.integers(1, 5),
    # 0.4 s or more: every take is longer than the seconds filter's window (0.32 s) and one velocity
    seconds=st.lists(st.floats(0.4, 3.0).map(lambda f: round(f, 3)), min_size=2, max_size=5).map(
        lambda v: [max(v[0], 1.0), *v[1:]]  # one take of a second or more, the others of any length
    ),
    which=st.integers(0, 4),
    ends=st.tuples(st.floats(0.0, 1.0), st.floats(0.0, 1.0)),
    k=st.integers(1, 6),
    kinds=st.lists(st.sampled_from(KINDS), min_size=5, max_size=5),  # the first len(seconds) are the takes'
)
# Always run, whatever hypothesis draws (bench/mutation.py counts on them): the piece's ends between two grid
# points, the start nearer the later one (a floor instead of round moves it) and the end nearer the earlier
# one (a ceil moves it): 0.52 s is start 7.8 on a 2-frame grid at 30 fps, 1.21 s is end 18.15.
@example(fps=30.0, step=2, seconds=[2.0, 1.5, 1.0], which=0, ends=(0.26, 0.6045), k=3, kinds=KINDS[:5])
# the same at a frame rate off the usual ones, one-frame blocks, the piece in a later take (27.9 to 45.19)
@example(fps=37.5, step=1, seconds=[1.0, 2.4, 0.6], which=1, ends=(0.31, 0.5017), k=4, kinds=KINDS[1:6])
def test_a_piece_of_a_take_matches_the_reference(fps, step, seconds, which, ends, k, kinds) -> None:
    kinds = kinds[: len(seconds)]
    with tempfile.TemporaryDirectory() as tmp:
        s, takes = _library(Path(tmp), fps, step, seconds, kinds)
        t = which % len(takes)
        x = takes[t][0]
        m = naive.filter_frames(takes[t][3])  # velocity v comes from frames v .. v + m
        blocks = (len(x) - m) // step
        if blocks < 1:
            return
        duration = len(x) / fps
        a, b = sorted(ends)
        a, b = round(a * duration, 4), round(max(b * duration, a * duration + 1e-3) + 1e-3, 4)
        if not a < b:
            return
        # the piece on the grid, as documented: the block nearest each end, at least one block
        ja = int(np.clip(round(a * fps / step), 0, blocks - 1))
        jb = int(np.clip(round(b * fps / step), ja + 1, blocks))
        if a * fps >= blocks * step + m - 1:  # starts after the take's last frame with energies
            return
        name = s.table_.meta["name"].iloc[t]
        for keep in (False, True):
            try:
                hits = s.find(f"{name}@{a:g}-{b:g}", k=k, keep_self=keep)
            except Exception as e:  # only when every window overlaps the piece
                assert not keep and "no other window" in str(e)
                continue
            assert hits.attrs["query_span"][0] == pytest.approx(ja * step / fps)
            n = (jb - ja) * step
            q = (x[ja * step : jb * step + m], *takes[t][1:])
            excluded = None if keep else (t, ja * step, jb * step)
            ref = naive.subsequence_search(takes, q, n, k, step=step, exclude=excluded)
            _same(hits, ref, fps)
            np.testing.assert_allclose(hits["grid_s"], step * takes[t][3], rtol=1e-12)  # the files rate
            assert set(hits["match"]) <= {"window", "whole take"}
            assert ((hits["match"] == "whole take") == (hits["length_s"] * fps < n - 1e-6)).all()


@settings(max_examples=4, deadline=None, suppress_health_check=[HealthCheck.too_slow], **QUICK)
@given(
    fps=st.sampled_from([25.0, 30.0, 48.0]),
    step=st.integers(1, 4),
    # 0.4 s or more: longer than the seconds filter's window (0.32 s) and one velocity
    seconds=st.lists(st.floats(0.4, 2.5).map(lambda f: round(f, 3)), min_size=2, max_size=4),
    query_s=st.floats(0.4, 2.0).map(lambda f: round(f, 3)),
    kind=st.sampled_from(KINDS),
)
def test_a_query_file_matches_the_reference(fps, step, seconds, query_s, kind) -> None:
    # one take longer than the query, so that the normalisation is fitted on many windows: on two or three
    # (every take shorter than the query) float32 blocks give distances to about 1e-5 only
    seconds = [max(seconds[0], query_s + 1.0), *seconds[1:]]
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp)
        s, takes = _library(d, fps, step, seconds, ["walk", "kick", "wave", "run"][: len(seconds)])
        path = write_bvh(d / "query.bvh", make_motion(kind, seed=99, fps=fps, seconds=query_s, glitches=False))
        hits = s.find(str(path), k=4, skip_frames=0)
        q = _frames(path)
        n = max(1, round((len(q[0]) - naive.filter_frames(q[3])) / step)) * step
        _same(hits, naive.subsequence_search(takes, q, n, 4, step=step), fps)
        assert hits.attrs["n_excluded"] == 0


def test_ties_go_to_the_earlier_take_then_the_earlier_start(tmp_path: Path) -> None:
    """Two takes with the same frames: every window of the second ties with one of the first, and the
    hits alternate first take, second take (by library row), each pair in the same place."""
    fps = 30.0
    (tmp_path / "takes").mkdir()
    m = make_motion("walk", seed=4, fps=fps, seconds=2.0, glitches=False)
    for name in ("a", "b"):
        write_bvh(tmp_path / "takes" / f"{name}.bvh", m)
    write_bvh(tmp_path / "takes" / "c.bvh", make_motion("kick", seed=5, fps=fps, seconds=1.5, glitches=False))
    out = tmp_path / "lib.fmd"
    index_library([tmp_path / "takes"], out, skip_frames=0, window_hop=1 / fps, progress=False)
    s = WindowSearch(refine=False).fit(out)
    takes = [_frames(p) for p in map(str, s.table_.meta["path"])]
    hits = s.find("c@0.2-0.9", k=6)
    m = naive.filter_frames(1 / fps)  # velocities 6 .. 26 come from frames 6 .. 26 + m
    ref = naive.subsequence_search(takes, (takes[2][0][6 : 27 + m], *takes[2][1:]), 21, 6, exclude=(2, 6, 27))
    _same(hits, ref, fps)
    names = hits["name"].tolist()
    pairs = list(zip(names[0::2], names[1::2], strict=True))
    assert pairs[0] == ("a", "b") and hits["distance"].iloc[0] == hits["distance"].iloc[1]
    assert hits["start_frame"].iloc[0] == hits["start_frame"].iloc[1]


def test_window_features_are_the_references(tmp_path: Path) -> None:
    """The 61-LOG-cons-nqua features of a take, column by column, are naive.energy_features_61 of its frames."""
    from fmdistance.features import compute_features

    path = write_bvh(tmp_path / "kick.bvh", make_motion("kick", seed=3, fps=60.0, seconds=1.5, glitches=False))
    x, cols = compute_features([fmdistance_profile(path)], "61-LOG-cons-nqua-unnorm")
    frames, rotation, scale, dt, height = _frames(path)
    ref = naive.energy_features_61(frames, rotation, scale, dt, height=height)
    np.testing.assert_allclose(x[0], ref, rtol=1e-7, atol=1e-9)
    assert cols[-2:] == ["root_horizontal", "root_vertical"]


def fmdistance_profile(path):
    import fmdistance

    return fmdistance.profile(path, skip_frames=0)


def test_a_tie_across_starts_goes_to_the_earlier_take(tmp_path: Path) -> None:
    """Take "b" is take "a" from its 10th frame on: b's window at s is a's at s + 10, the same frames. The
    one best hit is a's (the earlier library row), though b's starts earlier."""
    fps = 30.0
    (tmp_path / "takes").mkdir()
    m = make_motion("walk", seed=4, fps=fps, seconds=2.0, glitches=False)
    write_bvh(tmp_path / "takes" / "a.bvh", m)
    write_bvh(tmp_path / "takes" / "b.bvh", m.__class__(**{**m.__dict__, "channels": m.channels[10:]}))
    write_bvh(tmp_path / "takes" / "c.bvh", make_motion("wave", seed=5, fps=fps, seconds=1.5, glitches=False))
    out = tmp_path / "lib.fmd"
    index_library([tmp_path / "takes"], out, skip_frames=0, window_hop=1 / fps, progress=False)
    s = WindowSearch(refine=False).fit(out)
    best = s.find("a@0.6-1.3", k=1, keep_self=True)  # a at frame 18 and b at frame 8: the same frames
    assert best["name"].tolist() == ["a"] and best["start_frame"].iloc[0] == 18 and best["distance"].iloc[0] < 1e-9
    two = s.find("a@0.6-1.3", k=2, keep_self=True)
    assert two["name"].tolist() == ["a", "b"] and two["start_frame"].tolist() == [18, 8]
    assert two["distance"].iloc[0] == two["distance"].iloc[1]
    takes = [_frames(p) for p in map(str, s.table_.meta["path"])]
    m = naive.filter_frames(1 / fps)
    _same(two, naive.subsequence_search(takes, (takes[0][0][18 : 39 + m], *takes[0][1:]), 21, 2), fps)


def test_takes_of_one_block_and_shorter_than_the_query(tmp_path: Path) -> None:
    """Takes of 1 velocity (M + 1 frames), of a few, and longer than the query: the short ones are one window each."""
    fps = 30.0
    m = naive.filter_frames(1 / fps)  # velocity v comes from frames v .. v + m
    (tmp_path / "takes").mkdir()
    for name, frames, kind in (("a", 60, "walk"), ("b", m + 1, "kick"), ("c", m + 9, "wave")):
        mo = make_motion(kind, seed=len(name) + frames, fps=fps, seconds=3.0, glitches=False)
        write_bvh(tmp_path / "takes" / f"{name}.bvh", mo.__class__(**{**mo.__dict__, "channels": mo.channels[:frames]}))
    out = tmp_path / "lib.fmd"
    index_library([tmp_path / "takes"], out, skip_frames=0, window_hop=1 / fps, progress=False)
    s = WindowSearch(refine=False).fit(out)
    path = write_bvh(tmp_path / "query.bvh", make_motion("run", seed=9, fps=fps, seconds=0.8, glitches=False))
    hits = s.find(str(path), k=10, skip_frames=0)
    takes = [_frames(p) for p in map(str, s.table_.meta["path"])]
    q = _frames(path)
    _same(hits, naive.subsequence_search(takes, q, len(q[0]) - m, 10), fps)
    short = hits[hits["name"].isin(["b", "c"])]
    assert sorted(short["name"]) == ["b", "c"] and (short["match"] == "whole take").all()
    assert sorted(round(v * fps) for v in short["length_s"]) == [1, 9]
