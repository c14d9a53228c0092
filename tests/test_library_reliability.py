"""Issue 8, the library: it stays readable at any scale, two runs never lose each other's work, an empty
root does not wipe it, killed runs leave nothing that lasts, and the exit code says when nothing indexed."""

from __future__ import annotations

import dataclasses
import io
import json
import os
import shutil
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import fmdistance
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from fmdistance.cli import EXIT_INPUT, EXIT_OK, main
from fmdistance.datasets import synthetic
from fmdistance.errors import FMDistanceError
from fmdistance.library import (
    Library,
    LibraryBusyError,
    LibraryLock,
    RemovalRefusedError,
    _store,
    index_library,
)
from fmdistance.library._lock import lock_path

SRC = str(Path(fmdistance.__file__).resolve().parents[1])


def _age(folder: Path, seconds: float = 3600) -> None:
    past = time.time() - seconds
    for p in folder.rglob("*"):
        if p.is_file():
            os.utime(p, (past, past))


@pytest.fixture(scope="module")
def made(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("made") / "takes"
    synthetic.write_demo_library(d, per_class=2)
    return d


@pytest.fixture
def takes(tmp_path: Path, made: Path) -> Path:
    dest = tmp_path / "takes"
    shutil.copytree(made, dest)
    _age(dest)
    return dest


def run_cli(argv: list[str]) -> tuple[int, str]:
    out = io.StringIO()
    return main(argv, out=out), out.getvalue()


def child_env() -> dict[str, str]:
    return os.environ | {"PYTHONPATH": SRC + os.pathsep + os.environ.get("PYTHONPATH", "")}


# ---------------------------------------------------------------- 1. readable at any scale


def _variants(p: fmdistance.EnergyProfile, n: int) -> list[fmdistance.EnergyProfile]:
    """``n`` copies of a profile whose skeletons all differ slightly (one bone offset), as for n subjects."""
    out = []
    for i in range(n):
        j = p.skeleton.joints[1]
        joints = list(p.skeleton.joints)
        joints[1] = dataclasses.replace(j, offset=(j.offset[0] + 1e-6 * i, j.offset[1], j.offset[2]))
        out.append(dataclasses.replace(p, skeleton=dataclasses.replace(p.skeleton, joints=tuple(joints))))
    return out


def test_skeletons_do_not_grow_the_footer(tmp_path: Path) -> None:
    """Skeletons were kept in the file-level metadata: 9,000 takes of slightly different subjects made a
    footer pyarrow refuses to read ("Exceeded size limit"). Now they are stored once each, in a column,
    and the footer is the same size whatever the number of skeletons."""
    p = fmdistance.profile(synthetic.write_demo_take(tmp_path / "walk.bvh", "walk", seed=0))
    footers = {}
    for n in (1, 300):
        lib = Library.from_profiles(_variants(p, n))
        assert len(lib._skeletons) == n
        lib.save(tmp_path / f"{n}.fmd")
        footers[n] = pq.ParquetFile(tmp_path / f"{n}.fmd").metadata.serialized_size
        back = Library.open(tmp_path / f"{n}.fmd")
        assert [back.skeleton_of(i) for i in range(n)] == [lib.skeleton_of(i) for i in range(n)]
    # 300 skeletons of 8 KB each in the metadata were 2.4 MB (twice, with the Arrow schema); now nothing
    assert footers[300] < 1.5 * footers[1] + 2048, footers
    meta = pq.ParquetFile(tmp_path / "300.fmd").schema_arrow.metadata
    assert sum(len(v) for v in meta.values()) < 20_000


def test_a_huge_joint_name_is_refused_with_its_line(tmp_path: Path) -> None:
    """A 40 MB ROOT name made a library nobody could open; now the reader refuses the file, naming the line."""
    take = synthetic.write_demo_take(tmp_path / "t" / "walk.bvh", "walk", seed=0)
    text = take.read_text().replace("ROOT root", "ROOT " + "n" * 2_000_000, 1)
    big = tmp_path / "t" / "big.bvh"
    big.write_text(text)
    with pytest.raises(fmdistance.errors.MotionFileError, match=r"big\.bvh:2.*name of 2000000 characters"):
        fmdistance.read(big)
    r = index_library([tmp_path / "t"], tmp_path / "lib.fmd")
    assert (r.indexed, [p for p, _ in r.failed]) == (1, [str(big)])
    assert len(Library.open(tmp_path / "lib.fmd")) == 2


def test_a_library_that_cannot_be_read_back_is_not_kept(takes: Path, tmp_path: Path, monkeypatch) -> None:
    out = tmp_path / "lib.fmd"
    index_library([takes], out)
    before = out.read_bytes()

    def unreadable(table, where, **kwargs):  # a write that "succeeds" but leaves a file no reader accepts
        where.write(b"PAR1" + b"\0" * 100 + b"PAR1")

    monkeypatch.setattr(_store.pq, "write_table", unreadable)
    synthetic.write_demo_take(takes / "bvh" / "new_01.bvh", "run", seed=3)
    with pytest.raises(FMDistanceError, match="cannot be read back, so it was not kept"):
        index_library([takes], out)
    assert out.read_bytes() == before
    assert not [p for p in tmp_path.iterdir() if p.name.endswith(".tmp")]


def test_format_version_1_files_still_open(takes: Path, tmp_path: Path) -> None:
    """A library written before skeletons moved to their own column (version 1) reads as before,
    and is written as version 2 by the next run."""
    out = tmp_path / "lib.fmd"
    index_library([takes], out)
    lib = Library.open(out)
    table = pq.read_table(out)
    meta = json.loads(table.schema.metadata[b"fmdistance"])
    meta["version"] = 1
    meta["skeletons"] = {k: _store.skeleton_to_dict(s) for k, s in lib._skeletons.items()}
    old = table.drop_columns([_store.SKELETON_COLUMN, "warnings"])  # and a column added since
    pq.write_table(old.replace_schema_metadata({b"fmdistance": json.dumps(meta).encode()}), out)
    back = Library.open(out)
    assert [back.skeleton_of(i) for i in range(len(back))] == [lib.skeleton_of(i) for i in range(len(lib))]
    assert back.entries["warnings"].isna().all()
    r = index_library([takes], out)
    assert r.files == 12
    assert json.loads(pq.ParquetFile(out).schema_arrow.metadata[b"fmdistance"])["version"] == _store.FORMAT_VERSION
    newer = pq.read_table(out)
    meta = json.loads(newer.schema.metadata[b"fmdistance"]) | {"version": 99, "fmdistance": "9.0"}
    pq.write_table(newer.replace_schema_metadata({b"fmdistance": json.dumps(meta).encode()}), out)
    with pytest.raises(FMDistanceError, match="format version 99, written by a newer fmdistance .9.0.*upgrade"):
        Library.open(out)


# ---------------------------------------------------------------- 2. two runs at once

SLOW_RUN = textwrap.dedent(
    """
    import os, sys, time
    from fmdistance.library import index_library
    root, out, gate = sys.argv[1:]
    def progress(ev):
        print("file", ev.done, flush=True)
        deadline = time.monotonic() + 120
        while ev.done == 1 and not os.path.exists(gate) and time.monotonic() < deadline:
            time.sleep(0.05)  # holds the lock until the test has seen the other run wait for it
    index_library([root], out, rebuild=True, jobs=1, progress=progress)
    print("done", flush=True)
    """
)


def test_concurrent_runs_lose_nothing(takes: Path, tmp_path: Path) -> None:
    """Run A (--rebuild, slow) and run B (incremental, new files) on one library: B waits for A's lock,
    then adds its files to what A wrote. Without the lock B's files were lost."""
    out = tmp_path / "lib.fmd"
    index_library([takes], out)
    script = tmp_path / "slow.py"
    script.write_text(SLOW_RUN)
    gate = tmp_path / "go"
    a = subprocess.Popen(
        [sys.executable, str(script), str(takes), str(out), str(gate)], stdout=subprocess.PIPE, text=True,
        env=child_env(),
    )
    b = None
    try:
        assert a.stdout.readline().strip() == "file 1"  # A holds the lock and is reading
        new = takes / "new"
        new.mkdir()
        for i, f in enumerate(sorted((takes / "bvh").glob("*.bvh"))[:5]):
            shutil.copy(f, new / f"added_{i}.bvh")
        cmd = [sys.executable, "-m", "fmdistance", "index", str(takes), "-o", str(out), "--no-progress"]
        busy = subprocess.run([*cmd, "--no-wait"], capture_output=True, text=True, env=child_env(), timeout=120)
        assert busy.returncode == EXIT_INPUT
        assert f"is being written by fmdistance pid {a.pid}" in busy.stderr and "Traceback" not in busy.stderr
        b = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=child_env())
        waited = b.stderr.readline()
        assert f"waiting for fmdistance pid {a.pid}" in waited, waited
        assert a.poll() is None  # B waited while A still ran
        gate.write_text("")
        rest_a = a.stdout.read()
        assert a.wait(timeout=120) == 0 and rest_a.strip().endswith("done")
        b_out, b_err = b.communicate(timeout=120)
        assert b.returncode == EXIT_OK, b_err
        assert "indexed 5, unchanged 12" in b_out
    finally:
        gate.write_text("")
        for p in (a, b):
            if p is not None and p.poll() is None:
                p.kill()
                p.wait()
        a.stdout.close()
    names = set(Library.open(out).entries["name"])
    assert {f"added_{i}" for i in range(5)} <= names and len(names) == 17


def test_lock_api(tmp_path: Path) -> None:
    lib = tmp_path / "lib.fmd"
    messages: list[str] = []
    with LibraryLock(lib):
        assert lock_path(lib).read_text().startswith(f"fmdistance pid {os.getpid()}")
        with pytest.raises(LibraryBusyError, match="is being written by"):
            LibraryLock(lib, wait=False).acquire()
        with pytest.raises(LibraryBusyError):
            LibraryLock(lib, wait=0.3, on_wait=messages.append).acquire()
        with pytest.raises(LibraryBusyError):
            index_library([tmp_path], lib, wait=False)
    assert len(messages) == 1 and "waiting for" in messages[0]
    assert lock_path(lib).read_text() == ""  # released: no holder named
    with LibraryLock(lib, wait=False):  # free again
        pass


def test_killed_holder_does_not_keep_the_lock(tmp_path: Path) -> None:
    lib = tmp_path / "lib.fmd"
    code = (
        f"from fmdistance.library import LibraryLock; lock = LibraryLock({str(lib)!r}).acquire(); "
        "print('held', flush=True); input()"
    )
    holder = subprocess.Popen([sys.executable, "-c", code], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                              text=True, env=child_env())  # fmt: skip
    try:
        assert holder.stdout.readline().strip() == "held"
        with pytest.raises(LibraryBusyError):
            LibraryLock(lib, wait=False).acquire()
        holder.send_signal(signal.SIGKILL)
        holder.wait(timeout=30)
    finally:
        if holder.poll() is None:
            holder.kill()
        holder.stdin.close()
        holder.stdout.close()
    with LibraryLock(lib, wait=False):  # the system dropped the killed holder's lock
        pass


# ---------------------------------------------------------------- 3. an empty root


def test_an_empty_root_does_not_wipe_the_library(takes: Path, tmp_path: Path) -> None:
    """A root that is suddenly empty (an unmounted disk) used to give "removed 12" and an empty library."""
    out = tmp_path / "lib.fmd"
    index_library([takes], out)
    before = out.read_bytes()
    moved = tmp_path / "elsewhere"
    takes.rename(moved)
    takes.mkdir()  # the mount point, empty
    with pytest.raises(RemovalRefusedError, match=r"refusing to remove 12 of the 12 entries.*unmounted.*prune=True"):
        index_library([takes], out)
    assert out.read_bytes() == before
    rc, _ = run_cli(["index", str(takes), "-o", str(out), "--no-progress"])
    assert rc == EXIT_INPUT and out.read_bytes() == before
    # more than half of the entries gone (though the root keeps some): refused as well
    shutil.rmtree(takes)
    moved.rename(takes)
    for f in sorted(takes.rglob("*.bvh")) + sorted(takes.rglob("*.amc"))[:1]:
        f.unlink()
    with pytest.raises(RemovalRefusedError, match="refusing to remove 7 of the 12"):
        index_library([takes], out)
    assert out.read_bytes() == before
    # a few files gone: dropped as before; --prune drops the rest
    r = index_library([takes], out, prune=True)
    assert (r.removed, len(Library.open(out))) == (7, 5)
    (takes / "amc" / "02_01.amc").unlink()
    assert index_library([takes], out).removed == 1


# ---------------------------------------------------------------- 4. what killed writes leave


def test_stale_temporary_files_are_removed(takes: Path, tmp_path: Path) -> None:
    out = tmp_path / "lib.fmd"
    index_library([takes], out)
    gone = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    dead_pid = int(gone.stdout)
    stale = tmp_path / f".lib.fmd.{dead_pid}.k1ll3d_x.tmp"
    stale.write_bytes(b"PAR1 half a library")
    unowned = tmp_path / ".lib.fmd.oldstyle.tmp"  # written before temporary names carried a pid, an hour ago
    unowned.write_bytes(b"PAR1")
    os.utime(unowned, (time.time() - 7200, time.time() - 7200))
    sleeper = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        live = tmp_path / f".lib.fmd.{sleeper.pid}.writing.tmp"  # a writer that still runs
        live.write_bytes(b"PAR1")
        other = tmp_path / f".other.fmd.{dead_pid}.x.tmp"  # another file's: not ours to judge
        other.write_bytes(b"x")
        r = index_library([takes], out)
        assert not stale.exists() and not unowned.exists()
        assert live.exists() and other.exists()
        assert sum("left by an earlier run that was killed" in n for n in r.notes) == 2
    finally:
        sleeper.kill()
        sleeper.wait()


# ---------------------------------------------------------------- 5. exit code


def test_exit_code_when_nothing_could_be_indexed(tmp_path: Path) -> None:
    bad = tmp_path / "bad"
    bad.mkdir()
    (bad / "a.bvh").write_text("HIERARCHY\nROOT x\n{\n")
    (bad / "b.bvh").write_text("not a bvh\n")
    rc, text = run_cli(["index", str(bad), "-o", str(tmp_path / "bad.fmd"), "--no-progress"])
    assert rc == EXIT_INPUT and "failed 2" in text
    lib = Library.open(tmp_path / "bad.fmd")  # the failures are still recorded
    assert len(lib.failed) == 2
    synthetic.write_demo_take(bad / "good.bvh", "walk", seed=1)
    rc, text = run_cli(["index", str(bad), "-o", str(tmp_path / "bad.fmd"), "--no-progress"])
    assert rc == EXIT_OK and "indexed 1" in text and "failed 2" in text
    r = index_library([bad], tmp_path / "api.fmd")
    assert r.ok == 1 and not r.nothing_indexed
    empty = tmp_path / "empty"
    empty.mkdir()
    assert not index_library([empty], tmp_path / "empty.fmd").nothing_indexed  # nothing found is not a failure


FULL_DISK_CHILD = textwrap.dedent(
    """
    import json, os, sys
    from fmdistance.cli import main
    takes, lib, filler = sys.argv[1:]
    first = main(["index", takes, "-o", lib, "--no-progress"])
    before = open(lib, "rb").read()
    st = os.statvfs(os.path.dirname(lib))
    with open(filler, "wb") as f:  # leave a few KB: too little for the new library
        f.write(b"x" * max(st.f_bavail * st.f_frsize - 8192, 0))
    second = main(["index", takes, "-o", lib, "--no-progress", "--skip-frames", "1"])
    print(json.dumps({"first": first, "second": second, "same": open(lib, "rb").read() == before,
                      "files": sorted(os.listdir(os.path.dirname(lib)))}))
    """
)


def test_a_full_disk_leaves_the_old_library(takes: Path, tmp_path: Path) -> None:
    """On a small file system that fills up, the new library cannot be written: exit 1 with a clear
    message, the old library byte for byte, no temporary file left."""
    if shutil.which("unshare") is None:
        pytest.skip("unshare is not installed: no small file system to fill")
    small = tmp_path / "small"
    small.mkdir()
    probe = subprocess.run(["unshare", "-rm", "sh", "-c", f"mount -t tmpfs -o size=64k none {small}"],
                           capture_output=True, text=True)  # fmt: skip
    if probe.returncode != 0:
        pytest.skip(f"cannot mount a small tmpfs here (unshare -rm): {probe.stderr.strip()}")
    script = tmp_path / "child.py"
    script.write_text(FULL_DISK_CHILD)
    cmd = (f"mount -t tmpfs -o size=512k none {small} && exec {sys.executable} {script} {takes} "
           f"{small / 'lib.fmd'} {small / 'filler'}")  # fmt: skip
    r = subprocess.run(["unshare", "-rm", "sh", "-c", cmd], capture_output=True, text=True, timeout=300,
                       env=child_env())  # fmt: skip
    assert "Traceback" not in r.stderr, r.stderr
    result = json.loads(r.stdout.strip().splitlines()[-1])
    assert (result["first"], result["second"], result["same"]) == (EXIT_OK, EXIT_INPUT, True), r.stderr
    assert "cannot write the library" in r.stderr and "No space left on device" in r.stderr
    assert result["files"] == [".lib.fmd.lock", "filler", "lib.fmd", "lib.fmd.windows.parquet"]


def test_store_refuses_a_table_it_cannot_write(tmp_path: Path) -> None:
    table = pa.table({"x": [1]})
    with pytest.raises(FMDistanceError, match="cannot be read back"):
        _store.write_library_file(tmp_path / "x.fmd", table)
    assert list(tmp_path.iterdir()) == []
