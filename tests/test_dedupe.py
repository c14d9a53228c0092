"""``--dedupe`` on every protocol path (leave-one-out, sweep, PCA curve, DTW baseline, DTW re-rank): a query's
copies are never its neighbours, so each path's accuracy is that of the library with the copies taken out
of the query's candidates (a reference computed here by brute force)."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest
from fmdistance import open_library, read
from fmdistance.analysis import pca_curve, sweep
from fmdistance.cli import main
from fmdistance.datasets.synthetic import make_motion
from fmdistance.evaluation import leave_one_out
from fmdistance.io.writers import write_bvh
from fmdistance.search import MotionSearch

FS = ("61-LOG-cons-nqua-norm", "4-LIN-est-qua-unnorm")
#: planted copies: (original, copy, the copy's label); one copy is mislabelled, so a copy as neighbour
#: changes the error count
COPIES = (("walk_0", "walk_0_copy", "walk"), ("run_1", "run_1_copy", "run"), ("wave_2", "wave_2_copy", "walk"))


@pytest.fixture(scope="module")
def library(tmp_path_factory):
    d = tmp_path_factory.mktemp("dedupe")
    rows = ["trial,label"]
    for s, k in enumerate(("walk", "run", "wave")):
        for r in range(3):
            write_bvh(d / f"{k}_{r}.bvh", make_motion(k, seed=10 * s + r, seconds=2.0, glitches=False))
            rows.append(f"{k}_{r},{k}")
    for orig, copy, label in COPIES:
        shutil.copy(d / f"{orig}.bvh", d / f"{copy}.bvh")
        rows.append(f"{copy},{label}")
    (d / "labels.csv").write_text("\n".join(rows) + "\n")
    lib = d / "lib.fmd"
    assert main(["index", str(d), "-o", str(lib), "--labels", str(d / "labels.csv"), "--no-progress"]) == 0
    t = open_library(lib).table()
    group = {n: o for o, c, _ in COPIES for n in (o, c)}
    t.meta = t.meta.assign(copy_group=[group.get(n) for n in t.meta["name"]])
    return lib, t


def _reference(D: np.ndarray, t) -> tuple[np.ndarray, int]:
    """Each entry's nearest neighbour among the others that are not its copies, and the errors."""
    g = t.meta["copy_group"].to_numpy()
    D = np.array(D, dtype=float)
    same = np.array([[a is not None and a == b for b in g] for a in g])
    D[same] = np.inf
    np.fill_diagonal(D, np.inf)
    nb = np.argmin(D, axis=1)
    y = t.meta["label"].astype(str).to_numpy()
    return nb, int((y[nb] != y).sum())


def _copy_of(t) -> dict[int, int]:
    names = list(t.meta["name"])
    pairs = [(names.index(o), names.index(c)) for o, c, _ in COPIES]
    return {**dict(pairs), **{c: o for o, c in pairs}}


def _euclid(t, fs: str) -> np.ndarray:
    X = MotionSearch(feature_set=fs).fit(t).features_
    return np.sqrt(((X[:, None, :] - X[None, :, :]) ** 2).sum(-1))


def _series(t):
    from fmdistance.evaluation._dtw import dtw_series

    return [dtw_series(m, m.up_axis or "y") for m in (read(p) for p in t.meta["path"])]


@pytest.mark.parametrize("fs", FS)
def test_loo_sweep_and_pca_curve(library, fs):
    _, t = library
    ref_nb, ref_err = _reference(_euclid(t, fs), t)
    copy_of = _copy_of(t)
    loo = leave_one_out(t, fs, copies="copy_group")
    s = sweep(t, [fs], copies="copy_group")
    assert s.result(fs).errors == loo.errors == ref_err
    assert s.neighbours[fs].tolist() == ref_nb.tolist()
    assert "copies of the query left out" in s.protocol
    curve = pca_curve(t, fs, copies="copy_group")
    assert int(curve["errors"].iloc[-1]) == ref_err  # all components: the distances without PCA
    assert "copies of the query left out" in curve.attrs["protocol"]
    # without dedupe, each copy is its original's neighbour (and the mislabelled one costs two errors)
    plain = sweep(t, [fs])
    assert all(plain.neighbours[fs][i] == j for i, j in copy_of.items())
    assert plain.result(fs).errors != ref_err
    assert int(pca_curve(t, fs)["errors"].iloc[-1]) == plain.result(fs).errors


def test_dtw_baseline_and_rerank(library):
    pytest.importorskip("dtaidistance", reason="the DTW baseline needs dtaidistance (pip install 'fmdistance[dtw]')")
    from dtaidistance import dtw_ndim
    from fmdistance.evaluation._dtw import dtw_leave_one_out, dtw_to, rerank_leave_one_out

    _, t = library
    raw = _series(t)
    allx = np.vstack(raw)
    normed = [np.ascontiguousarray((x - allx.mean(0)) / allx.std(0)) for x in raw]
    D = np.asarray(dtw_ndim.distance_matrix_fast(normed), dtype=float)
    D = np.where(np.isfinite(D), D, 0.0)
    ref_nb, ref_err = _reference(np.maximum(D, D.T), t)
    r = dtw_leave_one_out(t, series=raw, copies="copy_group")
    assert r.neighbour.tolist() == ref_nb.tolist() and r.errors == ref_err
    assert "copies of the query left out" in r.protocol
    copy_of = _copy_of(t)
    plain = dtw_leave_one_out(t, series=raw)
    assert all(plain.neighbour[i] == j for i, j in copy_of.items()) and plain.errors != ref_err

    # the re-rank with a shortlist of everything: DTW (normalised on query + candidates) over the non-copies
    n, g = len(t), t.meta["copy_group"].to_numpy()
    nb = []
    for i in range(n):
        cand = [j for j in range(n) if j != i and (g[i] is None or g[j] != g[i])]
        nb.append(cand[int(np.argmin(dtw_to(raw[i], [raw[j] for j in cand])))])
    y = t.meta["label"].astype(str).to_numpy()
    rr = rerank_leave_one_out(t, FS[0], shortlist=n, series=raw, copies="copy_group")
    assert rr.neighbour.tolist() == nb and rr.errors == int((y[nb] != y).sum())
    plain_rr = rerank_leave_one_out(t, FS[0], shortlist=n, series=raw)
    assert all(plain_rr.neighbour[i] == j for i, j in copy_of.items())


def test_cli_dedupe_on_sweep(library, capsys):
    lib, t = library
    _, ref_err = _reference(_euclid(t, FS[0]), t)
    assert main(["sweep", "-l", str(lib), "--dedupe", "-O", "json", "--feature-sets", FS[0], "--no-progress"]) == 0
    cap = capsys.readouterr()
    data = json.loads(cap.out)
    assert "copies of the query left out" in data["protocol"] and "--dedupe: 3 copies" in cap.err
    assert data["results"][0]["errors"] == ref_err
    assert main(["sweep", "-l", str(lib), "-O", "json", "--feature-sets", FS[0], "--no-progress"]) == 0
    assert json.loads(capsys.readouterr().out)["results"][0]["errors"] != ref_err


def test_cli_dedupe_on_evaluate_baseline_and_rerank(library, capsys):
    pytest.importorskip("dtaidistance", reason="the DTW baseline needs dtaidistance (pip install 'fmdistance[dtw]')")
    lib, t = library
    _, ref_err = _reference(_euclid(t, FS[0]), t)
    assert main(["evaluate", "-l", str(lib), "-f", FS[0], "--dedupe", "--baseline", "dtw", "--rerank", "dtw:20",
                 "--json"]) == 0  # fmt: skip
    data = json.loads(capsys.readouterr().out)
    assert data["errors"] == ref_err
    assert main(["evaluate", "-l", str(lib), "-f", FS[0], "--dedupe"]) == 0
    assert "copies of the query left out" in capsys.readouterr().out.splitlines()[1]  # the accuracy's line
    for what in (data["protocol"], data["baseline"]["protocol"], data["rerank"]["protocol"]):
        assert "copies of the query left out" in what


def test_report_says_the_protocol_of_each_number(library, tmp_path):
    import pandas as pd
    from fmdistance.analysis import build_report

    _, t = library
    _, ref_err = _reference(_euclid(t, FS[0]), t)
    page = build_report(t, tmp_path / "r", feature_set=FS[0], feature_sets=[FS[0]], copies="copy_group")
    md = (page.parent / "report.md").read_text()
    sweep_text, pca_text = md.split("paper Figure 7")[:2]
    assert "copies of the query left out" in sweep_text and "copies of the query left out" in pca_text
    assert "keeping copies whole" in md
    assert int(pd.read_csv(page.parent / "sweep.csv")["errors"].iloc[0]) == ref_err
    assert int(pd.read_csv(page.parent / "pca.csv")["errors"].iloc[-1]) == ref_err
