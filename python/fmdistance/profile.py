"""The FMDistance energy profile of a motion (section 3 and appendix A of the paper).

For every channel: angles are unwrapped (period 360 degrees), smoothed over full
windows only (N frames give N-M+1 smoothed frames, so at least M+1 frames are
needed), differentiated (first difference over the frame period), squared and
averaged over frames. The quaternion variant does the same per joint on unit
quaternions and projects the angular velocity on the joint's DOF axes. All angular
energies are in (deg/s)^2; translation energies are in (length unit/s)^2.

The *time base* says what the smoothing means (:data:`TIME_BASES`):

* ``"seconds"`` (the default): the velocity is the motion convolved with the derivative
  of a Gaussian of :data:`SIGMA_SECONDS` (40 ms, cut at :data:`HALF_WIDTH_SECONDS`, 4 sigma, each
  side), sampled on a canonical grid: every r-th frame, r the largest power of two that keeps at
  least :data:`GRID_MIN_FPS` (120, 60, 30 fps: a 30 fps grid), the taps r frames apart at the
  file's rate. A take's energy is then the mean over the r phases of the take decimated to the
  grid, so a take and its copy that keeps every 2nd or 4th frame see the same aliasing of
  jitter above 15 Hz. The filter is a property of time, not of the
  frames, so the same motion at 120, 60 or 30 fps gives the same energies (the smoothing
  passes 3.3 Hz at half power and almost nothing above 10 Hz, which 24 fps still resolves);
  a take then needs a third of a second and one frame (M = 2 ceil(0.16 fps)). The quaternion
  variant takes the exact rotation between consecutive smoothed frames (its angle over the frame
  period, not the chord, which shrinks with the period); lengths are in body heights
  (:attr:`EnergyProfile.body_height`).
* ``"paper"``: the paper's 5-frame moving average at the file's rate (M = 5), as in its
  tables: ``reproduce`` and ``sweep`` use it. Its energies depend on the frame rate.

The computation runs in the Rust core in one pass; profiling from a path keeps
no frames in memory (an AMASS ``.npz`` is converted block by block).

Sources that store rotations natively (SMPL axis-angle: :attr:`Motion.quaternions`)
give the quaternion variant each joint's rotation directly, with no detour through
Euler angles. Motions with gaps (C3D markers: NaN samples and
:attr:`Motion.allow_gaps`) are profiled per run of present frames: a channel's
energies average only the velocities whose six frames are all present, and
:attr:`EnergyProfile.missing` records the fraction of frames missing.
"""

from __future__ import annotations

import math
import os
import warnings
from pathlib import Path

import numpy as np

from . import _core
from ._energy_profile import (  # noqa: F401
    _AXES,
    DEFAULT_TIME_BASE,
    GRID_MIN_FPS,
    HALF_WIDTH_SECONDS,
    MIN_FRAMES,
    SIGMA_SECONDS,
    TIME_BASES,
    EnergyProfile,
    HeadingStats,
    TimeBase,
    Variant,
    check_time_base,
    grid_step,
    min_frames,
    total_energy,
)
from .bindpose import detect_bind_pose
from .checks import FrameFacts, check_take, rotation_mask, without_checks
from .errors import FMDistanceError, FMDistanceWarning, TooFewFramesError
from .io import _formats, _native, _open, detect_format
from .io.amc import amc_skeleton, angle_scale_unit, resolve_fps
from .io.asf import AsfSkeleton
from .io.bvh import _cached_skeleton as skeleton_from_header_cached
from .io.bvh import profile_bvh_file
from .io.npz import open_npz
from .motion import Motion, Skeleton
from .rig import body_height, lateral_axis, root_chain

__all__ = [
    "EnergyProfile", "HeadingStats", "profile", "profile_spec", "total_energy", "MIN_FRAMES", "TIME_BASES",
    "DEFAULT_TIME_BASE", "min_frames",
]  # fmt: skip



_SPECS: dict[int, tuple[Skeleton, tuple]] = {}


def profile_spec(skeleton: Skeleton) -> tuple[list[bool], list[float], list[list[tuple[int, int]]]]:
    """What the core needs per channel (rotation?, scale to degrees) and per joint (axes, columns)."""
    hit = _SPECS.get(id(skeleton))
    if hit is not None and hit[0] is skeleton:
        return hit[1]
    spec = _profile_spec(skeleton)
    if len(_SPECS) > 256:
        _SPECS.clear()
    _SPECS[id(skeleton)] = (skeleton, spec)
    return spec


def _profile_spec(skeleton: Skeleton) -> tuple[list[bool], list[float], list[list[tuple[int, int]]]]:
    rad = skeleton.angle_unit == "rad"
    rotation = [c.kind == "rotation" for c in skeleton.channels]
    scale = [math.degrees(1.0) if (r and rad) else 1.0 for r in rotation]
    joints = []
    for j in skeleton.joints:
        if not j.rotation_order:
            continue
        by_axis = {skeleton.channels[c].axis: c for c in j.columns if skeleton.channels[c].kind == "rotation"}
        joints.append([(_AXES.index(a.lower()), by_axis[a.lower()]) for a in j.rotation_order])
    return rotation, scale, joints


def _check_finite(m: Motion) -> None:
    from .io._files import MAX_VALUE

    bad = ~np.isfinite(m.channels)
    what = "non-finite"
    if not bad.any():
        bad = np.abs(m.channels) > MAX_VALUE
        what = f"out-of-range (over {MAX_VALUE:g} in magnitude, energies would overflow)"
    if bad.any():
        frame, col = (int(v) for v in np.argwhere(bad)[0])
        raise FMDistanceError(
            f"{m!r} has {int(bad.sum())} {what} value(s); the first at frame {frame + 1}, "
            f"channel {m.skeleton.channels[col].name} ({m.channels[frame, col]})"
        )


def _resolve_up(given: str | None, stated: str | None, notes: list[str]) -> tuple[str, list[str]]:
    """The up axis given, else the file's own, else y; a note where the two disagree."""
    if given is None:
        return stated or "y", notes
    if stated is not None and stated != given:
        notes = [*notes, f"up axis {given} as asked; the file's own is {stated}"]
    return given, notes


def _check_quaternions(m: Motion) -> np.ndarray:
    q = np.ascontiguousarray(m.quaternions, dtype=np.float64)
    norm = np.linalg.norm(q, axis=-1)
    bad = ~(np.isfinite(norm) & (norm > 1e-12))
    if bad.any():
        frame, joint = (int(v) for v in np.argwhere(bad)[0])
        name = [j.name for j in m.skeleton.joints if j.rotation_order][joint]
        raise FMDistanceError(
            f"{m!r} has {int(bad.sum())} quaternion(s) that are not finite or zero; the first at frame "
            f"{frame + 1}, joint {name}"
        )
    return q


def _profile_blocks(
    skeleton: Skeleton, blocks, dt: float, curves: bool, chain, hop=0, heading=None, time_base=DEFAULT_TIME_BASE
) -> dict:
    """The core's result for (channels, quaternions) blocks of frames, fed in order."""
    rotation, scale, joints = profile_spec(skeleton)
    prof = _core.ArrayProfiler(
        rotation, scale, joints, dt, curves, chain.spec(skeleton), True, hop, heading, time_base=time_base
    )
    for ch, q in blocks:
        prof.feed(np.ascontiguousarray(ch, dtype=np.float64), np.ascontiguousarray(q, dtype=np.float64))
    return prof.finish()


def _runs(ok: np.ndarray, least: int) -> list[tuple[int, int]]:
    """(start, stop) of the runs of True at least ``least`` long."""
    d = np.diff(np.concatenate([[0], ok.astype(np.int8), [0]]))
    starts, stops = np.flatnonzero(d == 1), np.flatnonzero(d == -1)
    return [(int(a), int(b)) for a, b in zip(starts, stops, strict=True) if b - a >= least]


def _profile_gaps(m: Motion, skip: int, curves: bool, time_base: str) -> tuple[dict, np.ndarray, list[str]]:
    """The core's result for a motion with gaps, from the runs of present frames of each joint.

    A joint's channels are profiled over each run of frames where all of them are present
    (joints without gaps together, in one pass); energies are weighted by velocities, means
    by frames. Root energies are those of the root joint's own translation channels.
    """
    skel = m.skeleton
    x = m.channels[skip:]
    n, k = x.shape
    dt = 1.0 / m.fps
    rotation, scale, joints = profile_spec(skel)
    finite = np.isfinite(x)
    least = min_frames(m.fps, time_base)
    nv = max(n - (least - 1), 0)
    acc = {key: np.zeros(k) for key in ("euler", "quaternion", "mean", "vel", "frames")}
    mrot, mrot_n = np.zeros((len(joints), 9)), np.zeros(len(joints))
    ce = np.full((nv, k), np.nan) if curves else None
    cq = np.full((nv, k), np.nan) if curves else None

    def run(cols: list[int], a: int, b: int) -> None:
        local = {c: i for i, c in enumerate(cols)}
        jidx = [ji for ji, axes in enumerate(joints) if axes[0][1] in local]
        spec = [[(ax, local[c]) for ax, c in joints[ji]] for ji in jidx]
        sub = np.ascontiguousarray(x[a:b, cols])
        r = _core.profile_array(
            sub, [rotation[c] for c in cols], [scale[c] for c in cols], spec, dt, 0, curves, [], time_base=time_base
        )
        v, f = int(r["n_velocities"]), int(r["n_frames"])
        acc["euler"][cols] += r["euler"] * v
        acc["quaternion"][cols] += r["quaternion"] * v
        acc["vel"][cols] += v
        acc["mean"][cols] += r["mean"] * f
        acc["frames"][cols] += f
        if jidx:
            mrot[jidx] += np.asarray(r["mean_rotation"]).reshape(len(jidx), 9) * f
            mrot_n[jidx] += f
        if ce is not None and cq is not None:
            ce[a : a + v, cols] = r["curves_euler"]
            cq[a : a + v, cols] = r["curves_quaternion"]

    groups = [list(j.columns) for j in skel.joints if j.columns]
    clean = [c for g in groups if finite[:, g].all() for c in g]
    if clean and n >= least:
        run(clean, 0, n)
    for g in groups:
        if not finite[:, g].all():
            for a, b in _runs(finite[:, g].all(axis=1), least):
                run(g, a, b)
    vel, frames = acc["vel"], acc["frames"]
    with np.errstate(invalid="ignore", divide="ignore"):
        euler = np.where(vel > 0, acc["euler"] / vel, 0.0)
        quaternion = np.where(vel > 0, acc["quaternion"] / vel, 0.0)
        present = np.where(finite, x, 0.0).sum(axis=0) / np.maximum(finite.sum(axis=0), 1)
        mean = np.where(frames > 0, acc["mean"] / frames, present)
        mean_rotation = np.where(mrot_n[:, None] > 0, mrot / np.maximum(mrot_n, 1)[:, None], np.eye(3).ravel())
    missing = 1.0 - finite.mean(axis=0) if n else np.zeros(k)
    notes = []
    dead = list(dict.fromkeys(skel.channels[c].joint for c in np.flatnonzero((vel == 0) & (missing > 0))))
    if dead and n >= least:
        shown = ", ".join(dead[:8]) + (", ..." if len(dead) > 8 else "")
        notes.append(
            f"{len(dead)} joint(s)/marker(s) never present for {least} frames in a row, energy 0: {shown}"
        )
    root = skel.joints[skel.root]
    tcols = {skel.channels[c].axis: c for c in root.columns if skel.channels[c].kind == "translation"}
    res = {
        "n_frames": n,
        "n_velocities": nv,
        "window": least - 1,
        "euler": euler,
        "quaternion": quaternion,
        "mean": mean,
        "root_energy": np.array([euler[tcols[a]] if a in tcols else 0.0 for a in _AXES]),
        "root_mean": np.array([mean[tcols[a]] if a in tcols else 0.0 for a in _AXES]),
        "mean_rotation": mean_rotation,
    }
    if ce is not None:
        res["curves_euler"], res["curves_quaternion"] = ce, cq
    # the keyframe and held-frame checks: a gap (NaN) is never a repeat of the frame before
    facts = _core.frame_facts(np.ascontiguousarray(x), rotation, scale)
    res.update({key: facts[key] for key in ("mean_step", "hold_counts", "hold_long_frames", "hold_longest")})
    return res, missing, notes


def _check_up(up_axis: str) -> str:
    up = str(up_axis).lower()
    if up not in ("x", "y", "z"):
        raise FMDistanceError(f"up_axis must be 'x', 'y' or 'z', got {up_axis!r}")
    return up


def _drop_leading(res: dict, s: int, k: int) -> dict:
    """The core's result without the first ``s`` frames (s <= the head it kept apart)."""
    if s == 0:
        return res
    n, nv = int(res["n_frames"]), int(res["n_velocities"])
    out = dict(res)
    out["n_frames"], out["n_velocities"] = n - s, nv - s
    e = (res["tail_euler"] + res["head_euler"][s:].sum(axis=0)) / (nv - s)
    q = (res["tail_quaternion"] + res["head_quaternion"][s:].sum(axis=0)) / (nv - s)
    m = (res["tail_mean"] + res["head_values"][s:].sum(axis=0)) / (n - s) - res["head_unwrap"][s]
    out["euler"], out["quaternion"], out["mean"] = e[:k], q[:k], m[:k]
    out["root_energy"], out["root_mean"] = e[k:], m[k:]
    if "tail_vel_stats" in res:
        out["vel_stats"] = (res["tail_vel_stats"] + res["head_vel_stats"][s:].sum(axis=0)) / (nv - s)
        out["frame_stats"] = (res["tail_frame_stats"] + res["head_frame_stats"][s:].sum(axis=0)) / (n - s)
    out["mean_rotation"] = (res["tail_rotation"] + res["head_rotation"][s:].sum(axis=0)) / (n - s)
    for key in ("curves_euler", "curves_quaternion", "curves_root"):
        if key in res:
            out[key] = res[key][s:]
    return out


def _in_body_heights(res: dict, windows: dict, skeleton: Skeleton, h: float) -> tuple[dict, dict]:
    """The result with every length divided by the body height ``h`` (energies by h^2)."""
    res, windows = dict(res), dict(windows)
    trans = ~rotation_mask(skeleton)
    e2, e1 = 1.0 / (h * h), 1.0 / h
    # one product per array with factors of 1.0 where nothing is scaled (x * 1.0 is x, bit for bit)
    k2, k1 = np.where(trans, e2, 1.0), np.where(trans, e1, 1.0)

    def first(a, factors):
        a = np.asarray(a, dtype=np.float64)
        f = np.ones(a.shape[-1])
        f[: len(factors)] = factors[: a.shape[-1]]
        return a * f

    for key in ("euler", "quaternion", "curves_euler", "curves_quaternion"):
        if key in res:
            res[key] = np.asarray(res[key], dtype=np.float64) * k2
    res["mean"] = np.asarray(res["mean"], dtype=np.float64) * k1
    res["root_energy"] = first(res["root_energy"], (e2, e2, e2))
    res["root_mean"] = first(res["root_mean"], (e1, e1, e1))
    if "curves_root" in res:
        res["curves_root"] = first(res["curves_root"], (e2, e2, e2))
    if "vel_stats" in res:
        res["vel_stats"] = first(res["vel_stats"], (e1, e1, e1, e2, e2, e2))
    for key in ("window_euler", "window_quaternion"):
        if windows.get(key) is not None:
            windows[key] = np.asarray(windows[key], dtype=np.float64) * k2
    if windows.get("window_root") is not None:
        windows["window_root"] = np.asarray(windows["window_root"], dtype=np.float64) * e2
    return res, windows


def _finish(
    res: dict, skeleton: Skeleton, *, fps, fps_source, up, path, fmt, notes, skip, curves, auto, chain, hop=0,
    lateral=None, frame_time=None, compression=None, fps_detail=None, missing=None, time_base=DEFAULT_TIME_BASE,
):  # fmt: skip
    window = int(res.get("window", _core.WINDOW))
    least = window + 1
    if "tail_vel_stats" in res:
        nv, nf = max(int(res["n_velocities"]), 1), max(int(res["n_frames"]), 1)
        res = dict(res)
        res["vel_stats"] = (res["tail_vel_stats"] + res["head_vel_stats"].sum(axis=0)) / nv
        res["frame_stats"] = (res["tail_frame_stats"] + res["head_frame_stats"].sum(axis=0)) / nf
    n = int(res["n_frames"])
    k = len(skeleton.channels)
    bind = None
    windows = {key: res.get(key) for key in ("window_euler", "window_quaternion", "window_root")}
    if windows["window_root"] is not None:
        windows["window_root"] = windows["window_root"][:, :3]
    if auto and n >= least:
        bind = detect_bind_pose(res, fps, min_frames=least)
        if bind.frames:
            res = _drop_leading(res, bind.frames, k)
            skip += bind.frames
            notes = [*notes, bind.message()]
        n = int(res["n_frames"])
    if n >= least:
        for key in ("euler", "quaternion", "mean", "root_energy", *(("vel_stats",) if "vel_stats" in res else ())):
            if not np.isfinite(res[key]).all():
                raise FMDistanceError(
                    f"{path if path is not None else 'motion'}: energies overflow (not finite): a channel value "
                    f"or the frame rate ({fps:g} fps) is far out of range"
                )
    if n < least:
        what = (
            f"a {window}-frame filter window and one velocity"
            if time_base == "paper"
            else f"{window / fps:.3g} s of filter window at {fps:g} fps ({window} frames) and one velocity"
        )
        from .checks import FPS_MAX

        hint = f"; the rate looks wrong ({fps:g} fps): give the right one (--fps)" if fps > FPS_MAX else ""
        raise TooFewFramesError(
            f"{n} frame(s) after skipping {skip}: too short, an energy profile needs at least {least} ({what}){hint}",
            path=path,
        )
    height = body_height(skeleton) if time_base == "seconds" else None
    if height is not None:
        res, windows = _in_body_heights(res, windows, skeleton, height)
    mean_rotation = np.asarray(res["mean_rotation"], dtype=np.float64).reshape(-1, 3, 3)
    # the rate and keyframe checks, on the frames profiled (those of a Motion's reader are redone)
    facts = FrameFacts.from_core(res, skeleton)
    frame_time = frame_time or res.get("frame_time_text")
    notes = without_checks(notes) + check_take(fps, fps_source, facts, frame_time_text=frame_time)
    return EnergyProfile(
        skeleton=skeleton,
        euler=res["euler"],
        quaternion=res["quaternion"],
        mean_pose=res["mean"],
        n_frames=n,
        fps=fps,
        fps_source=fps_source,
        up_axis=up,
        path=Path(path) if path is not None else None,
        format=fmt,
        warnings=notes,
        skipped_frames=skip,
        curves_euler=res.get("curves_euler") if curves else None,
        curves_quaternion=res.get("curves_quaternion") if curves else None,
        root_energy=np.asarray(res["root_energy"][:3], dtype=np.float64),
        root_mean=np.asarray(res["root_mean"][:3], dtype=np.float64),
        heading=HeadingStats.from_means(res["vel_stats"], res["frame_stats"], lateral.signed)
        if lateral is not None and "vel_stats" in res
        else None,
        heading_source=lateral.how if lateral is not None else "",
        mean_rotation=mean_rotation,
        root_chain=chain.names,
        bind_pose=bind,
        compression=compression,
        fps_detail=fps_detail,
        missing=missing,
        window_hop=int(hop) if windows["window_euler"] is not None else 0,
        window_offset=bind.frames if bind is not None else 0,
        time_base=time_base,
        filter_frames=window,
        body_height=height,
        **windows,
    )


def _finish_bvh(
    path, parts, found: dict, *, up, skip, curves, auto, hop, compression="?", time_base=DEFAULT_TIME_BASE
) -> EnergyProfile:
    """The profile of a BVH from :func:`~fmdistance.io.bvh.profile_bvh_file`'s answer ``parts``;
    ``found`` holds the skeleton and lateral axis the heading was resolved with."""
    skel, res, rate, src, notes, data_notes = parts
    lat = found.get("lateral") if found.get("skeleton") is skel else None
    for n in data_notes:
        warnings.warn(f"{path}: {n}", FMDistanceWarning, stacklevel=3)
    return _finish(
        res, skel, fps=rate, fps_source=src, up=up, path=path, fmt="bvh", notes=data_notes + notes, skip=skip,
        curves=curves, auto=auto, chain=root_chain(skel), hop=hop, lateral=lat,
        compression=_open.compression_of(path) if compression == "?" else compression, time_base=time_base,
    )  # fmt: skip


def _heading(skeleton: Skeleton, chain, up: str):
    """(core argument, Lateral) for the body's heading, or (None, None) where the rig has no sides."""
    lat = lateral_axis(skeleton, chain, up)
    if lat is None:
        return None, None
    return (tuple(float(v) for v in lat.axis), "xyz".index(up)), lat


def _check_skip(skip_frames) -> int | None:
    if skip_frames is None:
        return None
    if isinstance(skip_frames, bool) or not isinstance(skip_frames, int | np.integer) or skip_frames < 0:
        raise FMDistanceError(f"skip_frames must be a whole number >= 0, got {skip_frames!r}")
    return int(skip_frames)


def profile(
    source: Motion | str | os.PathLike,
    *,
    fps: float | None = None,
    asf: str | os.PathLike | AsfSkeleton | None = None,
    skip_frames: int | None = None,
    keep_leading_frames: bool = False,
    curves: bool = False,
    up_axis: str | None = None,
    format: str | None = None,
    window_hop: int = 0,
    time_base: TimeBase = DEFAULT_TIME_BASE,
) -> EnergyProfile:
    """The energy profile of a :class:`~fmdistance.Motion` or, streaming, of a file.

    Parameters
    ----------
    source : Motion or path-like
        From a path, the file is read in one pass without keeping its frames (any format
        :func:`fmdistance.read` reads, compressed or not).
    fps, asf, format
        As for :func:`fmdistance.read` (used only when ``source`` is a path).
    skip_frames : int, optional
        Leading frames to drop. By default leading bind-pose frames are found on the take
        itself and dropped (:mod:`fmdistance.bindpose`); an explicit number wins.
    keep_leading_frames : bool
        Keep every frame (no bind-pose detection) when ``skip_frames`` is not given.
    curves : bool
        Also keep the per-frame energies (memory then grows with the frames).
    up_axis : {"y", "z", "x"}, optional
        The vertical axis of root translation. By default the file's own where its format
        says (AMASS ``.npz``: ``"z"``; C3D: ``POINT:Y_SCREEN``), else ``"y"``.
    window_hop : int
        Also keep running sums of the energies every ``window_hop`` velocities (0: none), for
        the energy of any window of whole hops (:attr:`EnergyProfile.window_euler`).
    time_base : {"seconds", "paper"}
        The filter in seconds (the default: energies do not depend on the frame rate) or the
        paper's 5-frame filter at the file's rate (see the module doc).

    Examples
    --------
    >>> import tempfile, pathlib, fmdistance
    >>> from fmdistance.datasets import synthetic
    >>> path = synthetic.write_demo_take(pathlib.Path(tempfile.mkdtemp()) / "run.bvh", "run", seed=1)
    >>> p = fmdistance.profile(path)
    >>> p.euler.shape, p.n_frames > 100, p.root_horizontal > p.root_vertical
    ((62,), True, True)
    """
    up = _check_up(up_axis) if up_axis is not None else None
    tb = check_time_base(time_base)
    if isinstance(source, bytes):
        source = os.fsdecode(source)
    explicit = _check_skip(skip_frames)
    if isinstance(window_hop, bool) or not isinstance(window_hop, int | np.integer) or window_hop < 0:
        raise FMDistanceError(f"window_hop must be a whole number >= 0, got {window_hop!r}")
    hop = int(window_hop)
    auto = explicit is None and not keep_leading_frames
    skip_frames = explicit or 0
    if isinstance(source, Motion):
        m = source
        up, notes = _resolve_up(up, m.up_axis, list(m.warnings))
        chain = root_chain(m.skeleton)
        heading, lat = _heading(m.skeleton, chain, up)
        missing = None
        if m.allow_gaps and not np.isfinite(m.channels).all():
            res, missing, gap_notes = _profile_gaps(m, skip_frames, curves, tb)
            notes, auto, lat = notes + gap_notes, False, None
        else:
            _check_finite(m)
            rotation, scale, joints = profile_spec(m.skeleton)
            data = np.ascontiguousarray(m.channels, dtype=np.float64)
            try:
                if m.quaternions is not None:
                    q = _check_quaternions(m)
                    blocks = [(data[skip_frames:], q[skip_frames:])]
                    res = _profile_blocks(m.skeleton, blocks, 1.0 / m.fps, curves, chain, hop, heading, tb)
                else:
                    res = _core.profile_array(
                        data, rotation, scale, joints, 1.0 / m.fps, skip_frames, curves, chain.spec(m.skeleton), hop,
                        heading, time_base=tb,
                    )  # fmt: skip
            except ValueError as e:
                raise FMDistanceError(f"cannot profile {m!r}: {e}") from None
        return _finish(
            res, m.skeleton, fps=m.fps, fps_source=m.fps_source, up=up, path=m.path, fmt=m.format,
            notes=notes, skip=m.skipped_frames + skip_frames, curves=curves,
            auto=auto and m.skipped_frames == 0, chain=chain, hop=hop, lateral=lat, frame_time=m.frame_time_raw,
            compression=m.compression, fps_detail=m.fps_detail, missing=missing, time_base=tb,
        )  # fmt: skip

    path = source
    fmt = (format or detect_format(path)).lower()
    detail = None
    if fmt in ("bvh", "amc"):
        up = up or "y"  # these formats do not say
    whole = _formats.by_name(fmt)
    if whole is not None and not whole.streams:  # C3D, FBX, glTF: read whole (ezc3d, ufbx), through the Motion
        m = whole.read(path, fps)
        return profile(
            m, skip_frames=explicit, keep_leading_frames=keep_leading_frames, curves=curves, up_axis=up_axis,
            time_base=tb,
        )  # fmt: skip
    if fmt == "bvh":
        found: dict = {}

        def resolve(header: dict):
            found["skeleton"] = sk = skeleton_from_header_cached(header)
            arg, found["lateral"] = _heading(sk, root_chain(sk), up)
            return arg

        parts = profile_bvh_file(
            path, fps, skip_frames=skip_frames, curves=curves, hop=hop, resolve=resolve, time_base=tb
        )
        return _finish_bvh(path, parts, found, up=up, skip=skip_frames, curves=curves, auto=auto, hop=hop, time_base=tb)
    elif fmt == "amc":
        skel_asf, notes = amc_skeleton(path, asf)
        skel = skel_asf.skeleton
        rate, src, fps_notes = resolve_fps(fps, path)
        # the unit may come from the AMC header, known only after reading: profile in the ASF's
        # unit and redo in the other one in the rare case they disagree
        rotation, scale, joints = profile_spec(skel)
        root = root_chain(skel).spec(skel)
        heading, lat = _heading(skel, root_chain(skel), up)
        args = (list(skel_asf.layout), rotation, scale, joints, 1.0 / rate, skip_frames, curves, root, hop, heading)

        def run_amc(args):
            with _open.source(path) as src:
                return _native.call(path, _core.profile_amc, src, *args, time_base=tb)

        info, res = run_amc(args)
        unit = angle_scale_unit(info, skel, notes)
        if unit != skel.angle_unit:
            skel = Skeleton(skel.joints, skel.channels, unit, skel.length_unit, skel.length_scale, skel.root)
            rotation, scale, joints = profile_spec(skel)
            info, res = run_amc((args[0], rotation, scale, joints, *args[4:]))
        notes = notes + fps_notes
    elif fmt == "npz":
        take = open_npz(path, fps)
        skel, rate, src, notes, detail = take.skeleton, take.fps, take.fps_source, list(take.notes), take.fps_detail
        up, notes = _resolve_up(up, take.up_axis, notes)
        heading, lat = _heading(skel, root_chain(skel), up)
        res = _profile_blocks(skel, take.blocks(skip_frames), 1.0 / rate, curves, root_chain(skel), hop, heading, tb)
    else:
        raise FMDistanceError(f"unknown format {fmt!r}")
    return _finish(
        res, skel, fps=rate, fps_source=src, up=up, path=path, fmt=fmt, notes=notes, skip=skip_frames,
        curves=curves, auto=auto, chain=root_chain(skel), hop=hop, lateral=lat, compression=_open.compression_of(path),
        fps_detail=detail, time_base=tb,
    )  # fmt: skip
