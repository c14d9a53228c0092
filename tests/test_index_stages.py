"""The stages of an indexing run, each on its own: scan -> plan -> check_removals -> profile_batch -> merge -> store."""

from __future__ import annotations

import os
import shutil
import time
from pathlib import Path

import numpy as np
import pytest
from fmdistance.datasets import synthetic
from fmdistance.errors import FMDistanceError
from fmdistance.library import Library, _index
from fmdistance.library._index import (
    IndexReport,
    PreviousLibrary,
    RemovalRefusedError,
    check_removals,
    load_previous,
    make_options,
    merge,
    plan,
    profile_batch,
    scan,
    store,
)


@pytest.fixture(scope="module")
def made(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("stages") / "takes"
    synthetic.write_demo_library(d, per_class=2)  # 6 AMC (with ASFs) and 6 BVH
    return d


@pytest.fixture
def takes(tmp_path: Path, made: Path) -> Path:
    dest = tmp_path / "takes"
    shutil.copytree(made, dest)
    past = time.time() - 3600
    for p in dest.rglob("*"):
        os.utime(p, (past, past))
    return dest


def run_stages(roots, out: Path, **kw):
    """The pipeline by hand, as index_library runs it (without the lock)."""
    options = make_options(list(roots), **kw)
    found, notes = scan(roots)
    previous = load_previous(out, rebuild=options.rebuild)
    todo = plan(found, previous, options)
    check_removals(previous, todo.removed, list(roots), prune=options.prune)
    results = profile_batch(todo.tasks, jobs=options.jobs)
    report = IndexReport(output=out, files=len(found), jobs=options.jobs, notes=notes)
    rows, skeletons = merge(todo, results, previous, report)
    store(rows, skeletons, options.settings, out)
    return options, todo, results, report


def test_make_options_checks_before_anything(tmp_path: Path) -> None:
    with pytest.raises(FMDistanceError, match="jobs must be"):
        make_options([tmp_path], jobs=0)
    with pytest.raises(FMDistanceError, match="skip_frames"):
        make_options([tmp_path], skip_frames=-1)
    o = make_options([tmp_path], labels={"a": "walk"}, label_from=None, fps=60, jobs=2)
    assert (o.jobs, o.fps, o.label_map, o.settings["fps"]) == (2, 60.0, {"a": "walk"}, 60.0)


def test_scan_then_plan_from_nothing(takes: Path, tmp_path: Path) -> None:
    found, notes = scan([takes])
    assert len(found) == 12 and notes == []
    todo = plan(found, PreviousLibrary(), make_options([takes]))
    assert len(todo.tasks) == 12 and todo.rows == {} and todo.removed == []
    sizes = [t.size for t, _ in todo.tasks]
    assert sizes == sorted(sizes, reverse=True)  # largest first
    amc = [t for t, _ in todo.tasks if t.found.format == "amc"]
    assert all(t.asf is not None and t.asf.sha256 is not None for t in amc)  # ASFs hashed in planning


def test_plan_keeps_unchanged_and_reads_changed(takes: Path, tmp_path: Path) -> None:
    out = tmp_path / "lib.fmd"
    run_stages([takes], out)
    previous = load_previous(out)
    assert len(previous.rows) == 12 and previous.same_code and not previous.ignored
    found, _ = scan([takes])
    same = plan(found, previous, make_options([takes]))
    assert (len(same.rows), len(same.tasks)) == (12, 0)
    # a changed option re-reads every file; a touched file is re-hashed (may_keep), not re-profiled
    assert len(plan(found, previous, make_options([takes], skip_frames=1)).tasks) == 12
    os.utime(found[3].path, None)
    touched = plan(found, previous, make_options([takes]))
    assert [(t.found.path, t.may_keep) for t, _ in touched.tasks] == [(found[3].path, True)]
    results = profile_batch(touched.tasks)
    assert [r.outcome for r in results] == ["unchanged"]
    # rebuild: the rows are known (for check_removals) but not reused
    rebuilt = plan(found, load_previous(out, rebuild=True), make_options([takes], rebuild=True))
    assert len(rebuilt.tasks) == 12


def test_check_removals_rules(tmp_path: Path) -> None:
    def prev(roots: dict[str, int]) -> PreviousLibrary:
        rows = {f"{r}/{i}.bvh": {"root": r} for r, n in roots.items() for i in range(n)}
        return PreviousLibrary(rows=rows)

    p = prev({"/a": 6, "/b": 6})
    check_removals(p, ["/a/0.bvh", "/b/0.bvh"], ["/a", "/b"], prune=False)  # a few: fine
    with pytest.raises(RemovalRefusedError, match=r"all 6 entries of /b: no motion files were found under it"):
        check_removals(p, [f"/b/{i}.bvh" for i in range(6)], ["/a", "/b"], prune=False)
    with pytest.raises(RemovalRefusedError, match=r"all 6 entries of /b: it is no longer under the folders given"):
        check_removals(p, [f"/b/{i}.bvh" for i in range(6)], ["/a"], prune=False)
    many = [f"/a/{i}.bvh" for i in range(4)] + [f"/b/{i}.bvh" for i in range(3)]
    with pytest.raises(RemovalRefusedError, match="refusing to remove 7 of the 12"):
        check_removals(p, many, ["/a", "/b"], prune=False)
    check_removals(p, many, ["/a", "/b"], prune=True)
    check_removals(PreviousLibrary(), [], ["/a"], prune=False)


def test_profile_batch_jobs_agree_and_interrupt_stops(takes: Path) -> None:
    found, _ = scan([takes])
    todo = plan(found, PreviousLibrary(), make_options([takes]))
    one = {r.row["path"]: r for r in profile_batch(todo.tasks, jobs=1)}
    two = {r.row["path"]: r for r in profile_batch(todo.tasks, jobs=2)}
    assert set(one) == set(two) and all(r.outcome == "indexed" for r in one.values())
    for path, r in one.items():
        np.testing.assert_array_equal(r.row["euler"], two[path].row["euler"])
    seen = []

    def interrupt(t, r):
        seen.append(r)
        if len(seen) == 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        profile_batch(todo.tasks, jobs=2, on_done=interrupt)
    assert len(seen) == 2


def test_merge_counts_and_skeletons(takes: Path, tmp_path: Path) -> None:
    (takes / "bvh" / "broken.bvh").write_text("HIERARCHY\nROOT x\n{\n")
    found, _ = scan([takes])
    todo = plan(found, PreviousLibrary(), make_options([takes]))
    results = profile_batch(todo.tasks)
    report = IndexReport(output=tmp_path / "x.fmd", files=len(found))
    rows, skeletons = merge(todo, results, PreviousLibrary(), report)
    assert [r["path"] for r in rows] == sorted(r["path"] for r in rows)
    assert (report.indexed, len(report.failed), report.ok, report.failed_now) == (12, 1, 12, 1)
    assert {r["skeleton_key"] for r in rows if r["status"] == "ok"} == set(skeletons)
    assert len({s.signature for s in skeletons.values()}) == 2  # the generated AMC and BVH rigs (bodies vary)
    lib = Library(rows, skeletons)
    assert len(lib.ok) == 12


def test_store_and_reopen(takes: Path, tmp_path: Path) -> None:
    out = tmp_path / "lib.fmd"
    options, _todo, _results, report = run_stages([takes], out, label_from="folder")
    lib = Library.open(out)
    assert len(lib) == 12 and lib.settings == options.settings and report.ok == 12
    assert set(lib.entries["label"]) == {"amc", "bvh"}


def test_indexed_row_is_the_one_place_of_profile_columns(takes: Path) -> None:
    """The row of a profiled file is its file facts plus profile_row(profile): a new per-entry column is
    added in one function."""
    found, _ = scan([takes])
    (t, label), *_ = plan(found, PreviousLibrary(), make_options([takes])).tasks
    r = _index._process(t, label)
    from fmdistance.library._library import profile_row

    p = __import__("fmdistance").profile(t.found.path, up_axis=t.up_axis)
    from fmdistance.glitch import GLITCH_COLUMNS
    from fmdistance.library._windows import BLOCKS_KEY

    # plus the glitch columns, which read the frames (fmdistance.glitch), not only the profile, and the
    # window blocks (stored beside the library, fmdistance.subsequence)
    expected = set(profile_row(p, "")) | set(_index._base_row(t, label)) | {"sha256"} | set(GLITCH_COLUMNS)
    expected |= {"window_hop", BLOCKS_KEY}
    assert set(r.row) == expected
