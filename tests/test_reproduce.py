"""`fmdistance reproduce`: download from a local mirror on 127.0.0.1, index, sweep, report, and say what of
the paper's data it had (issue 17): counts by status, per class, the missing trials, the caveat, --strict."""

from __future__ import annotations

import io

import pandas as pd
import pytest
from fmdistance.analysis import reproduce
from fmdistance.analysis._reproduce import MISSING_CSV
from fmdistance.cli import EXIT_INPUT, EXIT_OK, main
from fmdistance.datasets.synthetic import write_demo_take
from test_datasets import serving

# paper226 trials served as generated takes of a matching kind (07_xx: Walking A01, 09_xx: Running A04)
TAKES = {"07_01": "walk", "07_02": "walk", "07_03": "walk", "09_01": "run", "09_02": "run", "09_03": "run"}
NO_ASF = {"16_15": "walk"}  # on the mirror without its subject's ASF: read with the standard layout
BROKEN = "09_04"  # on the mirror, but not a motion file
ABSENT = ["07_06", "09_05"]  # not on the mirror: 404
REQUESTED = sorted([*TAKES, *NO_ASF, BROKEN, *ABSENT])
CAVEAT = "not like for like: 7 takes of 2 classes here, the paper has 226 takes of 12"


def mirror_root(tmp_path):
    root = tmp_path / "mirror"
    for i, (trial, kind) in enumerate({**TAKES, **NO_ASF}.items()):
        write_demo_take(root / "subjects" / trial[:2] / f"{trial}.amc", kind, seed=i)
    (root / "subjects" / "16" / "16.asf").unlink()
    (root / "subjects" / "09" / f"{BROKEN}.amc").write_text(":FULLY-SPECIFIED\n:DEGREES\n1\nroot 0 0 zero\n")
    return root


@pytest.fixture(scope="module")
def served(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("repro")
    with serving(mirror_root(tmp)) as srv:
        r = reproduce(tmp / "data", tmp / "report", trials=",".join(REQUESTED), mirror=srv.mirror,
                      library=tmp / "library.fmd")  # fmt: skip
        yield tmp, srv, r


def test_counts_by_status_with_reasons(served):
    _tmp, _srv, r = served
    assert r.requested == 10 and r.used == 7 and r.labelled == 7
    assert r.counts() == {"downloaded": 7, "not on the server": 2, "unreadable": 1}
    assert r.downloaded == 10  # 8 AMC + the ASF of 07 and 09 (16's is not on the server)
    st = r.trials.set_index("trial")
    assert st.loc["07_06", "status"] == "not on the server" and "HTTP 404" in st.loc["07_06", "reason"]
    assert st.loc[BROKEN, "status"] == "unreadable" and "line" in st.loc[BROKEN, "reason"]
    assert st.loc["16_15", "used"] and st.loc["16_15", "asf"].startswith("absent: read with the standard CMU")
    assert not r.complete and sorted(r.missing["trial"]) == sorted([*ABSENT, BROKEN])
    cls = r.classes().set_index("code")
    assert cls.loc["A01", ["class", "paper", "requested", "used"]].tolist() == ["Walking", 47, 5, 4]
    assert cls.loc["A04", ["paper", "requested", "used"]].tolist() == [20, 5, 3]
    assert (cls.drop(index=["A01", "A04"])["used"] == 0).all() and cls["paper"].sum() == 226


def test_missing_trials_csv_beside_the_report(served):
    tmp, _srv, r = served
    assert r.missing_csv == tmp / "report" / MISSING_CSV
    missing = pd.read_csv(r.missing_csv, dtype=str)
    assert missing.columns.tolist() == ["trial", "category_code", "category_name", "status", "reason"]
    assert sorted(missing["trial"]) == sorted([*ABSENT, BROKEN])
    assert set(missing.loc[missing["trial"].isin(ABSENT), "status"]) == {"not on the server"}
    assert missing.loc[missing["trial"] == BROKEN, "category_name"].item() == "Running"


def test_summary_and_report_say_what_data_they_had_and_carry_the_caveat(served):
    tmp, _srv, r = served
    text = r.summary()
    first = text.splitlines()[0]
    assert first.startswith("7 of the 10 requested trials used (downloaded 7, not on the server 2, unreadable 1)")
    assert "the paper has 226 trials of 12 classes, 2 of them here" in first
    assert "1 trial(s) read without their subject's ASF (subject 16)" in text
    for line in (ln for ln in text.splitlines() if "(paper: " in ln):
        assert CAVEAT in line, line
    md = (tmp / "report" / "report.md").read_text(encoding="utf-8")
    head = md.split("## ")[0]
    assert "7 of the 10 requested trials used" in head and "not on the server 2" in head and "unreadable 1" in head
    assert "| A01 | Walking | 47 | 5 | 4 |" in md and MISSING_CSV in md
    assert md.count(CAVEAT) >= 4  # the intro, the sweep tables, the log/lin comparison, the PCA figure
    assert "LOG has the lower error in" in md and f"; {CAVEAT})." in md
    assert (tmp / "report" / "report.html").read_text(encoding="utf-8").count(CAVEAT) >= 4


def test_a_second_run_downloads_nothing_and_gives_the_same_numbers(served):
    tmp, srv, r = served
    again = reproduce(tmp / "data", tmp / "report", trials=",".join(REQUESTED), mirror=srv.mirror,
                      library=tmp / "library.fmd")  # fmt: skip
    assert again.downloaded == 0 and again.counts() == {"found": 7, "not on the server": 2, "unreadable": 1}
    assert again.sweep.error("3-LOG-est-nqua-norm") == r.sweep.error("3-LOG-est-nqua-norm")


def test_cli_warns_and_strict_exits_1(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)  # the report and the library go to the working directory
    argv = ["reproduce", "--data", str(tmp_path / "d"), "--trials", ",".join(REQUESTED), "--no-progress"]
    with serving(mirror_root(tmp_path)) as srv:
        out = io.StringIO()
        rc = main([*argv, "--mirror", srv.mirror], out=out)
        assert rc == EXIT_OK, capsys.readouterr().err
        text = out.getvalue()
        assert "7 of the 10 requested trials used" in text and f"(paper: 2.21%; {CAVEAT})" in text
        assert "warning: 3 of the 10 requested trials are missing or unreadable (listed in report/" in text
        assert (tmp_path / "report" / "report.html").is_file() and (tmp_path / "library.fmd").is_file()
        assert not (tmp_path / "d" / "report").exists() and not list((tmp_path / "d").glob("*.fmd"))
        rc = main([*argv, "--mirror", srv.mirror, "--strict"], out=io.StringIO())
        assert rc == EXIT_INPUT and "--strict" in capsys.readouterr().err
    # everything requested is there: --strict passes
    ok = [t for t in TAKES]
    rc = main(["reproduce", "--data", str(tmp_path / "d"), "--trials", ",".join(ok), "--no-download", "--strict",
               "--no-progress"], out=io.StringIO())  # fmt: skip
    assert rc == EXIT_OK


def test_no_download_lists_what_is_not_there(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    for i, (trial, kind) in enumerate(TAKES.items()):
        write_demo_take(tmp_path / "d" / trial[:2] / f"{trial}.amc", kind, seed=i)
    r = reproduce(tmp_path / "d", trials=",".join([*TAKES, *ABSENT]), download=False)
    assert r.counts() == {"found": 6, "not downloaded": 2}
    assert set(r.missing["reason"]) == {f"not in {tmp_path / 'd'} (downloading was not asked for)"}
    # offline, with nothing there: a clear error, no traceback
    rc = main(["reproduce", "--data", str(tmp_path / "empty"), "--no-download", "--trials", "07_01"], out=io.StringIO())
    err = capsys.readouterr().err
    assert rc == EXIT_INPUT and "none of the 1 trials" in err and "not downloaded: 1" in err and "Traceback" not in err


def test_data_folder_one_level_above_the_subject_folders(tmp_path, capsys, monkeypatch):
    """``--data cmu`` of a download laid out ``cmu/asfamc/SS/SS_TT.amc`` (issue 27): the subject folders are
    found below, the CLI says where, and the report and library go to the working directory (the data
    folder may be read-only)."""
    data = tmp_path / "cmu"
    for i, (trial, kind) in enumerate(TAKES.items()):
        write_demo_take(data / "asfamc" / trial[:2] / f"{trial}.amc", kind, seed=i)
    (data / "bvh" / "07").mkdir(parents=True)  # another format's subject folders beside: not these
    (data / "bvh" / "07" / "07_01.bvh").write_text("HIERARCHY\n")
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    data.chmod(0o555)
    try:
        out = io.StringIO()
        rc = main(["reproduce", "--data", str(data), "--trials", ",".join(TAKES), "--no-download", "--strict",
                   "--no-progress"], out=out)  # fmt: skip
    finally:
        data.chmod(0o755)
    err = capsys.readouterr().err
    assert rc == EXIT_OK, err
    text = out.getvalue()
    assert f"CMU subject folders found in {data / 'asfamc'} (below {data})" in text
    assert "the report goes to report, the library to library.fmd" in text
    assert "6 of the 6 requested trials used (found 6)" in text
    assert (work / "report" / "report.html").is_file() and (work / "library.fmd").is_file()
    assert sorted(p.name for p in data.iterdir()) == ["asfamc", "bvh"]
    r = reproduce(data, trials=",".join(TAKES), download=False)
    assert r.data == data / "asfamc" and r.used == 6 and r.report == work / "report" / "report.html"
