"""``index_library(..., dask_scheduler=...)``: the profile stage on a real Dask cluster (a LocalCluster
of two worker processes on 127.0.0.1) gives the library a local run gives, also when a worker dies
mid-run."""

from __future__ import annotations

import os
import signal
import warnings
from pathlib import Path

import pytest
from fmdistance.datasets import synthetic
from fmdistance.errors import FMDistanceError
from fmdistance.library import Library, _dask, index_library
from glitchgen import inject, vigorous
from test_index_batch import _same

distributed = pytest.importorskip("distributed", reason="the Dask tests need dask[distributed] (the dask extra)")


@pytest.fixture(scope="module")
def cluster():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        c = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                     dashboard_address=None)  # fmt: skip
    yield c
    c.close()


def _takes(root: Path, n: int) -> Path:
    from fmdistance.io.writers import write_amc, write_bvh

    root.mkdir(parents=True)
    for i in range(n):
        if i % 3 == 2:
            m, _ = inject(vigorous(("run", "jump", "dance")[i % 3], seed=i, seconds=3.0), n=2, seed=i)
            (write_bvh if i % 2 else write_amc)(root / (f"{i:02d}.bvh" if i % 2 else f"01_{i:02d}.amc"), m)
        else:
            synthetic.write_demo_take(root / (f"t{i:02d}.bvh" if i % 2 else f"02_{i:02d}.amc"), "walk", seed=i)
    (root / "broken.bvh").write_text("HIERARCHY\nROOT x\n{\n")
    return root


def _run(roots, out: Path, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return index_library(roots, out, jobs=2, **kw)


def test_dask_library_equals_local(cluster, tmp_path: Path) -> None:
    root = _takes(tmp_path / "takes", 12)
    local = _run([root], tmp_path / "local.fmd")
    remote = _run([root], tmp_path / "dask.fmd", dask_scheduler=cluster.scheduler_address)
    assert remote.indexed == local.indexed == 12 and len(remote.failed) == 1
    assert _same(Library.open(tmp_path / "local.fmd"), Library.open(tmp_path / "dask.fmd")) == 13


def test_a_worker_killed_mid_run_loses_and_duplicates_nothing(cluster, tmp_path: Path, monkeypatch) -> None:
    root = _takes(tmp_path / "takes", 30)
    monkeypatch.setattr(_dask, "_CHUNK_FILES", 1)  # one task per file: many in flight when the worker dies
    client = distributed.Client(cluster.scheduler_address)
    seen: list = []
    killed: list = []

    def progress(ev) -> None:
        seen.append(ev.path)
        if len(seen) == 3 and not killed:
            victim = sorted(client.scheduler_info()["workers"])[0]
            killed.append(victim)
            pid = client.run(os.getpid, workers=[victim])[victim]
            os.kill(pid, signal.SIGKILL)  # as the OOM killer would: no goodbye to the scheduler

    try:
        _run([root], tmp_path / "dask.fmd", dask_scheduler=cluster.scheduler_address, progress=progress)
    finally:
        client.close()
    assert killed
    assert len(seen) == len(set(seen)) == 31  # each file's entry once
    _run([root], tmp_path / "local.fmd")
    assert _same(Library.open(tmp_path / "local.fmd"), Library.open(tmp_path / "dask.fmd")) == 31


def test_an_unreachable_scheduler_is_a_clear_error(tmp_path: Path) -> None:
    root = _takes(tmp_path / "takes", 2)
    with pytest.raises(FMDistanceError, match="cannot reach the Dask scheduler"):
        _run([root], tmp_path / "x.fmd", dask_scheduler="tcp://127.0.0.1:9")
    assert not (tmp_path / "x.fmd").exists()
