"""What a profile holds: :class:`EnergyProfile`, its heading statistics, the time bases, the frames they need."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import numpy as np

from . import _core
from .bindpose import BindPose
from .errors import FMDistanceError
from .motion import Channel, Skeleton

#: Fewest frames a profile with the paper's filter needs: a 5-frame window and one velocity.
MIN_FRAMES = int(_core.MIN_FRAMES)
#: The time bases a profile is computed in (see the module doc).
TIME_BASES = ("seconds", "paper")
DEFAULT_TIME_BASE = "seconds"
#: The seconds filter: the Gaussian's width and its cut each side, in seconds.
SIGMA_SECONDS = float(_core.SIGMA_SECONDS)
HALF_WIDTH_SECONDS = float(_core.HALF_WIDTH_SECONDS)
#: The seconds filter's canonical grid keeps at least this rate (see the module doc).
GRID_MIN_FPS = float(_core.GRID_MIN_FPS)
Variant = Literal["euler", "quaternion"]
TimeBase = Literal["seconds", "paper"]
_AXES = "xyz"


def check_time_base(time_base: str) -> str:
    """``time_base`` if it is one of :data:`TIME_BASES`, else an :class:`FMDistanceError`."""
    if time_base not in TIME_BASES:
        raise FMDistanceError(f"time_base must be 'seconds' or 'paper', got {time_base!r}")
    return str(time_base)


def min_frames(fps: float, time_base: str = DEFAULT_TIME_BASE) -> int:
    """Fewest frames a profile at ``fps`` needs: the filter window M and one velocity.

    Examples
    --------
    >>> min_frames(120.0), min_frames(30.0), min_frames(30.0, "paper")
    (41, 11, 6)
    """
    return len(_core.smoothing_kernel(1.0 / float(fps), check_time_base(time_base))) + 1


def grid_step(fps: float) -> int:
    """r of the seconds filter's grid at ``fps``: the largest power of two that keeps ``fps / r >= GRID_MIN_FPS``.

    Examples
    --------
    >>> grid_step(120.0), grid_step(100.0), grid_step(30.0)
    (4, 4, 1)
    """
    return int(_core.grid_step(1.0 / float(fps)))


def total_energy(energies: np.ndarray, skeleton: Skeleton) -> np.ndarray:
    """``E_total``: the sum of the energies of the rotation channels, in (deg/s)^2.

    The one definition of a take's total energy (the paper's ``e_all`` of equation 6 is its
    ``log(E_total + 1)`` with constant weights): root translation is left out, its energies are
    in other units (length/s)^2.

    Parameters
    ----------
    energies : array_like of shape (K,) or (n, K)
        Per-channel energies of one or ``n`` takes of ``skeleton`` (K channels).
    skeleton : Skeleton

    Returns
    -------
    ndarray of shape () or (n,)

    Examples
    --------
    >>> from fmdistance.io.cmu import standard_skeleton
    >>> skel = standard_skeleton().skeleton  # 6 root channels (3 translations), then 56 rotations
    >>> float(total_energy(np.r_[[100.0, 100.0, 100.0, 1.0, 2.0, 3.0], np.ones(56)], skel))
    62.0
    """
    rot = np.array([c.kind == "rotation" for c in skeleton.channels], dtype=bool)
    e = np.asarray(energies, dtype=float)
    if e.shape[-1] != len(rot):
        raise FMDistanceError(f"{e.shape[-1]} energies for a skeleton of {len(rot)} channels")
    return e[..., rot].sum(axis=-1)


@dataclass(frozen=True)
class HeadingStats:
    """The root's motion in the body's heading frame, and the body's axes in it.

    The heading is the body's lateral (right-to-left hip) axis turned by the body root's world
    rotation and projected on the ground; the heading frame turns with it about the up axis, so
    "forward", "left" and "up" mean the same on every take. Velocities come from the smoothed
    world position turned by minus the smoothed heading; the yaw rate is the heading's derivative.

    Attributes
    ----------
    velocity, velocity_sq : ndarray of shape (3,)
        Mean and mean square of the root's velocity in the heading frame (length unit/s),
        along the world's x, y, z axis labels (the lateral axis lies along the ground axis after
        the up axis in x, y, z order: x for Y-up).
    yaw_rate, yaw_rate_sq : float
        Mean (signed: turning left is positive about the up axis) and mean square, in deg/s.
    up, lateral, up_sq, lateral_sq : ndarray of shape (3,)
        Mean and mean square of the body's up and lateral axes in the heading frame.
    signed : bool
        Whether the rig's names told left from right (otherwise the lateral sign is a guess).
    """

    velocity: np.ndarray
    velocity_sq: np.ndarray
    yaw_rate: float
    yaw_rate_sq: float
    up: np.ndarray
    lateral: np.ndarray
    up_sq: np.ndarray
    lateral_sq: np.ndarray
    signed: bool = True

    @classmethod
    def from_means(cls, vel: np.ndarray, frame: np.ndarray, signed: bool) -> HeadingStats:
        return cls(vel[0:3], vel[3:6], float(vel[6]), float(vel[7]), frame[0:3], frame[3:6], frame[6:9],
                   frame[9:12], signed)  # fmt: skip

    def as_array(self) -> np.ndarray:
        """The 20 raw numbers: velocity, velocity_sq, yaw_rate, yaw_rate_sq, up, lateral, up_sq, lateral_sq."""
        return np.concatenate([self.velocity, self.velocity_sq, [self.yaw_rate, self.yaw_rate_sq], self.up,
                               self.lateral, self.up_sq, self.lateral_sq])  # fmt: skip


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
    root_energy, root_mean : ndarray of shape (3,) or None
        Energy and mean of the body's world position along x, y, z: the translations and
        rotations from the top node down to the body's root (:attr:`body_root`) composed
        each frame, so a static top node above a moving ``Hips`` still gives root energy.
    mean_rotation : ndarray of shape (J, 3, 3) or None
        Mean rotation matrix of each joint with rotation channels (:attr:`rotation_joints`
        order): a mean pose without wrap-around.
    skipped_frames : int
        Leading frames left out (``skip_frames`` given, or a bind pose found: :attr:`bind_pose`).
    up_axis : str
        The vertical axis: the one given, else the file's own (AMASS ``.npz``: z; C3D: its
        ``POINT:Y_SCREEN``), else y.
    compression : str or None
        ``"gzip"``, ``"bz2"``, ``"xz"`` or ``"zip"`` when the file was read through one.
    fps_detail : str or None
        Where in the file the frame rate came from (``"mocap_framerate"``, ``"POINT:RATE"``).
    missing : ndarray of shape (K,) or None
        Fraction of frames missing per channel, for a motion with gaps (C3D); None otherwise.
    window_euler, window_quaternion, window_root : ndarray of shape (R, K), (R, K), (R, 3) or None
        With ``window_hop=h``: row ``r`` sums the per-velocity energies of velocities
        ``0 .. r h`` (of the frames read, before a bind pose was dropped), so the mean energy of
        velocities ``a h .. b h`` is ``(row b - row a) / ((b - a) h)``. Windows that start before
        :attr:`window_offset` (the bind-pose frames dropped) include them.
    warnings : list of str
        What the reader and the checks noticed: :class:`~fmdistance.motion.Note`
        strings with a ``kind`` (``"fps_out_of_range"``, ``"keyframes"``,
        ``"held_frames"``: see :mod:`fmdistance.checks`), or plain strings.
    time_base : {"seconds", "paper"}
        What the filter is defined in (see the module doc): energies of different time
        bases are not comparable.
    filter_frames : int
        M, the frames of the smoothing window: velocity ``v`` (a row of the curves, a step of
        the windows) comes from frames ``v .. v + M`` of the frames profiled (0 for a profile made
        by hand).
    body_height : float or None
        With ``time_base="seconds"``, every length (root energies and means, translation channels,
        heading velocities, curves and windows) is in body heights: the rig's standing height from
        its rest pose (:func:`fmdistance.rig.body_height`), this many file units. None: lengths in
        the file's unit (a rig that is not humanoid, or the paper's time base).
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
    root_energy: np.ndarray | None = None
    root_mean: np.ndarray | None = None
    mean_rotation: np.ndarray | None = None
    root_chain: tuple[str, ...] = ()
    bind_pose: BindPose | None = None
    compression: str | None = None
    fps_detail: str | None = None
    missing: np.ndarray | None = None
    window_hop: int = 0
    window_euler: np.ndarray | None = None
    window_quaternion: np.ndarray | None = None
    window_root: np.ndarray | None = None
    window_offset: int = 0
    heading: HeadingStats | None = None
    heading_source: str = ""
    time_base: str = DEFAULT_TIME_BASE
    filter_frames: int = 0
    body_height: float | None = None

    def describe_time_base(self) -> str:
        """The filter in words (for ``info``)."""
        if self.time_base == "paper":
            return f"paper: the 5-frame moving average at {self.fps:g} fps (energies depend on the frame rate)"
        grid = self.fps / grid_step(self.fps)
        return (
            f"seconds: the derivative of a {SIGMA_SECONDS * 1000:g} ms Gaussian on a {grid:g} fps grid, "
            f"{self.filter_frames + 1} frames at {self.fps:g} fps (energies do not depend on the frame rate)"
        )

    def describe_lengths(self) -> str:
        """The unit of root energies and translation channels in words (for ``info``)."""
        if self.body_height is not None:
            return (
                f"body heights (the body's standing height from the rig's rest pose, by its legs: "
                f"{self.body_height:.4g} "
                f"{self.skeleton.length_unit}); root energies in (body heights/s)^2"
            )
        why = "the paper's time base" if self.time_base == "paper" else "the rig is not a human body"
        return f"{self.skeleton.length_unit} ({why}); root energies in ({self.skeleton.length_unit}/s)^2"

    @property
    def length_unit(self) -> str:
        """The unit of every length: ``"body heights"`` (:attr:`body_height` file units each), or the file's."""
        return "body heights" if self.body_height is not None else self.skeleton.length_unit

    @property
    def body_root(self) -> str:
        """The joint whose world position gives the root energies."""
        return self.root_chain[-1] if self.root_chain else self.skeleton.joints[self.skeleton.root].name

    @property
    def rotation_joints(self) -> tuple[str, ...]:
        """Joints with rotation channels, in the order of :attr:`mean_rotation`."""
        return tuple(j.name for j in self.skeleton.joints if j.rotation_order)

    def __repr__(self) -> str:
        """One line: source, frames, rate, channels, energies in total (never the arrays)."""
        where = self.path.name if self.path is not None else "motion"
        rot = np.array([c.kind == "rotation" for c in self.channels], dtype=bool)
        total = float(np.sum(np.asarray(self.euler)[rot])) if rot.any() else 0.0
        skipped = f", {self.skipped_frames} skipped" if self.skipped_frames else ""
        notes = f", {len(self.warnings)} note(s)" if self.warnings else ""
        return (
            f"EnergyProfile({where!r}, {self.format}, {self.n_frames} frames{skipped} at {self.fps:g} fps "
            f"({self.fps_source}), {len(self.channels)} channels, skeleton {self.skeleton.signature}, "
            f"rotation energy {total:.4g} (deg/s)^2{notes})"
        )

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

    def total_energy(self, variant: Variant = "euler") -> float:
        """``E_total`` of this take (:func:`total_energy`: rotation channels only, (deg/s)^2)."""
        return float(total_energy(self.energies(variant), self.skeleton))

    def _root_translation_columns(self) -> dict[str, int]:
        root = self.skeleton.joints[self.skeleton.root].name
        return {c.axis: i for i, c in enumerate(self.channels) if c.joint == root and c.kind == "translation"}

    @property
    def root_translation(self) -> dict[str, float]:
        """Energy of the body root's world position along x, y and z (0 for an axis that does not move)."""
        if self.root_energy is not None:
            return {a: float(self.root_energy[i]) for i, a in enumerate(_AXES)}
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
        import pandas as pd  # lazy: loads pandas, pyarrow

        return pd.Series(self.energies(variant), index=self.channel_names, name=variant)
