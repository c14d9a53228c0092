"""What a new user trips over (issue 9): the API with scikit-learn, reprs, ``dir()``, and the command line
(options, help, quiet problems said once, one spelling of a missing label, progress)."""

from __future__ import annotations

import io
import json
import re

import fmdistance
import numpy as np
import pandas as pd
import pytest
from fmdistance import analysis
from fmdistance._argtypes import options_without_help
from fmdistance._progress import StageProgress
from fmdistance.cli import EXIT_OK, build_parser, main
from fmdistance.datasets import synthetic
from fmdistance.features import FMDistance
from fmdistance.library import Library, index_library
from fmdistance.table import UNLABELLED, ProfileTable
from sklearn.base import clone
from sklearn.model_selection import GridSearchCV, StratifiedKFold, cross_val_score, train_test_split
from sklearn.neighbors import KNeighborsClassifier
from sklearn.pipeline import Pipeline, make_pipeline
from sklearn.utils import _safe_indexing

KINDS = ["walk", "run", "wave", "jump"]


def run(argv):
    out = io.StringIO()
    try:
        rc = main(argv, out=out)
    except SystemExit as e:
        rc = e.code
    return rc, out.getvalue()


@pytest.fixture(scope="module")
def table():
    """24 generated takes: 5 of each of 4 classes, and 4 more jumps without a label."""
    kinds = [k for k in KINDS for _ in range(5)] + ["jump"] * 4
    profiles = [fmdistance.profile(synthetic.make_motion(k, seed=i)) for i, k in enumerate(kinds)]
    labels = [*kinds[:20], None, None, float("nan"), ""]
    return ProfileTable.from_profiles(profiles, labels=labels, names=[f"t{i:02d}" for i in range(len(kinds))])


@pytest.fixture(scope="module")
def library(tmp_path_factory):
    """An indexed generated library: 18 labelled BVH takes, 4 of them without a label."""
    d = tmp_path_factory.mktemp("usable")
    takes = synthetic.write_demo_library(d / "takes", per_class=3, formats=("bvh",))
    (d / "labels.csv").write_text("trial,label\n" + "".join(f"{p.stem},{k}\n" for p, k in takes[4:]))
    index_library([d / "takes"], d / "lib.fmd", labels=d / "labels.csv")
    return d


# ------------------------------------------------------------------------------------------------ item 1
def test_labelled_keeps_the_labelled_entries_for_a_classifier(table):
    lab = table.labelled()
    assert len(lab) == 20 and table.n_labelled == 20
    assert lab.meta["name"].tolist() == [f"t{i:02d}" for i in range(20)] and set(lab.labels) == set(KINDS)
    with pytest.raises(ValueError, match="NaN"):  # what the README used to do
        make_pipeline(FMDistance(), KNeighborsClassifier(1)).fit(table, table.labels)
    clf = make_pipeline(FMDistance(feature_set="31-LOG-cons-qua-norm"), KNeighborsClassifier(1))
    clf.fit(lab, lab.labels)
    assert clf.predict(table[20:]).tolist() == ["jump"] * 4  # the unlabelled takes are jumps


# ------------------------------------------------------------------------------------------------ item 2
def test_sklearn_indexes_a_table_with_integer_arrays_and_masks(table):
    rows = np.array([3, 0, 17])
    sub = _safe_indexing(table, rows)
    assert isinstance(sub, ProfileTable) and sub.meta["name"].tolist() == ["t03", "t00", "t17"]
    np.testing.assert_array_equal(sub.euler[2], table.euler[17])
    mask = np.zeros(len(table), dtype=bool)
    mask[[1, 5]] = True
    assert _safe_indexing(table, mask).meta["name"].tolist() == ["t01", "t05"]
    assert table.shape == (24,)
    a, b = train_test_split(table.labelled(), test_size=5, random_state=0)
    assert len(a) == 15 and len(b) == 5 and set(a.meta["name"]).isdisjoint(b.meta["name"])


def test_cross_val_score_equals_fitting_each_fold_by_hand(table):
    lab = table.labelled()
    y = lab.labels
    cv = StratifiedKFold(n_splits=4, shuffle=True, random_state=1)
    clf = Pipeline([("fm", FMDistance(feature_set="3-LIN-cons-nqua-unnorm")), ("knn", KNeighborsClassifier(1))])
    scores = cross_val_score(clf, lab, y, cv=cv, error_score="raise")
    by_hand = []
    for train, test in cv.split(np.zeros(len(y)), y):
        fitted = clone(clf).fit(lab[train], y[train])
        by_hand.append(float(np.mean(fitted.predict(lab[test]) == y[test])))
    np.testing.assert_allclose(scores, by_hand)
    assert len(scores) == 4


def test_grid_search_picks_among_feature_sets(table):
    lab = table.labelled()
    y = lab.labels
    cv = StratifiedKFold(n_splits=4, shuffle=True, random_state=2)
    clf = Pipeline([("fm", FMDistance()), ("knn", KNeighborsClassifier(1))])
    grid = {"fm__feature_set": ["61-LOG-cons-nqua-norm", "3-LIN-cons-nqua-unnorm"]}
    search = GridSearchCV(clf, grid, cv=cv, error_score="raise").fit(lab, y)
    for fs, mean in zip(search.cv_results_["param_fm__feature_set"], search.cv_results_["mean_test_score"],
                        strict=True):  # fmt: skip
        alone = cross_val_score(clone(clf).set_params(fm__feature_set=fs), lab, y, cv=cv, error_score="raise")
        assert mean == pytest.approx(alone.mean())
    best = max(zip(search.cv_results_["mean_test_score"], grid["fm__feature_set"], strict=True))[1]
    assert search.best_params_ == {"fm__feature_set": best}
    assert search.predict(table[20:]).shape == (4,)


def test_clone_of_a_fitted_pipeline_is_unfitted_with_the_same_params(table):
    lab = table.labelled()
    clf = make_pipeline(FMDistance(feature_set="29-LOG-est-qua-norm"), KNeighborsClassifier(1)).fit(lab, lab.labels)
    twin = clone(clf)
    assert twin.get_params()["fmdistance__feature_set"] == "29-LOG-est-qua-norm"
    assert not hasattr(twin.steps[0][1], "mean_")
    np.testing.assert_array_equal(twin.fit(lab, lab.labels).predict(lab), clf.predict(lab))


# ------------------------------------------------------------------------------------------------ items 3, 4
def test_reprs_are_one_short_line(table, library):
    text = repr(table)
    assert "\n" not in text and len(text) < 200
    sig = table.meta["skeleton"].iloc[0]
    assert text == f"ProfileTable(24 entries, 20 labelled in 4 classes (4 unlabelled), skeleton {sig}, 120 fps)"
    full = Library.open(library / "lib.fmd").table()
    assert repr(full).startswith("ProfileTable(18 entries, 14 labelled in 5 classes (4 unlabelled)")
    p = fmdistance.profile(synthetic.make_motion("walk", seed=1))
    rot = sum(float(e) for e, c in zip(p.euler, p.channels, strict=True) if c.kind == "rotation")
    assert "\n" not in repr(p) and len(repr(p)) < 250
    assert f"{p.n_frames} frames at 120 fps ({p.fps_source})" in repr(p) and f"{rot:.4g} (deg/s)^2" in repr(p)


def test_dir_lists_the_public_api():
    names = dir(fmdistance)
    for name in fmdistance.__all__:
        assert name in names, name
        assert getattr(fmdistance, name) is not None
    assert {"MotionSearch", "index_library", "open_library", "ProfileTable", "FMDistance"} <= set(names)


# ------------------------------------------------------------------------------------------------ item 5
def test_json_keys_are_snake_case_everywhere(library):
    lib = str(library / "lib.fmd")
    snake = re.compile(r"^[a-z][a-z0-9_]*$")

    def keys(obj):
        if isinstance(obj, dict):
            return set(obj) | {k for v in obj.values() for k in keys(v)}
        if isinstance(obj, list):
            return {k for v in obj for k in keys(v)}
        return set()

    for argv in (["search", "walk_03", "-l", lib, "-O", "json"], ["outliers", "-l", lib, "-O", "json"],
                 ["sweep", "-l", lib, "-O", "json", "--feature-sets", "3-LOG-est-nqua-norm", "61-LOG-cons-nqua-norm"]):
        rc, text = run(argv)
        assert rc == EXIT_OK, argv
        bad = {k for k in keys(json.loads(text)) if not snake.match(k)}
        assert not bad, (argv[0], bad)
    rc, text = run(["sweep", "-l", lib, "-O", "json", "--feature-sets", "61-LOG-cons-nqua-norm"])
    data = json.loads(text)
    assert data["results"][0]["error_pct"] == pytest.approx(100 * data["results"][0]["errors"] / 14, abs=0.01)
    assert data["results"][0]["paper_error_pct"] == 2.21 and "not like for like: 14 takes" in data["paper_caveat"]
    rc, text = run(["evaluate", "-l", lib, "-O", "json"])
    data = json.loads(text)
    assert data["unlabelled_left_out"] == 4 and data["n"] == 14
    assert all(snake.match(k) for k in data if k not in ("recall", "confusion"))


# ------------------------------------------------------------------------------------------------ items 6, 7
def test_index_label_and_key_columns(tmp_path):
    takes = synthetic.write_demo_library(tmp_path / "takes", per_class=2, formats=("amc",))
    codes = {k: f"A{i:02d}" for i, k in enumerate(synthetic.CLASSES, start=1)}
    rows = "".join(f"{p.stem},{codes[k]},{k.title()} motion\n" for p, k in takes)
    (tmp_path / "paper.csv").write_text("trial,category_code,category_name\n" + rows)
    lib = tmp_path / "lib.fmd"
    rc, text = run(["index", str(tmp_path / "takes"), "-o", str(lib), "--labels", str(tmp_path / "paper.csv"),
                    "--fps", "120"])  # fmt: skip
    assert rc == EXIT_OK and set(Library.open(lib).entries["label"]) == set(codes.values())  # the codes
    rc, text = run(["index", str(tmp_path / "takes"), "-o", str(lib), "--labels", str(tmp_path / "paper.csv"),
                    "--label-column", "category_name", "--fps", "120"])  # fmt: skip
    assert rc == EXIT_OK and "warning" not in text
    assert set(Library.open(lib).entries["label"]) == {f"{k.title()} motion" for k in synthetic.CLASSES}
    # a key column by name: the file names in a column that is not the first
    (tmp_path / "by_file.csv").write_text("kind,file\n" + "".join(f"{k},{p.name}\n" for p, k in takes))
    rc, text = run(["index", str(tmp_path / "takes"), "-o", str(lib), "--labels", str(tmp_path / "by_file.csv"),
                    "--key-column", "file", "--label-column", "kind", "--fps", "120"])  # fmt: skip
    assert rc == EXIT_OK and set(Library.open(lib).entries["label"]) == set(synthetic.CLASSES)


def test_index_says_each_quiet_problem_once_with_its_count(tmp_path, capsys):
    takes = synthetic.write_demo_library(tmp_path / "takes", per_class=2, formats=("amc",))
    (tmp_path / "takes" / "amc" / "01.asf").unlink()  # the two walks lose their skeleton
    (tmp_path / "empty").mkdir()
    labelled = takes[2:9]
    csv = "trial,label\n" + "".join(f"{p.stem},{k}\n" for p, k in labelled) + "99_01,ghost\n99_02,ghost\n"
    (tmp_path / "labels.csv").write_text(csv)
    rc, text = run(["index", str(tmp_path / "takes"), str(tmp_path / "empty"), "-o", str(tmp_path / "lib.fmd"),
                    "--labels", str(tmp_path / "labels.csv")])  # fmt: skip
    assert rc == EXIT_OK
    lines = [ln for ln in text.splitlines() if ln.startswith("warning:")]
    expect = {
        "label keys matching no file": "2 (99_01, 99_02)",
        "files without a label": f"{len(takes) - 7} (e.g. ",
        "AMC files read without their ASF (the standard CMU 31-bone layout was assumed)": "2 (",
        "AMC files at an assumed 120 fps (no --fps-table row, no --fps)": f"{len(takes)} (e.g. ",
        "folders with no .amc or .bvh file": "1 (",
    }
    assert len(lines) == len(expect)
    for kind, count in expect.items():
        [line] = [ln for ln in lines if ln.startswith(f"warning: {kind}: ")]
        assert line[len(f"warning: {kind}: ") :].startswith(count), line
    asf_line = next(ln for ln in lines if "without their ASF" in ln)
    assert "01_01.amc" in asf_line and "01_02.amc" in asf_line
    # a table whose keys match nothing says so
    (tmp_path / "wrong.csv").write_text("trial,label\nwalk one,walk\nwalk two,walk\n")
    rc, text = run(["index", str(tmp_path / "takes"), "-o", str(tmp_path / "lib.fmd"), "--labels",
                    str(tmp_path / "wrong.csv"), "--fps", "120"])  # fmt: skip
    assert "warning: label tables of which no key matches a file (check the key column, --key-column): 1" in text
    # a folder of links to folders looks empty: it says why
    (tmp_path / "links").mkdir()
    (tmp_path / "links" / "amc").symlink_to(tmp_path / "takes" / "amc", target_is_directory=True)
    rc, text = run(["index", str(tmp_path / "links"), "-o", str(tmp_path / "l.fmd")])
    assert "warning: folders with no .amc or .bvh file: 1 (" in text
    assert "its 1 symbolic link(s) to folders are not followed: give them as folders" in text
    # the Python API has the same counts
    report = index_library([tmp_path / "takes"], tmp_path / "lib.fmd", fps=120)
    assert list(report.warnings) == ["AMC files read without their ASF (the standard CMU 31-bone layout was assumed)"]
    assert capsys.readouterr().err == ""


def test_evaluate_and_sweep_say_how_many_unlabelled_entries_they_left_out(library):
    lib = str(library / "lib.fmd")
    rc, text = run(["evaluate", "-l", lib])
    assert rc == EXIT_OK and f"note: 4 of 18 entries are {UNLABELLED} and left out of the evaluation" in text
    assert "(0 of 14 misclassified)" in text or "of 14 misclassified" in text
    rc, text = run(["sweep", "-l", lib, "--feature-sets", "61-LOG-cons-nqua-norm", "--no-progress"])
    assert rc == EXIT_OK and "note: 4 of 18 entries are (unlabelled) and left out of the sweep" in text
    assert "note: the paper % and diff columns are not like for like: 14 takes of 5 classes here" in text


# ------------------------------------------------------------------------------------------------ item 8
def test_every_option_has_help_and_defaults_are_shown():
    parser = build_parser()
    assert options_without_help(parser) == []
    sub = next(a for a in parser._actions if a.dest == "command").choices
    text = sub["search"].format_help()
    flat = " ".join(text.split())
    assert "(default: 10)" in text and "(default: table)" in text
    assert "(default: 61-LOG-cons-nqua-norm on a library of one rig; 31-LOG-est-qua-norm" in flat
    assert "(default: None)" not in text and "(default: False)" not in text
    assert "(default: y)" in sub["index"].format_help()


def test_pca_beyond_the_maximum_is_clipped_with_a_warning(library, capsys):
    rc, text = run(["search", "walk_03", "-l", str(library / "lib.fmd"), "--pca", "99999", "-k", "3"])
    err = capsys.readouterr().err
    assert rc == EXIT_OK and "under 61-LOG-cons-nqua-norm (PCA 18)" in text
    assert "fmdistance: warning: pca=99999 is more than the 18 principal components" in err and "clipped to 18" in err
    assert err.count("warning") == 1 and "Traceback" not in err and "FMDistanceWarning" not in err


# ------------------------------------------------------------------------------------------------ item 9
def test_a_missing_label_is_spelled_one_way(library):
    lib = str(library / "lib.fmd")
    unlabelled = set(Library.open(library / "lib.fmd").entries.query("label.isna()")["name"])
    assert len(unlabelled) == 4
    for argv in (["search", "walk_01", "-l", lib, "-k", "17"], ["outliers", "-l", lib, "-n", "18"]):
        rc, text = run(argv)
        rows = [ln.split() for ln in text.splitlines() if ln.split() and ln.split()[1] in unlabelled]
        assert len(rows) == (3 if argv[0] == "search" else 4), text  # the query itself is not a result
        assert all(UNLABELLED in r for r in rows)
        assert "NaN" not in text and "None" not in text
    rc, text = run(["outliers", "-l", lib, "-n", "18", "-O", "json"])
    assert {r["label"] for r in json.loads(text) if r["name"] in unlabelled} == {None}
    m = analysis.map_data(Library.open(library / "lib.fmd").table())
    assert set(m.loc[m["name"].isin(unlabelled), "label"]) == {UNLABELLED}


# ------------------------------------------------------------------------------------------------ item 10
def test_sweep_and_report_show_what_they_compute(table, tmp_path):
    from rich.console import Console

    buf = io.StringIO()
    console = Console(file=buf, force_terminal=True, width=120)
    with StageProgress(console=console) as say:
        analysis.build_report(table, tmp_path / "rep", feature_sets=["61-LOG-cons-nqua-norm", "3-LOG-est-nqua-norm"],
                              progress=say)  # fmt: skip
    assert say.stages[0] == "leave-one-out 1-NN of every feature set"
    for stage in ("confusion matrix", "PCA curve", "outlier scores", "3-D maps", "writing the report"):
        assert stage in say.stages
    shown = buf.getvalue()
    assert "leave-one-out 1-NN of every feature set" in shown and "2/2" in shown and "PCA curve" in shown
    calls = []
    analysis.sweep(table, ["61-LOG-cons-nqua-norm", "3-LOG-est-nqua-norm"], progress=lambda *a: calls.append(a))
    assert calls == [(1, 2, "61-LOG-cons-nqua-norm"), (2, 2, "3-LOG-est-nqua-norm")]


def test_report_and_sweep_take_no_progress(library, tmp_path):
    rc, text = run(["report", "-l", str(library / "lib.fmd"), "-o", str(tmp_path / "r"), "--no-progress"])
    assert rc == EXIT_OK and (tmp_path / "r" / "report.html").is_file()
    assert "note: 4 of 18 entries are (unlabelled) and left out of the classification sections" in text


def test_outlier_columns_in_the_cli_are_those_the_text_explains(library):
    rc, text = run(["outliers", "-l", str(library / "lib.fmd"), "-n", "3", "-O", "csv"])
    cols = pd.read_csv(io.StringIO(text)).columns.tolist()
    assert "log_energy" in cols and "total_energy" not in cols
