"""A rerun of ``index``: a stat-only look at the library decides what to read, and nothing is written
when nothing changed."""

from __future__ import annotations

import os
import shutil
import time
from pathlib import Path

import pytest
from fmdistance.datasets import synthetic
from fmdistance.library import Library, index_library
from fmdistance.library._index import load_previous_stats


@pytest.fixture(scope="module")
def made(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("rerun") / "takes"
    synthetic.write_demo_library(d, per_class=1)  # 3 AMC (with ASFs) and 3 BVH
    return d


@pytest.fixture
def indexed(tmp_path: Path, made: Path) -> tuple[Path, Path]:
    """A copy of the takes (an hour old: not within the racy window) and its library."""
    takes = tmp_path / "takes"
    shutil.copytree(made, takes)
    past = time.time() - 3600
    for p in takes.rglob("*"):
        os.utime(p, (past, past))
    out = tmp_path / "lib.fmd"
    first = index_library([takes], out, label_from="folder", jobs=1)
    assert first.indexed == 6 and not first.failed
    return takes, out


def _written(out: Path) -> tuple[int, int]:
    s = out.stat()
    return s.st_ino, s.st_mtime_ns


def test_unchanged_rerun_reads_and_writes_nothing(indexed) -> None:
    takes, out = indexed
    before, windows = _written(out), _written(Path(f"{out}.windows.parquet"))
    again = index_library([takes], out, label_from="folder", jobs=1)
    assert (again.indexed, again.unchanged, again.rehashed, again.bytes, again.files) == (0, 6, 0, 0, 6)
    assert _written(out) == before and _written(Path(f"{out}.windows.parquet")) == windows
    assert again.warnings.keys() == index_library([takes], out, label_from="folder", rebuild=True).warnings.keys()


def test_library_stores_each_files_inode(indexed) -> None:
    takes, out = indexed
    e = Library.open(out).entries.set_index("path")
    for p in takes.rglob("*.bvh"):
        assert e.loc[str(p), "inode"] == p.stat().st_ino


def test_a_file_replaced_with_the_same_stat_is_hashed_again(indexed) -> None:
    takes, out = indexed
    victim = sorted(takes.rglob("*.bvh"))[0]
    st = victim.stat()
    copy = victim.with_name("copy.tmp")
    shutil.copy2(victim, copy)
    os.replace(copy, victim)  # the same bytes, size and mtime, another inode
    os.utime(victim, ns=(st.st_atime_ns, st.st_mtime_ns))
    assert victim.stat().st_ino != st.st_ino and victim.stat().st_mtime_ns == st.st_mtime_ns
    again = index_library([takes], out, label_from="folder", jobs=1)
    assert (again.indexed, again.rehashed, again.unchanged) == (0, 1, 6)
    assert Library.open(out).entries.set_index("path").loc[str(victim), "inode"] == victim.stat().st_ino


def test_a_new_label_rule_rewrites_the_library_without_reading_files(indexed) -> None:
    takes, out = indexed
    before = _written(out)
    again = index_library([takes], out, label_pattern=r"(?P<label>[a-z]+)_\d+", jobs=1)
    assert (again.indexed, again.rehashed, again.bytes) == (0, 0, 0)
    assert _written(out) != before
    assert set(Library.open(out).entries["label"].dropna()) == {"kick", "run", "wave"}


def test_stat_look_at_the_library_reads_no_arrays(indexed) -> None:
    _takes, out = indexed
    previous, settings = load_previous_stats(out)
    assert len(previous.rows) == 6 and settings["label_from"] == "folder"
    assert all("euler" not in r for r in previous.rows.values())
    assert all(r["window_hop"] == settings["window_hop"] for r in previous.rows.values() if r["status"] == "ok")
    assert load_previous_stats(out.with_name("none.fmd")) is None
