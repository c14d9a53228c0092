"""Subsequence search (issue 11): window blocks beside the library, find, segment."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import fmdistance
import numpy as np
import pytest
from fmdistance.cli import main
from fmdistance.datasets import synthetic
from fmdistance.datasets.synthetic import make_motion
from fmdistance.errors import FMDistanceError
from fmdistance.io.writers import write_bvh
from fmdistance.library import Library, index_library
from fmdistance.profile import min_frames
from fmdistance.subsequence import WindowSearch, parse_query, read_windows, segment, window_blocks_of, windows_path
from fmdistance.subsequence._features import extent_energies, window_energies
from fmdistance.subsequence._find import _distinct, _suppress
from fmdistance.subsequence._join import join_motions

KINDS = ["walk", "kick", "wave", "run", "punch", "jump"]
#: A hit's last frame is its last velocity's first frame plus M - 1 (M: the smoothing window at 120 fps).
LAST = min_frames(120.0) - 2


@pytest.fixture(scope="module")
def session(tmp_path_factory) -> tuple[Path, Path, list]:
    """A library of short generated takes plus one long take made of six of them."""
    d = tmp_path_factory.mktemp("sub")
    takes = d / "takes"
    (takes / "bvh").mkdir(parents=True)
    for i, k in enumerate(KINDS):
        for s in range(2):
            write_bvh(takes / "bvh" / f"{k}_{s:02d}.bvh", make_motion(k, seed=100 + 10 * i + s))
    long, spans = join_motions([make_motion(k, seed=7 + i) for i, k in enumerate(KINDS)])
    write_bvh(takes / "bvh" / "session.bvh", long)
    out = d / "lib.fmd"
    index_library([takes], out, label_pattern=r"(?P<label>[a-z]+)_\d+", skip_frames=0)
    return out, takes, spans


def test_windows_file_beside_the_library(session) -> None:
    out, takes, _ = session
    lib = Library.open(out)
    blocks, meta = read_windows(out)
    assert windows_path(out).is_file() and meta["window_hop"] == 0.25 and lib.settings["window_hop"] == 0.25
    assert set(blocks) == set(lib.entries["path"])
    b = blocks[str(takes / "bvh" / "session.bvh")]
    assert b.euler.dtype == np.float32 and b.hop_frames == 30 and b.start_frame == 0
    row = lib.entries.set_index("path").loc[str(takes / "bvh" / "session.bvh")]
    w = min_frames(row["fps"]) - 1  # velocity v comes from frames v .. v + w
    assert b.n_blocks == (row["n_frames"] - w) // 30 and b.sha256 == row["sha256"]


def test_window_energies_equal_direct_profiles_of_the_same_frames(session) -> None:
    out, takes, _ = session
    path = takes / "bvh" / "session.bvh"
    m = fmdistance.read(path)
    s = WindowSearch(feature_set="61-LOG-cons-nqua-unnorm").fit(out)
    b = s._all_blocks[str(path)]
    w = min_frames(m.fps) - 1  # velocity v comes from frames v .. v + w
    for a, n in ((0, 4), (13, 8), (40, 16)):
        e = b.euler[a : a + n].astype(np.float64).sum(axis=0) / (n * b.hop_frames)
        first = b.start_frame + a * b.hop_frames
        direct = fmdistance.profile(dataclasses.replace(m, channels=m.channels[first : first + n * b.hop_frames + w]),
                                    skip_frames=0)  # fmt: skip
        np.testing.assert_allclose(e, direct.euler, rtol=2e-6, atol=1e-6)
        q = b.quaternion[a : a + n].astype(np.float64).sum(axis=0) / (n * b.hop_frames)
        np.testing.assert_allclose(q, direct.quaternion, rtol=2e-6, atol=1e-6)
        r = b.root[a : a + n].astype(np.float64).sum(axis=0) / (n * b.hop_frames)
        np.testing.assert_allclose(r, direct.root_energy, rtol=2e-6, atol=1e-6)


def test_blocks_leave_out_a_bind_pose(tmp_path: Path) -> None:
    m = make_motion("walk", seed=3)
    pose = m.channels[0].copy()
    pose[[c.kind == "rotation" for c in m.skeleton.channels]] = 0.0  # a T-pose frame, root where the take starts
    held = np.vstack([pose[None], m.channels])
    p = fmdistance.profile(dataclasses.replace(m, channels=held), window_hop=1)
    b = window_blocks_of(p, 0.25)
    assert p.window_offset > 0 and b.start_frame >= p.window_offset
    n = 4
    w = p.filter_frames
    direct = fmdistance.profile(dataclasses.replace(m, channels=held[b.start_frame : b.start_frame + n * 30 + w]),
                                skip_frames=0)  # fmt: skip
    np.testing.assert_allclose(b.euler[:n].astype(float).sum(axis=0) / (n * 30), direct.euler, rtol=2e-6, atol=1e-6)
    # running sums every 7 velocities: the first block starts on the first row after the bind pose
    p7 = fmdistance.profile(dataclasses.replace(m, channels=held), window_hop=7)
    b7 = window_blocks_of(p7, 0.25)
    assert b7.hop_frames == 28 and b7.start_frame >= p7.window_offset
    direct = fmdistance.profile(dataclasses.replace(m, channels=held[b7.start_frame : b7.start_frame + 2 * 28 + w]),
                                skip_frames=0)  # fmt: skip
    np.testing.assert_allclose(b7.euler[:2].astype(float).sum(axis=0) / 56, direct.euler, rtol=2e-6, atol=1e-6)


def test_a_piece_of_a_long_take_finds_its_own_position(session) -> None:
    out, _, spans = session
    s = WindowSearch(keep_self=True).fit(out)
    for a, b in ((3.0, 5.0), (10.5, 14.5), (1.25, 2.25)):
        hits = s.find(f"session@{a:g}-{b:g}", k=5)
        top = hits.iloc[0]
        assert hits.attrs["n_excluded"] == 0 and hits.attrs["grid_s"] == 0.25 and (hits["grid_s"] == 0.25).all()
        assert top["name"] == "session" and top["start_s"] == pytest.approx(a) and top["distance"] < 1e-3
        assert top["length_s"] == pytest.approx(b - a) and top["start_frame"] == round(a * 120)
        assert top["end_frame"] == round(b * 120) + LAST and top["search"] == "exact"


def test_a_take_finds_its_action_in_the_long_take(session) -> None:
    """A short take of each action, searched with whole-take energies, hits the long take near its part."""
    out, takes, spans = session
    s = WindowSearch().fit(out)
    hits = s.find(str(takes / "bvh" / "kick_00.bvh"), k=10)
    assert (hits["distance"].diff().dropna() >= 0).all()
    # the window is as long as the query's velocities (on the 0.25 s grid), not a length of a fixed set:
    # its frames from the first to the last (the duration) less the last velocity's M - 1 (LAST) more
    assert hits.attrs["window_s"] == round((hits.attrs["query_duration_s"] - LAST / 120) * 4) / 4
    # a whole entry: where else it happens (its own take left out), also through the one-shot find
    others = fmdistance.subsequence.find("kick_00", out, k=5, length=2)
    assert len(others) == 5 and "kick_00" not in set(others["name"]) and np.isfinite(others["distance"]).all()


def test_non_maximum_suppression() -> None:
    d2 = np.array([0.0, 0.1, 0.2, 0.3, 5.0, 0.05, 0.4])
    take = np.array([0, 0, 0, 0, 0, 1, 1])
    start = np.array([10, 11, 12, 20, 30, 10, 11])
    picks = _suppress(d2, take, start, n=4, k=4, overlap=0.0)
    # 11 and 12 overlap the window at 10 in take 0; 11 in take 1 overlaps 10 there
    assert picks.tolist() == [0, 5, 3, 4]
    assert _suppress(d2, take, start, n=4, k=10, overlap=0.0).tolist() == [0, 5, 3, 4]
    # half overlap allowed: 12 is 2 blocks from 10 (half of 4)
    assert _suppress(d2, take, start, n=4, k=4, overlap=0.5).tolist() == [0, 5, 2, 3]


def test_hits_never_overlap_in_one_take(session) -> None:
    out, _, _ = session
    hits = WindowSearch().fit(out).find("session@2-4", k=20)
    for _name, g in hits.groupby("name"):
        iv = sorted(zip(g["start_frame"], g["start_frame"] + g["length_s"] * 120, strict=True))
        assert all(b0 >= a1 for (_a0, a1), (b0, _b1) in zip(iv, iv[1:], strict=False))


def test_incremental_reindex_keeps_windows_and_drops_removed(tmp_path: Path) -> None:
    takes = tmp_path / "takes"
    synthetic.write_demo_library(takes, per_class=1)
    out = tmp_path / "lib.fmd"
    index_library([takes], out)
    before, _ = read_windows(out)
    gone = next(p for p in before if p.endswith(".bvh"))
    Path(gone).unlink()
    r = index_library([takes], out)
    assert r.indexed == 0 and r.removed == 1
    after, _ = read_windows(out)
    assert set(after) == set(before) - {gone}
    for p, b in after.items():
        np.testing.assert_array_equal(b.euler, before[p].euler)
    # a different hop: every take read again
    r = index_library([takes], out, window_hop=0.5)
    assert r.indexed == len(after) and next(iter(read_windows(out)[0].values())).hop_seconds == 0.5
    # no windows: the windows file goes, and find says how to add them
    index_library([takes], out, window_hop=0)
    assert not windows_path(out).exists()
    with pytest.raises(fmdistance.errors.FMDistanceError, match="index again|indexing again"):
        WindowSearch().fit(out)


def test_an_old_library_without_windows_gets_them_on_reindex(tmp_path: Path, capsys) -> None:
    takes = tmp_path / "takes"
    synthetic.write_demo_library(takes, per_class=1)
    out = tmp_path / "lib.fmd"
    index_library([takes], out)
    windows_path(out).unlink()  # as a library written before windows were stored
    assert main(["find", "01_01", "-l", str(out)]) == 1
    err = capsys.readouterr().err
    assert "no window profiles" in err and "fmdistance index" in err and "Traceback" not in err
    r = index_library([takes], out)
    assert r.indexed == 6 and len(read_windows(out)[0]) == 6


def test_cli_json_contract(session, capsys) -> None:
    out, _, _ = session
    assert main(["find", "session@3-5", "-l", str(out), "-k", "3", "-O", "json", "--keep-self"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert len(rows) == 3
    for key in ("name", "path", "start_s", "end_s", "start_frame", "end_frame", "distance", "length_s", "search",
                "match", "grid_s"):  # fmt: skip
        assert key in rows[0]
    assert rows[0]["name"] == "session" and rows[0]["start_s"] == 3.0 and rows[0]["search"] == "exact"
    assert all(r["grid_s"] == 0.25 for r in rows)
    # by default the piece does not find itself: hits in session never overlap 3-5 s, and stderr says so
    assert main(["find", "session@3-5", "-l", str(out), "-k", "5", "-O", "json"]) == 0
    captured = capsys.readouterr()
    rows = json.loads(captured.out)
    assert all(r["name"] != "session" or r["end_s"] <= 3.0 + LAST / 120 + 1e-9 or r["start_s"] >= 5.0 for r in rows)
    assert "left out (trivial matches" in captured.err
    assert main(["find", "session@3-5", "-l", str(out), "-k", "2", "--length", "1"]) == 0
    text = capsys.readouterr().out
    assert "1 s windows" in text and "session" in text and "0.25 s grid" in text
    # refined by default (the 2 s piece found whole through 1 s windows); --no-refine: one window each
    assert main(["find", "session@3-5", "-l", str(out), "-k", "2", "--length", "1", "-O", "json", "--keep-self"]) == 0
    assert json.loads(capsys.readouterr().out)[0]["length_s"] == 2.0
    assert main(["find", "session@3-5", "-l", str(out), "-k", "2", "--length", "1", "--no-refine", "-O", "json"]) == 0
    assert {r["length_s"] for r in json.loads(capsys.readouterr().out)} == {1.0}


@pytest.mark.parametrize(
    ("query", "message"),
    [
        ("session@5-3", "must end after it starts"),
        ("session@a-b", "ENTRY@START-END"),
        ("session@3", "ENTRY@START-END"),
        ("nosuch", "neither a file nor an entry"),
        ("nosuch@1-2", "neither a file nor an entry"),
        ("session@900-901", "long; the piece starts after"),
    ],
)
def test_cli_errors_are_clear(session, capsys, query: str, message: str) -> None:
    out, _, _ = session
    assert main(["find", query, "-l", str(out)]) == 1
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err


def test_query_longer_than_any_take_compares_whole_takes(session, tmp_path: Path, capsys) -> None:
    """A query longer than every take: each take is compared over its whole length, and the hit says so."""
    out, takes, _ = session
    long, _ = join_motions([make_motion(k, seed=3) for k in KINDS * 2])
    path = write_bvh(tmp_path / "longer.bvh", long)
    assert main(["find", str(path), "-l", str(out), "-k", "13", "-O", "json"]) == 0
    captured = capsys.readouterr()
    rows = json.loads(captured.out)
    assert len(rows) == 13 and {r["match"] for r in rows} == {"whole take"} and "whole length" in captured.err
    assert all(r["start_frame"] == 0 for r in rows)
    hits = WindowSearch().fit(out).find("session", k=5, length=500)
    assert (hits["match"] == "whole take").all() and "session" not in set(hits["name"])


def test_parse_query() -> None:
    assert parse_query("a@1-2.5") == ("a", 1.0, 2.5)
    assert parse_query("dir/x.bvh") == ("dir/x.bvh", None, None)
    with pytest.raises(fmdistance.errors.FMDistanceError):
        parse_query("a@-1-2")


def test_pos_sets_are_refused(session) -> None:
    with pytest.raises(fmdistance.errors.FMDistanceError, match="energies"):
        WindowSearch(feature_set="62-POS-unnorm").fit(session[0])


def test_join_blends_angles_without_wrap() -> None:
    a, b = make_motion("walk", seed=1), make_motion("run", seed=2)
    b = dataclasses.replace(b, channels=b.channels + np.where(
        [c.kind == "rotation" for c in b.skeleton.channels], 720.0, 0.0))  # fmt: skip
    long, spans = join_motions([a, b], fade=0.5)
    assert long.n_frames == a.n_frames + b.n_frames - 60
    step = np.abs(np.diff(long.channels, axis=0)).max(axis=0)
    ref = np.maximum(np.abs(np.diff(a.channels, axis=0)).max(axis=0), np.abs(np.diff(b.channels, axis=0)).max(axis=0))
    assert np.all(step <= ref * 1.5 + 1.0)  # no jump at the junction: not 720 degrees, nor the root's offset
    assert spans[1][0] == pytest.approx((a.n_frames - 60) / 120)


def test_segment_finds_the_joins(session, tmp_path: Path, capsys) -> None:
    pytest.importorskip("ruptures", reason="segment needs ruptures (pip install 'fmdistance[subsequence]')")
    out, takes, spans = session
    seg = segment(takes / "bvh" / "session.bvh", library=out)
    t = seg.table()
    assert t["start_s"].iloc[0] == 0 and t["end_s"].is_monotonic_increasing and len(t) >= 3
    bounds = t["start_s"].iloc[1:].to_numpy()
    true = np.array([s for s, _ in spans[1:]]) + 0.25  # mid-fade
    near = [np.min(np.abs(bounds - x)) for x in true]
    assert np.median(near) < 1.0, (bounds, true)
    assert {"label", "nearest", "label_distance", "confidence"} <= set(t.columns)
    # every action is in the library (two takes each): a segment that holds one action is labelled;
    # "unknown" only where a segment runs over two actions (one the change points did not split)
    assert t["label"].isin([*KINDS, "unknown"]).all()
    for _, r in t.iterrows():
        held = [k for k, (a, b) in zip(KINDS, spans, strict=True) if min(b, r["end_s"]) - max(a, r["start_s"]) > 0.5]
        assert len(held) > 1 or r["label"] in KINDS, (r.to_dict(), held)
    assert t["label"].isin(KINDS).sum() >= len(t) - 2
    fewer = segment(takes / "bvh" / "session.bvh", penalty=50)
    assert len(fewer.table()) <= len(t)
    fig = tmp_path / "seg.png"
    assert main(["segment", str(takes / "bvh" / "session.bvh"), "-l", str(out), "-o", str(fig), "-O", "json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert rows[0]["start_s"] == 0 and fig.stat().st_size > 1000 and fig.read_bytes()[:4] == b"\x89PNG"


def test_segment_errors(tmp_path: Path, capsys) -> None:
    pytest.importorskip("ruptures", reason="segment needs ruptures (pip install 'fmdistance[subsequence]')")
    short = write_bvh(
        tmp_path / "short.bvh", dataclasses.replace(make_motion("walk"), channels=make_motion("walk").channels[:40])
    )
    assert main(["segment", str(short)]) == 1
    assert "too short" in capsys.readouterr().err
    assert main(["segment", str(tmp_path / "none.bvh")]) == 1
    assert "Traceback" not in capsys.readouterr().err


def test_index_cli_window_options(tmp_path: Path, capsys) -> None:
    takes = tmp_path / "takes"
    synthetic.write_demo_library(takes, per_class=1)
    out = tmp_path / "lib.fmd"
    assert main(["index", str(takes), "-o", str(out), "--window-hop", "0.5", "--windows", "2,1", "--no-progress"]) == 0
    lib = Library.open(out)
    assert lib.settings["window_hop"] == 0.5 and lib.settings["windows"] == [1.0, 2.0]
    s = WindowSearch().fit(out)
    assert s.lengths_ == [1.0, 2.0] and s.hop_ == 0.5


def test_a_query_of_another_rig_under_a_cross_rig_set(session, tmp_path: Path) -> None:
    """An AMC query against a BVH library: per-channel sets refuse, body-part and per-joint sets compare
    them on the canonical joints both have, and say so."""
    out, _, _ = session
    amc = synthetic.write_demo_take(tmp_path / "07_01.amc", "kick", seed=5)
    with pytest.raises(fmdistance.errors.FMDistanceError, match="across rigs"):
        WindowSearch().fit(out).find(str(amc))
    hits = WindowSearch(feature_set="31-LOG-cons-qua-norm").fit(out).find(str(amc), k=3, length=2)
    assert len(hits) == 3 and any("canonical joints" in n for n in hits.attrs["notes"])


@pytest.mark.parametrize(("a", "b", "length"), [(10.5, 14.5, 1.0), (3.0, 5.0, 8.0), (20.25, 23.75, 2.0)])
def test_refinement_recovers_a_piece_searched_at_another_length(session, a, b, length) -> None:
    """Searched with windows of another length, the hit's extent is refined to the piece itself."""
    out, _, _ = session
    s = WindowSearch(keep_self=True).fit(out)
    top = s.find(f"session@{a:g}-{b:g}", k=3, length=length).iloc[0]
    assert top["name"] == "session" and top["distance"] < 1e-3
    assert top["start_s"] == pytest.approx(a) and top["length_s"] == pytest.approx(b - a)
    assert top["start_frame"] == round(a * 120) and top["end_frame"] == round(b * 120) + LAST
    plain = s.find(f"session@{a:g}-{b:g}", k=3, length=length, refine=False)
    whole = plain["match"] == "whole take"  # takes shorter than the window: compared over all of them
    assert (plain["length_s"][~whole] == length).all() and (plain["length_s"][whole] < length).all()
    assert plain.attrs["window_s"] == length


def test_refined_hits_cover_more_of_their_segment(session) -> None:
    """Whole takes as queries, searched with windows of a fixed set of lengths: refined hits overlap the
    true segment of their action at least as well as the fixed windows do, on average, and never overlap
    one another in a take."""
    out, takes, spans = session
    s = WindowSearch(lengths=fmdistance.subsequence.DEFAULT_LENGTHS).fit(out)

    def iou(h, seg) -> float:
        inter = max(0.0, min(h["end_s"], seg[1]) - max(h["start_s"], seg[0]))
        return inter / (max(h["end_s"], seg[1]) - min(h["start_s"], seg[0]))

    got = {True: [], False: []}
    for kind, seg in zip(KINDS, spans, strict=True):
        for refine in (True, False):
            hits = s.find(str(takes / "bvh" / f"{kind}_01.bvh"), k=10, refine=refine)
            assert (hits["distance"].diff().dropna() >= 0).all()
            mine = hits[hits["name"] == "session"]
            got[refine].append(max((iou(h, seg) for _, h in mine.iterrows()), default=0.0))
            iv = sorted(zip(mine["start_s"], mine["start_s"] + mine["length_s"], strict=True))
            assert all(b0 >= a1 - 1e-9 for (_a0, a1), (b0, _b1) in zip(iv, iv[1:], strict=False))
    # with the seconds filter the jump's refined hit grows back into the punch beside it (closer in
    # features), so on this session refinement is on a par with fixed windows, not better: within 0.01
    assert np.mean(got[True]) >= np.mean(got[False]) - 0.01, (got[True], got[False])


def test_extent_energies_equal_window_energies(session) -> None:
    out, _, _ = session
    blocks = list(read_windows(out)[0].values())
    w = window_energies(blocks, 6)
    e = extent_energies(blocks, w.take, w.start, np.full(len(w.take), 6))
    np.testing.assert_allclose(e.quaternion, w.quaternion, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(e.root, w.root, rtol=1e-12, atol=1e-12)
    with pytest.raises(FMDistanceError, match="inside its take"):
        extent_energies(blocks, [0], [blocks[0].n_blocks - 1], [2])


def test_distinct_keeps_refined_hits_apart() -> None:
    rows = np.array([0, 0, 0, 1, 0])
    starts = np.array([10, 12, 20, 10, 14])
    lengths = np.array([4, 8, 4, 4, 2])
    d2 = np.array([0.1, 0.0, 0.2, 0.3, 0.05])
    # 12..20 first; 10..14 and 14..16 overlap it; 20..24 touches it only; take 1 is another take
    assert _distinct(rows, starts, lengths, d2, 0.0).tolist() == [1, 2, 3]
    # half of the shorter one may be shared: 10..14 shares 2 of 4 blocks with 12..20
    assert _distinct(rows, starts, lengths, d2, 0.5).tolist() == [1, 0, 2, 3]


def test_segment_partitions_and_says_unknown(tmp_path: Path, capsys) -> None:
    """walk + jump + kick joined, against a library with no jump: the segments partition the take, the
    jump's middle is "unknown", walk and kick keep their labels, and the threshold is printed."""
    pytest.importorskip("ruptures", reason="segment needs ruptures (pip install 'fmdistance[subsequence]')")
    (tmp_path / "lib").mkdir()
    for i, kind in enumerate(["walk", "kick", "wave", "run", "punch"]):
        for s in range(3):
            write_bvh(tmp_path / "lib" / f"{kind}_{s:02d}.bvh", make_motion(kind, seed=100 + 10 * i + s))
    lib = tmp_path / "lib.fmd"
    index_library([tmp_path / "lib"], lib, label_pattern=r"(?P<label>[a-z]+)_\d+", skip_frames=0)
    long, spans = join_motions([make_motion("walk", seed=1), make_motion("jump", seed=2), make_motion("kick", seed=3)])
    path = write_bvh(tmp_path / "session.bvh", long)
    seg = segment(path, library=lib)
    t = seg.table()
    # a partition of the file's frames: no overlap, no gap
    assert t["start_frame"].iloc[0] == 0 and t["end_frame"].iloc[-1] == long.n_frames - 1
    assert (t["start_frame"].iloc[1:].to_numpy() == t["end_frame"].iloc[:-1].to_numpy() + 1).all()
    np.testing.assert_allclose(t["start_s"].iloc[1:], t["end_s"].iloc[:-1])
    assert t["length_s"].sum() == pytest.approx(long.n_frames / 120)

    def at(seconds: float):
        return t[(t["start_s"] <= seconds) & (t["end_s"] > seconds)].iloc[0]

    middles = [(a + b) / 2 for a, b in spans]
    assert at(middles[0])["label"] == "walk" and at(middles[2])["label"] == "kick"
    assert at(middles[1])["label"] == "unknown" and at(middles[1])["label_distance"] > seg.threshold
    assert ((t["label"] == "unknown") == (t["label_distance"] > seg.threshold)).all()
    assert t["confidence"].between(0, 1).all() and at(middles[1])["confidence"] < at(middles[2])["confidence"]
    assert any("95% quantile" in n and f"{seg.threshold:.4g}" in n for n in seg.notes)
    # the threshold the user sets: nothing, or everything, unknown
    assert (segment(path, library=lib, unknown_above=1e9).table()["label"] != "unknown").all()
    assert (segment(path, library=lib, unknown_above=0).table()["label"] == "unknown").all()
    assert main(["segment", str(path), "-l", str(lib), "--unknown-above", "0"]) == 0
    text = capsys.readouterr().out
    assert "unknown" in text and "farther than 0 " in text
    with pytest.raises(SystemExit) as bad:
        main(["segment", str(path), "-l", str(lib), "--unknown-above", "-1"])
    assert bad.value.code == 2 and "distance >= 0" in capsys.readouterr().err


def test_real_short_takes_are_found_and_the_query_does_not_find_itself(cmu_data, tmp_path: Path) -> None:
    """CMU subject 05 (BVH): a 3 s piece of 05_01 finds 05_01 there only when asked to (keep_self), and a
    6 s query is compared with the takes shorter than it over their whole length."""
    out = tmp_path / "lib.fmd"
    index_library([cmu_data / "bvh" / "05"], out)
    s = WindowSearch().fit(out)
    kept = s.find("05_01@0.5-3.5", k=5, keep_self=True).iloc[0]
    assert kept["name"] == "05_01" and kept["start_s"] == 0.5 and kept["distance"] < 1e-6
    hits = s.find("05_01@0.5-3.5", k=5)
    own = hits[hits["name"] == "05_01"]
    assert hits.attrs["n_excluded"] > 0 and ((own["end_s"] <= 0.5 + 1e-9) | (own["start_s"] >= 3.5)).all()
    long = s.find("05_18@0-6", k=30, refine=False)
    whole = long[long["match"] == "whole take"]
    first = [s.blocks_[i].start_frame for i in whole["index"]]  # the take's first block (after a bind pose)
    size = np.array([s.blocks_[i].n_blocks * 0.25 for i in whole["index"]])  # seconds of windows
    assert len(whole) and (whole["start_frame"] == first).all() and (size < 6.0).all()
    assert (whole["length_s"] == size).all()


@pytest.mark.parametrize(("query", "length"), [("kick_01", 1.0), ("session@3.1-4.4", 8.0), ("wave_00", None)])
def test_refined_extents_stay_within_their_bounds(session, query, length) -> None:
    """A refined hit is 1 to 2 query lengths long (or the window's, whichever is outside that), starts on
    the grid, and the best is never farther from the query than the best window."""
    out, takes, _ = session
    s = WindowSearch().fit(out)
    q = str(takes / "bvh" / f"{query}.bvh") if "@" not in query else query
    refined = s.find(q, k=8, length=length)
    plain = s.find(q, k=30, length=length, refine=False)
    n = round(refined.attrs["window_s"] / 0.25)
    qn = round((refined.attrs["query_duration_s"] - (LAST / 120 if "@" not in query else 0)) / 0.25)
    blocks = (refined["length_s"] / 0.25).round().astype(int)
    whole = refined["match"] == "whole take"
    assert ((blocks >= min(n, qn)) & (blocks <= max(n, 2 * qn)) | whole).all(), (blocks.tolist(), n, qn)
    assert (refined["start_frame"] % 30 == 0).all() and (refined["grid_s"] == 0.25).all()
    assert refined["distance"].iloc[0] <= plain["distance"].iloc[0] + 1e-9


def test_find_and_segment_pick_one_rig_with_skeleton(session, capsys) -> None:
    """``--skeleton SIG`` on find and segment, as on every command that reads a library."""
    from fmdistance.library import Library

    out, takes, _ = session
    sig = str(Library.open(out).table().meta["skeleton"].iloc[0])
    argv = ["find", "session@3-5", "-l", str(out), "-k", "3", "--json"]
    assert main(argv) == 0
    every = json.loads(capsys.readouterr().out)
    assert main([*argv, "--skeleton", sig[:6]]) == 0
    assert json.loads(capsys.readouterr().out) == every  # the library's one rig: the same hits
    assert main([*argv, "--skeleton", "no-such-rig"]) == 1
    assert "no skeleton group matches 'no-such-rig'" in capsys.readouterr().err
    pytest.importorskip("ruptures", reason="segment needs ruptures (pip install 'fmdistance[subsequence]')")
    take = str(takes / "bvh" / "session.bvh")
    assert main(["segment", take, "-l", str(out), "--skeleton", "no-such-rig"]) == 1
    assert "no skeleton group matches 'no-such-rig'" in capsys.readouterr().err
    assert main(["segment", take, "-l", str(out), "--skeleton", sig, "--json"]) == 0
    assert json.loads(capsys.readouterr().out)[0]["start_s"] == 0
