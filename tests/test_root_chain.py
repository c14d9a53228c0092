"""The moving root: root energies from the body's world position on any rig (issue 7, section 2)."""

from __future__ import annotations

import fmdistance
import numpy as np
import pytest
from fmdistance.rig import root_chain

FPS = 60.0
N = 240


def _rz(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])


def _rx(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[1.0, 0, 0], [0, c, -s], [0, s, c]])


def _ry(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0, s], [0, 1.0, 0], [-s, 0, c]])


def body_motion(seed=0):
    """World position (N, 3) of the hips, and joint angles (N, 3) for the hips and each limb joint."""
    rng = np.random.default_rng(seed)
    t = np.arange(N) / FPS
    pos = np.column_stack([120 * t + 3 * np.sin(7 * t), 90 + 4 * np.sin(2 * np.pi * 2 * t), 20 * np.sin(0.7 * t)])
    angles = {j: 25 * np.sin(2 * np.pi * 1.3 * t[:, None] + rng.uniform(0, 6, 3)) for j in ("hips", "l", "r", "s")}
    return pos, angles


BODY = """\t{pad}JOINT LeftUpLeg
{pad}\t{{
{pad}\t\tOFFSET 10 0 0
{pad}\t\tCHANNELS 3 Zrotation Xrotation Yrotation
{pad}\t\tEnd Site
{pad}\t\t{{
{pad}\t\t\tOFFSET 0 -40 0
{pad}\t\t}}
{pad}\t}}
{pad}\tJOINT RightUpLeg
{pad}\t{{
{pad}\t\tOFFSET -10 0 0
{pad}\t\tCHANNELS 3 Zrotation Xrotation Yrotation
{pad}\t\tEnd Site
{pad}\t\t{{
{pad}\t\t\tOFFSET 0 -40 0
{pad}\t\t}}
{pad}\t}}
{pad}\tJOINT Spine
{pad}\t{{
{pad}\t\tOFFSET 0 10 0
{pad}\t\tCHANNELS 3 Zrotation Xrotation Yrotation
{pad}\t\tEnd Site
{pad}\t\t{{
{pad}\t\t\tOFFSET 0 40 0
{pad}\t\t}}
{pad}\t}}
"""


def hips_block(pad: str, kw: str, channels: str) -> str:
    head = f"{pad}{kw} Hips\n{pad}{{\n{pad}\tOFFSET 0 0 0\n{pad}\tCHANNELS {channels}\n"
    return head + BODY.format(pad=pad) + f"{pad}}}\n"


def write(path, hierarchy: str, rows: np.ndarray) -> str:
    text = "HIERARCHY\n" + hierarchy + f"MOTION\nFrames: {len(rows)}\nFrame Time: {1 / FPS:.8f}\n"
    text += "\n".join(" ".join(f"{v:.6f}" for v in r) for r in rows) + "\n"
    path.write_text(text)
    return str(path)


SIX = "6 Xposition Yposition Zposition Zrotation Xrotation Yrotation"


def limb_columns(angles):
    return np.hstack([angles["hips"], angles["l"], angles["r"], angles["s"]])


@pytest.fixture
def reference(tmp_path):
    pos, angles = body_motion()
    rows = np.hstack([pos, limb_columns(angles)])
    return fmdistance.profile(write(tmp_path / "plain.bvh", hips_block("", "ROOT", SIX), rows))


def assert_same_root(p, ref):
    assert p.body_root == "Hips"
    for a in "xyz":
        assert p.root_translation[a] == pytest.approx(ref.root_translation[a], rel=1e-6, abs=1e-6)
    assert p.root_horizontal == pytest.approx(ref.root_horizontal, rel=1e-6)
    assert p.root_vertical == pytest.approx(ref.root_vertical, rel=1e-6)
    assert ref.root_horizontal > 1000  # the take does travel


def test_plain_hips_root(reference):
    assert reference.root_chain == ("Hips",)
    assert reference.root_horizontal > reference.root_vertical > 0


@pytest.mark.parametrize("static", [(0, 0, 0, 0, 0, 0), (5, 0, -3, 0, 0, 0)])
def test_static_top_node_with_six_channels(tmp_path, reference, static):
    pos, angles = body_motion()
    hier = f"ROOT Reference\n{{\n\tOFFSET 0 0 0\n\tCHANNELS {SIX}\n" + hips_block("\t", "JOINT", SIX) + "}\n"
    rows = np.hstack([np.tile(static, (N, 1)), pos - np.array(static[:3]), limb_columns(angles)])
    p = fmdistance.profile(write(tmp_path / "ref.bvh", hier, rows))
    assert p.root_chain == ("Reference", "Hips")
    assert_same_root(p, reference)
    # the top node's own channels carry nothing
    assert p.euler[:3].max() == 0.0


def test_armature_without_channels(tmp_path, reference):
    pos, angles = body_motion()
    hier = "ROOT Armature\n{\n\tOFFSET 0 0 0\n\tCHANNELS 0\n" + hips_block("\t", "JOINT", SIX) + "}\n"
    p = fmdistance.profile(write(tmp_path / "arm.bvh", hier, np.hstack([pos, limb_columns(angles)])))
    assert p.root_chain == ("Armature", "Hips")
    assert_same_root(p, reference)


def test_top_node_with_a_constant_rotation(tmp_path, reference):
    """A Z-up scene root (rotated -90 degrees about x) above a Y-up body."""
    pos, angles = body_motion()
    r = _rx(np.radians(-90))
    local = pos @ r  # r^T p for each row: the hips position in the rotated frame
    hier = (
        "ROOT Scene\n{\n\tOFFSET 0 0 0\n\tCHANNELS 3 Zrotation Xrotation Yrotation\n"
        + hips_block("\t", "JOINT", SIX)
        + "}\n"
    )
    rows = np.hstack([np.tile([0.0, -90.0, 0.0], (N, 1)), local, limb_columns(angles)])
    p = fmdistance.profile(write(tmp_path / "scene.bvh", hier, rows))
    assert p.root_chain == ("Scene", "Hips")
    assert_same_root(p, reference)


def test_root_motion_on_a_top_bone(tmp_path, reference):
    """Unreal-style: the top bone carries the ground trajectory and the heading, the pelvis the rest."""
    pos, angles = body_motion()
    t = np.arange(N) / FPS
    yaw = 40 * np.sin(0.9 * t)
    ground = np.column_stack([pos[:, 0], np.zeros(N), pos[:, 2]])
    local = np.array([_ry(np.radians(y)).T @ (p - g) for y, p, g in zip(yaw, pos, ground, strict=True)])
    hier = (
        "ROOT root\n{\n\tOFFSET 0 0 0\n\tCHANNELS 4 Xposition Yposition Zposition Yrotation\n"
        + hips_block("\t", "JOINT", SIX)
        + "}\n"
    )
    rows = np.hstack([ground, yaw[:, None], local, limb_columns(angles)])
    p = fmdistance.profile(write(tmp_path / "ue.bvh", hier, rows))
    assert p.root_chain == ("root", "Hips")
    assert_same_root(p, reference)


def test_a_translating_root_with_a_rotation_only_chain_stops_at_the_root(tmp_path):
    hier = (
        "ROOT Body\n{\n\tOFFSET 0 0 0\n\tCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n"
        "\tJOINT Tail1\n\t{\n\t\tOFFSET 0 0 -10\n\t\tCHANNELS 1 Yrotation\n"
        "\t\tJOINT Tail2\n\t\t{\n\t\t\tOFFSET 0 0 -10\n\t\t\tCHANNELS 1 Yrotation\n"
        "\t\t\tEnd Site\n\t\t\t{\n\t\t\t\tOFFSET 0 0 -10\n\t\t\t}\n\t\t}\n\t}\n}\n"
    )
    rows = np.column_stack([np.arange(N) * 1.0, np.zeros((N, 5)), 30 * np.sin(np.arange(N) / 5), np.zeros(N)])
    p = fmdistance.profile(write(tmp_path / "tail.bvh", hier, rows))
    assert p.root_chain == ("Body",)
    assert p.root_horizontal == pytest.approx(FPS**2, rel=1e-9)


def test_motion_and_file_paths_agree(tmp_path, reference):
    pos, angles = body_motion()
    hier = "ROOT Armature\n{\n\tOFFSET 1 2 3\n\tCHANNELS 0\n" + hips_block("\t", "JOINT", SIX) + "}\n"
    path = write(tmp_path / "arm.bvh", hier, np.hstack([pos, limb_columns(angles)]))
    from_file = fmdistance.profile(path)
    from_motion = fmdistance.profile(fmdistance.read(path))
    assert root_chain(from_motion.skeleton).names == from_file.root_chain
    np.testing.assert_allclose(from_motion.root_energy, from_file.root_energy, rtol=1e-12)
    np.testing.assert_allclose(from_motion.root_mean, from_file.root_mean, rtol=1e-12)
    np.testing.assert_allclose(from_file.root_mean, pos.mean(axis=0) + [1, 2, 3], rtol=1e-3)
    assert "Armature -> Hips" in root_chain(from_motion.skeleton).describe()


def test_the_library_and_the_root_features_use_the_body_root(tmp_path, reference):
    """A library of a static-top-node rig: 61 and 31 get the body's root energy, not the top node's zeros."""
    pos, angles = body_motion()
    hier = f"ROOT Reference\n{{\n\tOFFSET 0 0 0\n\tCHANNELS {SIX}\n" + hips_block("\t", "JOINT", SIX) + "}\n"
    rows = np.hstack([np.zeros((N, 6)), pos, limb_columns(angles)])
    folder = tmp_path / "takes"
    folder.mkdir()
    write(folder / "ref.bvh", hier, rows)
    write(folder / "ref2.bvh", hier, rows * np.r_[np.ones(6), [1.5, 1.0, 1.5], np.ones(12)])
    fmdistance.index_library([folder], tmp_path / "lib.fmd")
    table = fmdistance.open_library(tmp_path / "lib.fmd").table()
    assert set(table.meta["body_root"]) == {"Hips"}
    from fmdistance.features import compute_features

    x, cols = compute_features(table, "61-LIN-cons-nqua-unnorm")
    h = cols.index("root_horizontal")
    i = int(np.flatnonzero(table.meta["name"] == "ref")[0])
    assert x[i, h] == pytest.approx(reference.root_horizontal, rel=1e-6)
