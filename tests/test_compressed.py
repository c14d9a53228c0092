"""Compressed motion files (.gz, .bz2, .xz, a .zip of one file) read transparently, streamed into
the parsers; broken archives give errors naming the file. Files are made here, in code."""

from __future__ import annotations

import bz2
import gzip
import lzma
import shutil
import zipfile
from pathlib import Path

import fmdistance
import numpy as np
import pytest
from fmdistance import errors as E
from fmdistance.cli import main
from fmdistance.datasets.synthetic import write_demo_take
from fmdistance.io import _open, detect_format

PACK = {
    "gzip": (".gz", lambda b: gzip.compress(b)),
    "bz2": (".bz2", lambda b: bz2.compress(b)),
    "xz": (".xz", lambda b: lzma.compress(b)),
}


def pack(path: Path, compression: str, keep: bool = True) -> Path:
    """``path`` compressed beside it (``walk.bvh`` -> ``walk.bvh.gz`` or ``walk.bvh.zip``)."""
    if compression == "zip":
        out = path.with_name(path.name + ".zip")
        with zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as zf:
            zf.write(path, path.name)
    else:
        suffix, fn = PACK[compression]
        out = path.with_name(path.name + suffix)
        out.write_bytes(fn(path.read_bytes()))
    if not keep:
        path.unlink()
    return out


@pytest.fixture(scope="module")
def takes(tmp_path_factory):
    d = tmp_path_factory.mktemp("takes")
    bvh = write_demo_take(d / "bvh" / "walk.bvh", "walk", seed=3)
    amc = write_demo_take(d / "amc" / "07_01.amc", "run", seed=4)
    return bvh, amc


@pytest.mark.parametrize("compression", ["gzip", "bz2", "xz", "zip"])
def test_bvh_round_trip(takes, tmp_path, compression):
    bvh, _ = takes
    src = tmp_path / bvh.name
    shutil.copy(bvh, src)
    packed = pack(src, compression)
    assert detect_format(packed) == "bvh" and _open.compression_of(packed) == compression
    a, b = fmdistance.read(src), fmdistance.read(packed)
    np.testing.assert_array_equal(a.channels, b.channels)
    assert (b.compression, a.compression) == (compression, None) and b.fps == a.fps
    pa, pb = fmdistance.profile(src), fmdistance.profile(packed)
    np.testing.assert_array_equal(pa.euler, pb.euler)
    np.testing.assert_array_equal(pa.quaternion, pb.quaternion)
    assert pb.compression == compression and pb.skipped_frames == pa.skipped_frames


@pytest.mark.parametrize("compression", ["gzip", "xz"])
def test_amc_round_trip_with_its_asf(takes, tmp_path, compression):
    _, amc = takes
    folder = tmp_path / "07"
    folder.mkdir()
    shutil.copy(amc, folder / amc.name)
    shutil.copy(amc.parent / "07.asf", folder / "07.asf")
    plain = fmdistance.profile(folder / amc.name, fps=120)
    packed = pack(folder / amc.name, compression, keep=False)
    pack(folder / "07.asf", compression, keep=False)  # the ASF compressed too: found beside it
    m = fmdistance.read(packed, fps=120)
    assert m.compression == compression and not any("standard CMU" in w for w in m.warnings)
    p = fmdistance.profile(packed, fps=120)
    np.testing.assert_array_equal(plain.euler, p.euler)


def test_npz_inside_gz(tmp_path):
    rng = np.random.default_rng(0)
    path = tmp_path / "take_poses.npz"
    np.savez(path, poses=rng.normal(0, 0.2, (40, 72)).cumsum(axis=0) * 0.05, trans=np.zeros((40, 3)),
             mocap_framerate=60.0)  # fmt: skip
    packed = pack(path, "gzip")
    assert detect_format(packed) == "npz"
    a, b = fmdistance.profile(path), fmdistance.profile(packed)
    np.testing.assert_array_equal(a.euler, b.euler)
    assert b.compression == "gzip" and b.fps_detail == "mocap_framerate"


def test_info_and_profile_say_the_file_was_compressed(takes, tmp_path, capsys):
    bvh, _ = takes
    packed = pack(Path(shutil.copy(bvh, tmp_path / bvh.name)), "gzip")
    assert main(["info", str(packed)]) == 0
    assert "read through gzip (compressed file)" in capsys.readouterr().out
    assert main(["profile", str(packed), "--top", "2"]) == 0
    assert "bvh (gzip-compressed)" in capsys.readouterr().out


def test_broken_archives(takes, tmp_path, capsys):
    bvh, _ = takes
    data = bvh.read_bytes()
    cases = {
        "truncated.bvh.gz": (gzip.compress(data)[:2000], "gzip data is corrupt or truncated (EOFError"),
        "notgzip.bvh.gz": (b"HIERARCHY\n" * 10, "gzip data is corrupt or truncated (BadGzipFile"),
        "garbage.bvh.bz2": (b"BZh9" + bytes(300), "bz2 data is corrupt or truncated"),
        "truncated.bvh.xz": (lzma.compress(data)[:1500], "xz data is corrupt or truncated"),
        "notzip.bvh.zip": (b"PK not really", "zip data is corrupt or truncated (BadZipFile"),
    }
    for name, (raw, text) in cases.items():
        p = tmp_path / name
        p.write_bytes(raw)
        for call in (fmdistance.read, fmdistance.profile):
            with pytest.raises(E.MotionFileError) as exc:
                call(p)
            assert str(exc.value).startswith(f"{p}: {text}"), str(exc.value)
    two = tmp_path / "two.zip"
    with zipfile.ZipFile(two, "w") as zf:
        zf.writestr("a.bvh", data)
        zf.writestr("b.bvh", data)
    with pytest.raises(E.UnsupportedFormatError, match="a zip archive of 2 files"):
        fmdistance.read(two)
    # a parse error inside a compressed file names the file and the (decompressed) line
    bad = tmp_path / "bad.bvh.gz"
    bad.write_bytes(gzip.compress(data.replace(b"Frames:", b"Frames: x", 1)))
    with pytest.raises(E.ParseError) as exc:
        fmdistance.profile(bad)
    assert str(exc.value).startswith(f"{bad}:") and exc.value.line is not None
    p = tmp_path / "truncated.bvh.gz"
    assert main(["info", str(p)]) == 1
    err = capsys.readouterr().err
    assert f"{p}: gzip data is corrupt or truncated" in err and "Traceback" not in err
    with pytest.raises(E.MotionFileNotFoundError):
        fmdistance.read(tmp_path / "missing.bvh.gz")


def test_sniffing_unnamed_files(takes, tmp_path):
    bvh, _ = takes
    plain = tmp_path / "take"
    plain.write_bytes(bvh.read_bytes())
    assert detect_format(plain) == "bvh"
    hidden = tmp_path / "take2"
    hidden.write_bytes(gzip.compress(bvh.read_bytes()))
    with pytest.raises(E.UnsupportedFormatError, match="looks gzip-compressed"):
        detect_format(hidden)


def test_index_finds_compressed_files(takes, tmp_path):
    from fmdistance.library import Library, index_library

    bvh, amc = takes
    root = tmp_path / "lib"
    (root / "07").mkdir(parents=True)
    pack(Path(shutil.copy(bvh, root / "walk.bvh")), "gzip", keep=False)
    pack(Path(shutil.copy(bvh, root / "walk2.bvh")), "zip", keep=False)
    pack(Path(shutil.copy(amc, root / "07" / amc.name)), "bz2", keep=False)
    shutil.copy(amc.parent / "07.asf", root / "07" / "07.asf")
    (root / "notes.txt.gz").write_bytes(gzip.compress(b"not motion"))
    with zipfile.ZipFile(root / "archive.zip", "w") as zf:  # many takes: not read, said so
        zf.writestr("a.bvh", b"x")
        zf.writestr("b.bvh", b"x")
    report = index_library([root], tmp_path / "lib.fmd", fps=120)
    assert report.indexed == 3 and not report.failed, report.summary()
    assert any("archive.zip: skipped, a zip archive of 2 files" in n for n in report.notes), report.notes
    table = Library.open(tmp_path / "lib.fmd").table()
    assert sorted(table.meta["format"]) == ["amc", "bvh", "bvh"]
