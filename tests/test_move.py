"""The move sets (features/_move.py): ROM and CAD against a from-first-principles NumPy version."""

from __future__ import annotations

import fmdistance
import naive
import numpy as np
import pytest
import rigs
from fmdistance.datasets.synthetic import make_motion
from fmdistance.features import MOVE_SETS, POSE_SETS, compute_features, parse_feature_set
from fmdistance.features._bodymap import _cached
from fmdistance.features._move import PARTS, angular_spread, part_of
from fmdistance.features._plus import blocks_of
from fmdistance.motion import Motion
from fmdistance.profile import profile_spec
from fmdistance.rig import root_chain
from scipy.spatial.transform import Rotation


def frame_rotations(m: Motion) -> dict[str, np.ndarray]:
    """Each rotating joint's (n, 3, 3) local rotations, from its Euler channels by scipy (intrinsic, in order)."""
    skel = m.skeleton
    out = {}
    for j in skel.joints:
        if not j.rotation_order:
            continue
        by_axis = {skel.channels[c].axis: c for c in j.columns if skel.channels[c].kind == "rotation"}
        angles = m.channels[:, [by_axis[a.lower()] for a in j.rotation_order]]
        if skel.angle_unit == "rad":
            angles = np.degrees(angles)
        out[j.name] = Rotation.from_euler(j.rotation_order.upper(), angles, degrees=True).as_matrix()
    return out


def spread_by_frames(r: np.ndarray) -> float:
    """``2 mean_t (1 - cos angle(Q^T R_t))`` in deg^2 of (n, 3, 3) rotations, ``Q`` their chordal mean by scipy
    (the rotation nearest the mean matrix: Markley's quaternion average, not an SVD of it)."""
    q = Rotation.from_matrix(r).mean().as_matrix()
    return float(2.0 * np.mean(1.0 - np.cos(Rotation.from_matrix(q.T @ r).magnitude()))) * (180 / np.pi) ** 2


def reference_parts(m: Motion) -> tuple[list[str], np.ndarray, np.ndarray, np.ndarray]:
    """(joints, their spreads, each part's Euler energy, each part's spread) from the frames: each joint's
    spread by :func:`spread_by_frames` (deg^2), its energies by the NumPy profile."""
    skel = m.skeleton
    chain = set(root_chain(skel).names)
    rot = {k: v for k, v in frame_rotations(m).items() if k not in chain}
    joints = list(rot)
    s2 = np.array([spread_by_frames(rot[j]) for j in joints])
    rotation, scale, jts = profile_spec(skel)
    ref = naive.profile(m.channels, rotation, scale, jts, 1.0 / m.fps)
    bm = _cached(skel, ())
    e_part, s_part = np.zeros(len(PARTS)), np.zeros(len(PARTS))
    for i, c in enumerate(skel.channels):
        pl = bm.placements.get(c.joint)
        if c.kind == "rotation" and c.joint not in chain and pl is not None:
            part = part_of(pl.upper_lower, pl.limb_trunk, pl.side)
            if part is not None:
                e_part[PARTS.index(part)] += ref["euler"][i]
    for j, s in zip(joints, s2, strict=True):
        pl = bm.placements.get(j)
        part = None if pl is None else part_of(pl.upper_lower, pl.limb_trunk, pl.side)
        if part is not None:
            s_part[PARTS.index(part)] += s
    return joints, s2, e_part, s_part


def reference_move(s2, e_part, s_part, log: bool) -> tuple[np.ndarray, np.ndarray]:
    """(ROM, CAD): the spreads' f minus their mean; per part sqrt(energy / spread) in rad/s, f of it."""
    f = np.log1p(s2) if log else s2
    rom = f - f.mean()
    w = np.where(s_part > 1e-9, np.sqrt(e_part / np.where(s_part > 1e-9, s_part, 1.0)), 0.0)
    return rom, np.log1p(w) if log else w


def test_the_family_has_16_names_parsed_as_plus():
    assert len(MOVE_SETS) == 16 and all(n.startswith("move-") for n in MOVE_SETS)
    assert [n[4:] for n in MOVE_SETS] == [n[4:] for n in POSE_SETS]
    spec = parse_feature_set("move-LOG-cons-nqua-unnorm")
    assert spec.family == "move" and spec.kind == "plus" and not spec.in_paper


def test_angular_spread_is_twice_the_mean_of_one_minus_cos():
    rng = np.random.default_rng(1)
    centre = Rotation.random(random_state=2).as_matrix()
    for scale in (0.05, 0.4, 1.0):
        r = centre @ Rotation.from_rotvec(rng.normal(0, scale, (400, 3))).as_matrix()
        np.testing.assert_allclose(angular_spread(r.mean(axis=0)), spread_by_frames(r), rtol=1e-6)
        if scale == 0.05:  # small angles: the mean squared angle itself
            np.testing.assert_allclose(angular_spread(r.mean(axis=0)), np.mean(np.degrees(
                Rotation.from_matrix(centre.T @ r).magnitude()) ** 2), rtol=0.02)  # fmt: skip
    assert angular_spread(np.eye(3)) == 0.0


@pytest.mark.parametrize("convention", ["mixamo", "smpl"])
def test_rom_and_cad_match_the_reference_on_random_rigs(tmp_path, convention):
    path = rigs.write_rig(tmp_path / f"{convention}.bvh", rigs.CONVENTIONS[convention], seed=1, frames=60)
    m = fmdistance.read(path)
    p = fmdistance.profile(path, skip_frames=0)
    joints, s2, e_part, s_part = reference_parts(m)
    for log in (True, False):
        x, cols = compute_features([p], f"move-{'LOG' if log else 'LIN'}-cons-nqua-unnorm")
        blocks = blocks_of(cols)
        assert list(blocks) == ["E", "RPOS", "ROOT", "PM", "CT", "ROM", "CAD"]
        rom, cad = reference_move(s2, e_part, s_part, log)
        assert [c.split("/", 1)[1] for c in np.array(cols)[blocks["ROM"]]] == joints
        assert [c.split("/", 1)[1] for c in np.array(cols)[blocks["CAD"]]] == list(PARTS)
        np.testing.assert_allclose(x[0, blocks["ROM"]], rom, rtol=1e-6, atol=1e-6)
        np.testing.assert_allclose(x[0, blocks["CAD"]], cad, rtol=1e-6, atol=1e-9)
        assert np.count_nonzero(cad) >= 4  # the random takes move every part


def swinging_knee(freq: float, amp: float) -> Motion:
    """A held pose whose left knee alone swings as ``amp sin(2 pi freq t)`` degrees about its own axis."""
    m = make_motion("walk", seed=0, seconds=4.0, glitches=False)
    x = np.zeros_like(m.channels)
    t = np.arange(m.n_frames) / m.fps
    c = next(i for i, ch in enumerate(m.skeleton.channels) if ch.joint == "ltibia" and ch.kind == "rotation")
    x[:, c] = amp * np.sin(2 * np.pi * freq * t)
    return Motion(channels=x, skeleton=m.skeleton, fps=m.fps, fps_source="argument")


@pytest.mark.parametrize(("freq", "amp"), [(0.8, 25.0), (1.2, 10.0)])
def test_cad_is_the_swing_frequency_whatever_its_amplitude(freq, amp):
    p = fmdistance.profile(swinging_knee(freq, amp), keep_leading_frames=True)
    x, cols = compute_features([p], "move-LIN-cons-nqua-unnorm")
    cad = dict(zip([c.split("/", 1)[1] for c in np.array(cols)[blocks_of(cols)["CAD"]]], x[0, blocks_of(cols)["CAD"]],
                   strict=True))  # fmt: skip
    # the 40 ms Gaussian derivative passes 1 Hz at 0.97 of its amplitude: within 5 % of 2 pi f
    np.testing.assert_allclose(cad["lleg"], 2 * np.pi * freq, rtol=0.05)
    assert cad["trunk"] == cad["larm"] == cad["rarm"] == cad["rleg"] == 0.0  # still parts
    rom = x[0, blocks_of(cols)["ROM"]]
    names = [c.split("/", 1)[1] for c in np.array(cols)[blocks_of(cols)["ROM"]]]
    assert abs(rom.mean()) < 1e-9 and names[int(np.argmax(rom))] == "ltibia"


def test_across_rigs_the_blocks_use_the_canonical_joints(tmp_path):
    paths = [rigs.write_rig(tmp_path / f"{c}.bvh", rigs.CONVENTIONS[c], seed=2, frames=120) for c in ("mixamo", "smpl")]
    profiles = [fmdistance.profile(pth, skip_frames=0) for pth in paths]
    x, cols = compute_features(profiles, "move-LOG-cons-nqua-unnorm")
    blocks = blocks_of(cols)
    rpos = list(dict.fromkeys(c.split("/", 1)[1].rsplit(".", 1)[0] for c in np.array(cols)[blocks["RPOS"]]))
    assert [c.split("/", 1)[1] for c in np.array(cols)[blocks["ROM"]]] == rpos
    assert np.all(np.isfinite(x)) and np.allclose(x[:, blocks["ROM"]].mean(axis=1), 0.0)
