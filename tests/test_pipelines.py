"""Cross-pipeline search on a few shared CMU trials: AMC, BVH and a 30 fps / metres / bind-frame copy
(the fast version of bench/bench_pipelines.py, whose functions it uses)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest
from conftest import DATA, needs_cmu
from fmdistance._feature_defaults import MIXED_RIG_FEATURE_SET
from fmdistance.datasets.synthetic import make_motion
from fmdistance.rig import body_height

_BENCH = Path(__file__).resolve().parents[1] / "bench" / "bench_pipelines.py"


def _bench():
    spec = importlib.util.spec_from_file_location("bench_pipelines", _BENCH)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_the_copy_is_the_same_take_at_30_fps_in_metres_with_a_bind_frame():
    m = make_motion("walk", seed=1, glitches=False)
    c = _bench().resampled_metres_bind(m, step=4, unit=0.05)
    assert c.fps == m.fps / 4 and c.n_frames == len(m.channels[::4]) + 1
    rot = np.array([ch.kind == "rotation" for ch in m.skeleton.channels])
    assert np.all(c.channels[0, rot] == 0.0)
    np.testing.assert_allclose(c.channels[1:, ~rot], m.channels[::4, ~rot] * 0.05)
    assert body_height(c.skeleton) == pytest.approx(0.05 * body_height(m.skeleton))


@needs_cmu
def test_each_take_finds_its_counterpart_in_the_other_pipelines(tmp_path):
    bench = _bench()
    trials = bench.shared_trials(DATA)[::5][:8]
    if len(trials) < 4:
        pytest.skip("fewer than 4 trials in both AMC and BVH here")
    lib = bench.build(DATA, trials, tmp_path)
    meta = lib.table().meta
    assert set(meta["time_base"]) == {"seconds"} and set(meta["fps"]) == {30.0, 120.0}
    assert bench.SETS[0] == MIXED_RIG_FEATURE_SET  # the bench measures the default for several rigs first
    res = bench.table(lib, MIXED_RIG_FEATURE_SET)
    assert len(res) == 6
    for (a, b), (top1, top10, n) in res.items():
        assert n == len(trials)
        assert top1 >= 0.95 and top10 == 1.0, (a, b, top1)
