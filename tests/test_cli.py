"""The command line, through main([...]) and once through the installed console script."""

from __future__ import annotations

import io
import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

import fmdistance
import numpy as np
import pytest
from fmdistance.cli import EXIT_INPUT, EXIT_OK, EXIT_USAGE, main
from fmdistance.datasets import synthetic
from fmdistance.evaluation import leave_one_out
from fmdistance.library import Library
from fmdistance.search import MotionSearch


def run(argv):
    out = io.StringIO()
    try:
        rc = main(argv, out=out)
    except SystemExit as e:  # argparse usage errors
        rc = e.code
    return rc, out.getvalue()


@pytest.fixture(scope="module")
def take(tmp_path_factory):
    d = tmp_path_factory.mktemp("cli")
    return synthetic.write_demo_take(d / "walk.bvh", "walk", seed=0)


def test_profile_table_json_csv(take):
    p = fmdistance.profile(take)
    rc, text = run(["profile", str(take), "--top", "5"])
    assert rc == EXIT_OK
    assert "120 fps (file)" in text
    lines = text.splitlines()
    header = next(i for i, line in enumerate(lines) if line.split()[:1] == ["channel"])
    listed = [line.split()[0] for line in lines[header + 1 :]]
    top = np.argsort(-p.euler, kind="stable")[:5]
    assert listed == [p.channel_names[i] for i in top]  # the five most energetic channels, highest first
    rc, text = run(["profile", str(take), "-O", "json", "--variant", "quaternion"])
    [data] = json.loads(text)  # a list, also for one file
    assert data["frames"] == p.n_frames and [e["energy"] for e in data["energies"]] == p.quaternion.tolist()
    # the library's one total energy (rotation channels only), as the outlier scores use it
    rot = np.array([c.kind == "rotation" for c in p.channels])
    assert data["total_energy_euler"] == pytest.approx(p.euler[rot].sum(), rel=1e-12)
    assert data["total_energy_quaternion"] == pytest.approx(p.quaternion[rot].sum(), rel=1e-12)
    assert data["total_energy_euler"] < float(p.euler.sum())  # root translation (cm^2/s^2) is not added
    rc, text = run(["profile", str(take), "-O", "csv"])
    assert text.splitlines()[0] == "path,channel,kind,energy,mean" and len(text.splitlines()) == 63


def test_profile_top_applies_to_every_output(take, tmp_path):
    other = synthetic.write_demo_take(tmp_path / "run.bvh", "run", seed=3)
    energies = {}
    for path in (take, other):
        p = fmdistance.profile(path)
        energies[str(path)] = sorted(zip(p.euler.tolist(), p.channel_names, strict=True), reverse=True)[:3]
    rc, text = run(["profile", str(take), str(other), "--top", "3", "-O", "json"])
    data = json.loads(text)
    assert rc == EXIT_OK and isinstance(data, list) and len(data) == 2
    for d in data:
        assert [(e["energy"], e["channel"]) for e in d["energies"]] == energies[d["path"]]
        assert all(re.fullmatch(r"[a-z0-9_]+", k) for k in d)  # snake_case keys
    rc, text = run(["profile", str(take), str(other), "--top", "3", "-O", "csv"])
    rows = text.splitlines()[1:]
    assert len(rows) == 6 and [r.split(",")[1] for r in rows[:3]] == [c for _, c in energies[str(take)]]
    rc, text = run(["profile", str(take), "--top", "3"])
    lines = text.splitlines()
    shown = [line.split()[0] for line in lines[[ln.split()[0] for ln in lines].index("channel") + 1 :]]
    assert shown == [c for _, c in energies[str(take)]]


def test_info(take):
    rc, text = run(["info", str(take)])
    assert rc == EXIT_OK
    assert "BVH" in text and "lfemur" in text and "ZYX" in text


def test_bad_input_exit_codes(tmp_path, capsys):
    rc, _ = run(["profile", str(tmp_path / "missing.bvh")])
    assert rc == EXIT_INPUT
    assert "missing.bvh: no such file" in capsys.readouterr().err
    bad = tmp_path / "bad.bvh"
    bad.write_text("HIERARCHY\nROOT a\n{\n OFFSET 0 0 x\n}\n")
    rc, _ = run(["profile", str(bad)])
    err = capsys.readouterr().err
    assert rc == EXIT_INPUT and "bad.bvh:4:" in err and "Traceback" not in err
    rc, _ = run(["profile", "x.bvh", "--fps", "-3"])
    assert rc == EXIT_USAGE
    rc, _ = run(["nonsense"])
    assert rc == EXIT_USAGE


@pytest.mark.parametrize("command", [["index", "takes", "-o", "lib.fmd"], ["reproduce", "--data", "d"]])
@pytest.mark.parametrize("jobs", ["0", "-2", "two"])
def test_jobs_is_checked_once_with_a_usage_message(command, jobs, tmp_path, capsys):
    rc, _ = run([*command, "--jobs", jobs])
    err = capsys.readouterr().err
    assert rc == EXIT_USAGE and "usage: fmdistance" in err and "--jobs" in err and "Traceback" not in err
    assert not (tmp_path / "lib.fmd").exists()


def test_demo_runs(tmp_path):
    """The demo prints what the library API finds on the files it wrote, and it convinces: the
    paper's best set classifies well, three numbers per take do not, the new run finds runs."""
    rc, text = run(["demo", "--out", str(tmp_path), "--per-class", "5"])
    assert rc == EXIT_OK
    assert (tmp_path / "takes" / "amc" / "01.asf").exists()
    table = Library.open(tmp_path / "library.fmd").table()
    assert len(table) == 30 and sorted(set(table.labels)) == sorted(synthetic.CLASSES)
    best, weak = leave_one_out(table, "61-LOG-cons-nqua-norm"), leave_one_out(table, "3-LOG-est-nqua-norm")
    assert best.summary() in text and weak.summary() in text
    assert best.error_rate <= 0.1 and weak.error_rate >= best.error_rate + 0.2
    query = fmdistance.profile(tmp_path / "query" / "99_01.amc", fps=120)
    want = MotionSearch(feature_set="61-LOG-cons-nqua-norm").fit(table).query(query, k=5)
    rows = [line.split() for line in text.split("4. Searched")[1].splitlines()[2:7]]
    assert [r[1] for r in rows] == want["name"].tolist() and [r[2] for r in rows] == want["label"].tolist()
    np.testing.assert_allclose([float(r[3]) for r in rows], want["distance"], rtol=1e-6)
    assert want["label"].tolist()[:3] == ["run"] * 3


@pytest.fixture(scope="module")
def library(tmp_path_factory):
    d = tmp_path_factory.mktemp("lib")
    takes = synthetic.write_demo_library(d / "takes", per_class=3, formats=("bvh",))
    (d / "labels.csv").write_text("trial,label\n" + "".join(f"{p.stem},{k}\n" for p, k in takes))
    rc, text = run(["index", str(d / "takes"), "-o", str(d / "lib.fmd"), "--labels", str(d / "labels.csv")])
    assert rc == EXIT_OK, text
    assert "indexed 18" in text
    return d


def test_index_again_is_unchanged(library):
    rc, text = run(["index", str(library / "takes"), "-o", str(library / "lib.fmd"), "--labels",
                    str(library / "labels.csv")])  # fmt: skip
    assert rc == EXIT_OK and "unchanged 18" in text


def test_search_entry_and_file(library, tmp_path):
    """The command prints what MotionSearch finds on the same library, for an entry and for a file."""
    table = Library.open(library / "lib.fmd").table()
    search = MotionSearch(feature_set="61-LOG-cons-nqua-norm").fit(table)
    rc, text = run(["search", "walk_01", "--library", str(library / "lib.fmd"), "-k", "2", "-O", "csv"])
    want = search.query(int(np.flatnonzero(table.meta["name"] == "walk_01")[0]), k=2)
    got = [line.split(",") for line in text.splitlines()[1:]]
    assert rc == EXIT_OK and [r[1] for r in got] == want["name"].tolist() and "walk_01" not in want["name"].tolist()
    q = synthetic.write_demo_take(tmp_path / "q.bvh", "wave", seed=77)
    rc, text = run(["search", str(q), "--library", str(library / "lib.fmd"), "-k", "3", "-O", "json"])
    rows = json.loads(text)
    want = search.query(fmdistance.profile(q), k=3)
    assert rc == EXIT_OK and [r["name"] for r in rows] == want["name"].tolist()
    assert [r["label"] for r in rows] == want["label"].tolist()
    # the second search answers from the feature cache the first one filled: float32 features
    assert any(p.name.endswith(".npy") for p in (library / ".lib.fmd.cache").iterdir())
    np.testing.assert_allclose([r["distance"] for r in rows], want["distance"], rtol=1e-6)
    assert {r["search"] for r in rows} == {"exact"}


def test_evaluate(library):
    rc, text = run(["evaluate", "--library", str(library / "lib.fmd"), "-f", "29-LOG-cons-qua-norm"])
    assert rc == EXIT_OK and "leave-one-out 1-NN error" in text and "Confusion matrix" in text
    rc, text = run(["evaluate", "--library", str(library / "lib.fmd"), "-O", "json"])
    data = json.loads(text)
    r = leave_one_out(Library.open(library / "lib.fmd").table(), "61-LOG-cons-nqua-norm")
    assert data["n"] == r.n == 18 and data["errors"] == r.errors and data["error_rate"] == r.error_rate
    assert data["confusion"] == {k: {c: int(v) for c, v in row.items()} for k, row in r.confusion.iterrows()}
    wrong = r.predictions[r.predictions.label != r.predictions.predicted]
    assert [m["name"] for m in data["misclassified"]] == wrong["name"].tolist()


def test_library_errors(library, tmp_path, capsys):
    rc, _ = run(["search", "x", "--library", str(tmp_path / "none.fmd")])
    assert rc == EXIT_INPUT and "none.fmd" in capsys.readouterr().err
    rc, _ = run(["search", "walk_01", "--library", str(library / "lib.fmd"), "-f", "61-FOO"])
    err = capsys.readouterr().err
    assert rc == EXIT_INPUT and "61-FOO" in err
    rc, _ = run(["index", str(tmp_path / "missing-dir"), "-o", str(tmp_path / "x.fmd")])
    assert rc == EXIT_INPUT


def test_console_script_end_to_end(take, tmp_path):
    exe = shutil.which("fmdistance", path=str(Path(sys.executable).parent))
    if exe is None:
        pytest.skip("the fmdistance console script is not installed in this environment")
    ok = subprocess.run([exe, "profile", str(take), "--top", "3"], capture_output=True, text=True, timeout=60)
    assert ok.returncode == 0 and "lfemur" in ok.stdout
    bad = subprocess.run([exe, "info", str(tmp_path / "nope.amc")], capture_output=True, text=True, timeout=60)
    assert bad.returncode == 1 and "no such file" in bad.stderr and "Traceback" not in bad.stderr


def test_energy_command_lists_spikes_and_writes_the_figure(tmp_path):
    from fmdistance.analysis import energy_spikes
    from fmdistance.io.writers import write_bvh

    m = synthetic.make_motion("walk", seed=5, seconds=3.0, glitches=False)
    m.channels[200, 10] += 90.0  # a one-frame capture glitch at frame 201
    path = write_bvh(tmp_path / "glitch.bvh", m)
    rc, text = run(["energy", str(path), "-o", str(tmp_path / "e.png")])
    assert rc == EXIT_OK and "energy spike" in text
    lines = text.splitlines()
    start = next(i for i, line in enumerate(lines) if "energy spike" in line) + 2  # after the table's header
    rows = lines[start:]
    rows = rows[: next((i for i, line in enumerate(rows) if not line.strip()[:1].isdigit()), len(rows))]
    frames = [int(line.split()[0]) for line in rows]
    assert frames == [201]  # the glitch, and nothing else
    # the energy command reads spikes on the paper's per-frame energies (the seconds filter smooths a glitch)
    assert frames == energy_spikes(fmdistance.profile(path, curves=True, time_base="paper"))["frame"].tolist()
    assert (tmp_path / "e.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_mixed_skeletons(tmp_path, capsys):
    """An AMC and a BVH skeleton in one library: per-channel sets search within the query's skeleton,
    evaluate names the groups, body-part sets work across them."""
    takes = synthetic.write_demo_library(tmp_path / "takes", per_class=2, formats=("amc", "bvh"))
    (tmp_path / "labels.csv").write_text("trial,label\n" + "".join(f"{p.stem},{k}\n" for p, k in takes))
    lib = str(tmp_path / "lib.fmd")
    rc, _ = run(["index", str(tmp_path / "takes"), "-o", lib, "--labels", str(tmp_path / "labels.csv"), "--fps", "120"])
    assert rc == EXIT_OK
    rc, text = run(["search", "walk_02", "--library", lib, "-k", "3", "-f", "61-LOG-cons-nqua-norm"])
    assert rc == EXIT_OK and "note: 61-LOG-cons-nqua-norm compares channels" in text
    rc, text = run(["search", "walk_02", "--library", lib, "-k", "3", "-f", "29-LOG-cons-qua-norm"])
    assert rc == EXIT_OK and "note:" not in text
    # by default a library of several rigs is compared under a set that works across them, said in a note
    rc, text = run(["search", "walk_02", "--library", lib, "-k", "3"])
    assert rc == EXIT_OK and "compared under 31-LOG-est-qua-norm" in text
    rc, text = run(["evaluate", "--library", lib])
    assert rc == EXIT_OK and "compared under 31-LOG-est-qua-norm" in text
    rc, _ = run(["evaluate", "--library", lib, "-f", "61-LOG-cons-nqua-norm"])
    assert rc == EXIT_INPUT and "--skeleton" in capsys.readouterr().err
    rc, text = run(["evaluate", "--library", lib, "-f", "31-LOG-cons-qua-norm"])
    assert rc == EXIT_OK and "leave-one-out" in text


def test_library_errors_name_parameters_and_the_cli_shows_flags() -> None:
    """Below the CLI a message names the Python parameter; the command line shows its flag."""
    from fmdistance._argtypes import PARAM_FLAGS, as_flags

    assert as_flags("use skeleton=SIG or unmapped='drop'; index with rebuild=True (fps=)") == (
        "use --skeleton SIG or --unmapped drop; index with --rebuild (--fps)"
    )
    assert as_flags("the_skeleton=1 and x.fps=2 stay") == "the_skeleton=1 and x.fps=2 stay"
    assert all(flag.startswith("-") for flag in PARAM_FLAGS.values())
