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

import os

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
from ._profile_steps import (  # noqa: F401
    _check_finite,
    _check_quaternions,
    _check_skip,
    _check_up,
    _drop_leading,
    _finish,
    _finish_bvh,
    _heading,
    _in_body_heights,
    _profile_blocks,
    _profile_gaps,
    _profile_spec,
    _resolve_up,
    _runs,
    profile_spec,
)
from .errors import FMDistanceError
from .io import _formats, _native, _open, detect_format
from .io.amc import amc_skeleton, angle_scale_unit, resolve_fps
from .io.asf import AsfSkeleton
from .io.bvh import _cached_skeleton as skeleton_from_header_cached
from .io.bvh import profile_bvh_file
from .io.npz import open_npz
from .motion import Motion, Skeleton
from .rig import root_chain

__all__ = [
    "EnergyProfile", "HeadingStats", "profile", "profile_spec", "total_energy", "MIN_FRAMES", "TIME_BASES",
    "DEFAULT_TIME_BASE", "min_frames",
]  # fmt: skip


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
