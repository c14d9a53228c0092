"""The one progress bar (fmdistance._progress), used by indexing and downloading."""

from __future__ import annotations

from fmdistance import _progress
from fmdistance.datasets import synthetic
from fmdistance.library import index_library


def test_progress_bar_columns(capsys):
    bar = _progress.progress_bar(
        "indexing", lambda task: f"{task.completed * 2:.0f} files/s", "{task.fields[mb]:.1f} MB", remaining=True
    )
    with bar:
        task = bar.add_task("indexing", total=4, mb=0.0)
        bar.update(task, completed=4, mb=1.5)
    err = capsys.readouterr().err
    assert err.split()[:2] == ["indexing", "━" * len(err.split()[1])]
    assert "4/4 8 files/s 1.5 MB 0:00:00" in err


def test_indexing_draws_its_bar_with_it(tmp_path, monkeypatch, capsys):
    made = []
    real = _progress.progress_bar

    def recording(description, *fields, **kw):
        made.append(description)
        return real(description, *fields, **kw)

    monkeypatch.setattr(_progress, "progress_bar", recording)
    synthetic.write_demo_library(tmp_path / "takes", per_class=1, formats=("bvh",))
    index_library([tmp_path / "takes"], tmp_path / "lib.fmd", progress=True, jobs=1)
    assert made == ["indexing"]
    err = capsys.readouterr().err
    assert "6/6" in err and "files/s" in err and "MB/s" in err
