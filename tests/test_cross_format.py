"""The same CMU trial as AMC and as BVH is its own nearest neighbour across formats (issue 7).

A library indexed with default options from both folders: the BVH conversions start with a T-pose
frame that the default bind-pose detection drops, so each BVH's nearest AMC is the same trial.
"""

from __future__ import annotations

import fmdistance
import numpy as np
import pytest
from conftest import DATA, needs_cmu
from fmdistance.features import FMDistance

SETS_ALL = [
    "29-LOG-cons-qua-norm", "29-LOG-cons-qua-unnorm", "31-LOG-cons-qua-norm", "31-LOG-cons-qua-unnorm",
    "4-LOG-cons-qua-norm", "4-LOG-cons-qua-unnorm",
]  # fmt: skip


@pytest.fixture(scope="module", params=["seconds", "paper"])
def both(tmp_path_factory, request):
    out = tmp_path_factory.mktemp("cross") / "cmu.fmd"
    report = fmdistance.index_library(
        [DATA / "asfamc", DATA / "bvh"], out, fps_table=DATA / "index.csv", labels=None, time_base=request.param
    )
    table = fmdistance.open_library(out).table()
    return report, table, request.param


def nearest_same_trial(table, feature_set: str) -> tuple[int, int]:
    x = np.asarray(FMDistance(feature_set=feature_set).fit_transform(table), dtype=float)
    names = table.meta["name"].astype(str).to_numpy()
    fmt = table.meta["format"].astype(str).to_numpy()
    amc = np.flatnonzero(fmt == "amc")
    amc_names = set(names[amc])
    hits = total = 0
    for i in np.flatnonzero(fmt == "bvh"):
        if names[i] not in amc_names:
            continue
        total += 1
        d = np.linalg.norm(x[amc] - x[i], axis=1)
        hits += names[amc[np.argmin(d)]] == names[i]
    return hits, total


@needs_cmu
def test_the_bvh_tpose_is_dropped_and_said(both):
    report, table, _ = both
    bvh = table.meta["format"] == "bvh"
    found = table.meta.loc[bvh, "bind_pose_frames"] >= 1
    # a few BVH files have glitch steps right after the T-pose, as large as its jump: kept (the README)
    assert found.sum() >= int(bvh.sum()) - 6
    assert (table.meta.loc[~bvh, "bind_pose_frames"] == 0).all()
    dropped = report.warnings.get("files with leading bind-pose frames dropped (--keep-leading-frames keeps them)")
    assert dropped is not None and len(dropped) == int(found.sum())


@needs_cmu
@pytest.mark.parametrize("feature_set", SETS_ALL)
def test_every_bvh_finds_its_own_amc(both, feature_set):
    hits, total = nearest_same_trial(both[1], feature_set)
    assert total == 50
    # with the seconds filter the 4 body-part energies are smoother: one near tie (05_05 and 05_15,
    # 0.34 against 0.36) goes the other way under 4-LOG-cons-qua-unnorm; the per-joint sets find all
    four = feature_set.startswith("4-") and both[2] == "seconds"
    assert hits >= total - 1 if four else hits == total


@needs_cmu
def test_est_weights_find_it_too(both):
    hits, total = nearest_same_trial(both[1], "31-LOG-est-qua-norm")
    assert total == 50 and hits >= 48
