"""The steps :func:`fmdistance.profile.profile` runs: channel spec, checks, gaps, a leading bind pose, the finish."""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np

from . import _core
from ._energy_profile import (
    _AXES,
    DEFAULT_TIME_BASE,
    EnergyProfile,
    HeadingStats,
    min_frames,
)
from .bindpose import detect_bind_pose
from .checks import FPS_MAX, FPS_MIN, FrameFacts, check_take, rotation_mask, without_checks
from .errors import FMDistanceError, FMDistanceWarning, TooFewFramesError
from .io import _open
from .io._files import MAX_VALUE
from .motion import Motion, Skeleton, per_skeleton
from .rig import body_height, lateral_axis, root_chain


@per_skeleton
def profile_spec(skeleton: Skeleton) -> tuple[list[bool], list[float], list[list[tuple[int, int]]]]:
    """What the core needs per channel (rotation?, scale to degrees) and per joint (axes, columns)."""
    return _profile_spec(skeleton)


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
    k2, k1, e2, e1 = _height_factors(skeleton, h)
    mul = np.multiply  # one ufunc call per array (np.asarray(a, float64) * f, bit for bit)

    def first(a, factors):
        # the leading entries scaled: a * [factors..., 1, 1, ...], with the factor arrays made once per length
        n = a.shape[-1]
        f = factors.get(n)
        if f is None:
            f = factors[n] = np.ones(n)
            f[: factors["head"].size] = factors["head"][:n]
        return mul(a, f, dtype=np.float64)

    for key in ("euler", "quaternion", "curves_euler", "curves_quaternion"):
        if key in res:
            res[key] = mul(res[key], k2, dtype=np.float64)
    res["mean"] = mul(res["mean"], k1, dtype=np.float64)
    res["root_energy"] = first(res["root_energy"], e2)
    res["root_mean"] = first(res["root_mean"], e1)
    if "curves_root" in res:
        res["curves_root"] = first(res["curves_root"], e2)
    if "vel_stats" in res:
        res["vel_stats"] = first(res["vel_stats"], _vel_factors(e1, e2))
    for key in ("window_euler", "window_quaternion"):
        if key in windows and windows[key] is not None:
            windows[key] = mul(windows[key], k2, dtype=np.float64)
    if "window_root" in windows and windows["window_root"] is not None:
        windows["window_root"] = mul(windows["window_root"], e2["scalar"], dtype=np.float64)
    return res, windows


@per_skeleton
def _height_factors(skeleton: Skeleton, h: float) -> tuple:
    """(channel factors 1/h^2, channel factors 1/h, root factors 1/h^2, root factors 1/h) of a rig at
    body height ``h``, made once per skeleton object and height (the takes of a rig share both)."""
    trans = ~rotation_mask(skeleton)
    e2, e1 = 1.0 / (h * h), 1.0 / h
    # one product per array with factors of 1.0 where nothing is scaled (x * 1.0 is x, bit for bit)
    k2, k1 = np.where(trans, e2, 1.0), np.where(trans, e1, 1.0)
    return (k2, k1, {"head": np.array([e2, e2, e2]), "scalar": e2}, {"head": np.array([e1, e1, e1]), "scalar": e1})


def _vel_factors(e1: dict, e2: dict) -> dict:
    """The factors of the heading's velocity statistics (three lengths, three squares), kept with ``e1``."""
    f = e1.get("vel")
    if f is None:
        f = e1["vel"] = {"head": np.array([e1["scalar"]] * 3 + [e2["scalar"]] * 3)}
    return f


def _finish(
    res: dict, skeleton: Skeleton, *, fps, fps_source, up, path, fmt, notes, skip, curves, auto, chain, hop=0,
    lateral=None, frame_time=None, compression=None, fps_detail=None, missing=None, time_base=DEFAULT_TIME_BASE,
    as_path=True,
):  # fmt: skip
    window = int(res.get("window", _core.WINDOW))
    least = window + 1
    if "tail_vel_stats" in res:
        nv, nf = max(int(res["n_velocities"]), 1), max(int(res["n_frames"]), 1)
        res = dict(res)
        add = np.add.reduce  # what .sum(axis=0) calls, without its Python wrappers
        res["vel_stats"] = (res["tail_vel_stats"] + add(res["head_vel_stats"], axis=0)) / nv
        res["frame_stats"] = (res["tail_frame_stats"] + add(res["head_frame_stats"], axis=0)) / nf
    n = int(res["n_frames"])
    k = len(skeleton.channels)
    bind = None
    windows = {key: res[key] if key in res else None for key in ("window_euler", "window_quaternion", "window_root")}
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
        keys = ("euler", "quaternion", "mean", "root_energy", *(("vel_stats",) if "vel_stats" in res else ()))
        # every value tested at once (np.isfinite(...).all() of each of these 1-D arrays)
        if not np.logical_and.reduce(np.isfinite(np.concatenate([res[key] for key in keys]))):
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
    facts = FrameFacts.from_core(res, skeleton, step=fps < FPS_MIN)  # the mean step: for a low rate's checks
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
        path=Path(path) if path is not None and as_path else None,  # as_path=False: no Path (indexing keeps the text)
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
    path, parts, found: dict, *, up, skip, curves, auto, hop, compression="?", time_base=DEFAULT_TIME_BASE,
    as_path=True,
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
        as_path=as_path,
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
