"""``fmdistance label``: the calibrated classifier, unknown takes, grouped calibration, the labels file, the CLI."""

from __future__ import annotations

import csv
import threading

import fmdistance
import numpy as np
import pandas as pd
import pytest
from fmdistance.cli import main
from fmdistance.datasets import synthetic
from fmdistance.labeling import (
    UNKNOWN,
    LabelClassifier,
    LabelResult,
    coverage_table,
    expected_calibration_error,
    next_to_label,
    suggest_labels,
)
from fmdistance.labeling._labels_file import backup_path, save_labels
from sklearn.base import clone
from sklearn.model_selection import cross_val_score


def _two_gaussians(n: int, rng) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Classes a and b, equally likely, x ~ N(-1, 1) and N(+1, 1): P(a | x) = 1 / (1 + exp(2 x)) exactly."""
    y = rng.random(n) < 0.5
    x = np.where(y, rng.normal(-1.0, 1.0, n), rng.normal(1.0, 1.0, n))
    p_a = 1.0 / (1.0 + np.exp(2.0 * x))
    return x[:, None], np.where(y, "a", "b"), p_a


def test_confidence_matches_known_class_probabilities():
    rng = np.random.default_rng(1)
    X, y, _ = _two_gaussians(600, rng)
    Xq, yq, p_a = _two_gaussians(3000, rng)
    clf = LabelClassifier(feature_set=None, n_neighbors=25).fit(X, y)
    proba = clf.predict_proba(Xq)
    conf = proba.max(axis=1)
    pred = clf.classes_[proba.argmax(axis=1)]
    true_conf = np.where(pred == "a", p_a, 1 - p_a)  # the true probability that the prediction is right
    assert expected_calibration_error(conf, pred == yq) < 0.05
    assert np.abs(conf - true_conf).mean() < 0.08
    # the Bayes classifier's accuracy here is Phi(1) = 0.841: the classifier is near it, not above it
    assert 0.78 < (pred == yq).mean() < 0.87
    # the check has teeth: the raw 1-NN vote (confidence 1 for every take) is far from calibrated
    raw = LabelClassifier(feature_set=None, n_neighbors=1).fit(X, y)
    assert expected_calibration_error(np.ones(len(yq)), raw.predict(Xq) == yq) > 0.15


def test_a_class_without_labelled_takes_is_unknown():
    rng = np.random.default_rng(2)
    a = rng.normal((0, 0), 1.0, (20, 2))
    b = rng.normal((10, 0), 1.0, (20, 2))
    c = rng.normal((4, 40), 1.0, (10, 2))  # a third action, never labelled, nearer a than b
    clf = LabelClassifier(feature_set=None).fit(np.r_[a, b], ["a"] * 20 + ["b"] * 20)
    out = clf.suggest(c)
    assert [s["suggestion"] for s in out] == [UNKNOWN] * 10
    assert max(s["confidence"] for s in out) < 0.5
    known = clf.suggest(rng.normal((0, 0), 1.0, (10, 2)))
    assert sum(s["suggestion"] == "a" for s in known) >= 9


def test_grouped_calibration_never_sees_the_query_group():
    # each group labels the two actions the other way round: only takes of its own group can support a take
    rng = np.random.default_rng(3)
    X, y, g = [], [], []
    for group, (ca, cb) in enumerate([(0.0, 10.0), (10.0, 0.0), (0.0, 10.0), (10.0, 0.0)]):
        # groups 3 apart on the second axis: a group's nearest other group has the other layout
        X += [rng.normal((ca, 3.0 * group), 0.3, (8, 2)), rng.normal((cb, 3.0 * group), 0.3, (8, 2))]
        y += ["a"] * 8 + ["b"] * 8
        g += [group] * 16
    X, y, g = np.vstack(X), np.array(y), np.array(g)
    grouped = LabelClassifier(feature_set=None, cv=4).fit(X, y, groups=g)
    assert (g[grouped.oof_support_] != g).all()
    plain = LabelClassifier(feature_set=None, cv=4).fit(X, y)
    assert (g[plain.oof_support_] == g).mean() > 0.9  # without groups, a take's own group supports it
    # grouped, the calibration learns what a new group gets: the nearest takes' label is wrong there
    assert grouped.oof_right_.mean() < 0.1
    assert plain.oof_right_.mean() > 0.95
    own = (np.arange(len(y)), np.searchsorted(plain.classes_, y))  # each take's own group's label
    assert plain.predict_proba(X)[own].mean() > 0.9
    assert grouped.predict_proba(X)[own].mean() < 0.1


def test_grouped_calibration_from_a_table_column():
    rng = np.random.default_rng(4)
    X = np.r_[rng.normal(0, 1, (12, 2)), rng.normal(5, 1, (12, 2))]
    with pytest.raises(fmdistance.FMDistanceError, match="group_column needs a ProfileTable"):
        LabelClassifier(feature_set=None, group_column="subject").fit(X, ["a"] * 12 + ["b"] * 12)


@pytest.fixture(scope="module")
def profiles():
    kinds = ["walk", "run", "wave", "jump"] * 5
    return [fmdistance.profile(synthetic.make_motion(k, seed=i)) for i, k in enumerate(kinds)], kinds


def test_a_scikit_learn_classifier(profiles):
    ps, kinds = profiles
    clf = LabelClassifier(feature_set="31-LOG-est-qua-norm", cv=3)
    assert clone(clf).get_params() == clf.get_params()
    table = fmdistance.ProfileTable.from_profiles(ps, labels=kinds)
    scores = cross_val_score(clf, table, table.labels, cv=2)
    assert scores.shape == (2,) and scores.min() > 0.5  # 4 actions: chance is 0.25
    fitted = clf.fit(table)
    p = fitted.predict_proba(table[:4])
    assert p.shape == (4, 4) and np.allclose(p.sum(axis=1), 1.0)
    assert fitted.predict(table[:4]).tolist() == kinds[:4]
    assert fitted.classes_.tolist() == sorted(set(kinds))


def test_suggest_labels_and_next(profiles):
    ps, kinds = profiles
    labels = [k if i < 12 else None for i, k in enumerate(kinds)]
    table = fmdistance.ProfileTable.from_profiles(ps, labels=labels)
    res = suggest_labels(table, feature_set="31-LOG-est-qua-norm", threshold=0.5)
    s = res.suggestions
    assert len(s) == 8 and s["confidence"].is_monotonic_decreasing
    truth = np.asarray(kinds)[res.positions]  # the suggestions' rows in the table
    assert (s["best"].to_numpy() == truth).mean() >= 0.5  # 4 actions, 3 labelled takes each: chance is 0.25
    assert all(len(x.split(";")) >= 1 for x in s["support"])
    assert 0 <= res.ece <= 1 and "expected calibration error" in res.summary()
    nxt = next_to_label(res, table, 3)
    assert nxt["order"].tolist() == [1, 2, 3]
    assert nxt["coverage"].iloc[0] == 1.0  # the first is the take farthest from every labelled one


def test_next_puts_the_take_far_from_every_labelled_one_first():
    rng = np.random.default_rng(5)
    a = rng.normal(0, 1, (10, 3))
    b = rng.normal(6, 1, (10, 3))
    far = np.array([[0.0, 40.0, 0.0]])
    near = rng.normal(0, 1, (3, 3))
    X = np.r_[a, b, near, far]
    y = ["a"] * 10 + ["b"] * 10 + [None] * 4
    clf = LabelClassifier(feature_set=None).fit(X, y)
    assert clf.X_fit_.shape == (20, 3)
    assert clf.predict(far).tolist() in (["a"], ["b"])
    assert clf.suggest(far)[0]["suggestion"] == UNKNOWN


def test_coverage_table_and_ece_by_hand():
    t = coverage_table([0.99, 0.92, 0.91, 0.6], [True, True, False, True], levels=(0.9,))
    assert t.loc[0, "coverage"] == 0.75 and t.loc[0, "accuracy"] == pytest.approx(2 / 3)
    # two bins: [0.6] right (|1 - 0.6|), [0.91, 0.92, 0.99] 2 of 3 right
    want = 0.25 * 0.4 + 0.75 * abs(2 / 3 - (0.91 + 0.92 + 0.99) / 3)
    assert expected_calibration_error([0.99, 0.92, 0.91, 0.6], [True, True, False, True]) == pytest.approx(want)


def test_two_saves_at_once_lose_nothing(tmp_path):
    p = tmp_path / "labels.csv"
    p.write_text("trial,label,subject\n01_01,walk,01\n", encoding="utf-8")
    start = threading.Barrier(8)
    errors = []

    def save(i: int) -> None:
        try:
            start.wait()
            save_labels(p, {f"02_{i:02d}": f"label{i}"})
        except Exception as e:  # noqa: BLE001 - reported below
            errors.append(e)

    threads = [threading.Thread(target=save, args=(i,)) for i in range(8)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors
    rows = {r["trial"]: r for r in csv.DictReader(p.open(encoding="utf-8"))}
    assert rows["01_01"] == {"trial": "01_01", "label": "walk", "subject": "01"}
    assert {k: r["label"] for k, r in rows.items() if k != "01_01"} == {f"02_{i:02d}": f"label{i}" for i in range(8)}
    assert backup_path(p).exists() and len(backup_path(p).read_text().splitlines()) == 9  # header, 01_01, 7 of the 8


def test_save_refuses_empty_labels(tmp_path):
    with pytest.raises(fmdistance.FMDistanceError, match="empty"):
        save_labels(tmp_path / "l.csv", {"01_01": " "})


@pytest.fixture(scope="module")
def demo_library(tmp_path_factory):
    d = tmp_path_factory.mktemp("label")
    takes = synthetic.write_demo_library(d / "takes", per_class=4, formats=("amc",), glitches=False)
    fmdistance.index_library([d / "takes"], d / "lib.fmd", fps=120, progress=False)
    with open(d / "labels.csv", "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(["trial", "label", "actor"])
        for i, (path, kind) in enumerate(takes):
            w.writerow([path.stem, kind if i % 4 != 3 else "", f"s{i % 2}"])
    return d, takes


def test_cli_label(demo_library, capsys):
    d, takes = demo_library
    out = d / "sug.csv"
    rc = main(["label", str(d / "lib.fmd"), "--labels", str(d / "labels.csv"), "-f", "31-LOG-est-qua-norm",
               "-o", str(out), "--reliability", str(d / "rel.png"), "--threshold", "0.6"])  # fmt: skip
    text = capsys.readouterr().out
    assert rc == 0
    assert "expected calibration error" in text and "at confidence >= 0.6" in text and "<- threshold" in text
    rows = list(csv.DictReader(out.open(encoding="utf-8")))
    assert len(rows) == sum(1 for i in range(len(takes)) if i % 4 == 3)
    assert {"suggestion", "confidence", "runner_up", "support"} <= set(rows[0])
    truth = {p.stem: k for p, k in takes}
    right = [r["suggestion"] == truth[r["name"]] for r in rows if r["suggestion"] != UNKNOWN]
    assert right and np.mean(right) >= 0.8
    assert (d / "rel.png").read_bytes()[:4] == b"\x89PNG"
    rc = main(["label", str(d / "lib.fmd"), "--labels", str(d / "labels.csv"), "-f", "31-LOG-est-qua-norm",
               "--group-column", "actor", "--next", "2"])  # fmt: skip
    text = capsys.readouterr().out
    assert rc == 0 and "label these next (2" in text and "keeping actor groups whole" in text


def test_cli_label_errors(demo_library, capsys):
    d, _ = demo_library
    assert main(["label", str(d / "lib.fmd"), "--labels", str(d / "labels.csv"), "--group-column", "nope"]) == 1
    assert "no column 'nope'" in capsys.readouterr().err
    with pytest.raises(SystemExit) as e:
        main(["label", str(d / "lib.fmd"), "--threshold", "1.5"])
    assert e.value.code == 2
    assert main(["label", str(d / "lib.fmd"), "--labels", str(d / "missing.csv")]) == 1
    assert "does not exist" in capsys.readouterr().err


def test_report_part_has_the_reliability_diagram_and_coverage(profiles):
    from fmdistance.analysis._report import label_part

    ps, kinds = profiles
    table = fmdistance.ProfileTable.from_profiles(ps, labels=kinds)
    part = label_part(table, "31-LOG-est-qua-norm")
    assert part.images["reliability.png"][:4] == b"\x89PNG"
    rows = list(csv.DictReader(part.files["label_coverage.csv"].splitlines()))
    assert [float(r["confidence_at_least"]) for r in rows][:2] == [0.5, 0.6]
    assert all(0 <= float(r["coverage"]) <= 1 for r in rows)
    few = fmdistance.ProfileTable.from_profiles(ps[:3], labels=kinds[:3])
    assert "Left out" in label_part(few, "31-LOG-est-qua-norm").sections[0].blocks[0][1]


@pytest.mark.filterwarnings("ignore:Using `httpx` with `starlette.testclient`")
def test_label_api(demo_library):
    pytest.importorskip("fastapi", reason="the web extra is not installed (pip install 'fmdistance[web]')")
    from fastapi.testclient import TestClient
    from fmdistance.web import create_app

    d, takes = demo_library
    local = "http://127.0.0.1"  # the app answers to this machine's own names only
    with TestClient(create_app(d / "lib.fmd", labels=d / "labels.csv"), base_url=local) as client:
        r = client.get("/api/label", params={"feature_set": "31-LOG-est-qua-norm", "threshold": 0.6})
        assert r.status_code == 200, r.text
        body = r.json()
        assert body["labels_file"] and len(body["rows"]) == sum(1 for i in range(len(takes)) if i % 4 == 3)
        assert [x["confidence"] for x in body["rows"]] == sorted((x["confidence"] for x in body["rows"]), reverse=True)
        assert all(s["id"] for x in body["rows"] for s in x["support"])
        png = client.get("/api/label/reliability.png", params={"feature_set": "31-LOG-est-qua-norm"})
        assert png.status_code == 200 and png.content[:4] == b"\x89PNG"
        assert client.post("/api/label/save", json={"labels": {"0" * 12: "walk"}}).status_code == 404
        first = body["rows"][0]
        ok = client.post("/api/label/save", json={"labels": {first["id"]: first["best"]}})
        assert ok.status_code == 200 and ok.json()["updated"] == 1
        saved = {r["trial"]: r["label"] for r in csv.DictReader((d / "labels.csv").open(encoding="utf-8"))}
        assert saved[first["name"]] == first["best"]
        after = client.get("/api/label", params={"feature_set": "31-LOG-est-qua-norm", "threshold": 0.6}).json()
        assert first["name"] not in {x["name"] for x in after["rows"]}  # the saved file is read again
    with TestClient(create_app(d / "lib.fmd"), base_url=local) as client:
        r = client.post("/api/label/save", json={"labels": {first["id"]: "walk"}})
        assert r.status_code == 409 and "--labels" in r.json()["detail"]
        assert client.get("/api/label").status_code == 400  # the library stores no labels


def test_lda_metric_is_refitted_per_fold(profiles):
    ps, kinds = profiles
    table = fmdistance.ProfileTable.from_profiles(ps, labels=kinds)
    clf = LabelClassifier(feature_set="31-LOG-est-qua-norm", metric="lda", cv=2).fit(table)
    assert clf.transformer_.metric_ is not None and clf.predict_proba(table[:3]).shape == (3, 4)
    # each group did one action only: a fold's other folds hold one class, too few for an LDA
    two = [i for i, k in enumerate(kinds) if k in ("walk", "run")]
    sub = table[two]
    groups = [kinds[i] for i in two]
    one = LabelClassifier(feature_set="31-LOG-est-qua-norm", metric="lda", cv=2).fit(sub, groups=groups)
    assert not one.oof_right_.any()  # a new group's action was never seen: every out-of-fold guess is wrong
    assert one.oof_confidence_.max() < 0.2


def _one_action_per_group(rng) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Group 0 did only action a (8 takes), groups 1 and 2 only b (3 each); each group shifts its takes."""
    X, y, g = [], [], []
    for group, (label, n) in enumerate([("a", 8), ("b", 3), ("b", 3)]):
        centre = (0.0 if label == "a" else 10.0, 0.0) + rng.normal(0.0, 1.0, 2)  # the group's own style
        X.append(rng.normal(centre, 0.3, (n, 2)))
        y += [label] * n
        g += [group] * n
    return np.vstack(X), np.array(y), np.array(g)


def test_grouped_calibration_of_a_new_group_when_a_fold_lacks_its_class():
    # grouped folds: group 0's takes are guessed without any take of a (all wrong), groups 1 and 2's
    # from each other (all right). Those wrong guesses say nothing of a take whose class IS labelled:
    # a new group doing a must get a, confidently, not the other class (the old map flipped it to b)
    rng = np.random.default_rng(7)
    X, y, g = _one_action_per_group(rng)
    clf = LabelClassifier(feature_set=None, cv=3).fit(X, y, groups=g)
    assert not clf.oof_right_[g == 0].any() and clf.oof_right_[g > 0].all()
    assert (clf.oof_known_ == (g > 0)).all()
    new = np.r_[rng.normal((0.0, 0.0) + rng.normal(0.0, 1.0, 2), 0.3, (10, 2)),
                rng.normal((10.0, 0.0) + rng.normal(0.0, 1.0, 2), 0.3, (10, 2))]  # fmt: skip
    truth = np.array(["a"] * 10 + ["b"] * 10)
    proba = clf.predict_proba(new)
    pred, conf = clf.classes_[proba.argmax(axis=1)], proba.max(axis=1)
    assert (pred == truth).all() and conf.min() > 0.5
    assert expected_calibration_error(conf, pred == truth) < 0.3  # under-confident: 6 right guesses to learn from
    # a take of an action no group labelled, as far from the rest as group 0 was from b: not confident
    far = clf.predict_proba(rng.normal((5.0, 20.0), 0.3, (5, 2))).max(axis=1)
    assert far.max() < 0.5
    res = LabelResult(suggestions=pd.DataFrame({"suggestion": []}), classifier=clf, threshold=0.9, protocol="grouped")
    assert "8 of 14 labelled takes are of an action no other group did" in res.summary()
