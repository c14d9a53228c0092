"""Issue 8, the readers: no input hangs them or eats memory (FIFOs, devices, huge lines), every line
ending reads alike, absurd values are refused with their line, wide skeletons read, and Ctrl-C stops
an indexing run at once with the old library intact."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import fmdistance
import numpy as np
import pytest
from fmdistance import _core
from fmdistance import errors as E
from fmdistance.datasets import synthetic
from fmdistance.library import Library, index_library

SRC = str(Path(fmdistance.__file__).resolve().parents[1])
#: A hang shows as this many seconds passing (a bound on a stuck child, not a speed check).
HANG_S = 120


def env() -> dict[str, str]:
    return os.environ | {"PYTHONPATH": SRC + os.pathsep + os.environ.get("PYTHONPATH", "")}


def fmd(*args: str, timeout: float = HANG_S) -> subprocess.CompletedProcess:
    """The command line in a child process, so that a regression hangs the child, not the suite."""
    return subprocess.run([sys.executable, "-m", "fmdistance", *args], capture_output=True, text=True, env=env(),
                          timeout=timeout, stdin=subprocess.DEVNULL)  # fmt: skip


@pytest.fixture(scope="module")
def tree(tmp_path_factory) -> Path:
    """Two good takes, a FIFO named x.bvh, a link to /dev/zero named zero.bvh and a FIFO named 03.asf."""
    d = tmp_path_factory.mktemp("hostile")
    synthetic.write_demo_take(d / "walk_01.bvh", "walk", seed=0)
    synthetic.write_demo_take(d / "amc" / "02_01.amc", "run", seed=1)
    os.mkfifo(d / "x.bvh")
    (d / "zero.bvh").symlink_to("/dev/zero")
    os.mkfifo(d / "amc" / "fifo.asf")
    return d


# ---------------------------------------------------------------- 6. FIFOs and devices


@pytest.mark.parametrize("name, what", [("x.bvh", "FIFO"), ("zero.bvh", "character device")])
def test_fifo_and_device_are_refused_at_once(tree: Path, name: str, what: str) -> None:
    path = tree / name
    for call in (fmdistance.read, fmdistance.profile):
        with pytest.raises(E.NotRegularFileError, match=what) as info:
            call(path)
        assert info.value.path == path or str(info.value.path) == str(path)
    with pytest.raises(E.NotRegularFileError, match=what):
        fmdistance.read(str(path), format="bvh")
    for cmd in ("info", "profile"):
        r = fmd(cmd, str(path))
        assert r.returncode == 1 and what in r.stderr and "Traceback" not in r.stderr, r.stderr


def test_fifo_as_asf_and_unknown_suffix(tree: Path, tmp_path: Path) -> None:
    with pytest.raises(E.NotRegularFileError, match="FIFO"):
        fmdistance.read(tree / "amc" / "02_01.amc", asf=tree / "amc" / "fifo.asf")
    os.mkfifo(tmp_path / "take.txt")  # format detected from the first bytes: those are not read either
    with pytest.raises(E.NotRegularFileError, match="FIFO"):
        fmdistance.read(tmp_path / "take.txt")


def test_index_skips_fifo_and_device_with_a_note(tree: Path, tmp_path: Path) -> None:
    r = fmd("index", str(tree), "-o", str(tmp_path / "lib.fmd"), "--no-progress")
    assert r.returncode == 0, r.stderr
    assert "indexed 2" in r.stdout and "failed 0" in r.stdout
    assert f"{tree / 'x.bvh'}: skipped, a FIFO" in r.stdout
    assert f"{tree / 'zero.bvh'}: skipped, a character device" in r.stdout
    assert sorted(Library.open(tmp_path / "lib.fmd").entries["name"]) == ["02_01", "walk_01"]
    single = fmd("index", str(tree / "x.bvh"), "-o", str(tmp_path / "one.fmd"))
    assert single.returncode == 1 and "is a FIFO" in single.stderr


def test_a_file_swapped_for_a_fifo_after_the_scan_fails_cleanly(tmp_path: Path, monkeypatch) -> None:
    """The hash and the reader refuse what is not a regular file even when the scan saw one."""
    take = synthetic.write_demo_take(tmp_path / "t" / "a.bvh", "walk", seed=0)
    from fmdistance.library import _index

    real_scan = _index.scan

    def scan_then_swap(roots):
        found, notes = real_scan(roots)
        take.unlink()
        os.mkfifo(take)
        return found, notes

    monkeypatch.setattr(_index, "scan", scan_then_swap)
    r = index_library([tmp_path / "t"], tmp_path / "lib.fmd")
    assert r.failed == [(str(take), "[NotRegularFileError] a FIFO (named pipe), not a regular file: reading it "
                                    "could wait forever")]  # fmt: skip


def test_huge_line_and_name_are_bounded(tmp_path: Path) -> None:
    """A line without an end (a 70 MB run of bytes) stops at the line bound with its line number,
    instead of growing memory; a huge joint name is refused with its line and column."""
    take = synthetic.write_demo_take(tmp_path / "walk.bvh", "walk", seed=0)
    head, _, _ = take.read_bytes().partition(b"MOTION")
    big = tmp_path / "big.bvh"
    with open(big, "wb") as f:
        f.write(b"HIERARCHY\nROOT r\n{\n")
        f.write(b"x" * (70 << 20))
    with pytest.raises(E.FormatSyntaxError, match="a line longer than 64 MB") as info:
        fmdistance.read(big)
    assert info.value.line == 4
    named = tmp_path / "named.bvh"
    named.write_bytes(head.replace(b"ROOT root", b"ROOT " + b"n" * 5000, 1) + b"MOTION\nFrames: 0\nFrame Time: 0.01\n")
    with pytest.raises(E.FormatSyntaxError, match="joint name of 5000 characters") as info:
        fmdistance.read(named)
    assert (info.value.line, info.value.column) == (2, 6)


def test_asf_bone_name_and_values_are_bounded(tmp_path: Path) -> None:
    take = synthetic.write_demo_take(tmp_path / "02_01.amc", "walk", seed=0)
    asf = tmp_path / "02.asf"
    text = asf.read_text()
    asf.write_text(text.replace("name lfemur", "name " + "b" * 2000, 1))
    with pytest.raises(E.FormatSyntaxError, match="bone name of 2000 characters"):
        fmdistance.read(take)
    asf.write_text(text.replace("length", "length 1e300 #", 1))
    with pytest.raises(E.NumberError, match="out of range"):
        fmdistance.read(take)


# ---------------------------------------------------------------- 7. line endings


@pytest.mark.parametrize("fmt", ["bvh", "amc"])
@pytest.mark.parametrize("end", [b"\r", b"\r\n", b"\n"])
def test_cr_lf_and_crlf_read_alike(tmp_path: Path, fmt: str, end: bytes) -> None:
    """An AMC with bare CR read as 0 frames; a BVH failed in the header. Both now read as with LF."""
    take = synthetic.write_demo_take(tmp_path / "lf" / f"02_01.{fmt}", "walk", seed=3)
    ref = fmdistance.read(take)
    d = tmp_path / "other"
    d.mkdir()
    for src in take.parent.iterdir():
        (d / src.name).write_bytes(src.read_bytes().replace(b"\n", end))
    m = fmdistance.read(d / take.name)
    assert m.n_frames == ref.n_frames > 100
    np.testing.assert_array_equal(m.channels, ref.channels)
    np.testing.assert_array_equal(fmdistance.profile(d / take.name).euler, fmdistance.profile(take).euler)


def test_bare_cr_error_lines_count_cr(tmp_path: Path) -> None:
    p = tmp_path / "bad.bvh"
    p.write_bytes(b"HIERARCHY\rROOT r\r{\rOFFSET 0 0 zero\r")
    with pytest.raises(E.NumberError) as info:
        fmdistance.read(p)
    assert info.value.line == 4


# ---------------------------------------------------------------- 8. absurd values


def test_absurd_frame_time_is_refused_with_its_line(tmp_path: Path) -> None:
    take = synthetic.write_demo_take(tmp_path / "walk.bvh", "walk", seed=0)
    lines = take.read_text().splitlines()
    n = next(i for i, s in enumerate(lines, 1) if s.startswith("Frame Time:"))
    for value in ("1e308", "1e-6", "7200"):
        lines[n - 1] = f"Frame Time: {value}"
        bad = tmp_path / f"ft_{value}.bvh"
        bad.write_text("\n".join(lines) + "\n")
        for call in (fmdistance.read, fmdistance.profile):
            with pytest.raises(E.NumberError, match=f"Frame Time {value} s .*outside.*give the rate") as info:
                call(bad)
            assert (info.value.line, info.value.column) == (n, 13)
        assert fmdistance.read(bad, fps=120).fps == 120  # a rate given: the file's does not matter
        assert fmdistance.profile(bad, fps=120).fps == 120
    r = fmd("info", str(bad))
    assert r.returncode == 1 and f"{bad}:{n}:13: Frame Time 7200 s" in r.stderr
    lines[n - 1] = "Frame Time: 1.0"  # 1 fps: odd (keyframes?) but not absurd
    ok = tmp_path / "one_fps.bvh"
    ok.write_text("\n".join(lines) + "\n")
    assert fmdistance.read(ok).fps == 1.0


@pytest.mark.parametrize("fps", ["1e308", "1e-9"])
def test_absurd_fps_argument_is_refused(tmp_path: Path, fps: str) -> None:
    take = synthetic.write_demo_take(tmp_path / "walk.bvh", "walk", seed=0)
    with pytest.raises(E.FMDistanceError, match="outside"):
        fmdistance.profile(take, fps=float(fps))
    r = fmd("profile", str(take), "--fps", fps)
    assert r.returncode in (1, 2) and "outside" in r.stderr and "Traceback" not in r.stderr


def test_absurd_array_values_name_frame_and_channel() -> None:
    m = synthetic.make_motion("walk", seed=0)
    m.channels[7, 5] = 1e300
    with pytest.raises(E.FMDistanceError, match=r"out-of-range.*frame 8, channel root\.rz"):
        fmdistance.profile(m)


# ---------------------------------------------------------------- 9. wide skeletons


def wide_bvh(path: Path, n: int, frames: int = 8) -> Path:
    with open(path, "w") as f:
        f.write("HIERARCHY\nROOT r\n{\nOFFSET 0 0 0\nCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation "
                "Yrotation\n")  # fmt: skip
        for i in range(n):
            f.write(f"JOINT j{i}\n{{\nOFFSET 0 1 0\nCHANNELS 1 Xrotation\nEnd Site\n{{\nOFFSET 0 1 0\n}}\n}}\n")
        f.write(f"}}\nMOTION\nFrames: {frames}\nFrame Time: 0.01\n")
        rng = np.random.default_rng(0)
        rows = [" ".join(f"{v:.3f}" for v in rng.normal(size=n + 6)) + "\n" for _ in range(7)]
        for i in range(frames):  # a few distinct rows, cycled: quick to write, still motion to profile
            f.write(rows[i % 7])
    return path


def test_a_flat_skeleton_of_30000_joints_reads(tmp_path: Path) -> None:
    """Its duplicate-name check was a scan per joint (quadratic); bench/bench_wide_skeleton.py times it."""
    path = wide_bvh(tmp_path / "wide.bvh", 30_000)
    m = fmdistance.read(path)
    assert (len(m.skeleton.joints), m.n_channels, m.n_frames) == (30_001, 30_006, 8)
    p = fmdistance.profile(path)
    assert p.euler.shape == (30_006,) and np.isfinite(p.euler).all()
    dup = tmp_path / "dup.bvh"
    dup.write_text(path.read_text().replace("JOINT j29999\n", "JOINT j12\n"))
    with pytest.raises(E.FormatSyntaxError, match="joint name 'j12' used twice"):
        fmdistance.read(dup)


# ---------------------------------------------------------------- 10. Ctrl-C


def test_native_reader_stops_when_cancelled(tmp_path: Path) -> None:
    """The flag a run sets on Ctrl-C stops a reader in another thread at its next chunk."""
    path = wide_bvh(tmp_path / "wide.bvh", 2000, frames=3000)  # about 20 MB of frames
    flag = _core.CancelFlag()
    flag.set()
    errors: list[BaseException] = []

    def work():
        _core.set_thread_cancel(flag)
        try:
            fmdistance.profile(path)
        except BaseException as e:  # noqa: BLE001 - handed to the test thread
            errors.append(e)
        finally:
            _core.set_thread_cancel(None)

    t = threading.Thread(target=work)
    t.start()
    t.join(HANG_S)
    assert len(errors) == 1 and "cancelled" in str(errors[0])
    assert fmdistance.profile(path).n_frames == 3000  # this thread watches no flag


def test_ctrl_c_stops_index_at_once_without_traceback(tmp_path: Path) -> None:
    """One SIGINT: exit 130 with one line, no traceback, the old library byte for byte, no temporary file."""
    root = tmp_path / "takes"
    root.mkdir()
    for i in range(6):
        wide_bvh(root / f"w{i}.bvh", 1000, frames=2500)  # 6 files of ~12 MB
    out = tmp_path / "lib.fmd"
    index_library([root / "w0.bvh"], out)
    before = out.read_bytes()
    child = subprocess.Popen(
        [sys.executable, "-c", CTRL_C_CHILD, str(root), str(out)], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
        text=True, env=env(),
    )  # fmt: skip
    try:
        assert child.stdout.readline().strip() == "reading"
        child.send_signal(signal.SIGINT)
        out_text, err = child.communicate(timeout=HANG_S)
    finally:
        if child.poll() is None:
            child.kill()
            child.wait()
    assert child.returncode == 130, err
    assert "Traceback" not in err and err.strip() == "fmdistance: interrupted", err
    assert out.read_bytes() == before
    assert not [p for p in tmp_path.iterdir() if p.name.endswith(".tmp")]
    assert "left" not in out_text


CTRL_C_CHILD = """
import sys, threading
from fmdistance import cli
from fmdistance.library import _batch, _index
started = threading.Event()
def say_reading(real):  # the first file read, by the per-file path or the native batch (whichever comes first)
    def wrapped(*args, **kwargs):
        if not started.is_set():
            started.set()
            print("reading", flush=True)
        return real(*args, **kwargs)
    return wrapped
_index._process = say_reading(_index._process)
_batch.profile_files = say_reading(_batch.profile_files)
sys.exit(cli.main(["index", sys.argv[1], "-o", sys.argv[2], "--prune", "--no-progress", "--jobs", "2"]))
"""


def test_interrupt_in_the_api_leaves_no_worker_running(tmp_path: Path) -> None:
    root = tmp_path / "takes"
    root.mkdir()
    for i in range(4):
        wide_bvh(root / f"w{i}.bvh", 500, frames=2000)
    calls = []

    def interrupt(ev):
        calls.append(ev)
        raise KeyboardInterrupt

    before = {t.name for t in threading.enumerate()}
    with pytest.raises(KeyboardInterrupt):
        index_library([root], tmp_path / "lib.fmd", jobs=2, progress=interrupt)
    time.sleep(0.05)
    assert not [t for t in threading.enumerate() if t.name.startswith("fmdistance-index") and t.name not in before]
    assert not (tmp_path / "lib.fmd").exists() and len(calls) == 1
