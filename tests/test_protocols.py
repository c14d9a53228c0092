"""Honest evaluation protocols (issue 10 part 1): label-CSV metadata, exclude-same, group-by, nearest(groups=)."""

from __future__ import annotations

import json

import fmdistance
import numpy as np
import pytest
from fmdistance.cli import main
from fmdistance.datasets.synthetic import make_motion
from fmdistance.errors import FMDistanceError
from fmdistance.evaluation import group_codes, leave_one_out, resolve_protocol
from fmdistance.io.writers import write_bvh
from fmdistance.search import nearest
from fmdistance.table import ProfileTable

KINDS = ("walk", "run", "wave")


def brute_nearest(X, groups):
    d = ((X[:, None, :] - X[None, :, :]) ** 2).sum(-1)
    d[groups[:, None] == groups[None, :]] = np.inf
    j = np.argmin(d, axis=1)
    best = d[np.arange(len(X)), j]
    return np.where(np.isfinite(best), j, -1), np.sqrt(best)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_nearest_with_groups_matches_brute_force(seed):
    rng = np.random.default_rng(seed)
    X = rng.normal(size=(120, 7))
    X[5] = X[9]  # a tie
    g = rng.integers(0, 6, 120)
    idx, dist = nearest(X, X, 1, groups=g)
    ref_i, ref_d = brute_nearest(X, g)
    np.testing.assert_array_equal(idx[:, 0], ref_i)
    np.testing.assert_allclose(dist[:, 0], ref_d)
    assert np.all(g[idx[:, 0]] != g)


def test_nearest_groups_fills_minus_one_when_no_candidate():
    X = np.arange(4.0)[:, None]
    idx, dist = nearest(X, X, 2, groups=np.array([0, 0, 0, 1]))
    assert idx[3].tolist() == [2, 1] and idx[0].tolist() == [3, -1]
    assert np.isinf(dist[0, 1])
    with pytest.raises(FMDistanceError, match="one value per (row|query)"):
        nearest(X, X[:2], 1, groups=np.array([0, 0, 0, 1]))


def test_group_codes_missing_values_are_their_own_group():
    codes = group_codes(["a", None, "a", float("nan"), "", "b"])
    assert codes[0] == codes[2] and len({codes[1], codes[3], codes[4]}) == 3 and codes[5] not in codes[:5]


def sibling_table(n_styles=3, per=2):
    """Three kinds in several styles; sibling takes of one style share a seed-derived quirk."""
    ps, labels, styles = [], [], []
    for s in range(n_styles):
        for k in KINDS:
            for r in range(per):
                ps.append(fmdistance.profile(make_motion(k, seed=100 * s + r, seconds=3.0)))
                labels.append(k)
                styles.append(f"style{s}")
    return ProfileTable.from_profiles(ps, labels=labels, columns={"style": styles})


@pytest.fixture(scope="module")
def table():
    return sibling_table()


def test_exclude_same_never_picks_a_neighbour_of_the_same_style(table):
    r = leave_one_out(table, "61-LOG-cons-nqua-norm", exclude_same="style")
    style = dict(zip(table.meta["name"], table.meta["style"], strict=True))
    assert r.n == len(table)
    for q, nb in zip(r.predictions["name"], r.predictions["neighbour"], strict=True):
        assert style[q] != style[nb]
    assert "exclude same style" in r.protocol and "exclude same style" in r.summary()
    plain = leave_one_out(table, "61-LOG-cons-nqua-norm")
    assert plain.protocol.startswith("leave-one-out")
    # the protocol uses the same features: a query whose plain neighbour had another style keeps it
    other = [
        i for i, (q, nb) in enumerate(zip(plain.predictions["name"], plain.predictions["neighbour"], strict=True))
        if style[q] != style[nb]
    ]
    assert other, "the generated takes should have some cross-style nearest neighbours"
    for i in other:
        assert r.predictions["neighbour"].iloc[i] == plain.predictions["neighbour"].iloc[i]


def test_exclude_same_accepts_values_and_rejects_an_unknown_column(table):
    a = leave_one_out(table, "31-LOG-cons-nqua-norm", exclude_same="style")
    b = leave_one_out(table, "31-LOG-cons-nqua-norm", exclude_same=list(table.meta["style"]))
    assert a.predictions.equals(b.predictions)
    with pytest.raises(FMDistanceError, match="no column 'subject'.*style"):
        leave_one_out(table, exclude_same="subject")


def test_one_group_leaves_every_query_without_candidates(table):
    r = leave_one_out(table, exclude_same=["same"] * len(table))
    assert r.n == 0 and r.no_candidates == len(table) and "no candidate" in " ".join(r.notes)


def test_protocol_fit_folds():
    t = sibling_table(2, 1)
    p = resolve_protocol(t, groups="style", exclude_same=None)
    assert p.exclude.tolist() == list(range(len(t)))  # neighbours: every other entry
    folds = p.fit_folds(len(t))
    assert len(folds) == 2 and all(len(set(t.meta["style"].iloc[f])) == 1 for f in folds)
    k = resolve_protocol(t, folds=3).fit_folds(len(t))
    assert sorted(np.concatenate(k).tolist()) == list(range(len(t))) and len(k) == 3


def test_sweep_under_exclude_same_equals_leave_one_out(table):
    from fmdistance.analysis import sweep

    sets = ["61-LOG-cons-nqua-norm", "4-LOG-est-qua-unnorm"]
    r = sweep(table, sets, exclude_same="style")
    assert "exclude same style" in r.protocol and "exclude same style" in r.summary()
    for fs in sets:
        lo = leave_one_out(table, fs, exclude_same="style")
        assert r.result(fs).errors == lo.errors
        assert r.result(fs).predictions["neighbour"].tolist() == lo.predictions["neighbour"].tolist()


# ------------------------------------------------------------------ the label CSV's other columns


@pytest.fixture(scope="module")
def labelled_library(tmp_path_factory):
    d = tmp_path_factory.mktemp("proto")
    rows = ["trial,label,style,subject"]
    i = 0
    for s in range(3):
        for k in KINDS:
            for r in range(2):
                name = f"t{i:02d}"
                write_bvh(d / f"{name}.bvh", make_motion(k, seed=100 * s + r, seconds=3.0))
                subject = "" if i == 0 else f"p{r}"
                rows.append(f"{name},{k},style{s},{subject}")
                i += 1
    (d / "labels.csv").write_text("\n".join(rows) + "\n")
    lib = d / "lib.fmd"
    assert main(["index", str(d), "-o", str(lib), "--labels", str(d / "labels.csv"), "--no-progress"]) == 0
    return d, lib


def test_index_keeps_the_other_columns_as_metadata(labelled_library):
    d, lib = labelled_library
    library = fmdistance.open_library(lib)
    t = library.table()
    assert {"style", "subject"} <= set(t.meta.columns)
    row = t.meta.set_index("name").loc["t07"]
    assert (row["label"], row["style"], row["subject"]) == ("walk", "style1", "p1")
    assert t.meta.set_index("name")["subject"].isna()["t00"]  # an empty cell is no value
    stored = json.loads(library.entries.set_index("name").loc["t07"]["metadata"])
    assert stored == {"style": "style1", "subject": "p1"}
    # reopened from disk: the same
    again = fmdistance.open_library(lib).table()
    assert again.meta["style"].tolist() == t.meta["style"].tolist()


def test_label_column_names_the_label_and_the_rest_is_metadata(labelled_library, tmp_path):
    d, _ = labelled_library
    lib = tmp_path / "by_style.fmd"
    args = ["index", str(d), "-o", str(lib), "--labels", str(d / "labels.csv"), "--label-column", "style"]
    assert main([*args, "--no-progress"]) == 0
    t = fmdistance.open_library(lib).table()
    assert set(t.meta["label"]) == {"style0", "style1", "style2"}
    assert json.loads(fmdistance.open_library(lib).entries["metadata"].iloc[1]) == {"label": "walk", "subject": "p1"}
    assert t.meta.set_index("name").loc["t07"]["meta_label"] == "walk"  # a built-in name is kept as meta_<name>


def test_cli_evaluate_exclude_same_and_group_by(labelled_library, capsys):
    _, lib = labelled_library
    assert main(["evaluate", "-l", str(lib), "--exclude-same", "style"]) == 0
    text = capsys.readouterr().out
    assert "protocol: neighbours only from entries of another style" in text
    assert main(["evaluate", "-l", str(lib), "--group-by", "style", "--metric", "lda", "-O", "json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["metric"] == "lda" and "leave-one-style-out" in data["protocol"]
    assert main(["evaluate", "-l", str(lib), "--exclude-same", "colour"]) == 1
    err = capsys.readouterr().err
    assert "no column 'colour'" in err and "style, subject" in err and "Traceback" not in err


def test_cli_sweep_and_report_state_the_protocol(labelled_library, tmp_path, capsys):
    _, lib = labelled_library
    sets = ["61-LOG-cons-nqua-norm", "plus-LOG-cons-nqua-norm"]
    assert main(["sweep", "-l", str(lib), "--exclude-same", "style", "--feature-sets", *sets, "-O", "json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert "exclude same style" in data["protocol"]
    rows = {r["features"]: r for r in data["results"]}
    assert rows["61-LOG-cons-nqua-norm"]["in_paper"] and not rows["plus-LOG-cons-nqua-norm"]["in_paper"]
    out = tmp_path / "rep"
    args = ["report", "-l", str(lib), "-o", str(out), "--exclude-same", "style", "--no-progress"]
    assert main(args) == 0
    md = (out / "report.md").read_text()
    assert "protocol: neighbours only from entries of another style" in md
    assert "Beyond the paper: the plus feature sets (not in the paper)" in md
