"""The DTW-1NN baseline (issue 10 part 4): evaluate --baseline dtw."""

from __future__ import annotations

import json

import fmdistance
import numpy as np
import pytest
from fmdistance.cli import main
from fmdistance.datasets.synthetic import make_motion
from fmdistance.io.writers import write_bvh
from fmdistance.rig import root_chain

pytest.importorskip("dtaidistance", reason="the DTW baseline needs dtaidistance (pip install 'fmdistance[dtw]')")

from fmdistance.evaluation._dtw import DTW_FPS, dtw_distance_matrix, dtw_leave_one_out, dtw_series  # noqa: E402


def naive_dtw(a: np.ndarray, b: np.ndarray) -> float:
    """The textbook recursion: squared Euclidean frame costs, summed along the best path, square-rooted."""
    n, m = len(a), len(b)
    acc = np.full((n + 1, m + 1), np.inf)
    acc[0, 0] = 0.0
    for i in range(1, n + 1):
        for j in range(1, m + 1):
            cost = float(((a[i - 1] - b[j - 1]) ** 2).sum())
            acc[i, j] = cost + min(acc[i - 1, j], acc[i, j - 1], acc[i - 1, j - 1])
    return float(np.sqrt(acc[n, m]))


def test_distance_matrix_matches_the_textbook_recursion():
    rng = np.random.default_rng(3)
    series = [np.ascontiguousarray(rng.normal(size=(int(rng.integers(5, 25)), 3))) for _ in range(6)]
    D = dtw_distance_matrix(series)
    for i in range(6):
        for j in range(6):
            assert D[i, j] == pytest.approx(naive_dtw(series[i], series[j]), rel=1e-9, abs=1e-9)


def test_series_are_non_root_angles_and_height_at_15_fps():
    m = make_motion("walk", seed=1, seconds=4.0)
    x = dtw_series(m)
    chain = set(root_chain(m.skeleton).names)
    n_rot = sum(c.kind == "rotation" and c.joint not in chain for c in m.skeleton.channels)
    assert x.shape[1] == n_rot + 1
    assert abs(len(x) - m.n_frames * DTW_FPS / m.fps) <= 1


@pytest.fixture(scope="module")
def library(tmp_path_factory):
    d = tmp_path_factory.mktemp("dtw")
    rows = ["trial,label,style"]
    for s in range(2):
        for k in ("walk", "run", "wave"):
            for r in range(2):
                name = f"{k}_{s}{r}"
                write_bvh(d / f"{name}.bvh", make_motion(k, seed=20 * s + r, seconds=2.5))
                rows.append(f"{name},{k},s{s}")
    (d / "labels.csv").write_text("\n".join(rows) + "\n")
    lib = d / "lib.fmd"
    assert main(["index", str(d), "-o", str(lib), "--labels", str(d / "labels.csv"), "--no-progress"]) == 0
    return lib


def test_dtw_baseline_follows_the_protocol(library):
    t = fmdistance.open_library(library).table()
    r = dtw_leave_one_out(t, exclude_same="style")
    style = dict(zip(t.meta["name"], t.meta["style"], strict=True))
    assert r.n == len(t)
    for q, nb in zip(r.names, r.neighbour, strict=True):
        assert style[q] != style[r.names[nb]]
    plain = dtw_leave_one_out(t)
    assert plain.accuracy >= 0.5 and plain.ms_per_query > 0
    assert "exclude same style" in r.protocol


def test_cli_prints_both_accuracies_and_times(library, capsys):
    assert main(["evaluate", "-l", str(library), "--baseline", "dtw", "--exclude-same", "style"]) == 0
    text = capsys.readouterr().out
    assert "DTW-1NN baseline" in text and "ms/query" in text and "against DTW's" in text
    assert main(["evaluate", "-l", str(library), "--baseline", "dtw", "-O", "json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["baseline"]["method"] == "dtw" and 0 <= data["baseline"]["accuracy"] <= 1
    assert data["ms_per_query"] > 0
