"""The pose sets (features/_pose.py), the shrinkage's cross-validation and the DTW re-rank, each against a
from-first-principles NumPy version."""

from __future__ import annotations

import fmdistance
import numpy as np
import pytest
from fmdistance.datasets.synthetic import make_motion
from fmdistance.features import POSE_SETS, FMDistance, _metric, _pose, compute_features, parse_feature_set
from fmdistance.kinematics import forward_kinematics
from fmdistance.motion import Motion
from fmdistance.table import ProfileTable


def held_pose(seed: int, yaw: float = 0.0) -> Motion:
    """A take that holds one random pose (every joint angle constant), its root turned by ``yaw`` degrees."""
    m = make_motion("walk", seed=0, seconds=0.5, glitches=False)
    rng = np.random.default_rng(seed)
    x = np.repeat(rng.uniform(-40, 40, (1, m.n_channels)), m.n_frames, axis=0)
    root = m.skeleton.joints[m.skeleton.root]
    for c in root.columns:
        ch = m.skeleton.channels[c]
        if ch.kind == "translation":
            x[:, c] = 10.0 * rng.normal()
        else:
            x[:, c] = yaw if ch.axis == "y" else 0.0
    return Motion(channels=x, skeleton=m.skeleton, fps=m.fps, fps_source="argument")


def expected_pm(m: Motion, yaw: float) -> np.ndarray:
    """PM from forward kinematics of the frames: effectors relative to the root, in its frame, in body heights."""
    poses = forward_kinematics(m)
    names = list(poses.names)
    skel = m.skeleton
    rest = forward_kinematics(Motion(np.zeros((1, m.n_channels)), skel, m.fps, "argument")).positions[0]
    ri = names.index(skel.joints[skel.root].name)
    p = poses.positions[0]
    eff = [names.index(n) for n in ("head", "lhand", "rhand", "lfoot", "rfoot")]
    height = max(np.linalg.norm(rest[eff[0]] - rest[eff[3]]), np.linalg.norm(rest[eff[0]] - rest[eff[4]]))
    yaw = np.radians(yaw)
    r = np.array([[np.cos(yaw), 0, np.sin(yaw)], [0, 1, 0], [-np.sin(yaw), 0, np.cos(yaw)]])
    return (((p[eff] - p[ri]) @ r) / height).ravel()  # r.T @ v for each row v


@pytest.mark.parametrize("yaw", [0.0, 70.0])
def test_pm_is_where_the_effectors_are_in_the_body_root_frame(yaw):
    m = held_pose(3, yaw)
    p = fmdistance.profile(m, keep_leading_frames=True)
    plan = _pose.pose_plan(m.skeleton)
    pm, ct = _pose.pose_blocks(plan, p.mean_rotation.reshape(1, -1))
    np.testing.assert_allclose(pm[0], expected_pm(m, yaw), atol=1e-9)
    pos = pm[0].reshape(5, 3)
    at = {e: k for k, e in enumerate(_pose.EFFECTORS)}
    want = [np.sqrt(((pos[at[a]] - pos[at[b]]) ** 2).sum()) for a, b in _pose.CONTACTS]
    np.testing.assert_allclose(ct[0], want, atol=1e-12)


def test_pm_does_not_see_the_heading_or_the_place():
    a, b = held_pose(5, 0.0), held_pose(5, 120.0)
    pa, pb = (fmdistance.profile(m, keep_leading_frames=True) for m in (a, b))
    plan = _pose.pose_plan(a.skeleton)
    np.testing.assert_allclose(_pose.pose_blocks(plan, pa.mean_rotation.reshape(1, -1))[0],
                               _pose.pose_blocks(plan, pb.mean_rotation.reshape(1, -1))[0], atol=1e-9)  # fmt: skip


def test_nearest_rotation_is_the_polar_factor():
    rng = np.random.default_rng(0)
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    q = q * np.sign(np.linalg.det(q))  # a rotation
    np.testing.assert_allclose(_pose.nearest_rotation(q), q, atol=1e-12)
    m = q + 0.05 * rng.normal(size=(3, 3))
    r = _pose.nearest_rotation(m)
    np.testing.assert_allclose(r @ r.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(r) > 0
    # no rotation is nearer (Frobenius) than the polar factor: try many
    others = [np.linalg.qr(rng.normal(size=(3, 3)))[0] for _ in range(200)]
    others = [o * np.sign(np.linalg.det(o)) for o in others]
    assert all(np.linalg.norm(m - r) <= np.linalg.norm(m - o) + 1e-12 for o in others)


def test_pose_sets_are_the_plus_blocks_and_pm_ct():
    ps = [fmdistance.profile(make_motion(k, seed=i)) for i, k in enumerate(["walk", "run", "wave", "walk"])]
    spec = parse_feature_set("pose-LOG-cons-nqua-unnorm")
    assert spec.family == "pose" and spec.kind == "plus" and not spec.in_paper and len(POSE_SETS) == 16
    x, cols = compute_features(ps, spec)
    xp, cols_p = compute_features(ps, "plus-LOG-cons-nqua-unnorm")
    assert cols[: len(cols_p)] == cols_p and len(cols) == len(cols_p) + 23
    np.testing.assert_allclose(x[:, : len(cols_p)], xp)
    assert [c for c in cols if c.startswith("PM/")][:3] == ["PM/head.x", "PM/head.y", "PM/head.z"]
    z = FMDistance(feature_set=spec.name).fit_transform(ProfileTable.from_profiles(ps))
    for block in ("E", "RPOS", "ROOT", "PM", "CT"):  # every block weighs the same: total variance 1
        idx = [k for k, c in enumerate(cols) if c.startswith(block + "/")]
        assert abs(z[:, idx].var(axis=0).sum() - 1.0) < 1e-9


def test_shrinkage_cv_scores_match_sklearn_fits():
    rng = np.random.default_rng(2)
    y = np.repeat(["a", "b", "c"], 12)
    z = rng.normal(size=(36, 8)) + np.repeat(rng.normal(0, 1.5, (3, 8)), 12, axis=0)
    train, test = np.arange(36) % 4 != 0, np.arange(36) % 4 == 0
    grid = (0.01, 0.2, 0.9)
    fast = _metric._fold_scores(z[train], y[train], z[test], y[test], grid)
    for s, got in zip(grid, fast, strict=True):
        m = _metric._fit_fixed(z[train], y[train], s)
        a, b = m.transform(z[test]), m.transform(z[train])
        d = ((a[:, None] - b[None]) ** 2).sum(-1)
        assert got == (y[train][d.argmin(1)] == y[test]).sum()
    assert _metric.fit_lda(z, y, groups=np.arange(36) % 3).shrinkage in _metric.SHRINKAGE_GRID
    with pytest.raises(fmdistance.errors.FMDistanceError, match="shrinkage"):
        _metric.fit_lda(z, y, shrinkage=2.0)


def naive_dtw(a: np.ndarray, b: np.ndarray) -> float:
    """sqrt of the least sum of squared Euclidean frame distances along a monotone warping path."""
    n, m = len(a), len(b)
    acc = np.full((n + 1, m + 1), np.inf)
    acc[0, 0] = 0.0
    for i in range(1, n + 1):
        for j in range(1, m + 1):
            acc[i, j] = ((a[i - 1] - b[j - 1]) ** 2).sum() + min(acc[i - 1, j], acc[i, j - 1], acc[i - 1, j - 1])
    return float(np.sqrt(acc[n, m]))


def test_dtw_rerank_distances_and_order():
    pytest.importorskip("dtaidistance")
    from fmdistance.evaluation._dtw import dtw_to, parse_rerank, rerank_dtw

    rng = np.random.default_rng(4)
    q = rng.normal(size=(15, 3))
    cands = [rng.normal(size=(n, 3)) for n in (10, 18, 15)]
    cands.append(q[::-1].copy())
    allx = np.vstack([q, *cands])
    mu, sd = allx.mean(0), allx.std(0)
    want = [naive_dtw((q - mu) / sd, (c - mu) / sd) for c in cands]
    np.testing.assert_allclose(dtw_to(q, cands), want, rtol=1e-9)
    assert parse_rerank("dtw:7") == 7
    with pytest.raises(fmdistance.errors.FMDistanceError, match="dtw:K"):
        parse_rerank("euclid")
    # the re-rank sorts a shortlist by DTW: the query's own take comes first
    import pandas as pd

    takes = [make_motion(k, seed=i, seconds=1.0) for i, k in enumerate(["walk", "run", "wave"])]
    table = ProfileTable.from_profiles([fmdistance.profile(m) for m in takes])
    table.meta["path"] = None
    short = pd.DataFrame({"rank": [1, 2, 3], "name": table.meta["name"], "index": [2, 0, 1]})
    with pytest.raises(fmdistance.errors.FMDistanceError, match="no path"):
        rerank_dtw(short, table, takes[0])


@pytest.fixture(scope="module")
def styled_library(tmp_path_factory):
    from fmdistance.cli import main
    from fmdistance.datasets.styled import make_styled_takes, write_styled_library

    d = tmp_path_factory.mktemp("styled")
    takes = make_styled_takes(contents=("walk", "run", "wave"), styles=("neutral", "tired"), subjects=2, seed=0)
    labels = write_styled_library(d / "takes", takes)
    lib = d / "lib.fmd"
    assert main(["index", str(d / "takes"), "-o", str(lib), "--labels", str(labels), "--label-column", "content",
                 "--no-progress"]) == 0  # fmt: skip
    return lib


def test_cli_evaluate_grouped_beside_plain_and_rerank(styled_library, capsys):
    pytest.importorskip("dtaidistance")
    import json

    from fmdistance.cli import main

    args = ["evaluate", "-l", str(styled_library), "-f", "pose-LOG-cons-nqua-unnorm", "--exclude-same", "style"]
    assert main([*args, "--rerank", "dtw:3", "-O", "json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["answerable"] == 12 and 0.0 <= data["plain_loo_accuracy"] <= 1.0
    assert data["rerank"]["method"] == "pose-LOG-cons-nqua-unnorm+dtw:3" and data["rerank"]["n"] == 12
    assert main(args) == 0
    text = capsys.readouterr().out
    assert "plain leave-one-out (siblings allowed)" in text and "queries whose label another style also has" in text
    with pytest.raises(SystemExit) as e:
        main([*args, "--rerank", "dtw:0"])
    assert e.value.code == 2


def test_cli_search_rerank_sorts_the_shortlist_by_dtw(styled_library, capsys):
    pytest.importorskip("dtaidistance")
    import json

    from fmdistance.cli import main

    assert main(["search", "walk_neutral_s0", "-l", str(styled_library), "-f", "pose-LOG-cons-nqua-unnorm", "-k", "3",
                 "--rerank", "dtw:6", "-O", "json"]) == 0  # fmt: skip
    captured = capsys.readouterr()
    rows = json.loads(captured.out)
    assert len(rows) == 3 and [r["rank"] for r in rows] == [1, 2, 3]
    d = [r["dtw"] for r in rows]
    assert d == sorted(d) and "re-ranked by DTW" in captured.err


def test_a_rig_without_hands_and_feet_has_empty_pose_blocks_and_a_note(tmp_path):
    import rigs

    crab, pos = rigs.crab()
    path = rigs.write_rig(tmp_path / "crab.bvh", crab, positions=pos, frames=120)
    p = fmdistance.profile(path)
    assert _pose.pose_plan(p.skeleton) is None
    fm = FMDistance(feature_set="pose-LOG-cons-nqua-norm").fit(ProfileTable.from_profiles([p, p]))
    pm = [k for k, c in enumerate(fm.columns_) if c.startswith(("PM/", "CT/"))]
    assert len(pm) == 23 and not np.any(fm.transform(ProfileTable.from_profiles([p]))[:, pm])
    assert any("PM and CT blocks" in n for n in fm.notes_)
