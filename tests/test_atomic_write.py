"""One atomic write for all of fmdistance (io.writers.atomic_write): fsync of the file and its folder,
nothing left on failure, links replaced and never followed, used by the library, the analyses and the
downloader alike."""

from __future__ import annotations

import os
import stat
from pathlib import Path

import pytest
from fmdistance.analysis import _io as analysis_io
from fmdistance.datasets import _download, _manifest
from fmdistance.io import writers
from fmdistance.io.writers import atomic_write, remove_stale_temporaries


def test_fsyncs_file_and_folder(tmp_path: Path, monkeypatch) -> None:
    synced: list[str] = []
    real = os.fsync

    def spy(fd):
        synced.append("folder" if stat.S_ISDIR(os.fstat(fd).st_mode) else "file")
        return real(fd)

    monkeypatch.setattr(os, "fsync", spy)
    with atomic_write(tmp_path / "a.txt") as f:
        f.write("x")
    assert synced == ["file", "folder"]
    assert (tmp_path / "a.txt").read_text() == "x"


def test_failure_and_refused_check_leave_the_target(tmp_path: Path) -> None:
    target = tmp_path / "a.bin"
    target.write_bytes(b"old")
    target.chmod(0o640)
    with pytest.raises(RuntimeError), atomic_write(target, "wb") as f:
        f.write(b"half")
        raise RuntimeError("disk gone")

    def refuse(tmp: Path) -> None:
        assert tmp.read_bytes() == b"new" and tmp.name.startswith(f".a.bin.{os.getpid()}.")
        raise ValueError("not readable back")

    with pytest.raises(ValueError), atomic_write(target, "wb", verify=refuse) as f:
        f.write(b"new")
    assert target.read_bytes() == b"old" and sorted(p.name for p in tmp_path.iterdir()) == ["a.bin"]
    with atomic_write(target, "wb") as f:
        f.write(b"new")
    assert target.read_bytes() == b"new" and stat.S_IMODE(target.stat().st_mode) == 0o640  # mode kept


def test_a_link_at_the_target_is_replaced_not_followed(tmp_path: Path) -> None:
    outside = tmp_path / "outside.txt"
    outside.write_text("keep")
    link = tmp_path / "d" / "MANIFEST.csv"
    link.parent.mkdir()
    link.symlink_to(outside)
    with atomic_write(link, "w", newline="") as f:
        f.write("path\r\n")
    assert outside.read_text() == "keep" and not link.is_symlink() and link.read_bytes() == b"path\r\n"


def test_every_writer_goes_through_it(tmp_path: Path, monkeypatch) -> None:
    used: list[str] = []
    real = writers.atomic_write

    def counting(path, *a, **kw):
        used.append(Path(path).name)
        return real(path, *a, **kw)

    monkeypatch.setattr(analysis_io, "atomic_write", counting)
    monkeypatch.setattr(_manifest, "atomic_write", counting)
    analysis_io.save_text("t", tmp_path / "r" / "report.md")
    analysis_io.atomic_write_bytes(tmp_path / "r" / "fig.png", lambda f: f.write(b"\x89PNG"))
    _download._write_manifest(tmp_path, {})
    assert used == ["report.md", "fig.png", "MANIFEST.csv", "checksums.sha256"]
    from fmdistance.library import _store

    assert _store.atomic_write is writers.atomic_write


def test_stale_temporaries(tmp_path: Path) -> None:
    lib = tmp_path / "lib.fmd"
    mine = tmp_path / f".lib.fmd.{os.getpid()}.abc.tmp"  # this (running) process's: kept
    mine.write_bytes(b"")
    fresh_unowned = tmp_path / ".lib.fmd.zz9.tmp"  # no pid, just written: kept
    fresh_unowned.write_bytes(b"")
    folder = tmp_path / ".lib.fmd.1.x.tmp"  # not a regular file: never removed
    folder.mkdir()
    assert remove_stale_temporaries(lib) == []
    assert mine.exists() and fresh_unowned.exists() and folder.exists()
