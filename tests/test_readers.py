"""Readers: what BVH and ASF/AMC files may contain, and what the Motion says about them."""

from __future__ import annotations

import warnings

import fmdistance
import numpy as np
import pytest
from conftest import DATA, needs_cmu
from fmdistance.datasets import synthetic
from fmdistance.errors import AssumedValueWarning, FMDistanceError, FMDistanceWarning
from fmdistance.io.cmu import standard_skeleton
from fmdistance.io.writers import write_amc, write_bvh

BVH = """HIERARCHY
ROOT Hips
{{
\tOFFSET 0 0 0
\tCHANNELS 6 {root}
\tJOINT Bip01 L Thigh
\t{{
\t\tOFFSET 1.5 -2 0
\t\tCHANNELS 3 Xrotation Zrotation Yrotation
\t\tJOINT Knee
\t\t{{
\t\t\tOFFSET 0 -4 0
\t\t\tCHANNELS 0
\t\t\tEnd Site
\t\t\t{{
\t\t\t\tOFFSET 0 -4 0
\t\t\t}}
\t\t}}
\t}}
}}
MOTION
Frames: {n}
Frame Time: {ft}
"""


def bvh_text(n=8, ft="0.033333", root="Xposition Yposition Zposition Zrotation Xrotation Yrotation", rows=None):
    rows = rows if rows is not None else [" ".join(f"{(i + 1) * 0.5 + c:g}" for c in range(9)) for i in range(n)]
    return BVH.format(n=n, ft=ft, root=root) + "\n".join(rows) + "\n"


def test_bvh_structure_channels_and_orders(tmp_path):
    p = tmp_path / "a.bvh"
    p.write_text(bvh_text())
    m = fmdistance.read(p)
    assert m.n_frames == 8 and m.n_channels == 9
    assert [j.name for j in m.joints] == ["Hips", "Bip01 L Thigh", "Knee"]
    assert [j.parent for j in m.joints] == [None, 0, 1]
    assert m.joints[1].offset == (1.5, -2.0, 0.0)
    assert m.joints[0].rotation_order == "ZXY"
    assert m.joints[1].rotation_order == "XZY"
    assert m.joints[2].columns == () and m.joints[2].end_sites == ((0.0, -4.0, 0.0),)
    assert m.descriptors[3].name == "Hips.rz" and m.descriptors[3].kind == "rotation"
    assert m.descriptors[0].kind == "translation" and m.descriptors[0].axis == "x"
    np.testing.assert_array_equal(m.channels[0], np.arange(9) + 0.5)


def test_bvh_frame_time_snaps_and_keeps_raw(tmp_path):
    p = tmp_path / "a.bvh"
    p.write_text(bvh_text(ft="0.033333"))
    m = fmdistance.read(p)
    assert m.fps == 30.0 and m.fps_source == "file" and m.frame_time_raw == "0.033333"
    assert any("0.033333" in w for w in m.warnings)
    p.write_text(bvh_text(ft=".0083333"))
    assert fmdistance.read(p).fps == 120.0
    p.write_text(bvh_text(ft="0.0333667"))  # 29.97 fps is a real rate, not a truncation
    assert fmdistance.read(p).fps == pytest.approx(29.97, abs=1e-3)


def test_fps_argument_overrides_file(tmp_path):
    p = tmp_path / "a.bvh"
    p.write_text(bvh_text())
    m = fmdistance.read(p, fps=60)
    assert m.fps == 60 and m.fps_source == "argument"
    assert any("overrides" in w for w in m.warnings)
    with pytest.raises(FMDistanceError, match="positive"):
        fmdistance.read(p, fps=-1)


def test_bvh_rotation_first_root_crlf_tabs_and_scientific(tmp_path):
    rows = ["1e0\t2E+0  3.0e-1 4 5 6 7 8 9", "-1.5e-3 2 3 4 5 6 7 8 9"] * 4
    text = bvh_text(root="Zrotation Xrotation Yrotation Xposition Yposition Zposition", rows=rows)
    p = tmp_path / "a.bvh"
    p.write_bytes(text.replace("\n", "\r\n").encode())
    m = fmdistance.read(p)
    assert m.joints[0].rotation_order == "ZXY"
    assert m.descriptors[0].kind == "rotation" and m.descriptors[3].kind == "translation"
    assert m.channels[0, 2] == 0.3 and m.channels[1, 0] == -0.0015


def test_bvh_frame_count_off_by_one_warns(tmp_path):
    p = tmp_path / "a.bvh"
    rows = [" ".join(["1"] * 9)] * 7
    p.write_text(bvh_text(n=8, rows=rows))
    with pytest.warns(FMDistanceWarning, match="declares 8 frames"):
        m = fmdistance.read(p)
    assert m.n_frames == 7


def test_write_read_roundtrip_bvh_and_amc(tmp_path):
    m = synthetic.make_motion("run", seed=2, seconds=1.0)
    write_bvh(tmp_path / "r.bvh", m)
    from fmdistance.io.cmu import asf_text

    (tmp_path / "09.asf").write_text(asf_text(name="fmdistance-synthetic"))
    write_amc(tmp_path / "09_01.amc", m)
    b = fmdistance.read(tmp_path / "r.bvh")
    a = fmdistance.read(tmp_path / "09_01.amc", fps=120)
    np.testing.assert_allclose(a.channels, m.channels, atol=1e-6)
    pa, pb = fmdistance.profile(a), fmdistance.profile(b)
    # same take: the same energies per joint, whatever the format
    ja, jb = pa.joint_energies("quaternion"), pb.joint_energies("quaternion")
    for joint, e in ja.items():
        assert jb[joint] == pytest.approx(e, rel=1e-6, abs=1e-6)
    # in file units: the ASF written here is the standard body, not the take's own size (lengths are in
    # each rig's body heights)
    assert pa.root_horizontal * pa.body_height**2 == pytest.approx(pb.root_horizontal * pb.body_height**2, rel=1e-9)


def test_amc_variants_comments_crlf_radians(tmp_path):
    from fmdistance.io.cmu import asf_text

    (tmp_path / "07.asf").write_text(asf_text().replace("angle deg", "angle rad"))
    m = synthetic.make_motion("walk", seed=1, seconds=0.5)
    rad = m.channels.copy()
    rot = np.array([c.kind == "rotation" for c in m.descriptors])
    rad[:, rot] = np.radians(rad[:, rot])
    lines = ["# comment", "#!OML:ASF x"]
    for i, row in enumerate(rad, start=1):
        lines.append(str(i))
        for j in m.joints:
            if j.columns:
                lines.append(j.name + " " + " ".join(f"{v:.12g}" for v in row[list(j.columns)]))
    (tmp_path / "07_01.amc").write_bytes(("\r\n".join(lines) + "\r\n").encode())
    a = fmdistance.read(tmp_path / "07_01.amc")
    assert a.skeleton.angle_unit == "rad" and a.fps_source == "assumed" and a.fps == 120
    # the angles are the point here: in file units (the standard ASF is not the take's own body size)
    pa = fmdistance.profile(tmp_path / "07_01.amc", time_base="paper")
    pm = fmdistance.profile(m, time_base="paper")
    np.testing.assert_allclose(pa.euler, pm.euler, rtol=1e-6, atol=1e-6)
    # an explicit :DEGREES in the AMC wins over the ASF's unit
    lines.insert(2, ":DEGREES")
    deg_lines = lines[:3]
    for i, row in enumerate(m.channels, start=1):
        deg_lines.append(str(i))
        for j in m.joints:
            if j.columns:
                deg_lines.append(j.name + " " + " ".join(f"{v:.12g}" for v in row[list(j.columns)]))
    (tmp_path / "07_02.amc").write_text("\n".join(deg_lines))
    pd_ = fmdistance.profile(tmp_path / "07_02.amc", time_base="paper")
    assert pd_.skeleton.angle_unit == "deg"
    np.testing.assert_allclose(pd_.euler, pm.euler, rtol=1e-6, atol=1e-6)


def test_amc_without_asf_uses_standard_cmu_layout(tmp_path):
    m = synthetic.make_motion("kick", seed=0, seconds=0.5)
    write_amc(tmp_path / "take.amc", m)
    with pytest.warns(AssumedValueWarning, match="standard CMU"):
        a = fmdistance.read(tmp_path / "take.amc")
    assert a.skeleton.channel_names == standard_skeleton().skeleton.channel_names
    assert a.n_channels == 62


def test_profile_streaming_equals_profile_of_motion(tmp_path):
    path = synthetic.write_demo_take(tmp_path / "w.bvh", "walk", seed=4)
    a = fmdistance.profile(path, curves=True)
    b = fmdistance.profile(fmdistance.read(path), curves=True)
    np.testing.assert_array_equal(a.euler, b.euler)
    np.testing.assert_array_equal(a.quaternion, b.quaternion)
    np.testing.assert_array_equal(a.curves_euler, b.curves_euler)
    assert a.curves_euler.shape == (a.n_frames - a.filter_frames, 62)
    assert np.allclose(a.curves_euler.mean(axis=0), a.euler)


def test_profile_length_independent_and_up_axis(tmp_path):
    m = synthetic.make_motion("walk", seed=0, seconds=8.0)
    half = fmdistance.Motion(m.channels[: m.n_frames // 2], m.skeleton, m.fps, "argument")
    full, part = fmdistance.profile(m), fmdistance.profile(half)
    # a steady walk has about the same energy in each half: the profile does not grow with length
    assert np.log1p(part.euler).sum() == pytest.approx(np.log1p(full.euler).sum(), rel=0.05)
    z = fmdistance.profile(m, up_axis="z")
    assert z.root_vertical == pytest.approx(full.root_translation["z"])
    assert z.root_horizontal == pytest.approx(full.root_translation["x"] + full.root_translation["y"])
    with pytest.raises(FMDistanceError, match="up_axis"):
        fmdistance.profile(m, up_axis="w")


@pytest.mark.parametrize("where", [0, 50, -1])
@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_values_in_a_motion_are_refused(where, bad):
    m = synthetic.make_motion("wave", seed=0, seconds=1.0)
    m.channels[where, 7] = bad
    with pytest.raises(FMDistanceError, match="non-finite"):
        fmdistance.profile(m)


def test_radian_and_degree_motions_give_the_same_profile():
    m = synthetic.make_motion("punch", seed=3, seconds=1.0)
    rad = m.channels.copy()
    rot = np.array([c.kind == "rotation" for c in m.descriptors])
    rad[:, rot] = np.radians(rad[:, rot])
    sk = m.skeleton
    mr = fmdistance.Motion(rad, fmdistance.Skeleton(sk.joints, sk.channels, "rad"), m.fps, "argument")
    np.testing.assert_allclose(fmdistance.profile(mr).euler, fmdistance.profile(m).euler, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(
        fmdistance.profile(mr).quaternion, fmdistance.profile(m).quaternion, rtol=1e-9, atol=1e-9
    )


@needs_cmu
def test_cmu_files_read_as_expected():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        a = fmdistance.read(DATA / "asfamc/02/02_01.amc")
    b = fmdistance.read(DATA / "bvh/02/02_01.bvh")
    assert (a.n_channels, b.n_channels) == (62, 96)
    assert a.n_frames + 1 == b.n_frames  # the BVH adds a T-pose frame
    assert b.fps == 120 and b.fps_source == "file"
    assert a.fps_source == "assumed"
    assert a.skeleton.length_scale == 0.45
    np.testing.assert_allclose(a.channels[0, :3], b.channels[1, :3], atol=1e-4)
