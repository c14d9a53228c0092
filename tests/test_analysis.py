"""fmdistance.analysis: the sweep equals leave_one_out, the data behind every figure, outliers, the report, the CLI."""

from __future__ import annotations

import argparse
import io
import json
import re
import warnings

import fmdistance
import numpy as np
import pandas as pd
import pytest
from conftest import DATA, needs_cmu
from fmdistance import analysis
from fmdistance.analysis import _cli
from fmdistance.analysis import _sweep as sweep_module
from fmdistance.datasets import synthetic
from fmdistance.errors import FMDistanceError
from fmdistance.evaluation import leave_one_out
from fmdistance.features import FEATURE_SETS, FMDistance
from fmdistance.library import Library, index_library
from fmdistance.motion import Motion
from fmdistance.search import MotionSearch
from fmdistance.table import ProfileTable
from sklearn.decomposition import PCA

PAPER = DATA.parents[1] / "paper" / "fmdistance-paper.txt"

SEVERAL = [
    "61-LOG-cons-nqua-norm",
    "61-LOG-cons-nqua-unnorm",
    "3-LOG-est-nqua-norm",
    "4-LIN-est-qua-unnorm",
    "29-LIN-cons-qua-norm",
    "31-LOG-est-qua-unnorm",
    "59-LOG-est-qua-norm",
    "62-LIN-cons-nqua-norm",
    "62-POS-norm",
    "62-POS-unnorm",
]


# ------------------------------------------------------------------------------------------------ fixtures
@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    """A demo library written as AMC files and indexed: 5 takes of each of the 6 classes."""
    d = tmp_path_factory.mktemp("demo")
    takes = synthetic.write_demo_library(d / "takes", per_class=5, formats=("amc",))
    index_library([d / "takes"], d / "lib.fmd", labels={p.stem: label for p, label in takes}, fps=120)
    return d / "lib.fmd"


@pytest.fixture(scope="module")
def table(demo):
    return Library.open(demo).table()


@pytest.fixture(scope="module")
def result(table):
    return analysis.sweep(table)


def _motion(kind: str, seed: int, *, glitches: bool = True) -> Motion:
    return synthetic.make_motion(kind, seed=seed, glitches=glitches)


def _with_channels(m: Motion, channels: np.ndarray) -> Motion:
    return Motion(channels=channels, skeleton=m.skeleton, fps=m.fps, fps_source=m.fps_source, format=m.format)


#: 1-based frames of the injected one-frame glitches and of the start of a jump that lasts 40 frames.
GLITCHES = (150, 300)
STEP = 420


def _spiky(seed: int = 4) -> Motion:
    m = _motion("walk", seed, glitches=False)
    assert m.n_frames > STEP + 60
    x = m.channels.copy()
    names = m.skeleton.channel_names
    for f in GLITCHES:
        x[f - 1, names.index("lhumerus.rz")] += 150.0
        x[f - 1, names.index("rfemur.rx")] -= 120.0
    x[STEP - 1 : STEP - 1 + 40, names.index("head.ry")] += 170.0  # a marker swap: jumps, stays, jumps back
    return _with_channels(m, x)


@pytest.fixture(scope="module")
def spiky_table():
    kinds = [k for k in synthetic.CLASSES for _ in range(4)]
    # the paper's filter: its per-frame energies keep a glitch frame's spike (the seconds filter smooths it
    # away, leaving glitches to the glitch detector)
    profiles = [fmdistance.profile(_motion(k, seed=10 + i), time_base="paper") for i, k in enumerate(kinds)]
    names = [f"{k}_{i:02d}" for i, k in enumerate(kinds)]
    profiles.append(fmdistance.profile(_spiky(), time_base="paper"))
    return ProfileTable.from_profiles(profiles, labels=[*kinds, "walk"], names=[*names, "spiky_walk"])


# ------------------------------------------------------------------------------------------------ the paper's numbers
def test_paper_errors_are_the_114_tables_entries():
    assert list(analysis.PAPER_ERRORS) == list(FEATURE_SETS)
    for name, v in analysis.PAPER_ERRORS.items():  # every % is a count out of 226
        assert abs(round(v * 2.26) / 2.26 - v) < 0.006, name
    assert min(analysis.PAPER_ERRORS.values()) == analysis.PAPER_ERRORS[analysis.PAPER_BEST]
    conf = analysis.PAPER_CONFUSION
    assert sum(sum(r.values()) for r in conf.values()) == analysis.PAPER_N
    wrong = sum(v for t, r in conf.items() for p, v in r.items() if p != t)
    assert round(100 * wrong / analysis.PAPER_N, 2) == analysis.PAPER_ERRORS[analysis.PAPER_BEST]
    if not PAPER.is_file():
        pytest.skip(f"paper text not found at {PAPER}: checked against itself only")
    # every entry as the paper's Tables 1-4 print it
    rows = re.findall(r"^(\d+-(?:LOG|LIN|POS)[\w-]*)\t.*\t([\d.]+)%$", PAPER.read_text(), flags=re.M)
    assert {name: float(v) for name, v in rows} == analysis.PAPER_ERRORS


# ------------------------------------------------------------------------------------------------ sweep
@pytest.mark.parametrize("feature_set", SEVERAL)
def test_sweep_equals_leave_one_out(table, result, feature_set):
    loo = leave_one_out(table, feature_set)
    assert result.error(feature_set) == round(100 * loo.error_rate, 2)
    mine = result.result(feature_set)
    assert mine.errors == loo.errors and mine.n == loo.n
    pd.testing.assert_frame_equal(mine.predictions, loo.predictions)
    pd.testing.assert_frame_equal(mine.confusion, loo.confusion)
    pd.testing.assert_series_equal(mine.recall, loo.recall)


def test_sweep_covers_all_114_and_computes_each_base_once(table, monkeypatch):
    calls = []
    real = sweep_module.compute_features

    def counting(t, fs, **kw):
        calls.append(str(getattr(fs, "name", fs)))
        return real(t, fs, **kw)

    monkeypatch.setattr(sweep_module, "compute_features", counting)
    r = analysis.sweep(table)
    assert r.feature_sets == list(FEATURE_SETS)
    assert len(calls) == 57 == len({c.rsplit("-", 1)[0] for c in calls})  # 56 energy sets + 62-POS, norm/unnorm shared
    assert r.results["% error"].notna().all() and not r.skipped
    assert r.n == len(table) == 30 and r.classes == sorted(synthetic.CLASSES)


def test_sweep_tables_have_the_papers_layout(result):
    tables = result.tables()
    assert list(tables) == ["Table 1", "Table 2", "Table 3", "Table 4"]
    assert [len(t) for t in tables.values()] == [32, 32, 32, 18]
    t1 = tables["Table 1"]
    assert t1.columns.tolist() == ["features", "m_j", "quaternion", "normalized", "% error", "paper %", "diff"]
    assert t1.iloc[0].tolist()[:4] == ["3-LOG-cons-nqua-norm", "constant", "N", "Y"]
    assert tables["Table 4"].iloc[-1].tolist()[:4] == ["62-POS-unnorm", "N/A", "N/A", "N"]
    for df in tables.values():
        np.testing.assert_allclose(df["paper %"], df["features"].map(analysis.PAPER_ERRORS))
        np.testing.assert_allclose(df["diff"], (df["% error"] - df["paper %"]).round(2))
    assert result.tables(paper=False)["Table 2"].columns.tolist()[-1] == "% error"


def test_ranking_sorted_and_ranked(result):
    rk = result.ranking()
    assert rk["rank"].tolist() == list(range(1, 115))
    assert rk["% error"].is_monotonic_increasing
    assert rk["features"].iloc[0] == result.best()
    assert set(rk["features"]) == set(FEATURE_SETS)
    assert rk.loc[rk["features"] == "61-LOG-cons-nqua-norm", "paper rank"].item() == 1  # tied with 62-LOG-cons


def test_sweep_leaves_out_unlabelled_entries(table):
    t = table.subset(range(len(table)))
    t.meta.loc[[0, 7], "label"] = [None, ""]
    r = analysis.sweep(t, ["61-LOG-cons-nqua-norm", "4-LOG-est-qua-norm"])
    assert r.n == len(t) - 2
    for fs in r.feature_sets:
        assert r.result(fs).errors == leave_one_out(t, fs).errors


def test_sweep_skips_per_channel_sets_on_several_skeletons(tmp_path):
    kinds = ["walk", "run", "wave"] * 2
    profiles = [fmdistance.profile(_motion(k, seed=i)) for i, k in enumerate(kinds)]
    bvh = [fmdistance.profile(synthetic.write_demo_take(tmp_path / f"{k}{i}.bvh", k, seed=50 + i))
           for i, k in enumerate(kinds)]  # fmt: skip
    t = ProfileTable.from_profiles(profiles + bvh, labels=kinds * 2)
    assert len(t.groups()) == 2
    r = analysis.sweep(t, ["61-LOG-cons-nqua-norm", "29-LOG-cons-nqua-norm", "62-POS-norm"])
    assert set(r.skipped) == {"61-LOG-cons-nqua-norm", "62-POS-norm"}
    assert "skeleton" in r.skipped["61-LOG-cons-nqua-norm"]
    assert r.ranking()["features"].tolist() == ["29-LOG-cons-nqua-norm"]
    assert r.result("29-LOG-cons-nqua-norm").errors == leave_one_out(t, "29-LOG-cons-nqua-norm").errors
    with pytest.raises(FMDistanceError, match="no result"):
        r.result("61-LOG-cons-nqua-norm")
    with pytest.raises(Exception, match="skeleton"):
        analysis.sweep(t, ["61-LOG-cons-nqua-norm"], on_error="raise")


def test_sweep_of_hundreds_of_entries_does_one_pass_per_set(table, monkeypatch):
    """The work is bounded by counts (bench/bench_robustness.py times it): 57 feature matrices and one
    leave-one-out search of all entries per feature set, whatever the library's size."""
    rng = np.random.default_rng(0)
    reps = 10  # 300 entries: the demo takes with jittered energies
    big = table.subset(np.tile(np.arange(len(table)), reps))
    big.euler = [e * rng.uniform(0.8, 1.25, e.shape) for e in big.euler]
    big.quaternion = [q * rng.uniform(0.8, 1.25, q.shape) for q in big.quaternion]
    searches, features = [], []
    real_nearest, real_features = sweep_module.nearest, sweep_module.compute_features

    def nearest(X, Q, k, **kw):
        searches.append((len(X), len(Q), k))
        return real_nearest(X, Q, k, **kw)

    def compute_features(*args, **kw):
        features.append(args[1])
        return real_features(*args, **kw)

    monkeypatch.setattr(sweep_module, "nearest", nearest)
    monkeypatch.setattr(sweep_module, "compute_features", compute_features)
    r = analysis.sweep(big)
    assert r.n == 300 and r.results["% error"].notna().all()
    assert len(features) == 57 and searches == [(300, 300, 1)] * 114


# ------------------------------------------------------------------------------------------------ PCA curve
def test_pca_curve_all_components_equal_no_pca(table, result):
    curve = analysis.pca_curve(table, "61-LOG-cons-nqua-norm")
    assert curve["n_components"].tolist() == list(range(1, 31))  # 30 takes: at most 30 components
    assert curve["% error"].iloc[-1] == result.error("61-LOG-cons-nqua-norm")
    for k in (1, 2, 3, 10):
        assert curve["errors"].iloc[k - 1] == leave_one_out(table, "61-LOG-cons-nqua-norm", pca=k).errors
    short = analysis.pca_curve(table, "29-LOG-est-qua-unnorm", 5)
    assert short["n_components"].tolist() == [1, 2, 3, 4, 5]
    assert short["errors"].iloc[-1] == leave_one_out(table, "29-LOG-est-qua-unnorm", pca=5).errors
    full = analysis.pca_curve(table, "29-LOG-est-qua-unnorm")
    assert full["% error"].iloc[-1] == result.error("29-LOG-est-qua-unnorm")


# ------------------------------------------------------------------------------------------------ figure data
def test_ranking_data_and_figure(result):
    data = analysis.ranking_data(result)
    assert data["% error"].is_monotonic_increasing and data["paper %"].is_monotonic_increasing
    assert data["rank"].tolist() == list(range(1, 115))
    assert sorted(data["paper features"]) == sorted(data["features"])
    np.testing.assert_allclose(data["paper %"], data["paper features"].map(analysis.PAPER_ERRORS))
    fig = analysis.plot_ranking(data)
    ax = fig.axes[0]
    lines = ax.get_lines()
    np.testing.assert_allclose(lines[0].get_ydata(), data["% error"])
    np.testing.assert_allclose(lines[1].get_ydata(), data["paper %"])
    assert ax.get_xlabel() and ax.get_ylabel() and ax.get_legend() is not None


def test_log_lin_pairs_matched_by_name(result):
    pairs = analysis.log_lin_data(result)
    assert len(pairs) == 56
    for _, p in pairs.iterrows():
        assert p["LOG"].replace("-LOG-", "-LIN-") == p["LIN"]
        assert p["variant"] == p["LOG"].replace("-LOG-", "-***-")
        assert p["LOG %"] == result.error(p["LOG"]) and p["LIN %"] == result.error(p["LIN"])
        assert p["paper LOG %"] == analysis.PAPER_ERRORS[p["LOG"]]
    # the paper's one exception (section 4.1): LOG is worse than LIN only for 29-***-est-qua-norm
    worse = pairs.loc[pairs["paper LOG %"] > pairs["paper LIN %"], "variant"].tolist()
    assert worse == ["29-***-est-qua-norm"]
    fig = analysis.plot_log_lin(pairs)
    assert len(fig.axes) == 2
    xs = np.concatenate([c.get_offsets()[:, 0] for c in fig.axes[0].collections])
    ys = np.concatenate([c.get_offsets()[:, 1] for c in fig.axes[0].collections])
    assert sorted(zip(xs, ys, strict=True)) == sorted(zip(pairs["LOG %"], pairs["LIN %"], strict=True))


def test_confusion_data_and_figure(table, result):
    conf = analysis.confusion_data(result, "61-LOG-cons-nqua-norm")
    loo = leave_one_out(table, "61-LOG-cons-nqua-norm")
    pd.testing.assert_frame_equal(conf, loo.confusion)
    assert int(conf.to_numpy().sum()) == loo.n
    conf = analysis.confusion_data(result, "3-LIN-cons-qua-unnorm")  # one with mistakes
    assert (conf.to_numpy() - np.diag(np.diag(conf.to_numpy()))).sum() == result.result("3-LIN-cons-qua-unnorm").errors
    fig = analysis.plot_confusion(conf)
    ax = fig.axes[0]
    np.testing.assert_array_equal(ax.images[0].get_array(), conf.to_numpy())
    cells = sorted(int(t.get_text()) for t in ax.texts)
    assert cells == sorted(int(v) for v in conf.to_numpy().ravel() if v)
    assert [t.get_text() for t in ax.get_xticklabels()] == [str(c) for c in conf.columns]
    assert [t.get_text() for t in ax.get_yticklabels()] == [str(c) for c in conf.index]


def test_pca_figure_shows_the_curve(table, result):
    curve = analysis.pca_curve(table, "61-LOG-cons-nqua-norm", 12)
    fig = analysis.plot_pca_curve(curve, baseline=result.error("61-LOG-cons-nqua-norm"), paper=True)
    line = fig.axes[0].get_lines()[0]
    np.testing.assert_array_equal(line.get_xdata(), curve["n_components"])
    np.testing.assert_array_equal(line.get_ydata(), curve["% error"])


def test_map_coordinates_equal_the_features(table):
    m = analysis.map_data(table, outliers=["01_02"])
    X = FMDistance(feature_set="3-LOG-est-nqua-norm").fit_transform(table)
    np.testing.assert_array_equal(m[["e_all", "r_u/l", "r_l/t"]].to_numpy(), X)
    assert m["name"].tolist() == table.meta["name"].tolist()
    assert m["label"].tolist() == table.meta["label"].tolist()
    assert m.loc[m["outlier"], "name"].tolist() == ["01_02"]

    p = analysis.map_data(table, "61-LOG-cons-nqua-norm", pca=True)
    assert [c.split(" ")[0] for c in p.columns[2:5]] == ["PC1", "PC2", "PC3"]
    np.testing.assert_allclose(p.iloc[:, 2:5].to_numpy(), MotionSearch(pca=3).fit(table).features_)
    Z = PCA(3).fit_transform(FMDistance().fit_transform(table))  # the same up to the sign of each axis
    np.testing.assert_allclose(np.abs(p.iloc[:, 2:5].to_numpy()), np.abs(Z), atol=1e-9)
    with pytest.raises(ValueError, match="3 coordinates"):
        analysis.map_data(table, "61-LOG-cons-nqua-norm")


def test_map_figures_png_and_html(table, tmp_path):
    marked = ["01_02", "04_05"]
    maps = {
        "3-LOG": analysis.map_data(table, outliers=marked),
        "PCA": analysis.map_data(table, "61-LOG-cons-nqua-norm", pca=True, outliers=marked),
    }
    fig = analysis.plot_map3d(maps)
    assert len([a for a in fig.axes if a.name == "3d"]) == 2
    ax = fig.axes[0]
    pts = np.concatenate([c._offsets3d[0] for c in ax.collections[:-1]])  # the label groups, then the outlier rings
    assert sorted(pts) == sorted(maps["3-LOG"]["e_all"])
    # the ringed points carry their rank, not their names (which pile up); a key names each rank
    texts = [t.get_text().strip() for t in ax.texts]
    assert sorted(t for t in texts if t.isdigit()) == ["1", "2"]
    labels = dict(zip(table.meta["name"], table.meta["label"], strict=True))
    key = [t.get_text() for t in fig.legends[1].get_texts()]
    assert key == [f" {i + 1}  {n} ({labels[n]})" for i, n in enumerate(marked)]
    unlabelled = analysis.map_data(table, outliers=marked).assign(label=analysis.UNLABELLED)
    assert [t.get_text() for t in analysis.plot_map3d(unlabelled).legends[1].get_texts()] == [" 1  01_02", " 2  04_05"]
    # the axes are explained on the figure
    note = next(t for t in texts if not t.isdigit())
    assert "e_all = log(E_total + 1)" in note and "upper against lower body" in note and "limbs against trunk" in note
    assert ax.get_xlabel() == "e_all"
    assert "PC1" in fig.axes[1].get_xlabel() and "1st principal component" in fig.axes[1].texts[-1].get_text()
    png = analysis.save_png(fig, tmp_path / "map.png")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"

    page = analysis.save_map_html(maps, tmp_path / "map3d.html", plotly_js="inline").read_text(encoding="utf-8")
    for name in table.meta["name"]:
        assert f'"{name}"' in page  # in the hover data
    for path in table.meta["path"]:
        assert path.replace("/", "\\u002f") in page  # the file too (plotly writes "/" as \\u002f)
    assert "hovertemplate" in page and "customdata" in page and "file: %{customdata[2]}" in page
    # it fills the window and follows it: no fixed height, a responsive plot of the whole viewport
    assert '"responsive": true' in page and "100vh" in page and '"height"' not in page.split("</script>")[-2][-3000:]
    assert "e_all = log(E_total + 1)" in page
    assert not re.search(r'<script[^>]+src="https?://', page)  # plotly.js embedded: works offline
    from plotly.offline import get_plotlyjs

    assert get_plotlyjs() in page


def test_energy_curves_and_figure():
    m = _spiky()
    p = fmdistance.profile(m, curves=True, time_base="paper")
    curves = analysis.energy_curves(p)
    assert curves.shape == (m.n_frames - 5, m.n_channels)
    assert curves.index[0] == 3 and curves.index[-1] == m.n_frames - 3
    np.testing.assert_array_equal(curves.to_numpy(), p.curves_euler)
    top = analysis.top_channels(curves, 3)
    assert set(top) == {"lhumerus.rz", "rfemur.rx", "head.ry"}
    spikes = analysis.energy_spikes(p)
    fig = analysis.plot_energy_curves(curves, highlight=top, spikes=spikes)
    lines = fig.axes[0].get_lines()
    assert len(lines) == m.n_channels
    np.testing.assert_array_equal(lines[-1].get_xdata(), curves.index)
    np.testing.assert_array_equal(lines[-1].get_ydata(), curves[top[-1]])
    assert len(fig.axes[0].patches) == len(spikes)
    with pytest.raises(FMDistanceError, match="curves=True"):
        analysis.energy_spikes(fmdistance.profile(m))


def test_energy_figure_colours_every_highlight_and_shades_the_tallest_channel_peaks():
    from matplotlib.colors import to_hex

    m = _spiky()
    curves = analysis.energy_curves(fmdistance.profile(m, curves=True, time_base="paper"))
    peaks = analysis.channel_peaks(curves, 3)
    # the injected glitches (frames 150, 300) and the jump of head.ry (frame 420) are the tallest channel peaks
    assert set(peaks["channel"]) <= {"lhumerus.rz", "rfemur.rx", "head.ry"} and len(peaks) == 3
    for f, c in zip(peaks["frame"], peaks["channel"], strict=True):
        assert min(abs(f - g) for g in (*GLITCHES, STEP, STEP + 40)) <= 3, (f, c)
        assert curves.loc[f, c] == curves.loc[f].max()  # the most energetic channel of that frame
    assert peaks["energy"].is_monotonic_decreasing and (np.diff(np.sort(peaks["frame"])) >= 8).all()
    assert peaks["energy"].iloc[-1] > curves.drop(index=[f for g in peaks["frame"] for f in range(g - 7, g + 8)],
                                                  errors="ignore").max().max()  # fmt: skip
    top = analysis.top_channels(curves, 12)
    fig = analysis.plot_energy_curves(curves, highlight=top, peaks=peaks)
    lines = fig.axes[0].get_lines()
    grey = to_hex(lines[0].get_color())
    shown = {ln.get_label(): to_hex(ln.get_color()) for ln in lines[-len(top):]}
    assert list(shown) == top and grey not in shown.values() and len(set(shown.values())) == len(top)
    assert all(len({c[1:3], c[3:5], c[5:7]}) > 1 for c in shown.values())  # no grey of any shade
    assert len(fig.axes[0].patches) == len(peaks)
    assert sorted(t.get_text() for t in fig.axes[0].texts) == sorted(peaks["channel"])
    assert "tallest channel peaks" in [t.get_text() for t in fig.legends[0].get_texts()]


# ------------------------------------------------------------------------------------------------ outliers
def test_spiky_take_ranks_first(spiky_table):
    scores = analysis.outlier_scores(spiky_table)
    assert scores["name"].tolist() == spiky_table.meta["name"].tolist()
    assert sorted(scores["rank"]) == list(range(1, len(spiky_table) + 1))
    top = analysis.outliers(spiky_table, n=3)
    assert top["name"].iloc[0] == "spiky_walk" and top["rank"].tolist() == [1, 2, 3]
    row = scores.set_index("name").loc["spiky_walk"]
    assert row["energy_rank"] == 1 and row["energy_z"] > 2
    rot = [c.kind == "rotation" for c in spiky_table.skeletons[spiky_table.meta.skeleton[0]].channels]
    np.testing.assert_allclose(scores["total_energy"], [e[rot].sum() for e in spiky_table.euler])
    np.testing.assert_allclose(scores["log_energy"], np.log1p(scores["total_energy"]))
    np.testing.assert_allclose(scores["score"], np.maximum(scores["distance_z"], scores["energy_z"]))
    # kth_distance is the distance to the k-th nearest other entry under the feature set
    X = FMDistance().fit_transform(spiky_table)
    d = np.linalg.norm(X[:, None] - X[None], axis=2)
    np.fill_diagonal(d, np.inf)
    np.testing.assert_allclose(scores["kth_distance"], np.sort(d, axis=1)[:, 4], rtol=1e-9)
    with pytest.raises(FMDistanceError, match="k must"):
        analysis.outlier_scores(spiky_table, k=len(spiky_table))


@pytest.mark.parametrize("skip", [0, 25])
def test_spike_frames_are_the_injected_ones(skip):
    p = fmdistance.profile(_spiky(), curves=True, skip_frames=skip, time_base="paper")
    spikes = analysis.energy_spikes(p)
    # each one-frame glitch and each edge of the 40-frame jump is one event centred on its frame
    assert spikes["frame"].tolist() == [*GLITCHES, STEP, STEP + 40]
    for f, first, last in spikes[["frame", "first", "last"]].itertuples(index=False):
        assert first <= f <= last and last - first <= 6
    assert spikes["channels"].iloc[0].split(",")[:2] == ["lhumerus.rz", "rfemur.rx"]
    assert spikes["channels"].iloc[2].startswith("head.ry")
    assert (spikes["z"] > 10).all() and (spikes["ratio"] > 1).all()
    clean_p = fmdistance.profile(_motion("walk", 4, glitches=False), curves=True, time_base="paper")
    clean = analysis.energy_spikes(clean_p)
    assert clean.empty and clean.columns.tolist() == spikes.columns.tolist()


def test_robust_z():
    z = analysis.robust_z([1.0, 2.0, 3.0, 4.0, 100.0])
    assert z[2] == 0 and z[-1] > 50
    np.testing.assert_allclose(analysis.robust_z(np.r_[np.zeros(8), 1.0, 2.0])[-1], 2 / (1.2533 * 0.3))


# ------------------------------------------------------------------------------------------------ report
def test_report_end_to_end(table, result, tmp_path):
    out = tmp_path / "rep"
    page = analysis.build_report(table, out, title="Demo report", sweep_result=result)
    assert page == out / "report.html"
    assert {p.name for p in out.iterdir()} == set(analysis.REPORT_FILES)
    md = (out / "report.md").read_text(encoding="utf-8")
    assert md.startswith("# Demo report")
    assert "| features | m_j | quaternion | normalized | % error | paper % | diff |" in md
    for fs in FEATURE_SETS:
        v = result.error(fs)
        assert f"| {fs} | " in md and re.search(rf"\| {re.escape(fs)} \|[^\n]*\| {v:.2f} \| ", md), fs
    for section in ("Confusion matrix", "principal components", "3-D maps", "Outliers", "Energy against time",
                    "Label suggestions"):  # fmt: skip
        assert section in md
    for img in ("ranking.png", "log_lin.png", "confusion.png", "pca.png", "map3d.png", "energy.png", "reliability.png"):
        assert f"]({img})" in md
    text = page.read_text(encoding="utf-8")
    assert text.count("data:image/png;base64,") == 7 and 'href="map3d.html"' in text
    assert "61-LOG-cons-nqua-norm" in text and "<table" in text
    sweep_csv = pd.read_csv(out / "sweep.csv")
    assert sweep_csv["features"].tolist() == list(FEATURE_SETS)
    np.testing.assert_allclose(sweep_csv["% error"], result.results["% error"])
    top = pd.read_csv(out / "outliers.csv", dtype={"name": str})["name"].iloc[0]
    assert f"top outlier, {top}" in md
    # a second build replaces the files in place and leaves no temporary folder behind
    analysis.build_report(table, out, feature_set="29-LOG-cons-qua-norm", sweep_result=result)
    assert "Confusion matrix of 29-LOG-cons-qua-norm" in (out / "report.md").read_text(encoding="utf-8")
    assert [p.name for p in tmp_path.iterdir()] == ["rep"]


def test_report_stages_each_stand_alone(table, result, tmp_path):
    from fmdistance.analysis import _report as rep

    intro = rep.report_intro(table, result)
    assert intro[0].startswith("30 takes: 30 labelled in 6 classes (") and "((" not in intro[0]
    assert "not like for like: 30 takes of 6 classes here, the paper has 226 takes of 12" in intro[1]
    t = table.subset(range(8))
    t.meta.loc[[0, 1], "label"] = None
    assert t.meta.label.tolist()[2:] == ["walk"] * 3 + ["run"] * 3
    expect = "8 takes: 6 labelled in 2 classes (run 3, walk 3), 2 unlabelled; 1 skeleton group(s)."
    assert rep.report_intro(t)[0] == expect

    part = rep.sweep_part(result)
    assert set(part.images) == {"ranking.png", "log_lin.png"} and list(part.files) == ["sweep.csv"]
    md = rep.render_report("t", [], [part])["report.md"]
    assert "not like for like" in md and "| Table 1" not in md and "Table 1, part A" in md

    scores = analysis.outlier_scores(table)
    part = rep.outlier_part(scores, 5, 5, "61-LOG-cons-nqua-norm")
    [(kind, (df, _fmts, _cap))] = [b for b in part.sections[0].blocks if b[0] == "table"]
    assert "log_energy" in df.columns and "total_energy" not in df.columns and len(df) == 5
    assert "log_energy: log(E_total + 1)" in part.sections[0].blocks[0][1]
    assert pd.read_csv(io.StringIO(part.files["outliers.csv"]))["rank"].tolist() == list(range(1, 31))

    part = rep.pca_part(table, result, "61-LOG-cons-nqua-norm")
    full = pd.read_csv(io.StringIO(part.files["pca.csv"]))
    [(_, (rows, _f, caption))] = [b for b in part.sections[0].blocks if b[0] == "table"]
    assert len(full) == 30 and len(rows) < 15 and "every row in pca.csv" in caption
    assert rows["n_components"].iloc[:5].tolist() == [1, 2, 3, 4, 5] and rows["n_components"].iloc[-1] == 30
    first_ok = full.loc[full["% error"] <= result.error("61-LOG-cons-nqua-norm"), "n_components"].min()
    assert first_ok in rows["n_components"].tolist()

    part = rep.map_part(table, "61-LOG-cons-nqua-norm", ["01_01"], title="x")
    assert set(part.images) == {"map3d.png"} and set(part.files) == {"map3d.html", "plotly.min.js"} and not part.notes
    part = rep.energy_part(table, "nobody")
    assert part.sections == [] and part.notes == ["energy of nobody: no entry is named 'nobody'"]
    part = rep.energy_part(table, "01_01")
    assert set(part.images) == {"energy.png"}
    assert any(b[0] == "table" and b[1][2] == "tallest single-channel peaks" for b in part.sections[0].blocks)

    files = rep.render_report("Stages", ["intro"], [part, rep.energy_part(table, "nobody")])
    assert set(files) == {"energy.png", "report.md", "report.html"} and "## Notes" in files["report.md"]
    page = rep.write_report(files, tmp_path / "r")
    assert page == tmp_path / "r" / "report.html"
    assert sorted(p.name for p in (tmp_path / "r").iterdir()) == sorted(files)


def test_report_without_labels_or_files(table, tmp_path):
    t = table.subset(range(12))
    t.meta["label"] = None
    t.meta["path"] = None
    page = analysis.build_report(t, tmp_path / "r", feature_sets=["61-LOG-cons-nqua-norm"], n_outliers=3)
    md = (page.parent / "report.md").read_text(encoding="utf-8")
    assert "Left out" in md and "Outliers" in md and "Notes" in md
    assert not (page.parent / "sweep.csv").exists()


# ------------------------------------------------------------------------------------------------ CLI glue
def _run(argv: list[str]) -> str:
    parser = argparse.ArgumentParser(prog="fmdistance")
    sub = parser.add_subparsers(dest="command", required=True)
    _cli.add_parsers(sub)
    args = parser.parse_args(argv)
    out = io.StringIO()
    assert args.func(args, out) == 0
    return out.getvalue()


def test_cli_commands(demo, result, tmp_path):
    text = _run(["sweep", "--library", str(demo), "--figures", str(tmp_path / "figs")])
    assert "Table 1, part A" in text and "61-LOG-cons-nqua-norm" in text and "paper %" in text
    assert (tmp_path / "figs" / "ranking.png").exists() and (tmp_path / "figs" / "log_lin.png").exists()
    csv = pd.read_csv(io.StringIO(_run(["sweep", "-l", str(demo), "-O", "csv"])))
    paper = csv[csv["in paper"]]  # the plus sets follow, marked as not in the paper
    np.testing.assert_allclose(paper["% error"], result.results["% error"])
    assert csv[~csv["in paper"]]["features"].str.startswith("plus-").sum() == 16
    data = json.loads(_run(["sweep", "-l", str(demo), "-O", "json", "--feature-sets", "3-LOG-est-nqua-norm"]))
    assert data["n"] == 30 and [r["features"] for r in data["results"]] == ["3-LOG-est-nqua-norm"]

    text = _run(["outliers", "--library", str(demo), "-n", "4", "-k", "3"])
    assert "4 most unusual of 30 takes" in text
    rows = json.loads(_run(["outliers", "-l", str(demo), "-n", "4", "-O", "json"]))
    assert [r["rank"] for r in rows] == [1, 2, 3, 4]

    text = _run(["report", "--library", str(demo), "-o", str(tmp_path / "rep")])
    assert "report.html" in text and (tmp_path / "rep" / "report.md").exists()


# ------------------------------------------------------------------------------------------------ real data
@needs_cmu
def test_cmu_sweep(tmp_path):
    """The sweep on the CMU AMC files (labels: paper226.csv where listed, else CMU's descriptions)."""
    from fmdistance.datasets.cmu import cmu_labels

    labels = cmu_labels(DATA / "index.csv", DATA / "paper226.csv")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        index_library([DATA / "asfamc"], tmp_path / "cmu.fmd", labels=labels, fps_table=DATA / "index.csv")
    table = Library.open(tmp_path / "cmu.fmd").table()
    r = analysis.sweep(table)
    print()
    print(r.summary())
    with pd.option_context("display.width", 200, "display.max_rows", 200):
        for name, df in r.tables().items():
            print(f"\n{name}, {analysis.TABLE_CAPTIONS[name]}")
            print(df.to_string(index=False))
        scores = analysis.outlier_scores(table).set_index("name")
        print("\nwhere the paper's noisy ballet takes rank among", len(table), "takes:")
        print(scores.loc[[n for n in analysis.PAPER_OUTLIERS if n in scores.index],
                         ["rank", "energy_rank", "distance_rank", "energy_z", "distance_z"]])  # fmt: skip
    assert r.n >= 120 and not r.skipped
    assert r.error("61-LOG-cons-nqua-norm") == round(100 * leave_one_out(table, "61-LOG-cons-nqua-norm").error_rate, 2)
    assert r.error("61-LOG-cons-nqua-norm") < 20
