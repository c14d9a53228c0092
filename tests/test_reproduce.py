"""`fmdistance reproduce`: download from a local mirror, index, sweep, report, in one command."""

from __future__ import annotations

import io

import pandas as pd
from fmdistance.analysis import reproduce, sweep
from fmdistance.cli import EXIT_INPUT, EXIT_OK, main
from fmdistance.datasets.synthetic import write_demo_take
from fmdistance.evaluation import leave_one_out
from fmdistance.library import Library
from test_datasets import serving

# paper226 trials of four categories, served as generated takes of a matching kind
TAKES = (
    {t: "walk" for t in ("07_01", "07_02", "07_03", "07_06")}
    | {t: "run" for t in ("09_01", "09_02", "09_03", "09_04")}
    | {t: "kick" for t in ("10_01", "10_02", "10_03", "10_05")}
    | {t: "jump" for t in ("13_11", "13_13", "13_19", "13_32")}
)
CATEGORY = {"walk": "Walking", "run": "Running", "kick": "Kicking", "jump": "Jumping"}


def mirror_root(tmp_path):
    root = tmp_path / "mirror"
    for i, (trial, kind) in enumerate(TAKES.items()):
        write_demo_take(root / "subjects" / trial[:2] / f"{trial}.amc", kind, seed=i)
    return root


def test_reproduce_downloads_indexes_sweeps_and_reports(tmp_path):
    with serving(mirror_root(tmp_path)) as srv:
        r = reproduce(tmp_path / "data", tmp_path / "report", trials=",".join(TAKES), mirror=srv.mirror)
        assert r.downloaded == 20  # 16 AMC + 4 ASF
        assert r.trials == 16 and r.labelled == 16
        # the library holds the trials with the paper's categories ...
        table = Library.open(r.library).table()
        assert dict(zip(table.meta["name"], table.meta["label"], strict=True)) == {
            t: CATEGORY[k] for t, k in TAKES.items()
        }
        # ... and the sweep is the sweep of that library, set by set
        pd.testing.assert_frame_equal(r.sweep.results, sweep(table).results)
        for fs in ("61-LOG-cons-nqua-norm", "3-LOG-est-nqua-norm", "62-POS-unnorm"):
            assert r.sweep.result(fs).errors == leave_one_out(table, fs).errors
        # the paper's best set separates the four kinds well; three numbers per take do not
        assert r.sweep.error("61-LOG-cons-nqua-norm") <= 12.5  # at most 2 of 16
        assert r.sweep.error("3-LOG-est-nqua-norm") >= r.sweep.error("61-LOG-cons-nqua-norm") + 15
        md = (tmp_path / "report" / "report.md").read_text()
        assert "61-LOG-cons-nqua-norm" in md and "Walking" in md and "Jumping" in md
        # a second run downloads nothing and gives the same numbers
        again = reproduce(tmp_path / "data", tmp_path / "report", trials=",".join(TAKES), mirror=srv.mirror)
        assert again.downloaded == 0
        assert again.sweep.error("3-LOG-est-nqua-norm") == r.sweep.error("3-LOG-est-nqua-norm")


def test_reproduce_cli_offline_and_errors(tmp_path, capsys):
    with serving(mirror_root(tmp_path)) as srv:
        out = io.StringIO()
        trials = ",".join(list(TAKES)[:8])  # the walks and the runs
        rc = main(["reproduce", "--data", str(tmp_path / "d"), "--trials", trials, "--mirror", srv.mirror,
                   "--no-progress"], out=out)  # fmt: skip
    assert rc == EXIT_OK, capsys.readouterr().err
    assert "leave-one-out 1-NN error" in out.getvalue() and "report:" in out.getvalue()
    # offline, with nothing there: a clear error, no traceback
    rc = main(["reproduce", "--data", str(tmp_path / "empty"), "--no-download", "--trials", "07_01"], out=io.StringIO())
    err = capsys.readouterr().err
    assert rc == EXIT_INPUT and "none of the 1 trials" in err and "Traceback" not in err
