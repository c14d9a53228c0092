"""The profile stage of indexing on a Dask cluster (``fmdistance index --dask-scheduler``).

The planned files are cut into chunks (a few files, a few tens of MB each); every chunk is one Dask
task that runs the very profile stage a local run runs (:func:`._index.profile_batch`: the native
batch path, the per-file path for the rest) on the worker's threads and sends the entries back. The
client merges and writes them as a local run does, so the library is the one a local run leaves.

The files must lie on storage every worker sees, under the same paths. A task is pure (it reads
files and returns entries), so a worker that dies mid-run costs nothing but time: the scheduler runs
its tasks again elsewhere, and each chunk's answer is taken once.
"""

from __future__ import annotations

import os
import socket
import uuid
from collections.abc import Callable
from typing import Any
from urllib.parse import urlsplit

from ..errors import FMDistanceError

__all__ = ["profile_on_dask", "LOCAL"]

#: ``--dask-scheduler local``: a LocalCluster on this machine (processes, 127.0.0.1).
LOCAL = "local"
_CHUNK_FILES = 16
_CHUNK_BYTES = 64 << 20


def _chunks(tasks: list, max_files: int, max_bytes: int) -> list[list]:
    out: list[list] = []
    cur: list = []
    nbytes = 0
    for tl in tasks:
        size = tl[0].size or 0
        if cur and (len(cur) >= max_files or nbytes + size > max_bytes):
            out.append(cur)
            cur, nbytes = [], 0
        cur.append(tl)
        nbytes += size
    if cur:
        out.append(cur)
    return out


def _worker_threads() -> int:
    try:
        from distributed import get_worker  # lazy: optional (fmdistance[dask])

        return max(int(get_worker().state.nthreads), 1)
    except Exception:  # noqa: BLE001 - outside a worker, or another distributed version
        try:
            return max(len(os.sched_getaffinity(0)), 1)
        except (AttributeError, OSError):
            return os.cpu_count() or 1


def run_chunk(chunk: list, work: Callable[..., Any], jobs: int | None = None) -> list[tuple[Any, Any]]:
    """Runs on a worker: (task, result) of each file of ``chunk``, as a local run makes them with
    ``work`` (:func:`._index.profile_batch`, passed in so that this module does not import the indexer)."""
    out: list[tuple[Any, Any]] = []
    work(chunk, jobs=jobs or _worker_threads(), on_done=lambda t, r: out.append((t, r)))
    return out


def _client(scheduler: str, n_workers: int | None):
    try:
        from distributed import Client, LocalCluster  # lazy: optional (fmdistance[dask])
    except ImportError:
        raise FMDistanceError(
            "dask_scheduler= needs Dask: pip install 'fmdistance[dask]' (dask[distributed])"
        ) from None
    if scheduler == LOCAL:
        n = n_workers or 2
        cores = os.cpu_count() or 1
        cluster = LocalCluster(n_workers=n, threads_per_worker=max(cores // n, 1), processes=True, host="127.0.0.1",
                               dashboard_address=None)  # fmt: skip
        return Client(cluster), cluster
    _refused(scheduler)
    try:
        return Client(scheduler, timeout="20s"), None
    except (OSError, TimeoutError, ValueError) as e:
        raise FMDistanceError(f"cannot reach the Dask scheduler at {scheduler}: {e}") from None


def _refused(scheduler: str) -> None:
    """Fails at once for a ``tcp://host:port`` where nothing listens (the client would retry for its
    whole timeout); other addresses, and hosts that do not answer, are left to the client."""

    try:
        u = urlsplit(scheduler)
        host, port = u.hostname, u.port
    except ValueError:
        return
    if u.scheme != "tcp" or host is None or port is None:
        return
    try:
        socket.create_connection((host, port), timeout=2.0).close()
    except ConnectionRefusedError as e:
        raise FMDistanceError(f"cannot reach the Dask scheduler at {scheduler}: {e.strerror or e}") from None
    except OSError:
        return  # no answer within the probe's time: the client says more


def profile_on_dask(
    tasks: list,
    *,
    scheduler: str,
    work: Callable[..., Any],
    on_done: Callable[[Any, Any], None],
    n_workers: int | None = None,
    chunk_files: int = _CHUNK_FILES,
    chunk_bytes: int = _CHUNK_BYTES,
) -> list:
    """Profiles ``tasks`` (:func:`._index.plan`'s) on the cluster at ``scheduler`` (an address, or
    ``"local"``) with ``work(tasks, jobs=, on_done=)`` (:func:`._index.profile_batch`) on each worker;
    ``on_done(task, result)`` runs here as each file's entry arrives.

    Raises
    ------
    FMDistanceError
        When Dask is not installed, the scheduler cannot be reached, or a chunk failed on every
        worker that tried it (a worker killed by it, say); nothing is written then.
    KeyboardInterrupt
        Passed on after the chunks still queued are cancelled.
    """
    if not tasks:
        return []
    client, cluster = _client(scheduler, n_workers)
    from distributed import as_completed  # lazy: optional (fmdistance[dask])

    results = []
    run = uuid.uuid4().hex[:12]
    futures = []
    try:
        chunks = _chunks(tasks, chunk_files, chunk_bytes)
        futures = [client.submit(run_chunk, c, work, key=f"fmdistance-index-{run}-{i}", pure=False, retries=2)
                   for i, c in enumerate(chunks)]  # fmt: skip
        for fut in as_completed(futures):
            try:
                got = fut.result()
            except Exception as e:  # noqa: BLE001 - a chunk that failed everywhere (KilledWorker, ...)
                files = [t.found.path for t, _ in chunks[futures.index(fut)]]
                raise FMDistanceError(
                    f"a Dask task failed on every worker that tried it ({type(e).__name__}: {e}); its files: "
                    + ", ".join(files[:5]) + (" ..." if len(files) > 5 else "") + ". Nothing was written"
                ) from None
            for t, r in got:
                results.append(r)
                on_done(t, r)
    except BaseException:
        client.cancel(futures)
        raise
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    return results
