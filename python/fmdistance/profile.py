"""The FMDistance energy profile of a motion (section 3 and appendix A of the paper).

For every channel: angles are unwrapped (period 360 degrees), smoothed with a
5-frame moving average over full windows only (N frames give N-4 smoothed
frames, so at least 6 frames are needed), differentiated (first difference
over the frame period), squared and averaged over frames. The quaternion
variant does the same per joint on unit quaternions and projects the angular
velocity on the joint's DOF axes. All angular energies are in (deg/s)^2;
translation energies are in (length unit/s)^2.

The computation runs in the Rust core in one pass; profiling from a path keeps
no frames in memory.
"""

from __future__ import annotations

import math
import os
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import numpy as np

from . import _core
from .errors import FMDistanceError, FMDistanceWarning, TooFewFramesError
from .io import _native, detect_format
from .io.amc import amc_skeleton, angle_scale_unit, resolve_fps
from .io.asf import AsfSkeleton
from .io.bvh import profile_bvh_file
from .motion import Channel, Motion, Skeleton

__all__ = ["EnergyProfile", "profile", "profile_spec", "MIN_FRAMES"]

#: Fewest frames a profile needs: a 5-frame window and one velocity.
MIN_FRAMES = int(_core.MIN_FRAMES)
Variant = Literal["euler", "quaternion"]
_AXES = "xyz"


@dataclass(frozen=True)
class EnergyProfile:
    """Per-channel mean energies of one motion, both variants, and what they came from.

    Attributes
    ----------
    euler, quaternion : ndarray of shape (K,)
        Mean energy per channel; the quaternion variant equals the Euler one
        for translation channels.
    mean_pose : ndarray of shape (K,)
        Mean value of each channel (angles unwrapped, in degrees): the paper's 62-POS.
    curves_euler, curves_quaternion : ndarray of shape (n_frames - 5, K) or None
        Per-frame energies, when asked for with ``curves=True``.
    """

    skeleton: Skeleton
    euler: np.ndarray
    quaternion: np.ndarray
    mean_pose: np.ndarray
    n_frames: int
    fps: float
    fps_source: str
    up_axis: str = "y"
    path: Path | None = None
    format: str = "array"
    warnings: list[str] = field(default_factory=list)
    skipped_frames: int = 0
    curves_euler: np.ndarray | None = None
    curves_quaternion: np.ndarray | None = None

    @property
    def channels(self) -> tuple[Channel, ...]:
        return self.skeleton.channels

    @property
    def channel_names(self) -> list[str]:
        return self.skeleton.channel_names

    @property
    def duration(self) -> float:
        """Seconds from the first to the last frame profiled."""
        return max(self.n_frames - 1, 0) / self.fps

    def energies(self, variant: Variant = "euler") -> np.ndarray:
        """Per-channel energies of ``"euler"`` or ``"quaternion"``."""
        if variant == "euler":
            return self.euler
        if variant == "quaternion":
            return self.quaternion
        raise FMDistanceError(f"variant must be 'euler' or 'quaternion', got {variant!r}")

    def _root_translation_columns(self) -> dict[str, int]:
        root = self.skeleton.joints[self.skeleton.root].name
        return {c.axis: i for i, c in enumerate(self.channels) if c.joint == root and c.kind == "translation"}

    @property
    def root_translation(self) -> dict[str, float]:
        """Root energy along x, y and z (0 for an axis the file does not move)."""
        cols = self._root_translation_columns()
        return {a: float(self.euler[cols[a]]) if a in cols else 0.0 for a in _AXES}

    @property
    def root_vertical(self) -> float:
        """Root energy along the up axis."""
        return self.root_translation[self.up_axis]

    @property
    def root_horizontal(self) -> float:
        """Root energy across the ground plane (the two axes other than up)."""
        t = self.root_translation
        return sum(v for a, v in t.items() if a != self.up_axis)

    def joint_energies(self, variant: Variant = "euler") -> dict[str, float]:
        """Sum of rotation-channel energies per joint (joints without rotations left out)."""
        e = self.energies(variant)
        out: dict[str, float] = {}
        for i, c in enumerate(self.channels):
            if c.kind == "rotation":
                out[c.joint] = out.get(c.joint, 0.0) + float(e[i])
        return out

    def as_series(self, variant: Variant = "euler"):
        """The energies as a pandas Series indexed by channel name."""
        import pandas as pd

        return pd.Series(self.energies(variant), index=self.channel_names, name=variant)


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


def _check_up(up_axis: str) -> str:
    up = str(up_axis).lower()
    if up not in ("x", "y", "z"):
        raise FMDistanceError(f"up_axis must be 'x', 'y' or 'z', got {up_axis!r}")
    return up


def _finish(res: dict, skeleton: Skeleton, *, fps, fps_source, up, path, fmt, notes, skip, curves):
    n = int(res["n_frames"])
    if n >= MIN_FRAMES:
        for key in ("euler", "quaternion", "mean"):
            if not np.all(np.isfinite(res[key])):
                raise FMDistanceError(
                    f"{path if path is not None else 'motion'}: energies overflow (not finite): a channel value "
                    f"or the frame rate ({fps:g} fps) is far out of range"
                )
    if n < MIN_FRAMES:
        raise TooFewFramesError(
            f"{n} frame(s) after skipping {skip}: an energy profile needs at least {MIN_FRAMES} "
            "(a 5-frame filter window and one velocity)",
            path=path,
        )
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
    )


def profile(
    source: Motion | str | os.PathLike,
    *,
    fps: float | None = None,
    asf: str | os.PathLike | AsfSkeleton | None = None,
    skip_frames: int = 0,
    curves: bool = False,
    up_axis: str = "y",
    format: str | None = None,
) -> EnergyProfile:
    """The energy profile of a :class:`~fmdistance.Motion` or, streaming, of a file.

    Parameters
    ----------
    source : Motion or path-like
        From a path, the file is read in one pass without keeping its frames.
    fps, asf, skip_frames, format
        As for :func:`fmdistance.read` (used only when ``source`` is a path).
    curves : bool
        Also keep the per-frame energies (memory then grows with the frames).
    up_axis : {"y", "z", "x"}
        The vertical axis of root translation (``"z"`` for Z-up files).

    Examples
    --------
    >>> import tempfile, pathlib, fmdistance
    >>> from fmdistance.datasets import synthetic
    >>> path = synthetic.write_demo_take(pathlib.Path(tempfile.mkdtemp()) / "run.bvh", "run", seed=1)
    >>> p = fmdistance.profile(path)
    >>> p.euler.shape, p.n_frames > 100, p.root_horizontal > p.root_vertical
    ((62,), True, True)
    """
    up = _check_up(up_axis)
    if isinstance(source, bytes):
        source = os.fsdecode(source)
    if isinstance(skip_frames, bool) or not isinstance(skip_frames, int) or skip_frames < 0:
        raise FMDistanceError(f"skip_frames must be a whole number >= 0, got {skip_frames!r}")
    if isinstance(source, Motion):
        m = source
        _check_finite(m)
        rotation, scale, joints = profile_spec(m.skeleton)
        data = np.ascontiguousarray(m.channels, dtype=np.float64)
        try:
            res = _core.profile_array(data, rotation, scale, joints, 1.0 / m.fps, skip_frames, curves)
        except ValueError as e:
            raise FMDistanceError(f"cannot profile {m!r}: {e}") from None
        return _finish(
            res, m.skeleton, fps=m.fps, fps_source=m.fps_source, up=up, path=m.path, fmt=m.format,
            notes=list(m.warnings), skip=m.skipped_frames + skip_frames, curves=curves,
        )  # fmt: skip

    path = source
    fmt = (format or detect_format(path)).lower()
    if fmt == "bvh":
        skel, res, rate, src, notes, data_notes = profile_bvh_file(path, fps, skip_frames=skip_frames, curves=curves)
        for n in data_notes:
            warnings.warn(f"{path}: {n}", FMDistanceWarning, stacklevel=2)
        notes = data_notes + notes
    elif fmt == "amc":
        skel_asf, notes = amc_skeleton(path, asf)
        skel = skel_asf.skeleton
        rate, src, fps_notes = resolve_fps(fps, path)
        # the unit may come from the AMC header, known only after reading: profile in the ASF's
        # unit and redo in the other one in the rare case they disagree
        rotation, scale, joints = profile_spec(skel)
        args = (os.fspath(path), list(skel_asf.layout), rotation, scale, joints, 1.0 / rate, skip_frames, curves)
        info, res = _native.call(path, _core.profile_amc, *args)
        unit = angle_scale_unit(info, skel, notes)
        if unit != skel.angle_unit:
            skel = Skeleton(skel.joints, skel.channels, unit, skel.length_unit, skel.length_scale, skel.root)
            rotation, scale, joints = profile_spec(skel)
            args = (args[0], args[1], rotation, scale, joints, *args[5:])
            info, res = _native.call(path, _core.profile_amc, *args)
        notes = notes + fps_notes
    else:
        raise FMDistanceError(f"unknown format {fmt!r}")
    return _finish(
        res, skel, fps=rate, fps_source=src, up=up, path=path, fmt=fmt, notes=notes, skip=skip_frames, curves=curves
    )
