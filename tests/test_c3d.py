"""C3D marker files (the optional extra ``fmdistance[c3d]``): files are written here with ezc3d, with
gaps and in mm and m, and their energies checked against the NumPy reference in tests/naive.py."""

from __future__ import annotations

import gzip
import shutil
import sys
from pathlib import Path

import fmdistance
import naive
import numpy as np
import pytest
from fmdistance import errors as E
from fmdistance.cli import main
from fmdistance.features import FeatureSetError, compute_features
from fmdistance.io.c3d import have_ezc3d

needs_ezc3d = pytest.mark.skipif(
    not have_ezc3d(), reason="ezc3d is not installed (the optional extra: pip install 'fmdistance[c3d]')"
)


def marker_motion(n=300, markers=4, fps=100.0, seed=0):
    """Positions in metres (frames, markers, 3): a body walking along x, z up, markers bobbing."""
    rng = np.random.default_rng(seed)
    t = np.arange(n)[:, None] / fps
    xyz = np.empty((n, markers, 3))
    for i in range(markers):
        f = rng.uniform(0.5, 2.0, 3)
        xyz[:, i, 0] = 1.1 * t[:, 0] + 0.05 * np.sin(2 * np.pi * f[0] * t[:, 0]) + 0.1 * i
        xyz[:, i, 1] = 0.3 * i + 0.04 * np.sin(2 * np.pi * f[1] * t[:, 0])
        xyz[:, i, 2] = 0.2 + 0.4 * i + 0.03 * np.sin(2 * np.pi * f[2] * t[:, 0])
    return xyz


def write_c3d(path: Path, xyz_m, labels, *, fps=100.0, unit="mm", gaps=None, residual_gaps=None, zero_gaps=None,
              y_screen=None, params=None) -> Path:  # fmt: skip
    """Writes marker positions given in metres as a C3D in ``unit``; gaps are (frame slice, marker)
    written as NaN, as residual -1 or as exact zeros."""
    import ezc3d

    scale = {"mm": 1000.0, "m": 1.0, "cm": 100.0}[unit]
    n, k, _ = xyz_m.shape
    pts = np.ones((4, k, n))
    pts[:3] = (xyz_m * scale).transpose(2, 1, 0)
    residuals = np.zeros((1, k, n))
    for sl, m in gaps or []:
        pts[:3, m, sl] = np.nan
    for sl, m in residual_gaps or []:
        residuals[0, m, sl] = -1.0
    for sl, m in zero_gaps or []:
        pts[:3, m, sl] = 0.0
    c = ezc3d.c3d()
    c["parameters"]["POINT"]["RATE"]["value"] = [fps]
    c["parameters"]["POINT"]["LABELS"]["value"] = tuple(labels)
    c.add_parameter("POINT", "UNITS", unit)
    if y_screen:
        c.add_parameter("POINT", "Y_SCREEN", y_screen)
    for name, value in (params or {}).items():
        c.add_parameter("POINT", name, value)
    c["data"]["points"] = pts
    c["data"]["meta_points"] = {"residuals": residuals, "camera_masks": np.zeros((7, k, n), dtype=bool)}
    c.write(str(path))
    return path


def reference(xyz_m, gaps_mask, order, fps):
    """The reference energies of positions (metres) with gaps, markers in ``order``, and the positions."""
    x = xyz_m[:, order, :].copy()
    x[gaps_mask[:, order]] = np.nan
    return naive.gap_energy(x.reshape(len(x), -1), 1.0 / fps), x.reshape(len(x), -1)


@needs_ezc3d
def test_read_labels_units_rate_and_axes(tmp_path):
    xyz = marker_motion(markers=5)
    labels = ["Bob:RASI", "Bob:LASI", "Bob:HEAD", "*3", "Bob:LKneeAngles"]
    path = write_c3d(tmp_path / "walk.c3d", xyz, labels, params={"ANGLES": "Bob:LKneeAngles"})
    m = fmdistance.read(path)
    assert m.format == "c3d" and m.skeleton.joint_names == ["markers", "HEAD", "LASI", "RASI"]
    assert m.skeleton.channel_names[:3] == ["HEAD.tx", "HEAD.ty", "HEAD.tz"]
    assert (m.fps, m.fps_source, m.fps_detail) == (100.0, "file", "POINT:RATE")
    assert m.metadata["subject"] == "Bob" and m.metadata["unit"] == "mm"
    assert m.up_axis == "z" and any("z assumed" in w for w in m.warnings)
    assert any("model output" in w for w in m.warnings) and any("unlabelled" in w for w in m.warnings)
    # positions in metres whatever the file's unit: HEAD is the file's third point
    np.testing.assert_allclose(m.channels[:, :3], xyz[:, 2, :], atol=1e-6)
    up_y = fmdistance.read(write_c3d(tmp_path / "y.c3d", xyz[:, :2], ["A", "B"], y_screen="+Y"))
    assert up_y.up_axis == "y" and up_y.metadata["up_from"] == "POINT:Y_SCREEN"
    assert not m.allow_gaps or not np.isnan(m.channels).any()


@needs_ezc3d
def test_gaps_are_not_velocities(tmp_path):
    xyz = marker_motion(markers=4)
    n = len(xyz)
    gaps = [(slice(40, 55), 1)]
    residual_gaps = [(slice(100, 103), 2), (slice(250, 300), 2)]
    zero_gaps = [(slice(0, 4), 3), (slice(200, 202), 3)]
    labels = ["D", "C", "B", "A"]  # stored in reverse: the reader sorts them
    path = write_c3d(tmp_path / "gaps.c3d", xyz, labels, gaps=gaps, residual_gaps=residual_gaps, zero_gaps=zero_gaps)
    mask = np.zeros((n, 4), dtype=bool)
    for sl, m in gaps + residual_gaps + zero_gaps:
        mask[sl, m] = True
    order = [3, 2, 1, 0]  # A, B, C, D
    _, x = reference(xyz, mask, order, 100.0)
    m = fmdistance.read(path)
    np.testing.assert_array_equal(np.isnan(m.channels), np.isnan(x))
    np.testing.assert_allclose(m.channels, x, atol=1e-6)  # C3D stores float32
    ref = naive.gap_energy(m.channels, 0.01)
    assert m.allow_gaps and any(w.startswith("gaps: 3 of 4 markers") for w in m.warnings)
    p = fmdistance.profile(path, curves=True)
    np.testing.assert_allclose(p.euler, ref, rtol=1e-9, atol=1e-15)
    np.testing.assert_allclose(p.quaternion, ref, rtol=1e-9, atol=1e-15)
    np.testing.assert_allclose(p.missing, np.repeat(mask[:, order].mean(axis=0), 3))
    # curves: NaN where a velocity's M + 1 frames are not all present
    c = 2 * 3  # marker C (the file's second point) has the NaN gap at frames 40..54
    w = p.filter_frames
    assert np.isnan(p.curves_euler[40 - w : 55, c : c + 3]).all()
    assert np.isfinite(p.curves_euler[[39 - w, 55], c : c + 3]).all() and np.isfinite(p.curves_euler[:, 9:12]).all()
    # filling the gap by interpolation would have made other numbers
    filled = xyz[:, order].reshape(n, -1).copy()
    assert not np.allclose(naive.gap_energy(filled, 0.01)[3:], ref[3:], rtol=1e-6)
    # the motion and the path give the same profile
    q = fmdistance.profile(m)
    np.testing.assert_array_equal(q.euler, p.euler)
    assert p.root_horizontal == 0.0  # the virtual root does not move: marker sets carry the motion


@needs_ezc3d
def test_mm_and_m_files_have_equal_energies(tmp_path):
    xyz = marker_motion(markers=3, seed=2)
    a = fmdistance.profile(write_c3d(tmp_path / "mm.c3d", xyz, ["A", "B", "C"], unit="mm"))
    b = fmdistance.profile(write_c3d(tmp_path / "m.c3d", xyz, ["A", "B", "C"], unit="m"))
    c = fmdistance.profile(write_c3d(tmp_path / "cm.c3d", xyz, ["A", "B", "C"], unit="cm"))
    np.testing.assert_allclose(a.euler, b.euler, rtol=1e-6)
    np.testing.assert_allclose(c.euler, b.euler, rtol=1e-6)
    assert a.skeleton.signature == b.skeleton.signature
    ref = naive.gap_energy(fmdistance.read(tmp_path / "m.c3d").channels, 0.01)
    np.testing.assert_allclose(b.euler, ref, rtol=1e-9)
    assert a.skeleton.length_unit == "m (file: mm)"


@needs_ezc3d
def test_marker_feature_sets(tmp_path):
    labels = ["A", "B", "C"]
    slow = fmdistance.profile(write_c3d(tmp_path / "slow.c3d", marker_motion(markers=3) * 0.5, labels))
    fast = fmdistance.profile(write_c3d(tmp_path / "fast.c3d", marker_motion(markers=3, seed=1) * 2, labels))
    x, cols = compute_features([slow, fast], "M-LOG-unnorm")
    assert cols == ["A.horizontal", "A.vertical", "B.horizontal", "B.vertical", "C.horizontal", "C.vertical"]
    e = slow.euler.reshape(3, 3)
    np.testing.assert_allclose(x[0], np.log1p(np.c_[e[:, 0] + e[:, 1], e[:, 2]]).ravel())
    assert np.all(x[1] > x[0])
    lin, _ = compute_features([slow], "M-LIN-norm")
    np.testing.assert_allclose(lin[0], np.expm1(x[0]))
    with pytest.raises(FeatureSetError, match="no rotation channels.*M-LOG-norm"):
        compute_features([slow], "61-LOG-cons-nqua-norm")
    from fmdistance.features import FMDistance

    fm = FMDistance(feature_set="M-LOG-norm").fit([slow, fast])
    assert fm.transform([fast]).shape == (1, 6) and fm.skeleton_signature_ == slow.skeleton.signature


@needs_ezc3d
def test_a_marker_never_present_long_enough(tmp_path):
    xyz = marker_motion(markers=2)
    gaps = [(slice(i, i + 1), 1) for i in range(0, 300, 4)]  # at most 3 frames in a row
    for time_base in ("seconds", "paper"):
        p = fmdistance.profile(write_c3d(tmp_path / "flicker.c3d", xyz, ["A", "B"], gaps=gaps), time_base=time_base)
        assert np.all(p.euler[3:] == 0.0) and np.all(p.euler[:3] > 0)
        need = p.filter_frames + 1  # 6 with the paper's filter
        assert any(f"never present for {need} frames in a row, energy 0: B" in w for w in p.warnings)


@needs_ezc3d
def test_compressed_c3d_and_index(tmp_path):
    from fmdistance.library import Library, index_library

    xyz = marker_motion(markers=3)
    folder = tmp_path / "lab"
    folder.mkdir()
    plain = write_c3d(folder / "a.c3d", xyz, ["A", "B", "C"], y_screen="+Z")
    with open(plain, "rb") as src, gzip.open(folder / "b.c3d.gz", "wb") as dst:
        shutil.copyfileobj(src, dst)
    a, b = fmdistance.profile(plain), fmdistance.profile(folder / "b.c3d.gz")
    np.testing.assert_array_equal(a.euler, b.euler)
    assert b.compression == "gzip" and fmdistance.read(folder / "b.c3d.gz").compression == "gzip"
    report = index_library([folder], tmp_path / "lib.fmd")
    assert report.indexed == 2 and not report.failed, report.summary()
    table = Library.open(tmp_path / "lib.fmd").table()
    assert set(table.meta["format"]) == {"c3d"} and set(table.meta["up_axis"]) == {"z"}


@needs_ezc3d
def test_bad_c3d_files(tmp_path, capsys):
    bad = tmp_path / "bad.c3d"
    bad.write_bytes(b"not a c3d file at all" * 40)
    for call in (fmdistance.read, fmdistance.profile):
        with pytest.raises(E.ParseError) as exc:
            call(bad)
        assert str(exc.value).startswith(f"{bad}: not a C3D file")
    good = write_c3d(tmp_path / "good.c3d", marker_motion(markers=2), ["A", "B"])
    # ezc3d would read a truncated file as a shorter take (or hang on some): the size is checked first
    for n, text in ((700, "truncated: the parameter section"), (5000, "truncated: the header promises 300 frames")):
        cut = tmp_path / f"cut{n}.c3d"
        cut.write_bytes(good.read_bytes()[:n])
        with pytest.raises(E.ParseError, match=text):
            fmdistance.profile(cut)
    # a damaged parameter section: a record pointing outside the section
    raw = bytearray(good.read_bytes())
    raw[512 + 4 + 2 + 5 : 512 + 4 + 2 + 7] = (30000).to_bytes(2, "little")
    broken = tmp_path / "broken.c3d"
    broken.write_bytes(bytes(raw))
    with pytest.raises(E.ParseError, match="broken.c3d: damaged C3D parameter"):
        fmdistance.read(broken)
    assert main(["info", str(bad)]) == 1
    err = capsys.readouterr().err
    assert f"{bad}: not a C3D file" in err and "Traceback" not in err
    assert main(["info", str(good)]) == 0
    out = capsys.readouterr().out
    assert "C3D, 300 frames" in out and "from POINT:RATE" in out and "lengths m (file: mm)" in out
    with pytest.raises(E.MotionFileNotFoundError):
        fmdistance.read(tmp_path / "missing.c3d")


def test_without_ezc3d_the_message_names_the_extra(tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "ezc3d", None)  # import ezc3d now raises ImportError
    path = tmp_path / "take.c3d"
    path.write_bytes(b"\x02\x50" + bytes(510))
    with pytest.raises(E.OptionalDependencyError, match=r"fmdistance\[c3d\]"):
        fmdistance.read(path)
    assert main(["info", str(path)]) == 1
    assert "pip install 'fmdistance[c3d]'" in capsys.readouterr().err
