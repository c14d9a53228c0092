"""fmdistance duplicates: every kind of copy found on generated motions, and the takes that are not copies."""

from __future__ import annotations

import shutil
from dataclasses import replace
from itertools import combinations

import numpy as np
import pytest
from fmdistance.cli import main
from fmdistance.datasets import synthetic
from fmdistance.duplicates import KINDS, align, count_copies, find_duplicates, motion_hash, pose_track
from fmdistance.duplicates._copies import jittered, mirrored, resampled, rescaled, trimmed
from fmdistance.io import read
from fmdistance.io.writers import atomic_write, write_amc, write_bvh
from fmdistance.library import Library, index_library


def _still(seed: int, kind: str = "wave") -> object:
    """A take that holds one pose for 80 % of its length, then moves."""
    m = synthetic.make_motion(kind, seed=seed, seconds=6.0, glitches=False)
    x = m.channels.copy()
    cut = int(0.8 * len(x))
    x[:cut] = x[cut]
    return replace(m, channels=x)


@pytest.fixture(scope="module")
def lib(tmp_path_factory):
    """A library of generated takes and their copies; returns (library path, {file: (source, kind)})."""
    d = tmp_path_factory.mktemp("dupes")
    takes = d / "takes"
    src = {}
    for name, kind, seed in [("walkA", "walk", 1), ("walkB", "walk", 2), ("runA", "run", 3), ("waveA", "wave", 4),
                             ("jumpA", "jump", 5)]:  # fmt: skip
        src[name] = synthetic.make_motion(kind, seed=seed, seconds=5.0, glitches=False)
    for what in ("orig", "exact", "other"):
        (takes / what).mkdir(parents=True)
        with atomic_write(takes / what / "01.asf") as f:
            f.write(synthetic.asf_text(name="fmdistance-synthetic"))
    truth = {}
    for name, m in src.items():
        write_amc(takes / "orig" / f"01_{name}.amc", m)
    walk, run = src["walkA"], src["runA"]
    shutil.copy(takes / "orig" / "01_walkA.amc", takes / "exact" / "01_walkA.amc")
    truth["exact"] = ("orig/01_walkA.amc", "exact/01_walkA.amc")
    write_bvh(takes / "other" / "walk_format.bvh", walk)
    truth["format"] = ("orig/01_walkA.amc", "other/walk_format.bvh")
    write_bvh(takes / "other" / "run_rate.bvh", resampled(run, 60.0))  # AMC has no frame rate: BVH says it
    truth["rate"] = ("orig/01_runA.amc", "other/run_rate.bvh")
    write_bvh(takes / "other" / "wave_rig.bvh", rescaled(src["waveA"], 1.3))
    write_bvh(takes / "other" / "wave_bvh.bvh", src["waveA"])
    truth["rig"] = ("other/wave_bvh.bvh", "other/wave_rig.bvh")
    truth["format "] = ("orig/01_waveA.amc", "other/wave_bvh.bvh")  # (a second format pair)
    write_amc(takes / "other" / "01_jump_trim.amc", trimmed(src["jumpA"], 1.0, 3.5))
    truth["trim"] = ("orig/01_jumpA.amc", "other/01_jump_trim.amc")
    write_amc(takes / "other" / "01_run_mirror.amc", mirrored(run))
    truth["mirror"] = ("orig/01_runA.amc", "other/01_run_mirror.amc")
    write_amc(takes / "other" / "01_walkB_near.amc", jittered(src["walkB"], 0.04, seed=9))
    truth["near"] = ("orig/01_walkB.amc", "other/01_walkB_near.amc")
    # not copies: still takes (still for 80 % of their length), and walks by other performers
    for seed in (11, 12, 13):
        write_amc(takes / "orig" / f"01_still{seed}.amc", _still(seed))
    for seed in (21, 22):
        write_amc(takes / "orig" / f"01_walk{seed}.amc", synthetic.make_motion("walk", seed=seed, seconds=5.0,
                                                                            glitches=False))  # fmt: skip
    index_library([takes], d / "lib.fmd", jobs=1)
    return d / "lib.fmd", truth


@pytest.fixture(scope="module")
def rep(lib):
    return find_duplicates(lib[0])


def _found(rep) -> dict[frozenset, str]:
    def key(p: str) -> str:
        parts = p.replace("\\", "/").split("/")
        return "/".join(parts[-2:])

    rows = rep.pairs[["path_a", "path_b", "kind"]].itertuples(index=False)
    return {frozenset((key(a), key(b))): k for a, b, k in rows}


def test_every_kind_is_found_with_its_kind(lib, rep):
    path, truth = lib
    found = _found(rep)
    for kind, (a, b) in truth.items():
        kind = kind.strip()
        assert found.get(frozenset((a, b))) == kind, (kind, a, b, rep.pairs[["path_a", "path_b", "kind", "evidence"]])


def test_copies_of_one_take_are_grouped_and_nothing_else_is_a_copy(lib, rep):
    path, truth = lib
    # copies of one take are copies of one another: every pair inside each family of copies, nothing else
    family: dict[str, set[str]] = {}
    for a, b in truth.values():
        fa = next((f for f in family.values() if a in f or b in f), None)
        (fa if fa is not None else family.setdefault(a, set())).update((a, b))
    expected = {frozenset(p) for f in family.values() for p in combinations(sorted(f), 2)}
    assert set(_found(rep)) == expected
    names = set(rep.groups["path"].map(lambda p: p.replace("\\", "/").split("/")[-1]))
    assert not any("still" in n or "walk2" in n for n in names)  # still takes and other performers: no copies
    assert rep.groups["group"].nunique() == len(family) == 5  # walkA, walkB, runA, waveA, jumpA


def test_still_takes_and_other_performers_are_far_frame_by_frame(lib):
    path, _ = lib
    meta = Library.open(path).table().meta
    tracks = {}
    for p in meta["path"]:
        if "still" in p or "walk2" in p:
            asf = meta.loc[meta["path"] == p, "asf"].iloc[0]
            tracks[p] = pose_track(read(p, asf=asf))
    assert len(tracks) == 5
    for a, b in combinations(sorted(tracks), 2):
        assert align(tracks[a], tracks[b]).error > 0.5, (a, b)


def test_trim_offset_and_evidence(rep):
    row = rep.pairs[rep.pairs["kind"] == "trim"].iloc[0]
    assert row["path_a"].endswith("01_jumpA.amc")  # a: the longer take, the offset into it
    assert abs(row["offset_s"] - 1.0) < 0.02
    assert "2.50 s of" in row["evidence"] and "frame error" in row["evidence"]


def test_thresholds_are_reported_and_settable(lib, rep):
    strict = find_duplicates(lib[0], copy_tolerance=1e-9, near_tolerance=1e-9, windows=False)
    assert strict.thresholds["copy_tolerance"] == 1e-9
    # with no tolerance only the same motion is a copy (another format of it too): no near duplicates, no noise
    assert (strict.pairs["frame_error"] <= 1e-9).all() and "exact" in set(strict.pairs["kind"])
    assert "near" not in set(strict.pairs["kind"]) and len(strict.pairs) < len(rep.pairs)
    assert rep.thresholds["typical_distance"] > 0
    assert "copy frame error <= 0.08" in rep.summary()


def test_motion_hash_is_of_the_decoded_motion_not_the_bytes(tmp_path):
    m = synthetic.make_motion("walk", seed=3, seconds=1.0)
    a = write_bvh(tmp_path / "a.bvh", m)
    b = tmp_path / "b.bvh"
    b.write_text(a.read_text().replace(" ", "  "))  # other bytes, the same motion
    assert a.read_bytes() != b.read_bytes()
    assert motion_hash(read(a)) == motion_hash(read(b))
    assert motion_hash(read(a)) != motion_hash(replace(m, channels=m.channels + 1e-2))


def test_mirror_twice_is_the_motion():
    m = synthetic.make_motion("wave", seed=2, seconds=2.0)
    twice = mirrored(mirrored(m))
    assert np.allclose(twice.channels, m.channels)
    t, tm = pose_track(m), pose_track(mirrored(m))
    assert align(t, tm.mirrored()).error < 1e-6
    assert align(t, tm).error > 0.1  # a wave with one arm is not its own mirror image


def test_count_copies_is_cheap_and_counts_identical(lib):
    path, _ = lib
    c = count_copies(Library.open(path).table())
    assert c["identical"] == 1 and c["near_zero"] >= 2 and c["entries"] == 18
    # a large library: only the hash count, the neighbour search left out
    big = count_copies(Library.open(path).table(), max_search=10)
    assert big == {"entries": 18, "identical": 1, "near_zero": None}


def test_cli(lib, tmp_path, capsys):
    path, _ = lib
    out = tmp_path / "d.csv"
    assert (
        main(["duplicates", str(path), "-o", str(out), "--kinds", "exact,format", "--no-progress", "--no-windows"]) == 0
    )
    text = capsys.readouterr().out
    assert "thresholds:" in text and "exact" in text and "format" in text
    import pandas as pd

    kinds = pd.read_csv(out)["kind"]
    assert set(kinds) == {"exact", "format"} and (kinds == "exact").sum() == 1
    with pytest.raises(SystemExit) as e:
        main(["duplicates", str(path), "--kinds", "copy"])
    assert e.value.code == 2
    assert main(["duplicates", str(tmp_path / "none.fmd")]) == 1
    assert main(["duplicates", str(path), "--copy-tolerance", "0.3", "--near-tolerance", "0.2", "--no-windows"]) == 1
    assert "must be at least" in capsys.readouterr().err


def test_kinds_are_checked():
    from fmdistance.errors import FMDistanceError

    with pytest.raises(FMDistanceError, match="unknown kind"):
        find_duplicates("x.fmd", kinds=("copy",))
    assert KINDS[0] == "exact"


def test_dedupe_leaves_copies_out_of_the_neighbours():
    import fmdistance
    from fmdistance.evaluation import leave_one_out
    from fmdistance.table import ProfileTable

    kinds = [k for k in ("walk", "run", "wave") for _ in range(3)]
    ps = [fmdistance.profile(synthetic.make_motion(k, seed=i)) for i, k in enumerate(kinds)]
    names = [f"t{i}" for i in range(9)] + ["t0copy", "t4copy"]
    group = [1, None, None, None, 2, None, None, None, None, 1, 2]
    t = ProfileTable.from_profiles(ps + [ps[0], ps[4]], labels=kinds + ["walk", "run"], names=names,
                                   columns={"copy_group": group})  # fmt: skip
    plain = leave_one_out(t, "61-LOG-cons-nqua-norm").predictions.set_index("name")
    assert plain.loc["t0", "neighbour"] == "t0copy" and plain.loc["t0", "distance"] == 0
    r = leave_one_out(t, "61-LOG-cons-nqua-norm", copies="copy_group")
    dd = r.predictions.set_index("name")
    assert dd.loc["t0", "neighbour"] != "t0copy" and dd.loc["t4copy", "neighbour"] != "t4"
    assert (dd["distance"] > 0).all() and "copies of the query left out" in r.protocol


def test_index_and_info_print_the_copies(lib, capsys):
    path, _ = lib
    assert main(["info", str(path)]) == 0
    text = capsys.readouterr().out
    assert "18 entries" in text and "copies: 1 entries with an identical profile" in text


def test_other_walks_of_one_actor_are_not_near_duplicates_but_a_retimed_copy_is(tmp_path):
    """Subject 35's walks are one action by one actor: at their best offset some are within the near
    tolerance of each other (frame error 0.17-0.21), yet none is a copy; a re-timed copy of one is."""
    from conftest import cmu_files

    files = cmu_files("bvh/35/35_*.bvh") + cmu_files("bvh/02/*.bvh") + cmu_files("bvh/05/*.bvh")
    if len(cmu_files("bvh/35/35_0[1-6].bvh")) < 6:
        pytest.skip("CMU BVH takes 35_01..35_06 not found (needs ../shared/data/cmu)")
    takes = tmp_path / "takes"
    takes.mkdir()
    for f in files:
        shutil.copy(f, takes / f.name)
    write_bvh(takes / "35_02_again.bvh", jittered(read(takes / "35_02.bvh"), 0.035, seed=3))
    index_library([takes], tmp_path / "lib.fmd", jobs=1)
    pairs = find_duplicates(tmp_path / "lib.fmd").pairs
    named = {frozenset((a, b)) for a, b in zip(pairs["name_a"], pairs["name_b"], strict=True)}
    assert named == {frozenset(("35_02", "35_02_again"))}, pairs[["name_a", "name_b", "kind", "frame_error"]]
    assert pairs["kind"].iloc[0] == "near" and "re-timed" in pairs["evidence"].iloc[0]


def test_a_retimed_copy_of_a_short_take_is_a_copy_once_retimed():
    """49_05 lasts 1.4 s: 35 ms of re-timing is a 16% change of speed, and its ends start off the
    band's corner; with open ends the re-timed error comes under the copy tolerance (0.083 without)."""
    from conftest import cmu_files
    from fmdistance.duplicates import DEFAULTS
    from fmdistance.duplicates._frames import warped_error

    amc, asf = cmu_files("asfamc/49/49_05.amc"), cmu_files("asfamc/49/49.asf")
    if not (amc and asf):
        pytest.skip("CMU 49_05.amc and 49.asf not found (needs ../shared/data/cmu)")
    m = read(amc[0], asf=asf[0], fps=120)
    a, b = pose_track(m), pose_track(jittered(m, 0.035, seed=4905))
    al = align(a, b)
    assert al.error > DEFAULTS["copy_tolerance"]  # not a copy as it is
    assert warped_error(a, b, al) < DEFAULTS["copy_tolerance"]
