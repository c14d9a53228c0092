"""The motion model every reader returns.

A :class:`Motion` is a frames x channels float64 matrix plus what is needed to
interpret it: one :class:`Channel` descriptor per column, the joint tree
(:class:`Joint`, with offsets and rotation orders), the frame rate and where it
came from, the units, and the source path.

Formats that store rotations natively (SMPL axis-angle) also give each joint's
rotation as a unit quaternion (:attr:`Motion.quaternions`): the quaternion energies
come from those, the Euler channels (derived in a fixed order) give the Euler ones.
Formats with missing samples (C3D marker gaps) hold NaN there and set
:attr:`Motion.allow_gaps`.

Rotation orders are written in composition order: ``"ZYX"`` means the joint's
rotation matrix is ``Rz @ Ry @ Rx`` (BVH channel order; for ASF/AMC, whose
``dof`` lists the axes in the order they are applied, the reversed list).
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import cached_property, wraps
from pathlib import Path
from typing import Any, Literal, TypeVar

import numpy as np

ChannelKind = Literal["rotation", "translation", "length"]
Axis = Literal["x", "y", "z"]
FpsSource = Literal["file", "argument", "table", "assumed"]

__all__ = ["Channel", "Joint", "Skeleton", "Motion", "Note", "per_skeleton"]

_T = TypeVar("_T")


def per_skeleton(fn: Callable[..., _T]) -> Callable[..., _T]:
    """Caches ``fn(skeleton, *args)`` per skeleton *object* and hashable ``args``.

    By identity, not by value: hashing a skeleton walks every joint (about 1 ms), and the takes of a
    rig share one object, so the first take of a rig pays and the rest look up. The entry keeps the
    skeleton alive, so an id is never reused while its entry stands; 256 entries at the most.

    >>> calls = []
    >>> @per_skeleton
    ... def n_joints(skeleton):
    ...     calls.append(1)
    ...     return len(skeleton.joints)
    >>> from fmdistance.io.cmu import standard_skeleton
    >>> s = standard_skeleton().skeleton
    >>> n_joints(s), n_joints(s), len(calls)
    (31, 31, 1)
    """
    cache: dict[tuple, tuple[Any, _T]] = {}

    @wraps(fn)
    def cached(skeleton, *args):
        key = (id(skeleton), *args)
        hit = cache.get(key)
        if hit is not None and hit[0] is skeleton:
            return hit[1]
        value = fn(skeleton, *args)
        if len(cache) > 256:
            cache.clear()
        cache[key] = (skeleton, value)
        return value

    cached.cache_clear = cache.clear  # type: ignore[attr-defined]
    return cached


class Note(str):
    """A warning about one take: its message (the string itself) and a short ``kind`` code.

    A note is a ``str``, so lists of notes print, compare and serialise as their
    messages; ``kind`` says what it is about (``"fps_out_of_range"``,
    ``"keyframes"``, ... see :mod:`fmdistance.checks`), ``"note"`` for a plain
    remark. Plain strings in a ``warnings`` list count as kind ``"note"``.

    >>> n = Note("21 frames over 20 s", kind="keyframes")
    >>> n.kind, n.message, n == "21 frames over 20 s"
    ('keyframes', '21 frames over 20 s', True)
    """

    kind: str

    def __new__(cls, message: str, kind: str = "note") -> Note:
        self = super().__new__(cls, message)
        self.kind = str(kind)
        return self

    @property
    def message(self) -> str:
        return str.__str__(self)

    def __repr__(self) -> str:
        return f"Note({self.message!r}, kind={self.kind!r})"

    def __reduce__(self):
        return (Note, (self.message, self.kind))


@dataclass(frozen=True)
class Channel:
    """One column of a motion: which joint, what it moves, along which axis."""

    joint: str
    kind: ChannelKind
    axis: Axis | None

    @property
    def name(self) -> str:
        """Short name such as ``lfemur.rx`` or ``Hips.tx``."""
        prefix = {"rotation": "r", "translation": "t", "length": "l"}[self.kind]
        return f"{self.joint}.{prefix}{self.axis or ''}"


@dataclass(frozen=True)
class Joint:
    """A joint (ASF bone, BVH joint) of the skeleton.

    ``offset`` is the rest position relative to the parent joint, in the file's
    length units. ``columns`` are this joint's channel columns in the motion,
    in file order. ``rotation_order`` is in composition order (see module doc),
    empty for a joint with no rotation channels.
    """

    name: str
    parent: int | None
    offset: tuple[float, float, float]
    columns: tuple[int, ...] = ()
    rotation_order: str = ""
    end_sites: tuple[tuple[float, float, float], ...] = ()
    #: ASF only: the bone's axis angles (degrees) and their order, e.g. ((0, 0, 20), "XYZ").
    axis: tuple[tuple[float, float, float], str] | None = None


@dataclass(frozen=True)
class Skeleton:
    """Joint tree and channel layout, shared by all takes of one skeleton."""

    joints: tuple[Joint, ...]
    channels: tuple[Channel, ...]
    angle_unit: Literal["deg", "rad"] = "deg"
    #: Human-readable length unit, e.g. "file units" or "ASF units (length 0.45)".
    length_unit: str = "file units"
    #: Multiplier the file declares for lengths (ASF ``:units length``), or 1.
    length_scale: float = 1.0
    root: int = 0

    @property
    def joint_names(self) -> list[str]:
        return [j.name for j in self.joints]

    @property
    def channel_names(self) -> list[str]:
        return [c.name for c in self.channels]

    def joint_index(self, name: str) -> int:
        for i, j in enumerate(self.joints):
            if j.name == name:
                return i
        raise KeyError(name)

    @cached_property
    def signature(self) -> str:
        """A short hash of joint names, parents and channel layout: equal for takes that can be compared
        channel by channel (worked out once per skeleton: takes of one rig share it)."""
        h = hashlib.sha1()
        for j in self.joints:
            h.update(f"{j.name}|{j.parent}|{j.rotation_order};".encode())
        for c in self.channels:
            h.update(f"{c.name};".encode())
        return h.hexdigest()[:12]


@dataclass
class Motion:
    """A motion: channels (frames x K, float64) and how to read them."""

    channels: np.ndarray
    skeleton: Skeleton
    fps: float
    fps_source: FpsSource
    path: Path | None = None
    format: Literal["bvh", "amc", "npz", "c3d", "fbx", "gltf", "array"] = "array"
    #: The frame time as the file wrote it (BVH ``Frame Time:``), if any.
    frame_time_raw: str | None = None
    #: What a reader or a check noticed (:class:`Note`, or plain strings).
    warnings: list[str] = field(default_factory=list)
    #: Frames dropped from the start (``skip_frames``).
    skipped_frames: int = 0
    #: The vertical axis where the format says (AMASS ``.npz``: ``"z"``); None: not said (y assumed).
    up_axis: str | None = None
    #: ``"gzip"``, ``"bz2"``, ``"xz"`` or ``"zip"`` when the file was read through one, else None.
    compression: str | None = None
    #: Where in the file the frame rate came from (``"mocap_framerate"``, ``"POINT:RATE"``), if not obvious.
    fps_detail: str | None = None
    #: What else the file says (SMPL ``gender``, ``betas``, ``model``; C3D ``unit``, ``subject``, ...).
    metadata: dict = field(default_factory=dict)
    #: (n_frames, J, 4) unit quaternions (w, x, y, z) of the J joints with rotation channels
    #: (skeleton order), for formats that store rotations natively; None otherwise.
    quaternions: np.ndarray | None = None
    #: NaN samples are gaps (missing samples, as in C3D), not errors: profiles average only
    #: the velocities whose frames are all present.
    allow_gaps: bool = False

    def __post_init__(self) -> None:
        self.channels = np.asarray(self.channels, dtype=np.float64)
        if self.channels.ndim != 2 or self.channels.shape[1] != len(self.skeleton.channels):
            raise ValueError(
                f"channels must be frames x {len(self.skeleton.channels)}, got shape {self.channels.shape}"
            )
        if not (np.isfinite(self.fps) and self.fps > 0):
            raise ValueError(f"fps must be positive, got {self.fps}")
        if self.quaternions is not None:
            self.quaternions = np.asarray(self.quaternions, dtype=np.float64)
            n_rot = sum(1 for j in self.skeleton.joints if j.rotation_order)
            if self.quaternions.shape != (self.n_frames, n_rot, 4):
                raise ValueError(
                    f"quaternions must be ({self.n_frames}, {n_rot}, 4) (frames, joints with rotations, wxyz), "
                    f"got shape {self.quaternions.shape}"
                )

    @property
    def descriptors(self) -> tuple[Channel, ...]:
        return self.skeleton.channels

    @property
    def joints(self) -> tuple[Joint, ...]:
        return self.skeleton.joints

    @property
    def n_frames(self) -> int:
        return int(self.channels.shape[0])

    @property
    def n_channels(self) -> int:
        return int(self.channels.shape[1])

    @property
    def frame_time(self) -> float:
        return 1.0 / self.fps

    @property
    def duration(self) -> float:
        """Seconds from the first to the last frame."""
        return max(self.n_frames - 1, 0) / self.fps

    def __repr__(self) -> str:
        src = f" from {self.path.name!r}" if self.path else ""
        return (
            f"<Motion{src}: {self.n_frames} frames x {self.n_channels} channels, "
            f"{len(self.joints)} joints, {self.fps:g} fps ({self.fps_source})>"
        )
