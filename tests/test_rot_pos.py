"""ROT-POS: the mean pose without wrap-around as a feature set (issue 7, section 5)."""

from __future__ import annotations

import dataclasses

import fmdistance
import numpy as np
import pytest
from fmdistance.datasets.synthetic import make_motion
from fmdistance.features import ROT_POS_SETS, FMDistance, compute_features, parse_feature_set
from fmdistance.table import ProfileTable


def test_rot_pos_is_the_mean_rotation_of_every_joint():
    ps = [fmdistance.profile(make_motion(k, seed=i)) for i, k in enumerate(("walk", "wave", "kick"))]
    x, cols = compute_features(ps, "ROT-POS-unnorm")
    assert x.shape == (3, 9 * len(ps[0].rotation_joints)) and len(cols) == x.shape[1]
    np.testing.assert_array_equal(x[1], ps[1].mean_rotation.ravel())
    assert parse_feature_set("ROT-POS-norm").normalized and ROT_POS_SETS == ("ROT-POS-norm", "ROT-POS-unnorm")


def test_rot_pos_does_not_wrap_where_62_pos_does():
    """The same pose written once with an angle near +180 and once near -180."""
    m = make_motion("walk", seed=0)
    col = next(c for c in m.skeleton.joints[m.skeleton.root].columns if m.skeleton.channels[c].kind == "rotation")
    a = m.channels.copy()
    a[:, col] = 179.0 + np.sin(np.arange(m.n_frames) / 9)
    b = a.copy()
    b[:, col] = np.where(a[:, col] > 180, a[:, col] - 360, a[:, col] - 360)  # the same angles, a turn lower
    pa = fmdistance.profile(dataclasses.replace(m, channels=a))
    pb = fmdistance.profile(dataclasses.replace(m, channels=b))
    rot = np.asarray(compute_features([pa, pb], "ROT-POS-unnorm")[0])
    pos = np.asarray(compute_features([pa, pb], "62-POS-unnorm")[0])
    assert np.abs(rot[0] - rot[1]).max() < 1e-9
    assert np.abs(pos[0] - pos[1]).max() == pytest.approx(360.0, abs=1e-6)


def test_rot_pos_from_a_library(tmp_path):
    from fmdistance.datasets.synthetic import write_demo_library

    takes = write_demo_library(tmp_path / "m", per_class=2, formats=("amc",))
    fmdistance.index_library([tmp_path / "m"], tmp_path / "lib.fmd", labels={p.stem: k for p, k in takes}, fps=120)
    table = fmdistance.open_library(tmp_path / "lib.fmd").table()
    x = FMDistance(feature_set="ROT-POS-norm").fit_transform(table)
    assert x.shape[0] == len(table) and np.all(np.isfinite(x))
    hits = fmdistance.MotionSearch(feature_set="ROT-POS-norm").fit(table).query(0, k=1)
    assert len(hits) == 1


def test_a_table_without_mean_rotations_says_so():
    p = fmdistance.profile(make_motion("run", seed=1))
    t = ProfileTable.from_profiles([p, p])
    t.meta["mean_rotation"] = None
    with pytest.raises(fmdistance.errors.FMDistanceError, match="mean rotation"):
        compute_features(t, "ROT-POS-unnorm")
