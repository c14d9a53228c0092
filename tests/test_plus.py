"""The plus feature sets (issue 10 part 2): blocks against a NumPy reference, signs, mirrors, the library."""

from __future__ import annotations

import dataclasses

import fmdistance
import naive
import numpy as np
import pytest
import rigs
from fmdistance.datasets.synthetic import make_motion
from fmdistance.features import FEATURE_SETS, PLUS_SETS, FMDistance, compute_features, parse_feature_set
from fmdistance.features._plus import blocks_of
from fmdistance.profile import profile_spec
from fmdistance.rig import body_height, lateral_axis, root_chain
from fmdistance.table import ProfileTable
from test_heading import turning_walk
from test_mean_rotation import reference_mean_rotation


def reference_plus(m, log: bool = True) -> np.ndarray:
    """The three plus blocks straight from a motion's frames (numpy / scipy), cons weights, Euler energies."""
    skel = m.skeleton
    rotation, scale, joints = profile_spec(skel)
    ref = naive.profile(m.channels, rotation, scale, joints, 1.0 / m.fps)
    chain = root_chain(skel)
    root = set(chain.names)
    e = np.array([ref["euler"][i] for i, c in enumerate(skel.channels) if c.kind == "rotation" and c.joint not in root])
    rotating = [j.name for j in skel.joints if j.rotation_order]
    rot = reference_mean_rotation(m)[[k for k, n in enumerate(rotating) if n not in root]].reshape(-1)
    lat = lateral_axis(skel, chain, "y")
    if lat is None:  # no sides: no heading, an empty ROOT block
        return np.concatenate([np.log1p(e) if log else e, rot, np.zeros(20)])
    vel, frame = naive.heading_stats(m.channels, skel, chain.joints, lat.axis, 1, 1.0 / m.fps)
    vel = naive.heading_in_body_heights(vel, body_height(skel))  # lengths in body heights
    f = np.log1p if log else (lambda a: a)
    up, lateral, up_sq, lat_sq = frame[0:3], frame[3:6], frame[6:9], frame[9:12]
    root_block = np.concatenate([
        vel[0:3], f(vel[3:6]), [vel[6]], f(vel[7:8]), up, lateral,
        f(np.sqrt(np.maximum(up_sq - up**2, 0))), f(np.sqrt(np.maximum(lat_sq - lateral**2, 0))),
    ])  # fmt: skip
    return np.concatenate([f(e), rot, root_block])


def test_the_family_has_16_names_and_no_paper_set_changed():
    assert len(PLUS_SETS) == len(set(PLUS_SETS)) == 16 and len(FEATURE_SETS) == 114
    spec = parse_feature_set("plus-LOG-est-qua-unnorm")
    assert (spec.kind, spec.transform, spec.weights, spec.quaternion, spec.normalized) == (
        "plus", "LOG", "est", True, False,
    )  # fmt: skip
    assert not spec.in_paper and spec.cross_skeleton and parse_feature_set("61-LOG-cons-nqua-norm").in_paper
    with pytest.raises(fmdistance.FMDistanceError, match="plus-<LOG|LIN>"):
        parse_feature_set("plus-LOG-cons-nqua")


@pytest.mark.parametrize("convention", ["mixamo", "biped", "smpl", "unreal", "suffix"])
@pytest.mark.parametrize("seed", [0, 3])
@pytest.mark.parametrize("log", [True, False])
def test_blocks_match_the_reference_on_random_rigs(tmp_path, convention, seed, log):
    path = rigs.write_rig(tmp_path / f"{convention}.bvh", rigs.CONVENTIONS[convention], seed=seed, frames=150)
    m = fmdistance.read(path)
    p = fmdistance.profile(path, skip_frames=0)
    name = f"plus-{'LOG' if log else 'LIN'}-cons-nqua-unnorm"
    x, cols = compute_features([p], name)
    ref = reference_plus(m, log)
    assert x.shape == (1, len(ref)) and len(cols) == len(ref)
    np.testing.assert_allclose(x[0], ref, rtol=1e-6, atol=1e-7)
    blocks = blocks_of(cols)
    assert list(blocks) == ["E", "RPOS", "ROOT"] and len(blocks["ROOT"]) == 20
    # the body root's own channels are in no block (its orientation is the heading frame's business)
    chain = set(root_chain(m.skeleton).names)
    assert not any(c.split("/")[1].split(".")[0] in chain for c in cols if not c.startswith("ROOT/"))


def test_est_weights_the_energies_and_qua_takes_the_quaternion_ones():
    ps = [fmdistance.profile(make_motion(k, seed=i)) for i, k in enumerate(["walk", "wave"])]
    cons, cols = compute_features(ps, "plus-LIN-cons-qua-norm")
    est, _ = compute_features(ps, "plus-LIN-est-qua-norm")
    e = blocks_of(cols)["E"]
    m59, _ = compute_features(ps, "59-LIN-est-qua-norm")
    c59, c59cols = compute_features(ps, "59-LIN-cons-qua-norm")
    keep = [c59cols.index(c.split("/", 1)[1]) for c in np.asarray(cols)[e]]
    np.testing.assert_allclose(est[:, e], m59[:, keep])
    np.testing.assert_allclose(cons[:, e], c59[:, keep])
    rest = np.setdiff1d(np.arange(len(cols)), e)
    np.testing.assert_array_equal(est[:, rest], cons[:, rest])


def random_table(n=12):
    kinds = ["walk", "run", "wave", "kick"]
    ps = [fmdistance.profile(make_motion(kinds[i % 4], seed=i)) for i in range(n)]
    return ProfileTable.from_profiles(ps, labels=[kinds[i % 4] for i in range(n)])


@pytest.mark.parametrize("norm", ["norm", "unnorm"])
def test_each_block_has_total_variance_one_on_the_library(norm):
    t = random_table()
    fm = FMDistance(feature_set=f"plus-LOG-cons-nqua-{norm}").fit(t)
    z = fm.transform(t)
    raw, cols = compute_features(t, fm.feature_set)
    for _name, idx in blocks_of(cols).items():
        np.testing.assert_allclose(z[:, idx].mean(axis=0), 0, atol=1e-9)
        assert (z[:, idx] ** 2).mean(axis=0).sum() == pytest.approx(1.0, abs=1e-9)
        x = raw[:, idx]
        if norm == "norm":  # the numpy rule: population std, 0 -> 1, then sqrt(dim)
            sd = x.std(axis=0)
            live = sd > 1e-12 * np.maximum(abs(x.mean(0)), 1)
            ref = (x - x.mean(axis=0)) / np.where(live, sd, 1) / np.sqrt(live.sum())
        else:  # unnorm: the block keeps its columns' relative scale
            ref = (x - x.mean(axis=0)) / np.sqrt(x.var(axis=0).sum())
        np.testing.assert_allclose(z[:, idx], ref, rtol=1e-9, atol=1e-9)


def root_of(p, name="plus-LOG-cons-nqua-unnorm"):
    x, cols = compute_features([p], name)
    return dict(zip([c.split("/", 1)[1] for c in cols if c.startswith("ROOT/")], x[0, blocks_of(cols)["ROOT"]],
                    strict=True))  # fmt: skip


def test_turning_left_and_right_have_opposite_signed_yaw():
    left = root_of(fmdistance.profile(turning_walk(+1.0)))
    right = root_of(fmdistance.profile(turning_walk(-1.0)))
    assert left["yaw_rate"] == pytest.approx(30.0, rel=0.05) and right["yaw_rate"] == pytest.approx(-30.0, rel=0.05)
    assert left["yaw_rate_sq"] == pytest.approx(right["yaw_rate_sq"], rel=0.05)  # the energy cannot tell them
    # the same walk turning left or right: 0 apart under the paper's energies, well apart under plus
    t = ProfileTable.from_profiles([fmdistance.profile(turning_walk(s, seed=k)) for s in (1, -1) for k in range(3)])
    gap = {}
    for fs in ("61-LOG-cons-nqua-norm", "plus-LOG-cons-nqua-norm"):
        z = FMDistance(feature_set=fs).fit_transform(t)
        d = np.linalg.norm(z[:, None] - z[None], axis=-1)
        gap[fs] = np.diag(d[:3, 3:]) / np.median(d[np.triu_indices(6, 1)])
    assert gap["61-LOG-cons-nqua-norm"].max() < 1e-6
    assert gap["plus-LOG-cons-nqua-norm"].min() > 0.3


def mirrored(m):
    """The motion mirrored through the body's sagittal (y-z) plane, at the root: x -> -x. Rotations about
    x stay, those about y and z change sign (M R M with M = diag(-1, 1, 1))."""
    skel, data = m.skeleton, m.channels.copy()
    chain = root_chain(skel)
    for j in chain.joints:
        for c in skel.joints[j].columns:
            ch = skel.channels[c]
            if (ch.kind == "translation" and ch.axis == "x") or (ch.kind == "rotation" and ch.axis in "yz"):
                data[:, c] = -data[:, c]
    return dataclasses.replace(m, channels=data)


FLIPS = {"velocity_x", "yaw_rate", "up_x", "lateral_y", "lateral_z"}


def walking_rig(tmp_path, convention: str, seed: int, turn: float, drift: float):
    """A generated rig (its sides mirror each other exactly) whose body root walks forward along a turning
    path, drifting sideways, with the rig's own sinusoidal wobble on every other channel."""
    m = fmdistance.read(rigs.write_rig(tmp_path / f"{convention}{seed}.bvh", rigs.CONVENTIONS[convention],
                                       seed=seed, frames=240))  # fmt: skip
    skel, data = m.skeleton, m.channels.copy()
    body = skel.joints[root_chain(skel).joints[-1]]
    col = {skel.channels[c].kind[0] + skel.channels[c].axis: c for c in body.columns}
    t = np.arange(m.n_frames) / m.fps
    yaw = turn * t
    data[:, col["tx"]] = np.cumsum(100 * np.sin(np.radians(yaw)) / m.fps) + drift * t
    data[:, col["tz"]] = np.cumsum(100 * np.cos(np.radians(yaw)) / m.fps)
    data[:, col["ry"]] += yaw
    return dataclasses.replace(m, channels=data)


@pytest.mark.parametrize("convention", ["mixamo", "suffix"])
@pytest.mark.parametrize(("turn", "drift"), [(20.0, 15.0), (-35.0, 0.0), (0.0, -25.0)])
def test_a_mirrored_walk_flips_its_lateral_terms(tmp_path, convention, turn, drift):
    m = walking_rig(tmp_path, convention, 1, turn, drift)
    lat = lateral_axis(m.skeleton, root_chain(m.skeleton), "y")
    assert lat is not None and lat.signed
    a = root_of(fmdistance.profile(m, skip_frames=0))
    b = root_of(fmdistance.profile(mirrored(m), skip_frames=0))
    for k in a:
        sign = -1.0 if k in FLIPS else 1.0
        assert b[k] == pytest.approx(sign * a[k], rel=1e-6, abs=1e-7), k
    assert abs(a["velocity_x"]) > 1.0 or abs(a["yaw_rate"]) > 1.0
    if turn:  # the rig's own wobble turns it a little too
        assert a["yaw_rate"] == pytest.approx(turn, abs=8.0)


def test_library_round_trip(tmp_path):
    paths = []
    for i, k in enumerate(["walk", "run", "wave", "walk", "run", "wave"]):
        paths.append(tmp_path / "takes" / f"{k}_{i}.bvh")
        paths[-1].parent.mkdir(exist_ok=True)
        fmdistance.io.writers.write_bvh(paths[-1], make_motion(k, seed=i))
    report = fmdistance.index_library([tmp_path / "takes"], tmp_path / "lib.fmd")
    assert report.indexed == 6
    t = fmdistance.open_library(tmp_path / "lib.fmd").table()
    assert all(h is not None and len(h) == 20 for h in t.meta["heading"])
    direct = ProfileTable.from_profiles([fmdistance.profile(p) for p in sorted(paths)])
    for name in ("plus-LOG-cons-nqua-norm", "plus-LIN-est-qua-unnorm"):
        a, ca = compute_features(t, name)
        b, cb = compute_features(direct, name)
        assert ca == cb
        np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-12)
        za = FMDistance(feature_set=name).fit(t).transform(t)
        zb = FMDistance(feature_set=name).fit(direct).transform(direct)
        np.testing.assert_allclose(za, zb, rtol=1e-7, atol=1e-9)


def snake_bvh(path, seed: int):
    """A chain of three joints: no two mirrored sides, so no heading."""
    rng = np.random.default_rng(seed)
    n = 60
    data = np.column_stack([np.cumsum(rng.normal(0, 1, (n, 3)), axis=0), rng.normal(0, 5, (n, 9)).cumsum(axis=0)])
    rot = "CHANNELS 3 Zrotation Xrotation Yrotation"
    text = (
        "HIERARCHY\nROOT Body\n{\n OFFSET 0 0 0\n CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation "
        f"Yrotation\n JOINT Mid\n {{\n  OFFSET 0 0 10\n  {rot}\n  JOINT Tail\n  {{\n   OFFSET 0 0 10\n   {rot}\n"
        "   End Site\n   {\n    OFFSET 0 0 10\n   }\n  }\n }\n}\n"
        f"MOTION\nFrames: {n}\nFrame Time: 0.0333333\n"
        + "\n".join(" ".join(f"{v:.4f}" for v in r) for r in data)
        + "\n"
    )
    path.write_text(text)
    return path


def test_a_rig_without_sides_gets_an_empty_root_block_with_a_note(tmp_path):
    ps = [fmdistance.profile(snake_bvh(tmp_path / f"s{k}.bvh", k)) for k in range(4)]
    assert all(p.heading is None for p in ps)
    fm = FMDistance(feature_set="plus-LOG-cons-nqua-norm").fit(ps)
    z = fm.transform(ps)
    blocks = blocks_of(fm.get_feature_names_out())
    assert np.all(z[:, blocks["ROOT"]] == 0) and any("ROOT block" in n for n in fm.notes_)
    assert np.abs(z[:, blocks["E"]]).sum() > 0 and np.abs(z[:, blocks["RPOS"]]).sum() > 0


def test_an_old_library_without_heading_asks_for_a_rebuild():
    t = random_table(4)
    t.meta.loc[1, "heading"] = None
    with pytest.raises(fmdistance.FMDistanceError, match="index the library again"):
        compute_features(t, "plus-LOG-cons-nqua-norm")


def test_library_heading_is_null_where_the_rig_has_no_sides(tmp_path):
    (tmp_path / "takes").mkdir()
    for k in range(3):
        snake_bvh(tmp_path / "takes" / f"s{k}.bvh", k)
    fmdistance.index_library([tmp_path / "takes"], tmp_path / "lib.fmd")
    t = fmdistance.open_library(tmp_path / "lib.fmd").table()
    assert t.meta["heading"].isna().all()
    fm = FMDistance(feature_set="plus-LOG-cons-nqua-norm").fit(t)
    assert any("ROOT block" in n for n in fm.notes_)
