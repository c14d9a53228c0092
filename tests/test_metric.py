"""The learned metric (issue 10 part 3): lda in FMDistance / MotionSearch / evaluate, fitted honestly, saved."""

from __future__ import annotations

import json

import fmdistance
import numpy as np
import pytest
from fmdistance.cli import main
from fmdistance.datasets.synthetic import make_motion
from fmdistance.evaluation import leave_one_out
from fmdistance.features import FMDistance, SavedMetric, fit_lda, fit_metric
from fmdistance.features import _metric as metric_module
from fmdistance.io.writers import write_bvh
from fmdistance.search import MotionSearch
from fmdistance.table import ProfileTable
from sklearn.neighbors import KNeighborsClassifier
from sklearn.pipeline import make_pipeline

KINDS = ("walk", "run", "wave", "kick")


@pytest.fixture(scope="module")
def table():
    ps, labels, styles = [], [], []
    for s in range(3):
        for k in KINDS:
            for r in range(2):
                ps.append(fmdistance.profile(make_motion(k, seed=50 * s + r + 7, seconds=3.0)))
                labels.append(k)
                styles.append(f"s{s}")
    return ProfileTable.from_profiles(ps, labels=labels, columns={"style": styles})


def test_fit_lda_projects_onto_c_minus_1_unit_within_class_directions():
    rng = np.random.default_rng(1)
    y = np.repeat(["a", "b", "c"], 30)
    z = rng.normal(size=(90, 6)) + np.repeat([[0, 0, 0, 0, 0, 0], [4, 0, 0, 0, 0, 0], [0, 4, 0, 0, 0, 0]], 30, axis=0)
    z[:, 5] = 2.0  # a constant column is no trouble
    m = fit_lda(z, y)
    p = m.transform(z)
    assert p.shape == (90, 2) and np.all(m.components[5] == 0)
    within = np.mean([p[y == c].var(axis=0) for c in "abc"], axis=0)
    np.testing.assert_allclose(within, 1.0, rtol=0.15)  # unit within-class spread (shrinkage aside)
    assert np.all(np.array([p[y == c].mean(axis=0) for c in "abc"]).std(axis=0) > 1.0)


def test_fmdistance_lda_in_a_pipeline_and_on_a_table(table):
    labels = table.labels
    fm = FMDistance(feature_set="61-LOG-cons-nqua-norm", metric="lda").fit(table)
    assert fm.transform(table).shape == (len(table), len(KINDS) - 1)
    assert list(fm.get_feature_names_out()) == ["lda0", "lda1", "lda2"] and len(fm.columns_) == 61
    clf = make_pipeline(FMDistance(feature_set="plus-LOG-cons-nqua-norm", metric="lda"), KNeighborsClassifier(1))
    train = np.arange(len(table)) % 3 != 0
    clf.fit(table.subset(np.flatnonzero(train)), labels[train])
    pred = clf.predict(table.subset(np.flatnonzero(~train)))
    assert (pred == labels[~train]).mean() >= 0.75
    with pytest.raises(fmdistance.FMDistanceError, match="unknown metric"):
        FMDistance(metric="cosine").fit(table)


def test_motion_search_lda(table):
    s = MotionSearch(feature_set="plus-LOG-cons-nqua-norm", metric="lda").fit(table)
    assert s.features_.shape == (len(table), 3)
    assert s.query(0, k=1)["label"].iloc[0] == table.labels[0]


class Recorder:
    """Wraps fit_lda: records the rows and labels of every fit."""

    def __init__(self):
        self.fits = []
        self.groups = []
        self.real = metric_module.fit_lda

    def __call__(self, z, y, **kw):
        self.fits.append((np.array(z, copy=True), np.asarray(y)))
        self.groups.append(kw.get("groups"))
        return self.real(z, y, **kw)


def rows_in(fit_rows: np.ndarray, row: np.ndarray) -> bool:
    return bool(np.any(np.all(np.isclose(fit_rows, row[None, :], rtol=0, atol=1e-12), axis=1)))


@pytest.mark.parametrize("protocol", [{"exclude_same": "style"}, {"groups": "style"}])
def test_a_query_and_its_group_never_enter_the_fit(table, monkeypatch, protocol):
    rec = Recorder()
    monkeypatch.setattr(metric_module, "fit_lda", rec)
    r = leave_one_out(table, "61-LOG-cons-nqua-norm", metric="lda", **protocol)
    assert r.n == len(table) and len(rec.fits) == 3  # one fit per style
    X = MotionSearch(feature_set="61-LOG-cons-nqua-norm").fit(table).features_
    style = table.meta["style"].to_numpy()
    for rows, _y in rec.fits:
        inside = np.array([rows_in(rows, X[i]) for i in range(len(table))])
        held = set(style[~inside])
        assert len(held) == 1, "each fit leaves out exactly one style, whole"
        assert set(style[inside]).isdisjoint(held)
    for (rows, _y), groups in zip(rec.fits, rec.groups, strict=True):  # the shrinkage's CV folds: the fit's groups
        assert groups is not None and len(groups) == len(rows) and len(set(groups)) == 2
    # and each query was classified in the fit that left its style out
    assert "leave-one-style-out" in r.protocol


def test_k_fold_never_fits_on_the_query(table, monkeypatch):
    rec = Recorder()
    monkeypatch.setattr(metric_module, "fit_lda", rec)
    r = leave_one_out(table, "61-LOG-cons-nqua-norm", metric="lda", folds=4)
    assert len(rec.fits) == 4 and "4-fold" in r.protocol
    X = MotionSearch(feature_set="61-LOG-cons-nqua-norm").fit(table).features_
    seen_out = np.zeros(len(table), dtype=int)
    for rows, _y in rec.fits:
        inside = np.array([rows_in(rows, X[i]) for i in range(len(table))])
        seen_out += ~inside
    assert np.all(seen_out == 1), "every entry is held out of exactly one fit: the one that classifies it"
    assert r.n == len(table)


def test_learned_metric_beats_plain_where_it_must():
    """Profiles built so that only LDA can tell the classes: every channel's log energy varies a lot from
    take to take whatever the class, and the classes differ in two channels only, by less than that
    spread. The plain z-scored metric is near chance; LDA, which weighs directions by their within-class
    spread, is near perfect (and a broken metric would be neither)."""
    import dataclasses

    rng = np.random.default_rng(4)
    base = fmdistance.profile(make_motion("walk", seed=1, seconds=2.0))
    rot = np.flatnonzero([c.kind == "rotation" for c in base.skeleton.channels])
    signal = rot[[3, 17]]
    ps, labels = [], []
    for c in range(4):
        for _ in range(16):
            u = np.abs(5.0 + 1.5 * rng.normal(size=len(base.euler)))  # log(1 + E): a wide nuisance spread
            u[signal] = 3.0 + 0.6 * c + 0.05 * rng.normal(size=2)  # the class, in two channels
            e = np.expm1(u)
            ps.append(dataclasses.replace(base, euler=e, quaternion=e, root_energy=np.expm1(2 + rng.normal(size=3))))
            labels.append(f"c{c}")
    sessions = [f"s{i % 4}" for i in range(len(ps))]
    built = ProfileTable.from_profiles(ps, labels=labels, names=[f"e{i}" for i in range(len(ps))],
                                       columns={"session": sessions})  # fmt: skip
    plain = leave_one_out(built, "61-LOG-cons-nqua-norm")
    lda = leave_one_out(built, "61-LOG-cons-nqua-norm", metric="lda")
    assert lda.n == plain.n == 64 and lda.metric == "lda" and "lda metric" in lda.summary()
    assert plain.accuracy < 0.55 and lda.accuracy > 0.9, (plain.accuracy, lda.accuracy)  # chance: 0.25
    # leave one session out: LDA fitted without the query's session, and no neighbour from it
    by_session = leave_one_out(built, "61-LOG-cons-nqua-norm", metric="lda", exclude_same="session")
    session_of = dict(zip(built.meta["name"], sessions, strict=True))
    pred = by_session.predictions
    assert len(pred) == 64 and all(session_of[a] != session_of[b] for a, b in zip(pred["name"], pred["neighbour"],
                                                                                  strict=True))  # fmt: skip
    assert by_session.accuracy > 0.9


# ------------------------------------------------------------------ fit-metric and search --metric FILE


def test_saved_metric_round_trip(table, tmp_path):
    m = fit_metric(table, "plus-LOG-cons-nqua-norm", library="lib.fmd")
    path = m.save(tmp_path / "m.fmm")
    back = SavedMetric.load(path)
    np.testing.assert_allclose(back.transformer.transform(table), m.transformer.transform(table), atol=1e-12)
    assert back.fingerprint == m.fingerprint and back.feature_set == "plus-LOG-cons-nqua-norm"
    s = MotionSearch(metric=back).fit(table)
    assert s.feature_set_ == "plus-LOG-cons-nqua-norm" and not any("another library" in n for n in s.notes_)
    other = MotionSearch(metric=back).fit(table.subset(np.arange(12)))
    assert any("another library" in n for n in other.notes_)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.fmm"]  # no temporary left


@pytest.fixture(scope="module")
def libraries(tmp_path_factory):
    d = tmp_path_factory.mktemp("metric")
    (d / "a").mkdir()
    rows = ["trial,label,style"]
    for s in range(2):
        for k in KINDS:
            for r in range(3):
                name = f"{k}_{s}{r}"
                write_bvh(d / "a" / f"{name}.bvh", make_motion(k, seed=10 * s + r, seconds=3.0))
                rows.append(f"{name},{k},s{s}")
    (d / "labels.csv").write_text("\n".join(rows) + "\n")
    lib = d / "a.fmd"
    assert main(["index", str(d / "a"), "-o", str(lib), "--labels", str(d / "labels.csv"), "--no-progress"]) == 0
    # another rig: a generated rig of another convention
    import rigs

    (d / "b").mkdir()
    for s in range(3):
        rigs.write_rig(d / "b" / f"m{s}.bvh", rigs.CONVENTIONS["mixamo"], seed=s)
    other = d / "b.fmd"
    assert main(["index", str(d / "b"), "-o", str(other), "--no-progress"]) == 0
    return d, lib, other


def test_cli_fit_metric_and_search_with_it(libraries, capsys):
    d, lib, other = libraries
    out = d / "m.fmm"
    assert main(["fit-metric", "-l", str(lib), "-o", str(out)]) == 0
    text = capsys.readouterr().out
    assert "lda on plus-LOG-cons-nqua-norm" in text and "3 components" in text
    data = json.loads(out.read_text())
    assert data["format"] == "fmdistance-metric" and data["feature_set"] == "plus-LOG-cons-nqua-norm"
    assert len(data["columns"]) == len(data["mean"]) and data["library_fingerprint"]
    assert main(["search", "walk_00", "-l", str(lib), "--metric", str(out), "-k", "2", "-O", "json"]) == 0
    res = json.loads(capsys.readouterr().out)
    assert len(res) == 2 and all(r["name"] != "walk_00" for r in res)
    # another rig's library: refused, clearly
    assert main(["search", "m0", "-l", str(other), "--metric", str(out)]) == 1
    err = capsys.readouterr().err
    assert "another feature layout" in err and "fit-metric" in err and "Traceback" not in err
    # not a metric file
    (d / "bad.fmm").write_text("{}")
    assert main(["search", "walk_00", "-l", str(lib), "--metric", str(d / "bad.fmm")]) == 1
    assert "not a metric file" in capsys.readouterr().err


def test_cli_evaluate_lda_k_fold(libraries, capsys):
    _, lib, _ = libraries
    assert main(["evaluate", "-l", str(lib), "-f", "plus-LOG-cons-nqua-norm", "--metric", "lda", "--folds", "4"]) == 0
    text = capsys.readouterr().out
    assert "lda metric" in text and "metric fitted 4-fold" in text
