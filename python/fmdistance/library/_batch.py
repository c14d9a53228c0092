"""The profile stage of indexing for plain BVH and AMC files: batches through the native core.

One call of ``_core.profile_files`` reads a batch of files on all the run's threads (rayon), each
file once for both its SHA-256 and its parse, and hands back per file its hash, the core's profile
and the frames it read (for the glitch detector: no second read). Python then finishes each file as
:func:`fmdistance.profile` would (bind pose, checks, heading, ...), so an entry made here equals the
one the per-file path makes; compressed files, ``.npz``, ``.c3d`` and files whose stored entry may
still hold (``may_keep``) take the per-file path.

Skeletons are shared by fingerprint of the header (BVH) or by ASF (AMC); the heading of a BVH rig is
resolved once per fingerprint and run.
"""

from __future__ import annotations

import contextlib
import gc
import math
import os
import time
import warnings
from collections.abc import Callable, Iterator
from concurrent.futures import Future, ThreadPoolExecutor
from concurrent.futures import wait as wait_futures
from typing import Any

import numpy as np

from .. import _core
from ..errors import FMDistanceError, FMDistanceWarning
from ..io import _native, _open
from ..io._rate import check_fps as _check_fps
from ..io.amc import amc_skeleton, angle_scale_unit, resolve_fps
from ..io.bvh import _cached_skeleton, profiled_bvh
from ..motion import Motion
from ..profile import DEFAULT_TIME_BASE, _finish, _finish_bvh, _heading, profile_spec
from ..rig import root_chain

__all__ = ["batchable", "run_batches", "profile_files"]

#: Files and bytes per call of the core: enough to keep every thread busy, few enough for a steady
#: progress bar and bounded memory (the frames of a batch are held until its entries are made).
_BATCH_FILES = 32
_BATCH_BYTES = 96 << 20
#: The core reads the next batch in a worker thread while Python finishes this one; False: one after
#: the other in the calling thread (for a profile of the run that sees the core's calls).
_PREFETCH = True


def batchable(fmt: str, path: str, may_keep: bool) -> bool:
    """Whether a file goes through the batch path (plain BVH or AMC, to be profiled for sure)."""
    if fmt not in ("bvh", "amc") or may_keep:
        return False
    # os.path.splitext(path)[1] by string work: the last dot of the name, not a leading one
    cut = path.rfind(os.sep) + 1
    dot = path.rfind(".")
    ext = path[dot:] if dot > cut and path[cut:dot].lstrip(".") else ""
    return ext.lower() not in _open.COMPRESSIONS


def _raise(exc: BaseException):
    raise exc


def _mapped(path: str, exc: BaseException) -> BaseException:
    """The exception a single-file call would have raised for the core's ``exc`` (path, line, kind)."""
    try:
        _native.call(path, _raise, exc)
    except BaseException as e:  # noqa: BLE001 - it is returned, not swallowed
        return e
    return exc


def _fingerprint(header: dict) -> tuple[int, int]:
    """A BVH header's skeleton key, as the skeleton cache of :mod:`fmdistance.io.bvh` has it."""
    return header["fingerprint"], len(header["joints"])


class _Specs:
    """What the core needs per skeleton, built once per batch run (AMC: per ASF; BVH: per fingerprint)."""

    def __init__(self, up: str | None) -> None:
        self.up = up or "y"
        self.amc: list[tuple] = []
        self._amc_ix: dict[int, int] = {}
        self._amc_keep: list[Any] = []
        #: (fingerprint, joints) -> {"skeleton", "arg", "lateral"}, as profile()'s resolver leaves them
        self.bvh: dict[int, dict] = {}

    def amc_index(self, skel_asf, up: str) -> tuple[int, Any]:
        key = id(skel_asf)
        if key not in self._amc_ix:
            from ..glitch import to_radians  # lazy: loads pandas, pyarrow

            skel = skel_asf.skeleton
            rotation, scale, joints = profile_spec(skel)
            chain = root_chain(skel)
            heading, lat = _heading(skel, chain, up)
            self.amc.append((list(skel_asf.layout), rotation, scale, joints, chain.spec(skel), heading,
                             to_radians(skel)))  # fmt: skip
            self._amc_ix[key] = len(self.amc) - 1
            self._amc_keep.append((skel_asf, lat))
        i = self._amc_ix[key]
        return i, self._amc_keep[i][1]

    def resolve(self, header: dict):
        """The core's heading callback for a BVH header (once per fingerprint: the first answer is kept
        for the whole run, with the skeleton it was made for)."""
        hit = self.bvh.get(_fingerprint(header))
        if hit is not None:
            return hit["arg"]
        found: dict = {}
        found["skeleton"] = sk = _cached_skeleton(header)
        found["arg"], found["lateral"] = _heading(sk, root_chain(sk), self.up)
        self.bvh[_fingerprint(header)] = found
        return found["arg"]


def profile_files(
    jobs: list[dict[str, Any]], *, threads: int, specs: _Specs, cancel=None, hop: int = 0, curves: bool = False,
    hop_s: float = 0.0,
) -> list[dict[str, Any]]:
    """One call of the core for ``jobs`` (dicts with path, format, fps, asf, skip_frames, up_axis).

    ``hop_s`` > 0: each file's window hop is that many seconds in its own frames, worked out by the
    core from the rate it reads (its ``"hop"``), instead of ``hop`` frames for all.

    Returns per job the core's dict plus ``"amc"`` (the AMC's skeleton, notes and rate) where it
    applies. Errors in the options of a job (a bad fps) come back as its ``"error"``.
    """
    items, extra = [], []
    for j in jobs:
        path, fmt, skip = j["path"], j["format"], j["skip_frames"] or 0
        try:
            if fmt == "bvh":
                items.append((path, "bvh", _check_fps(j["fps"], path), skip, -1))
                extra.append(None)
            else:
                skel_asf, notes = amc_skeleton(path, j["asf"])
                rate, src, fps_notes = resolve_fps(j["fps"], path)
                ix, lat = specs.amc_index(skel_asf, j["up_axis"] or "y")
                items.append((path, "amc", float(rate), skip, ix))
                extra.append({"skel": skel_asf.skeleton, "notes": notes, "rate": rate, "src": src,
                              "fps_notes": fps_notes, "lateral": lat})  # fmt: skip
        except Exception as e:  # noqa: BLE001 - recorded against its file
            items.append(None)
            extra.append({"error": e})
    live = [it for it in items if it is not None]
    bases = {j.get("time_base", DEFAULT_TIME_BASE) for j in jobs} or {DEFAULT_TIME_BASE}
    if len(bases) > 1:
        raise FMDistanceError(f"one batch takes one time base, got {sorted(bases)}")
    got = iter(_core.profile_files(
        live, specs.amc, threads, curves, hop, True, specs.resolve, cancel, time_base=bases.pop(), hop_s=hop_s
    ))  # fmt: skip
    out = []
    for it, ex in zip(items, extra, strict=True):
        if it is None:
            out.append({"sha256": None, "error": ex["error"], "options": True})
            continue
        d = next(got)
        if ex is not None:
            d["amc"] = ex
        out.append(d)
    return out


def finish_one(job: dict[str, Any], d: dict[str, Any], specs: _Specs, *, hop: int = 0, curves: bool = False):
    """The :class:`~fmdistance.profile.EnergyProfile` and frames of a batch result, as
    ``profile(path, fps=..., asf=..., skip_frames=..., up_axis=..., format=...)`` gives it, but for its
    ``path``: None (the entry keeps the path's text; a ``Path`` per take is some 25 calls of Python).

    Raises what :func:`fmdistance.profile` would raise for the file.
    """
    path = job["path"]
    if "error" in d:
        raise finish_error(job, d)
    explicit = job["skip_frames"]
    auto, skip = explicit is None, explicit or 0
    up = job["up_axis"] or "y"
    res, frames = d["result"], d["frames"]
    if job["format"] == "bvh":
        header = d["header"]
        parts = profiled_bvh(path, _check_fps(job["fps"], path), header, d["data"], res, d["rate"])
        found = specs.bvh.get(_fingerprint(header), {})
        if found.get("skeleton") is not None and found["skeleton"] is not parts[0]:
            # equal headers, equal skeletons: the one the heading was resolved with (the skeleton cache
            # may have let it go since, with more rigs in a run than it holds)
            parts = (found["skeleton"], *parts[1:])
        p = _finish_bvh(
            path, parts, found, up=up, skip=skip, curves=curves, auto=auto, hop=hop, compression=None,
            time_base=job.get("time_base", DEFAULT_TIME_BASE), as_path=False,
        )  # fmt: skip
        return p, frames
    a = d["amc"]
    skel, notes = a["skel"], list(a["notes"])
    unit = angle_scale_unit(d["info"], skel, notes)
    if unit != skel.angle_unit:
        return None, None  # the AMC's own unit disagrees with its ASF: the per-file path redoes it
    p = _finish(
        res, skel, fps=a["rate"], fps_source=a["src"], up=up, path=path, fmt="amc", notes=notes + a["fps_notes"],
        skip=skip, curves=curves, auto=auto, chain=root_chain(skel), hop=hop, lateral=a["lateral"],
        compression=None, fps_detail=None, time_base=job.get("time_base", DEFAULT_TIME_BASE), as_path=False,
    )  # fmt: skip
    return p, frames


def glitch_motion(p, frames: np.ndarray, explicit_skip: int | None) -> Motion:
    """The motion :func:`fmdistance.glitch.glitches_of` would read again: the frames profiled."""
    start = int(p.skipped_frames) - int(explicit_skip or 0)
    return Motion(channels=np.ascontiguousarray(frames[start:]), skeleton=p.skeleton, fps=p.fps,
                  fps_source=p.fps_source, format=p.format, skipped_frames=int(p.skipped_frames))  # fmt: skip


def chunks(jobs: list[Any], sizes: list[int]) -> Iterator[list[int]]:
    """Indices of ``jobs`` in batches of at most ``_BATCH_FILES`` files and ``_BATCH_BYTES`` bytes."""
    cur: list[int] = []
    nbytes = 0
    for i, size in enumerate(sizes):
        if cur and (len(cur) >= _BATCH_FILES or nbytes + size > _BATCH_BYTES):
            yield cur
            cur, nbytes = [], 0
        cur.append(i)
        nbytes += size
    if cur:
        yield cur


@contextlib.contextmanager
def _gc_paused() -> Iterator[None]:
    """The cyclic garbage collector off for the block: the entries of a run make many containers and
    no cycles, and each collection would walk every one of them again."""
    was = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was:
            gc.enable()


def run_batches(
    jobs: list[dict[str, Any]],
    sizes: list[int],
    *,
    threads: int,
    up: str | None,
    cancel=None,
    on_batch: Callable[[list[int], list[dict[str, Any]], _Specs], None],
    hop: int = 0,
    curves: bool = False,
    hop_s: float = 0.0,
) -> None:
    """Profiles ``jobs`` batch by batch; ``on_batch(indices, core_dicts, specs)`` runs in the calling
    thread for each batch while the core reads the next one.

    A ``KeyboardInterrupt`` sets ``cancel`` (the core stops at its next chunk) and waits for the
    core before it is passed on.
    """
    specs = _Specs(up)
    batches = list(chunks(jobs, sizes))
    if not batches:
        return
    pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="fmdistance-batch")

    def submit(ix: list[int]) -> Future:
        return pool.submit(profile_files, [jobs[i] for i in ix], threads=threads, specs=specs, cancel=cancel,
                           hop=hop, curves=curves, hop_s=hop_s)  # fmt: skip

    try:
        if not _PREFETCH:
            with _gc_paused():
                for ix in batches:
                    got = profile_files([jobs[i] for i in ix], threads=threads, specs=specs, cancel=cancel, hop=hop,
                                        curves=curves, hop_s=hop_s)  # fmt: skip
                    on_batch(ix, got, specs)
            pool.shutdown(wait=True)
            return
        with _gc_paused():
            fut = submit(batches[0])
            for b, ix in enumerate(batches):
                while not wait_futures([fut], timeout=0.25).done:
                    pass  # the calling thread stays free to take Ctrl-C
                got = fut.result()
                if b + 1 < len(batches):
                    fut = submit(batches[b + 1])
                on_batch(ix, got, specs)
    except BaseException:
        if cancel is not None:
            cancel.set()
        pool.shutdown(wait=True, cancel_futures=True)
        raise
    pool.shutdown(wait=True)


def bench_pass(paths: list[str], *, threads: int = 1) -> float:
    """Seconds of the core's batch pass alone (hash, parse, profile, frames kept) over ``paths``."""
    items = [(os.fspath(p), "bvh", None, 0, -1) for p in paths if str(p).lower().endswith(".bvh")]
    specs = _Specs("y")
    amc = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FMDistanceWarning)
        for p in paths:
            if str(p).lower().endswith(".amc"):
                skel_asf, _ = amc_skeleton(p)
                ix, _ = specs.amc_index(skel_asf, "y")
                amc.append((os.fspath(p), "amc", 120.0, 0, ix))
    t0 = time.perf_counter()
    out = _core.profile_files(items + amc, specs.amc, threads, False, 0, True, specs.resolve, None)
    dt = time.perf_counter() - t0
    bad = [d["error"] for d in out if "error" in d]
    if bad:
        raise FMDistanceError(f"{len(bad)} file(s) failed in the benchmark pass: {bad[0]}")
    return dt


def finish_error(job: dict[str, Any], d: dict[str, Any]) -> BaseException:
    """The exception of a file the core could not read (as the per-file path reports it)."""
    return d["error"] if d.get("options") else _mapped(job["path"], d["error"])


def glitch_entry(p, frames: np.ndarray, explicit_skip: int | None, candidates=None) -> dict[str, Any]:
    """The glitch columns of an entry from the frames the core read (:func:`fmdistance.glitch.glitch_columns`);
    ``candidates``: the tracks the core's cheap pass left (None: all)."""
    from ..glitch import GLITCH_COLUMNS, find_glitches  # lazy: loads pandas, pyarrow

    if candidates is not None and not candidates[0] and not candidates[1]:
        # the core found every value finite and no track that can hold a glitch: the rule would find
        # none (the columns of an empty Glitches)
        return {"glitch_frames": 0, "glitch_events": 0, "glitch_score": 0.0}
    try:
        return find_glitches(glitch_motion(p, frames, explicit_skip), candidates=candidates).columns()
    except Exception:  # noqa: BLE001 - as glitch_columns: null is "not known", never a failed entry
        return dict.fromkeys(GLITCH_COLUMNS)


def glitch_entries(
    items: list[tuple[Any, np.ndarray, np.ndarray, int | None]], *, threads: int
) -> list[dict[str, Any]]:
    """:func:`glitch_entry` of each (profile, frames, steps, explicit skip), the tracks that cannot hold a glitch
    ruled out first by the core on ``threads`` threads; the exact rule then runs on the few left, in the core
    too (``_core.glitch_columns``: the rule of :func:`fmdistance.glitch.find_glitches`, checked against it)."""
    from ..glitch import glitch_spec  # lazy: loads pandas, pyarrow

    specs: list[tuple] = []
    where: dict[int, int] = {}
    args = []
    for p, frames, steps, explicit in items:
        key = id(p.skeleton)
        if key not in where:
            where[key] = len(specs)
            specs.append(glitch_spec(p.skeleton))
        start = int(p.skipped_frames) - int(explicit or 0)
        args.append((frames, steps, start, where[key]))
    cands = _core.glitch_candidates(args, specs, _MIN_DISPLACEMENT, _MIN_RATIO, threads)
    out: list[dict[str, Any] | None] = []
    exact, rigs, rig_of = [], [], {}
    for (p, frames, _, explicit), (rot, trans, finite), (_, _, start, si) in zip(items, cands, args, strict=True):
        if not finite:  # the exact rule in NumPy says what is not finite (and gives nulls)
            out.append(glitch_entry(p, frames, explicit, None))
            continue
        if not rot and not trans:  # no track can hold a glitch: the columns of an empty result
            out.append({"glitch_frames": 0, "glitch_events": 0, "glitch_score": 0.0})
            continue
        if si not in rig_of:
            rig_of[si] = len(rigs)
            rigs.append(_glitch_rig(p.skeleton, specs[si]))
        gap = max(1, int(math.floor(_MAX_GAP * p.fps + 0.5)))
        exact.append((len(out), (frames, start, rig_of[si], list(rot), list(trans), gap)))
        out.append(None)
    if exact:  # the exact rule on the tracks left, in the core (its NumPy statement: fmdistance.glitch)
        got = _core.glitch_columns([a for _, a in exact], rigs, (_MIN_DISPLACEMENT, _MIN_Z, _MIN_RATIO, _TOLERANCE),
                                   threads)  # fmt: skip
        for (i, _), (n_frames, n_events, score) in zip(exact, got, strict=True):
            out[i] = {"glitch_frames": n_frames, "glitch_events": n_events, "glitch_score": score}
    return out  # type: ignore[return-value]


def _glitch_rig(skeleton, spec: tuple) -> tuple:
    """What ``_core.glitch_columns`` needs of a rig: per rotation track of ``spec`` (:func:`glitch_spec`) its
    Euler factors (axis, column) in rotation order and weight, the translation joints' columns and
    weights, the factor to radians."""
    from ..glitch import to_radians  # lazy: loads pandas, pyarrow

    joints = profile_spec(skeleton)[2]
    rot, rot_w, trans, trans_w = spec
    return ([[(int(a), int(c)) for a, c in joints[j]] for j in rot], list(rot_w), [list(t) for t in trans],
            list(trans_w), float(to_radians(skeleton)))  # fmt: skip


#: The default rule of :func:`fmdistance.glitch.find_glitches`, which library entries use.
_MIN_DISPLACEMENT = 0.1
_MIN_RATIO = 1.5
_MIN_Z = 8.0
_MAX_GAP = 0.2
_TOLERANCE = 0.5
