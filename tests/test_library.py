"""fmdistance.library: indexing folders into a library file, incrementally and atomically."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import fmdistance
import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from conftest import DATA, needs_cmu
from fmdistance.datasets import synthetic
from fmdistance.errors import FMDistanceError
from fmdistance.library import (
    FORMAT_VERSION,
    IndexProgress,
    Library,
    _store,
    index_library,
    read_fps_table,
    read_labels,
)
from fmdistance.library._scan import MOTION_SUFFIXES

HOUR = 3600


def age(folder: Path, seconds: float = HOUR) -> None:
    """Moves every file's mtime into the past, out of the window where a rerun re-hashes to be safe."""
    past = time.time() - seconds
    for p in folder.rglob("*"):
        if p.is_file():
            os.utime(p, (past, past))


@pytest.fixture(scope="session")
def demo_takes(tmp_path_factory):
    """Generated takes, made once per session: ``demo_takes(per_class, dest)`` copies them to ``dest``."""
    made: dict[int, Path] = {}

    def copy(per_class: int, dest: Path) -> Path:
        if per_class not in made:
            made[per_class] = tmp_path_factory.mktemp(f"demo{per_class}") / "takes"
            synthetic.write_demo_library(made[per_class], per_class=per_class)
        shutil.copytree(made[per_class], dest)
        age(dest)
        return dest

    return copy


@pytest.fixture
def takes(tmp_path: Path, demo_takes) -> Path:
    """12 generated takes (6 AMC with their ASFs, 6 BVH) under tmp/takes, aged an hour."""
    return demo_takes(2, tmp_path / "takes")


def motion_files(folder: Path) -> list[Path]:
    return sorted(p for p in folder.rglob("*") if p.suffix in (".amc", ".bvh"))


def assert_same_library(a: Library, b: Library) -> None:
    pd.testing.assert_frame_equal(a.entries, b.entries)
    ta, tb = a.table(include_failed=True), b.table(include_failed=True)
    for name in ("euler", "quaternion", "mean_pose"):
        for x, y in zip(getattr(ta, name), getattr(tb, name), strict=True):
            np.testing.assert_array_equal(x, y)
    assert a.skeletons == b.skeletons
    assert [a.skeleton_of(i) for i in range(len(a))] == [b.skeleton_of(i) for i in range(len(b))]


# ---------------------------------------------------------------- round trip


def test_index_and_reopen_round_trip(takes: Path, tmp_path: Path) -> None:
    out = tmp_path / "lib.fmd"
    report = index_library([takes], out, jobs=2)
    files = motion_files(takes)
    assert (report.indexed, report.unchanged, report.removed, report.failed) == (12, 0, 0, [])
    assert report.files == 12 and report.bytes == sum(p.stat().st_size for p in files)
    assert report.output == out and out.is_file()
    lib = Library.open(out)
    assert len(lib) == 12 and len(lib.failed) == 0
    for i, path in enumerate(files):
        got, want = lib.profile(i), fmdistance.profile(path)
        assert got.path == path
        for name in ("euler", "quaternion", "mean_pose"):
            np.testing.assert_array_equal(getattr(got, name), getattr(want, name))
        assert (got.n_frames, got.fps, got.fps_source, got.format) == (want.n_frames, want.fps, want.fps_source,
                                                                       want.format)  # fmt: skip
        assert got.warnings == want.warnings
        assert lib.skeleton_of(i) == want.skeleton
    table = lib.table()
    for col in ("name", "label", "skeleton", "up_axis", "fps", "n_frames", "path"):
        assert col in table.meta.columns
    assert table.meta["name"].tolist() == [p.stem for p in files]
    assert table.meta["path"].tolist() == [str(p) for p in files]
    assert table.meta["n_frames"].dtype == np.int64
    e = lib.entries
    assert set(e["fps_source"]) == {"assumed", "file"}
    assert (e.loc[e.format == "amc", "asf"].map(lambda p: Path(p).name) == [f"0{i}.asf" for i in range(1, 7)]).all()
    assert all(len(h) == 64 for h in e["sha256"]) and (e["size"] > 0).all() and (e["mtime_ns"] > 0).all()
    # paths under the library's folder are stored relative to it
    stored = pq.read_table(out).column("path").to_pylist()
    assert stored == [p.relative_to(tmp_path).as_posix() for p in files]
    assert pq.read_table(out).schema.field("euler").type == pa.list_(pa.float64())
    assert lib.settings["roots"] == [str(takes)]


def test_library_views(takes: Path, tmp_path: Path) -> None:
    (takes / "bvh" / "broken.bvh").write_text("HIERARCHY\nROOT Hips\n{\n")
    index_library([takes], tmp_path / "lib.fmd")
    lib = Library.open(tmp_path / "lib.fmd")
    assert len(lib) == 13
    assert repr(lib) == "<Library 'lib.fmd': 13 entries (12 ok, 1 failed), 2 skeleton(s)>"
    g = lib.groups()  # the generated AMC and BVH takes differ in channel order: two skeletons
    assert sorted(g[["n_joints", "n_channels", "entries", "amc", "bvh"]].values.tolist()) == [
        [31, 62, 6, 0, 6],
        [31, 62, 6, 6, 0],
    ]
    sigs = {fmdistance.profile(p).skeleton.signature for p in motion_files(takes) if p.stem != "broken"}
    assert set(lib.skeletons) == set(g["skeleton"]) == sigs
    assert "euler" not in lib.entries.columns
    assert len(lib.table()) == 12
    full = lib.table(include_failed=True)
    assert len(full) == 13 and sum(len(x) == 0 for x in full.euler) == 1
    with pytest.raises(FMDistanceError, match="has no profile"):
        lib.profile(int(np.flatnonzero(lib.entries["status"] == "failed")[0]))


def test_from_profiles_and_save(takes: Path, tmp_path: Path) -> None:
    profiles = [fmdistance.profile(p) for p in motion_files(takes)[:3]]
    lib = Library.from_profiles(profiles, labels=["a", "b", None])
    assert lib.path is None and len(lib) == 3
    with pytest.raises(FMDistanceError, match="no path"):
        lib.save()
    lib.save(tmp_path / "mem.fmd")
    again = Library.open(tmp_path / "mem.fmd")
    assert_same_library(lib, again)
    assert again.entries["label"].tolist()[:2] == ["a", "b"]


# ---------------------------------------------------------------- labels and frame rates


def test_labels_from_csv(takes: Path, tmp_path: Path) -> None:
    csv = tmp_path / "labels.csv"
    csv.write_text("trial,description,label\n01_01,first walk,walking\n./bvh/walk_02.bvh,,walking\nrun_02,x,running\n")
    index_library([takes], tmp_path / "lib.fmd", labels=csv)
    e = Library.open(tmp_path / "lib.fmd").entries.set_index("name")
    assert e.loc["01_01", "label"] == "walking" and e.loc["walk_02", "label"] == "walking"
    assert e.loc["run_02", "label"] == "running"
    assert e["label"].isna().sum() == 9
    # without known column names: the first two columns
    csv.write_text("take;cls\n".replace(";", ",") + "02_01,r\n")
    assert read_labels(csv) == {"02_01": "r"}
    assert read_labels(tmp_path / "labels.csv", label_column="cls") == {"02_01": "r"}
    with pytest.raises(FMDistanceError, match="no column 'nope'"):
        read_labels(csv, label_column="nope")
    with pytest.raises(FMDistanceError, match="does not exist"):
        index_library([takes], tmp_path / "lib.fmd", labels=tmp_path / "missing.csv")


def test_labels_from_pattern_and_folder(takes: Path, tmp_path: Path) -> None:
    out = tmp_path / "lib.fmd"
    index_library([takes], out, label_pattern=r"(?P<label>[a-z]+)_\d+\.bvh$", labels={"01_01": "csv wins"})
    e = Library.open(out).entries.set_index("name")
    assert e.loc["walk_02", "label"] == "walk" and e.loc["kick_02", "label"] == "kick"
    assert e.loc["01_01", "label"] == "csv wins"
    assert e.loc["02_01", "label"] is None or pd.isna(e.loc["02_01", "label"])
    index_library([takes], out, label_from="folder")
    e = Library.open(out).entries
    assert (e["label"] == e["format"]).all()  # the folders are called amc and bvh
    with pytest.raises(FMDistanceError, match="group named 'label'"):
        index_library([takes], out, label_pattern=r"[a-z]+")
    with pytest.raises(FMDistanceError, match="not both"):
        index_library([takes], out, label_pattern=r"(?P<label>x)", label_from="folder")


def test_relabel_does_not_reread(takes: Path, tmp_path: Path) -> None:
    out = tmp_path / "lib.fmd"
    index_library([takes], out, label_from="folder")
    r = index_library([takes], out, labels={"01_01": "x"}, up_axis="z")
    assert (r.indexed, r.unchanged, r.rehashed, r.bytes) == (0, 12, 0, 0)
    e = Library.open(out).entries
    assert e.set_index("name")["label"].notna().sum() == 1 and set(e["up_axis"]) == {"z"}


def test_fps_table_and_argument(takes: Path, tmp_path: Path) -> None:
    table = tmp_path / "index.csv"  # shaped like the CMU index.csv
    table.write_text('trial,subject,description,fps\n01_01,01,"walk, slow",60\n02_01,02,run,120\nwalk_02,1,x,30\n')
    out = tmp_path / "lib.fmd"
    index_library([takes], out, fps_table=table, fps=100)
    lib = Library.open(out)
    e = lib.entries.set_index("name")
    assert tuple(e.loc["01_01", ["fps", "fps_source"]]) == (60.0, "table")
    assert tuple(e.loc["02_01", ["fps", "fps_source"]]) == (120.0, "table")
    assert tuple(e.loc["03_01", ["fps", "fps_source"]]) == (100.0, "argument")
    assert tuple(e.loc["walk_02", ["fps", "fps_source"]]) == (120.0, "file")  # BVH keeps its Frame Time
    i = int(np.flatnonzero(lib.entries["name"] == "01_01")[0])
    want = fmdistance.profile(takes / "amc" / "01_01.amc", fps=60)
    np.testing.assert_array_equal(lib.profile(i).euler, want.euler)
    # a different table re-profiles only the files whose rate changed
    table.write_text("trial,fps\n01_01,60\n02_01,50\n")
    r = index_library([takes], out, fps_table=table, fps=100)
    assert r.indexed_paths == [str(takes / "amc" / "02_01.amc")]
    r = index_library([takes], out, fps_table=table, fps=100, override_bvh_fps=True)
    assert r.indexed == 6 and all(p.endswith(".bvh") for p in r.indexed_paths)
    e = Library.open(out).entries
    assert set(e.loc[e.format == "bvh", "fps_source"]) == {"argument"}
    r = index_library([takes], out)
    assert r.indexed == 12 and set(Library.open(out).entries["fps_source"]) == {"assumed", "file"}
    assert read_fps_table({"a": "25"}) == {"a": 25.0}
    table.write_text("trial,fps\n01_01,fast\n")
    with pytest.raises(FMDistanceError, match=r"index.csv:2: frame rate 'fast' is not a number"):
        index_library([takes], out, fps_table=table)


def test_skip_frames_change_reprofiles(takes: Path, tmp_path: Path) -> None:
    out = tmp_path / "lib.fmd"
    index_library([takes], out)
    r = index_library([takes], out, skip_frames=3)
    assert r.indexed == 12
    lib = Library.open(out)
    np.testing.assert_array_equal(lib.profile(0).euler, fmdistance.profile(motion_files(takes)[0], skip_frames=3).euler)


# ---------------------------------------------------------------- failures


def test_broken_files_are_recorded(takes: Path, tmp_path: Path) -> None:
    bad = takes / "bvh" / "bad.bvh"
    bad.write_text("HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0 zero\n")
    short = takes / "amc" / "01_99.amc"
    short.write_text(":FULLY-SPECIFIED\n:DEGREES\n1\nroot 0 0 0 0 0 0\n")
    age(takes)
    out = tmp_path / "lib.fmd"
    r = index_library([takes], out, jobs=2)
    assert (r.indexed, r.files, r.failed_now) == (12, 14, 2)
    reasons = dict(r.failed)
    assert set(reasons) == {str(bad), str(short)}
    assert "[NumberError] line 4" in reasons[str(bad)]
    assert reasons[str(short)].startswith("[") and str(short) not in reasons[str(short)]
    assert "failed (" in r.summary() and str(bad) in r.summary()
    f = Library.open(out).failed
    assert len(f) == 2 and f["error"].notna().all() and f["sha256"].notna().all()
    assert f["skeleton"].isna().all()
    # not retried while unchanged...
    r = index_library([takes], out)
    assert (r.indexed, r.unchanged, len(r.failed), r.failed_now) == (0, 12, 2, 0)
    assert "(2 not retried)" in r.summary()
    r = index_library([takes], out, retry_failed=True)
    assert (r.indexed, r.failed_now) == (0, 2)
    # ... and once fixed, indexed
    synthetic.write_demo_take(bad, "wave", seed=5)
    r = index_library([takes], out)
    assert r.indexed_paths == [str(bad)] and len(r.failed) == 1


def test_unreadable_file_is_recorded(takes: Path, tmp_path: Path) -> None:
    if os.geteuid() == 0:
        link = takes / "bvh" / "dangling.bvh"
        link.symlink_to(takes / "nowhere.bvh")
    else:
        link = takes / "bvh" / "walk_02.bvh"
        link.chmod(0)
    r = index_library([takes], tmp_path / "lib.fmd")
    assert [p for p, _ in r.failed] == [str(link)] and "cannot be read" in r.failed[0][1]


# ---------------------------------------------------------------- incremental runs


def test_incremental_add_change_delete(takes: Path, tmp_path: Path) -> None:
    out = tmp_path / "lib.fmd"
    index_library([takes], out, label_from="folder")
    files = motion_files(takes)
    # nothing changed: nothing read
    r = index_library([takes], out, label_from="folder")
    assert (r.indexed, r.unchanged, r.removed, r.rehashed, r.bytes) == (0, 12, 0, 0, 0)
    # add one, change one, delete one
    added = synthetic.write_demo_take(takes / "bvh" / "extra_01.bvh", "jump", seed=77)
    changed = files[7]
    synthetic.write_demo_take(changed, "punch", seed=78)
    deleted = files[2]
    deleted.unlink()
    r = index_library([takes], out, label_from="folder")
    assert r.indexed_paths == sorted([str(added), str(changed)])
    assert r.removed_paths == [str(deleted)]
    assert (r.indexed, r.unchanged, r.removed, r.files) == (2, 10, 1, 12)
    assert r.bytes == added.stat().st_size + changed.stat().st_size
    # the result is what a run from scratch gives
    cold = tmp_path / "cold.fmd"
    index_library([takes], cold, label_from="folder")
    assert_same_library(Library.open(out), Library.open(cold))


def test_touched_file_is_rehashed_not_reprofiled(takes: Path, tmp_path: Path) -> None:
    out = tmp_path / "lib.fmd"
    index_library([takes], out)
    f = motion_files(takes)[4]
    os.utime(f, None)
    r = index_library([takes], out)
    assert (r.indexed, r.unchanged, r.rehashed, r.bytes) == (0, 12, 1, f.stat().st_size)
    e = Library.open(out).entries.set_index("path")
    assert e.loc[str(f), "mtime_ns"] == f.stat().st_mtime_ns


def test_change_within_timestamp_resolution_is_seen(takes: Path, tmp_path: Path) -> None:
    """A same-size rewrite that keeps the mtime, right after indexing, is still found (by hash)."""
    out = tmp_path / "lib.fmd"
    f = motion_files(takes)[0]
    os.utime(f, None)  # modified just now, as if edited while indexing
    index_library([takes], out)
    st = f.stat()
    data = bytearray(f.read_bytes())
    i = data.rindex(b"1")
    data[i : i + 1] = b"2"
    f.write_bytes(bytes(data))
    os.utime(f, ns=(st.st_atime_ns, st.st_mtime_ns))
    assert (f.stat().st_size, f.stat().st_mtime_ns) == (st.st_size, st.st_mtime_ns)
    r = index_library([takes], out)
    assert r.indexed_paths == [str(f)]


def test_asf_change_reprofiles_its_amcs(takes: Path, tmp_path: Path) -> None:
    out = tmp_path / "lib.fmd"
    index_library([takes], out)
    asf = takes / "amc" / "03.asf"
    os.utime(asf, None)  # touched only: content the same
    r = index_library([takes], out)
    assert (r.indexed, r.rehashed) == (0, 0)
    asf.write_text(asf.read_text().replace("angle deg", "angle rad"))
    r = index_library([takes], out)
    assert r.indexed_paths == [str(takes / "amc" / "03_01.amc")]
    lib = Library.open(out)
    i = lib.entries.index[lib.entries["name"] == "03_01"][0]
    fresh = fmdistance.profile(takes / "amc" / "03_01.amc")
    assert any("ASF says rad" in w for w in lib.profile(int(i)).warnings)
    assert lib.skeleton_of(int(i)) == fresh.skeleton and lib.profile(int(i)).warnings == fresh.warnings
    # an ASF removed: its AMC falls back to the standard layout, and is re-profiled
    asf.unlink()
    r = index_library([takes], out)
    assert r.indexed_paths == [str(takes / "amc" / "03_01.amc")]
    row = Library.open(out).entries.set_index("name").loc["03_01"]
    assert pd.isna(row["asf"]) and any("standard CMU" in w for w in row["warnings"])


def test_roots_define_the_library(takes: Path, tmp_path: Path) -> None:
    out = tmp_path / "lib.fmd"
    index_library([takes / "amc", takes / "bvh", takes], out)  # overlapping roots: each file once
    lib = Library.open(out)
    assert len(lib) == 12 and set(lib.entries["root"]) == {str(takes / "amc"), str(takes / "bvh")}
    with pytest.raises(FMDistanceError, match=r"refusing to remove 6 of the 12 entries.*amc.*no longer under"):
        index_library([takes / "bvh"], out)
    r = index_library([takes / "bvh"], out, prune=True)
    assert (r.removed, r.unchanged, len(Library.open(out))) == (6, 6, 6)
    before = out.read_bytes()
    with pytest.raises(FMDistanceError, match="does not exist"):
        index_library([takes / "bvh", tmp_path / "unmounted"], out)
    assert out.read_bytes() == before
    r = index_library([motion_files(takes)[0]], out, prune=True)  # a single file as a root
    assert r.files == 1


def test_empty_folder_and_odd_names(takes: Path, tmp_path: Path) -> None:
    (tmp_path / "empty").mkdir()
    r = index_library([tmp_path / "empty"], tmp_path / "empty.fmd")
    assert (r.files, r.indexed) == (0, 0)
    lib = Library.open(tmp_path / "empty.fmd")
    assert len(lib) == 0 and len(lib.table()) == 0 and len(lib.groups()) == 0
    # hidden files and folders are skipped, a name that is not UTF-8 is skipped with a note
    shutil.copy(takes / "bvh" / "walk_02.bvh", takes / "bvh" / ".hidden.bvh")
    (takes / ".git").mkdir()
    shutil.copy(takes / "bvh" / "walk_02.bvh", takes / ".git" / "x.bvh")
    shutil.copy(takes / "bvh" / "walk_02.bvh", takes / "bvh" / "caf\u00e9 walk.bvh")
    try:
        with open(os.path.join(os.fsencode(takes / "bvh"), b"bad\xff.bvh"), "wb") as f:
            f.write((takes / "bvh" / "walk_02.bvh").read_bytes())
        odd_name = True
    except OSError:  # a file system that wants UTF-8 names
        odd_name = False
    r = index_library([takes], tmp_path / "lib.fmd")
    assert (r.files, r.indexed, r.failed) == (13, 13, [])
    skipped = [n for n in r.notes if "not valid UTF-8" in n]
    assert len(skipped) == odd_name and all(n.startswith(f"{takes}/bvh/bad") for n in skipped)
    assert "caf\u00e9 walk" in set(Library.open(tmp_path / "lib.fmd").entries["name"])


def test_rerun_with_stored_settings(takes: Path, tmp_path: Path) -> None:
    out = tmp_path / "lib.fmd"
    labels = tmp_path / "labels.csv"
    labels.write_text("name,label\n01_01,a\n")
    index_library([takes], out, labels=labels, fps_table={"02_01": 60}, fps=90, skip_frames=1, up_axis="z")
    before = Library.open(out)
    r = index_library(output=out, **before.settings)
    assert (r.indexed, r.unchanged) == (0, 12)
    assert_same_library(before, Library.open(out))


def test_library_folder_can_move(takes: Path, tmp_path: Path) -> None:
    index_library([takes], tmp_path / "lib.fmd")
    moved = tmp_path.parent / (tmp_path.name + "-moved")
    shutil.copytree(tmp_path, moved)
    try:
        lib = Library.open(moved / "lib.fmd")
        assert lib.entries["path"].str.startswith(str(moved)).all()
        age(moved, 60)
        r = index_library([moved / "takes"], moved / "lib.fmd")
        assert (r.indexed, r.unchanged, r.removed) == (0, 12, 0)
    finally:
        shutil.rmtree(moved)


def test_new_fmdistance_version_reprofiles(takes: Path, tmp_path: Path, monkeypatch) -> None:
    from fmdistance.library import _index_plan

    out = tmp_path / "lib.fmd"
    index_library([takes], out)
    monkeypatch.setattr(_index_plan, "__version__", "99.0")
    assert index_library([takes], out).indexed == 12


def test_jobs_do_not_change_the_result(takes: Path, tmp_path: Path) -> None:
    (takes / "bvh" / "bad.bvh").write_text("nonsense\n")
    index_library([takes], tmp_path / "one.fmd", jobs=1)
    index_library([takes], tmp_path / "two.fmd", jobs=2)
    index_library([takes], tmp_path / "many.fmd", jobs=8)
    one = Library.open(tmp_path / "one.fmd")
    assert_same_library(one, Library.open(tmp_path / "two.fmd"))
    assert_same_library(one, Library.open(tmp_path / "many.fmd"))


# ---------------------------------------------------------------- progress and options


def test_progress_callback_and_bar(takes: Path, tmp_path: Path, capsys) -> None:
    events: list[IndexProgress] = []
    index_library([takes], tmp_path / "lib.fmd", jobs=2, progress=events.append)
    assert [e.done for e in events] == list(range(1, 13)) and events[-1].total == 12
    assert events[-1].bytes_done == events[-1].bytes_total > 0
    assert {e.outcome for e in events} == {"indexed"}
    index_library([takes], tmp_path / "lib2.fmd", progress=True)
    err = capsys.readouterr().err
    assert "12/12" in err and "files/s" in err and "MB/s" in err


def test_bad_options(takes: Path, tmp_path: Path) -> None:
    out = tmp_path / "lib.fmd"
    for kwargs, match in [
        ({"jobs": 0}, "jobs"),
        ({"skip_frames": -1}, "skip_frames"),
        ({"up_axis": "w"}, "up_axis"),
        ({"fps": -3}, "fps"),
        ({"label_from": "subject"}, "label_from"),
    ]:
        with pytest.raises(FMDistanceError, match=match):
            index_library([takes], out, **kwargs)
    with pytest.raises(FMDistanceError, match="no folders"):
        index_library([], out)
    with pytest.raises(FMDistanceError, match="is a folder"):
        index_library([takes], takes)
    assert not out.exists()


# ---------------------------------------------------------------- opening


def test_open_refuses_what_is_not_a_library(takes: Path, tmp_path: Path) -> None:
    with pytest.raises(FMDistanceError, match="no library at"):
        Library.open(tmp_path / "none.fmd")
    garbage = tmp_path / "garbage.fmd"
    garbage.write_bytes(b"PAR1 but not really" * 10)
    with pytest.raises(FMDistanceError, match="not a readable fmdistance library"):
        Library.open(garbage)
    foreign = tmp_path / "foreign.parquet"
    pq.write_table(pa.table({"x": [1, 2]}), foreign)
    with pytest.raises(FMDistanceError, match="not an fmdistance library"):
        Library.open(foreign)
    # index_library does not overwrite them unless asked
    with pytest.raises(FMDistanceError, match="not an fmdistance library"):
        index_library([takes], foreign)
    assert pq.read_table(foreign).column_names == ["x"]
    assert index_library([takes], foreign, rebuild=True).indexed == 12
    # a damaged (truncated) library
    out = tmp_path / "lib.fmd"
    index_library([takes], out)
    data = out.read_bytes()
    out.write_bytes(data[: len(data) // 2])
    with pytest.raises(FMDistanceError, match="not a readable"):
        Library.open(out)
    # a newer format version
    table, meta = pq.read_table(foreign), None
    meta = table.schema.metadata[b"fmdistance"].replace(
        f'"version": {FORMAT_VERSION}'.encode(), f'"version": {FORMAT_VERSION + 1}'.encode()
    )
    pq.write_table(table.replace_schema_metadata({b"fmdistance": meta}), out)
    with pytest.raises(FMDistanceError, match="format version"):
        Library.open(out)


# ---------------------------------------------------------------- atomicity


def test_failed_write_leaves_previous_library(takes: Path, tmp_path: Path, monkeypatch) -> None:
    out = tmp_path / "lib.fmd"
    index_library([takes], out, label_from="folder")
    before_bytes = out.read_bytes()
    before = Library.open(out)

    def half_then_fail(table, where, **kwargs):
        where.write(b"PAR1" + b"\0" * 4096)  # part of a file ...
        raise OSError(28, "No space left on device")  # ... then the disk is full

    monkeypatch.setattr(_store.pq, "write_table", half_then_fail)
    synthetic.write_demo_take(takes / "bvh" / "new_01.bvh", "run", seed=9)
    with pytest.raises(FMDistanceError, match="No space left"):
        index_library([takes], out, labels={"01_01": "changed"})
    assert out.read_bytes() == before_bytes
    assert_same_library(before, Library.open(out))
    # no temporary file left (the lock file stays: it holds no lock once its run ends)
    names = sorted(p.name for p in tmp_path.iterdir())
    assert names == [".lib.fmd.lock", "lib.fmd", "lib.fmd.windows.parquet", "takes"]


def test_interrupt_leaves_previous_library(takes: Path, tmp_path: Path) -> None:
    out = tmp_path / "lib.fmd"
    index_library([takes], out)
    before = out.read_bytes()
    for f in motion_files(takes):
        os.utime(f, None)

    def interrupt(ev: IndexProgress) -> None:
        if ev.done == 3:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        index_library([takes], out, skip_frames=2, jobs=2, progress=interrupt)
    assert out.read_bytes() == before


CHILD = textwrap.dedent(
    """
    import sys, time
    from fmdistance.library import index_library, _store
    mode, root, out = sys.argv[1:]
    if mode == "write":  # write the library slowly, so the kill lands inside the write
        real = _store.pq.write_table
        def slow(table, where, **kw):
            import io
            buf = io.BytesIO()
            real(table, buf, **kw)
            data = buf.getvalue()
            for i in range(0, len(data), 512):
                where.write(data[i:i + 512])
                where.flush()
                if i == 1024:
                    print("writing", flush=True)
                time.sleep(0.01)
        _store.pq.write_table = slow
        progress = None
    else:  # report each file, slowly, so the kill lands while files are read
        def progress(ev):
            print("file", ev.done, flush=True)
            time.sleep(0.02)
    index_library([root], out, labels={"01_01": "new label"}, skip_frames=1, jobs=2, progress=progress)
    print("done", flush=True)
    """
)


@pytest.mark.parametrize("mode", ["index", "write"])
def test_sigkill_part_way_leaves_previous_library(tmp_path: Path, demo_takes, mode: str) -> None:
    takes = demo_takes(8, tmp_path / "takes")  # 48 files
    out = tmp_path / "lib.fmd"
    index_library([takes], out)
    before_bytes = out.read_bytes()
    before = Library.open(out)
    script = tmp_path / "child.py"
    script.write_text(CHILD)
    child = subprocess.Popen(
        [sys.executable, str(script), mode, str(takes), str(out)], stdout=subprocess.PIPE, text=True, cwd=tmp_path
    )
    try:
        wanted = "writing" if mode == "write" else "file 5"
        lines = []
        for line in child.stdout:
            lines.append(line.strip())
            if line.strip() == wanted:
                break
        assert wanted in lines, lines
        child.send_signal(signal.SIGKILL)
        assert child.wait(timeout=30) == -signal.SIGKILL
    finally:
        if child.poll() is None:
            child.kill()
        child.stdout.close()
    assert out.read_bytes() == before_bytes
    assert_same_library(before, Library.open(out))
    leftovers = [p.name for p in tmp_path.iterdir() if p.name.endswith(".tmp")]
    assert len(leftovers) == (1 if mode == "write" else 0)
    # the next run is not bothered by what the killed one left
    r = index_library([takes], out, labels={"01_01": "new label"}, skip_frames=1)
    assert (r.indexed, len(r.failed)) == (48, 0)
    # ... and removes the temporary file of the killed write (its process is gone)
    assert [p.name for p in tmp_path.iterdir() if p.name.endswith(".tmp")] == []
    assert len([n for n in r.notes if "killed" in n]) == (1 if mode == "write" else 0)


# ---------------------------------------------------------------- the CMU files


@needs_cmu
def test_index_all_of_cmu(tmp_path: Path) -> None:
    out = tmp_path / "cmu.fmd"
    r = index_library([DATA], out, fps_table=DATA / "index.csv")
    n = sum(len(list(DATA.rglob(f"*{ext}"))) for ext in MOTION_SUFFIXES)  # AMC, BVH, and the FBX/GLB conversions
    print(r.summary())
    # every file of this set reads; the subject without an ASF (35) is read with the standard layout
    assert r.failed == [], r.summary()
    assert (r.files, r.indexed) == (n, n)
    lib = Library.open(out)
    e = lib.entries
    assert set(e.loc[e.format == "amc", "fps_source"]) == {"table"}
    assert set(e.loc[e.format == "bvh", "fps_source"]) == {"file"}
    no_asf = e[e.format == "amc"]["asf"].isna()
    assert set(e.loc[no_asf[no_asf].index, "name"].str[:2]) <= {"35"}
    r2 = index_library([DATA], out, fps_table=DATA / "index.csv")
    assert (r2.indexed, r2.unchanged, r2.removed, r2.failed) == (0, n, 0, [])
