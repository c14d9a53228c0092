"""`fmdistance reproduce`: download from a local mirror, index, sweep, report, in one command."""

from __future__ import annotations

import io

from fmdistance.analysis import reproduce
from fmdistance.cli import EXIT_INPUT, EXIT_OK, main
from fmdistance.datasets.synthetic import write_demo_take
from test_datasets import serving

# paper226 trials, served as generated takes of a matching kind
TAKES = {"07_01": "walk", "07_02": "walk", "07_03": "walk", "09_01": "run", "09_02": "run", "09_03": "run"}


def mirror_root(tmp_path):
    root = tmp_path / "mirror"
    for i, (trial, kind) in enumerate(TAKES.items()):
        write_demo_take(root / "subjects" / trial[:2] / f"{trial}.amc", kind, seed=i)
    return root


def test_reproduce_downloads_indexes_sweeps_and_reports(tmp_path):
    with serving(mirror_root(tmp_path)) as srv:
        r = reproduce(tmp_path / "data", tmp_path / "report", trials=",".join(TAKES), mirror=srv.mirror)
        assert r.downloaded == 8  # 6 AMC + 2 ASF
        assert r.trials == 6 and r.labelled == 6
        assert set(r.sweep.frame()["features"]) >= {"61-LOG-cons-nqua-norm", "62-POS-unnorm"}
        assert r.sweep.error("61-LOG-cons-nqua-norm") == 0.0  # walks and runs apart
        md = (tmp_path / "report" / "report.md").read_text()
        assert "61-LOG-cons-nqua-norm" in md and "Walking" in md
        # a second run downloads nothing and gives the same numbers
        again = reproduce(tmp_path / "data", tmp_path / "report", trials=",".join(TAKES), mirror=srv.mirror)
        assert again.downloaded == 0
        assert again.sweep.error("3-LOG-est-nqua-norm") == r.sweep.error("3-LOG-est-nqua-norm")


def test_reproduce_cli_offline_and_errors(tmp_path, capsys):
    with serving(mirror_root(tmp_path)) as srv:
        out = io.StringIO()
        rc = main(["reproduce", "--data", str(tmp_path / "d"), "--trials", ",".join(TAKES), "--mirror", srv.mirror,
                   "--no-progress"], out=out)  # fmt: skip
    assert rc == EXIT_OK, capsys.readouterr().err
    assert "leave-one-out 1-NN error" in out.getvalue() and "report:" in out.getvalue()
    # offline, with nothing there: a clear error, no traceback
    rc = main(["reproduce", "--data", str(tmp_path / "empty"), "--no-download", "--trials", "07_01"], out=io.StringIO())
    err = capsys.readouterr().err
    assert rc == EXIT_INPUT and "none of the 1 trials" in err and "Traceback" not in err
