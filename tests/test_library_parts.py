"""Libraries as a folder of Parquet parts and a manifest (``index_library(part_rows=...)``,
``fmdistance index --part-rows``): the same entries as one file, read by every command, written part by
part with the manifest as the commit point."""

from __future__ import annotations

import io
import json
import warnings
from pathlib import Path

import pytest
from fmdistance.cli import main
from fmdistance.datasets import synthetic
from fmdistance.errors import FMDistanceError
from fmdistance.library import Library, _store, index_library
from test_index_batch import _same


@pytest.fixture()
def takes(tmp_path: Path) -> Path:
    root = tmp_path / "takes"
    for i, kind in enumerate(["walk", "run", "jump", "wave", "punch", "walk", "run"]):
        synthetic.write_demo_take(root / (f"{kind}{i}.bvh" if i % 2 else f"05_{i:02d}.amc"), kind, seed=i)
    return root


def _index(roots, out, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return index_library(roots, out, jobs=2, **kw)


def test_parts_hold_what_one_file_holds(takes: Path, tmp_path: Path) -> None:
    _index([takes], tmp_path / "one.fmd")
    _index([takes], tmp_path / "parts.fmd", part_rows=3)
    folder = tmp_path / "parts.fmd"
    m = json.loads((folder / _store.MANIFEST).read_text())
    assert [p["rows"] for p in m["parts"]] == [3, 3, 1] and m["rows"] == 7
    assert sorted(x.name for x in folder.iterdir()) == sorted([_store.MANIFEST] + [p["file"] for p in m["parts"]])
    assert _same(Library.open(tmp_path / "one.fmd"), Library.open(folder)) == 7


def test_a_rerun_keeps_the_folder_and_its_part_size(takes: Path, tmp_path: Path) -> None:
    out = tmp_path / "parts.fmd"
    _index([takes], out, part_rows=2)
    first = set(_store.parts_of(out)["parts_files"])
    synthetic.write_demo_take(takes / "extra.bvh", "jump", seed=9)
    rep = _index([takes], out)
    assert rep.indexed == 1 and rep.unchanged == 7
    m = _store.parts_of(out)
    assert m["part_rows"] == 2 and [p["rows"] for p in m["parts"]] == [2, 2, 2, 2]
    assert not first & {x.name for x in out.iterdir()}  # the previous write's parts are gone
    assert len(Library.open(out).records()) == 8


def test_a_write_killed_midway_leaves_the_previous_library(takes: Path, tmp_path: Path, monkeypatch) -> None:
    out = tmp_path / "parts.fmd"
    _index([takes], out, part_rows=2)
    before = Library.open(out).records()
    real = _store.write_library_file
    calls = []

    def dies_on_the_third(path, table):
        calls.append(path)
        if len(calls) == 3:
            raise KeyboardInterrupt
        return real(path, table)

    monkeypatch.setattr(_store, "write_library_file", dies_on_the_third)
    with pytest.raises(KeyboardInterrupt):
        _index([takes], out, rebuild=True)
    monkeypatch.setattr(_store, "write_library_file", real)
    after = Library.open(out).records()
    assert [r["path"] for r in after] == [r["path"] for r in before]
    _index([takes], out, rebuild=True)  # the next write removes the parts the killed one left
    m = _store.parts_of(out)
    assert sorted(x.name for x in out.iterdir()) == sorted([_store.MANIFEST, *m["parts_files"]])


def test_commands_read_a_folder_library(takes: Path, tmp_path: Path) -> None:
    out = tmp_path / "parts.fmd"
    buf = io.StringIO()
    assert main(["index", str(takes), "-o", str(out), "--part-rows", "3", "--no-progress"], out=buf) == 0
    assert out.is_dir()
    buf = io.StringIO()
    assert main(["search", "05_00", "-l", str(out), "-k", "2"], out=buf) == 0
    assert "2 nearest of 05_00" in buf.getvalue()


def test_bad_folders_are_refused_clearly(tmp_path: Path, takes: Path) -> None:
    (tmp_path / "stuff").mkdir()
    (tmp_path / "stuff" / "notes.txt").write_text("mine")
    with pytest.raises(FMDistanceError, match="not an fmdistance library"):
        _index([takes], tmp_path / "stuff", part_rows=2)
    assert (tmp_path / "stuff" / "notes.txt").read_text() == "mine"
    with pytest.raises(FMDistanceError, match="folder"):
        Library.open(tmp_path / "stuff")
    bad = tmp_path / "bad.fmd"
    bad.mkdir()
    (bad / _store.MANIFEST).write_text("{not json")
    with pytest.raises(FMDistanceError, match="manifest"):
        Library.open(bad)
