"""The generated library (fmdistance.datasets.synthetic) is hard enough to tell feature sets apart.

Generated takes stand in for real data in most tests: if every feature set classified them
perfectly, an accuracy check on them would pass whatever the method did. On real libraries the
114 sets spread out (the paper's Tables 1-4: 2% to 37% error, LOG ahead of LIN); these tests keep
the generator there.
"""

from __future__ import annotations

import fmdistance
import numpy as np
import pytest
from fmdistance.analysis import sweep
from fmdistance.datasets import synthetic
from fmdistance.table import ProfileTable

PER_CLASS = 10


@pytest.fixture(scope="module")
def library() -> ProfileTable:
    """60 takes, seeded as write_demo_library(per_class=10) seeds them."""
    kinds = [k for k in synthetic.CLASSES for _ in range(PER_CLASS)]
    seeds = [ci * 100 + i for ci in range(len(synthetic.CLASSES)) for i in range(PER_CLASS)]
    # the paper's filter: the sweep is compared with the paper's tables (reproduce and sweep use it)
    ps = [
        fmdistance.profile(synthetic.make_motion(k, seed=s), time_base="paper")
        for k, s in zip(kinds, seeds, strict=True)
    ]
    return ProfileTable.from_profiles(ps, labels=kinds, names=[f"{k}{s}" for k, s in zip(kinds, seeds, strict=True)])


@pytest.fixture(scope="module")
def result(library):
    return sweep(library)


def test_feature_sets_spread_out_as_on_real_data(result):
    errors = result.results.set_index("features")["% error"]
    assert errors.notna().all() and len(errors) == 114
    assert (errors == 0).sum() <= 10, errors[errors == 0].index.tolist()
    assert errors.median() >= 5.0
    assert errors.max() >= 30.0  # the 3-feature sets cannot separate six classes well


def test_log_is_ahead_of_lin_in_most_pairs(result):
    errors = result.results.set_index("features")["% error"]
    log = [n for n in errors.index if "-LOG-" in n]
    ahead = sum(errors[n] < errors[n.replace("-LOG-", "-LIN-")] for n in log)
    assert len(log) == 56 and ahead >= 40, ahead


def test_good_sets_stay_accurate(result):
    assert result.error("61-LOG-cons-nqua-norm") <= 5.0  # the paper's best: 2.21%
    for name in ("59-LOG-cons-nqua-norm", "62-LOG-cons-nqua-norm", "31-LOG-est-qua-unnorm"):
        assert result.error(name) <= 12.0, name
    # the log matters: the same set without it is clearly worse
    assert result.error("61-LIN-cons-nqua-norm") >= result.error("61-LOG-cons-nqua-norm") + 5.0


def test_a_broken_method_is_caught(library, result):
    """On this data a method that mixes up the channels of each take scores far from the real one."""
    from fmdistance.features import FMDistance
    from fmdistance.search import nearest

    rng = np.random.default_rng(0)
    X = FMDistance(feature_set="61-LOG-cons-nqua-norm").fit_transform(library)
    broken = np.vstack([row[rng.permutation(len(row))] for row in X])
    y = library.labels.astype(str)
    idx, _ = nearest(broken, broken, 1, exclude_self=True)
    assert 100 * (y[idx[:, 0]] != y).mean() > result.error("61-LOG-cons-nqua-norm") + 30


def test_takes_vary_like_performers_and_captures():
    a, b = synthetic.make_motion("walk", seed=1), synthetic.make_motion("walk", seed=2)
    assert a.n_frames != b.n_frames  # timing: durations differ
    assert a.skeleton.signature == b.skeleton.signature  # one layout ...
    assert a.skeleton.joints[2].offset != b.skeleton.joints[2].offset  # ... on bodies of different sizes
    again = synthetic.make_motion("walk", seed=1)
    np.testing.assert_array_equal(a.channels, again.channels)  # reproducible from the seed
    pa, pb = fmdistance.profile(a), fmdistance.profile(b)
    assert not np.allclose(pa.euler, pb.euler, rtol=0.1)


def test_glitches_can_be_left_out():
    """Some takes carry a glitch (a one-frame spike or a short jump of one channel); without
    glitches the take is otherwise the same."""
    glitchy = [s for s in range(40) if not np.array_equal(
        synthetic.make_motion("wave", seed=s, seconds=1.0).channels,
        synthetic.make_motion("wave", seed=s, seconds=1.0, glitches=False).channels)]  # fmt: skip
    assert 10 <= len(glitchy) <= 30
    m = synthetic.make_motion("wave", seed=glitchy[0], seconds=1.0)
    clean = synthetic.make_motion("wave", seed=glitchy[0], seconds=1.0, glitches=False)
    diff = np.abs(m.channels - clean.channels)
    cols = np.flatnonzero(diff.max(axis=0) > 0)
    assert 1 <= len(cols) <= 3 and diff.max() >= 10.0
    assert all(m.skeleton.channels[c].kind == "rotation" for c in cols)


@pytest.mark.parametrize("kind", synthetic.CLASSES)
def test_every_class_is_a_valid_take(kind):
    m = synthetic.make_motion(kind, seed=5)
    assert m.n_channels == 62 and 3.0 * m.fps <= m.n_frames <= 6.0 * m.fps
    assert np.isfinite(m.channels).all()
    with pytest.raises(ValueError, match="kind must be one of"):
        synthetic.make_motion("swim")
