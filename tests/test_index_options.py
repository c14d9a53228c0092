"""One options object for indexing: ``IndexOptions``, made once (by the CLI from its flags) and passed down."""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path

import pytest
from fmdistance import library
from fmdistance.cli import build_parser
from fmdistance.datasets import synthetic
from fmdistance.errors import FMDistanceError
from fmdistance.library import IndexOptions, Library, index_library
from fmdistance.library._cli import index_options
from fmdistance.library._index_options import make_options


@pytest.fixture(scope="module")
def takes(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("opts") / "takes"
    for i, kind in enumerate(("walk", "run")):
        synthetic.write_demo_take(d / kind / f"{kind}_{i}.bvh", kind, seed=i)
    return d


def test_exported_with_the_library_api() -> None:
    assert "IndexOptions" in library.__all__ and library.IndexOptions is IndexOptions


def test_keywords_and_an_options_object_make_the_same_library(tmp_path: Path, takes: Path) -> None:
    kw = {"fps": 60, "label_from": "folder", "jobs": 1, "skip_frames": 0, "windows": [2, 1]}
    a = index_library([takes], tmp_path / "a.fmd", **kw)
    b = index_library([takes], tmp_path / "b.fmd", options=IndexOptions(**kw))
    assert a.indexed == b.indexed == 2
    la, lb = Library.open(tmp_path / "a.fmd"), Library.open(tmp_path / "b.fmd")
    assert la.settings == lb.settings
    assert la.settings["windows"] == [1.0, 2.0] and la.settings["fps"] == 60.0
    assert sorted(la.table().meta["label"]) == ["run", "walk"]
    assert la.table().meta["label"].tolist() == lb.table().meta["label"].tolist()


def test_keywords_override_the_options_object(tmp_path: Path, takes: Path) -> None:
    base = IndexOptions(fps=60, label_from="folder", jobs=1)
    index_library([takes], tmp_path / "l.fmd", options=base, fps=30, label_from=None)
    got = Library.open(tmp_path / "l.fmd").settings
    assert got["fps"] == 30.0 and got["label_from"] is None
    assert base.fps == 60.0  # the object given is left as it was


def test_a_rerun_from_the_stored_settings_takes_them_as_keywords(tmp_path: Path, takes: Path) -> None:
    out = tmp_path / "l.fmd"
    index_library([takes], out, label_from="folder", jobs=1)
    again = index_library(output=out, **Library.open(out).settings)
    assert again.unchanged == 2 and again.indexed == 0


def test_unknown_keywords_and_wrong_options_are_type_errors(tmp_path: Path, takes: Path) -> None:
    with pytest.raises(TypeError, match=r"index_library\(\) got an unexpected keyword argument 'fpz'"):
        index_library([takes], tmp_path / "l.fmd", fpz=60)
    with pytest.raises(TypeError, match="options must be an IndexOptions, got dict"):
        index_library([takes], tmp_path / "l.fmd", options={"fps": 60})
    assert not (tmp_path / "l.fmd").exists()


@pytest.mark.parametrize(
    ("bad", "names"),
    [
        ({"jobs": 0}, "jobs"),
        ({"jobs": True}, "jobs"),
        ({"skip_frames": -1}, "skip_frames"),
        ({"part_rows": 0}, "part_rows"),
        ({"fps": -5}, "fps"),
        ({"up_axis": "w"}, "up_axis"),
        ({"window_hop": -1.0}, "window_hop"),
        ({"windows": [0]}, "window lengths"),
        ({"time_base": "frames"}, "time_base"),
        ({"label_pattern": "(unclosed"}, "label_pattern"),
        ({"label_pattern": "x", "label_from": "folder"}, "label_pattern or label_from"),
        ({"label_from": "file"}, "label_from"),
        ({"unmapped": "ignore"}, "unmapped"),
        ({"wait": -1}, "wait"),
        ({"on_wait": "print"}, "on_wait"),
        ({"progress": "yes"}, "progress"),
        ({"dask_scheduler": 8786}, "dask_scheduler"),
    ],
)
def test_a_bad_value_fails_when_made_naming_its_parameter(tmp_path: Path, takes: Path, bad, names) -> None:
    with pytest.raises(FMDistanceError, match=re.escape(names)) as e:
        IndexOptions(**bad)
    assert "--" not in str(e.value)  # the parameter, not a command-line flag
    with pytest.raises(FMDistanceError, match=re.escape(names)):
        index_library([takes], tmp_path / "l.fmd", **bad)
    assert not (tmp_path / "l.fmd").exists()  # nothing written


def test_frozen_keyword_only_and_checked_again_when_replaced() -> None:
    o = IndexOptions(fps=60, up_axis="Z", window_hop=None, windows=[4, 1, 1])
    assert (o.fps, o.up_axis, o.window_hop, o.windows) == (60.0, "z", 0.0, (1.0, 4.0))  # kept checked
    with pytest.raises(dataclasses.FrozenInstanceError):
        o.fps = 30  # type: ignore[misc]
    with pytest.raises(TypeError):
        IndexOptions(4)  # type: ignore[misc]
    with pytest.raises(FMDistanceError, match="jobs"):
        dataclasses.replace(o, jobs=-2)
    assert dataclasses.replace(o, jobs=3).jobs == 3 and o.jobs is None


def test_make_options_reads_the_tables_of_an_options_object(tmp_path: Path) -> None:
    labels = tmp_path / "labels.csv"
    labels.write_text("trial,label,style\n01_01,walk,proud\n", encoding="utf-8")
    run = make_options([tmp_path], IndexOptions(labels=labels, keep_leading_frames=True), jobs=2)
    assert run.label_map == {"01_01": "walk"} and run.meta_map == {"01_01": {"style": "proud"}}
    assert run.skip_frames == 0 and run.jobs == 2  # keep_leading_frames: no bind-pose detection
    assert run.settings["labels"] == str(labels.resolve()) and run.settings["skip_frames"] == 0


def test_every_field_is_documented() -> None:
    doc = IndexOptions.__doc__ or ""
    params = doc.split("Parameters\n    ----------\n", 1)[1].split("\n    Raises\n", 1)[0]
    named = {n.strip() for line in re.findall(r"^    (\w[\w, ]*) : ", params, re.M) for n in line.split(",")}
    assert named == {f.name for f in dataclasses.fields(IndexOptions)}


def test_the_cli_makes_the_options_once_from_its_flags(tmp_path: Path) -> None:
    argv = ["index", str(tmp_path), "-o", str(tmp_path / "l.fmd"), "--fps", "50", "--label-from", "folder",
            "--no-wait", "--part-rows", "7", "--window-hop", "0.5", "--windows", "2,1", "--rebuild",
            "--up-axis", "z", "--skip-frames", "3", "--time-base", "paper", "-j", "2"]  # fmt: skip
    o = index_options(build_parser().parse_args(argv))
    assert isinstance(o, IndexOptions)
    assert (o.fps, o.label_from, o.wait, o.part_rows, o.window_hop, o.windows) == (50.0, "folder", False, 7, 0.5,
                                                                                     (1.0, 2.0))  # fmt: skip
    assert (o.rebuild, o.up_axis, o.skip_frames, o.time_base, o.jobs, o.prune) == (True, "z", 3, "paper", 2, False)
    assert callable(o.on_wait) and o.unmapped == "drop"
    defaults = index_options(build_parser().parse_args(["index", str(tmp_path), "-o", str(tmp_path / "l.fmd")]))
    assert dataclasses.replace(defaults, on_wait=None, progress=False) == IndexOptions(on_wait=None)
