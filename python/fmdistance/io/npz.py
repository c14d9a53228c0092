"""AMASS / SMPL-family ``.npz`` reader: axis-angle poses, root translation, frame rate.

What is read
------------
``poses``
    Axis-angle rotation of every joint, (frames, 3 J) or (frames, J, 3), radians. The
    model comes from the width: 22 joints (SMPL body, 66 values), 24 (SMPL, 72),
    52 (SMPL-H, 156: AMASS) or 55 (SMPL-X, 165). Without ``poses``, the split keys
    ``root_orient`` + ``pose_body`` (+ ``pose_hand``, + ``pose_jaw`` + ``pose_eye``) are
    joined in the same order.
``trans``
    Root translation (frames, 3), metres. A file without it is read with the root
    fixed (and a note).
``mocap_framerate`` (AMASS SMPL-H) or ``mocap_frame_rate`` (AMASS SMPL-X)
    The frame rate; :attr:`Motion.fps_detail` says which key gave it. A file with
    neither is refused unless ``fps`` is given.
``gender``, ``betas``, ``surface_model_type``
    Kept as :attr:`Motion.metadata` (``gender``, ``betas``, ``model``).

What is assumed
---------------
* The joint tree and names are the SMPL family's (``pelvis``, ``left_hip``,
  ``right_hip``, ``spine1``, ...; MANO fingers ``left_index1`` ...; SMPL-X ``jaw``,
  ``left_eye_smplhf``, ``right_eye_smplhf``). Offsets are rounded joint positions of the
  template body at ``betas = 0`` (the model files that turn ``betas`` into bone lengths
  are not needed and not read); they set bone lengths for the ``est`` weights only,
  never the energies.
* The vertical axis is z (AMASS's world frame): :attr:`Motion.up_axis` is ``"z"``.
* Each joint's rotation is kept as a unit quaternion (:attr:`Motion.quaternions`), from
  which the quaternion energies come directly. The Euler channels of the ``nqua``
  variants are the same rotations as Euler angles in degrees in the fixed composition
  order :data:`EULER_ORDER` = ``"ZYX"`` (``R = Rz Ry Rx``, BVH ``Zrotation Yrotation
  Xrotation``), the principal solution (middle angle within +-90 degrees); the root
  joint (``pelvis``) also has ``tx ty tz`` from ``trans``.

A file with no ``poses`` (AMASS's per-subject ``shape.npz``, which holds only
``betas`` and ``gender``) raises :class:`~fmdistance.errors.NotMotionError`, which
``index`` skips with a note.
"""

from __future__ import annotations

import os
import zipfile
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import MotionFileError, NonFiniteError, NotMotionError, ParseError
from ..motion import Channel, Joint, Motion, Skeleton
from ..rotations import axis_angle_to_quaternion, quaternion_to_euler
from . import _open
from ._limits import check_npy_member
from ._rate import check_fps

__all__ = ["read_npz", "open_npz", "NpzTake", "is_motion_npz", "smpl_skeleton", "EULER_ORDER", "FPS_KEYS", "MODELS"]

#: Composition order of the Euler channels made from the axis-angle rotations.
EULER_ORDER = "ZYX"
#: Keys that give the frame rate, in the order they are looked for.
FPS_KEYS = ("mocap_framerate", "mocap_frame_rate")
#: The vertical axis of AMASS files.
UP_AXIS = "z"
#: Frames converted at once when profiling (bounds the memory beyond the file's own arrays).
BLOCK = 4096

# ------------------------------------------------------------------ the SMPL family's joint trees

_BODY = (
    ("pelvis", None, (0.0, -0.223, 0.028)),
    ("left_hip", "pelvis", (0.068, -0.314, 0.024)),
    ("right_hip", "pelvis", (-0.068, -0.314, 0.022)),
    ("spine1", "pelvis", (-0.003, -0.111, -0.004)),
    ("left_knee", "left_hip", (0.104, -0.690, 0.017)),
    ("right_knee", "right_hip", (-0.104, -0.695, 0.016)),
    ("spine2", "spine1", (0.004, 0.024, 0.010)),
    ("left_ankle", "left_knee", (0.088, -1.088, -0.027)),
    ("right_ankle", "right_knee", (-0.092, -1.095, -0.027)),
    ("spine3", "spine2", (0.001, 0.078, 0.033)),
    ("left_foot", "left_ankle", (0.119, -1.144, 0.092)),
    ("right_foot", "right_ankle", (-0.119, -1.148, 0.097)),
    ("neck", "spine3", (-0.009, 0.288, -0.013)),
    ("left_collar", "spine3", (0.081, 0.193, -0.006)),
    ("right_collar", "spine3", (-0.082, 0.191, -0.011)),
    ("head", "neck", (0.003, 0.376, 0.039)),
    ("left_shoulder", "left_collar", (0.172, 0.237, -0.017)),
    ("right_shoulder", "right_collar", (-0.173, 0.236, -0.016)),
    ("left_elbow", "left_shoulder", (0.430, 0.212, -0.042)),
    ("right_elbow", "right_shoulder", (-0.430, 0.212, -0.040)),
    ("left_wrist", "left_elbow", (0.689, 0.220, -0.046)),
    ("right_wrist", "right_elbow", (-0.694, 0.221, -0.044)),
)
_SMPL_HANDS = (
    ("left_hand", "left_wrist", (0.774, 0.211, -0.058)),
    ("right_hand", "right_wrist", (-0.779, 0.212, -0.057)),
)
_FACE = (
    ("jaw", "head", (0.002, 0.330, 0.060)),
    ("left_eye_smplhf", "head", (0.031, 0.410, 0.090)),
    ("right_eye_smplhf", "head", (-0.031, 0.410, 0.090)),
)
# MANO finger chains from the wrist (left hand; the right one mirrors x): base offset, then each bone
_FINGERS = (
    ("index", (0.095, -0.005, 0.025), (0.035, 0.0, 0.0), (0.025, 0.0, 0.0)),
    ("middle", (0.100, -0.003, 0.000), (0.035, 0.0, 0.0), (0.027, 0.0, 0.0)),
    ("pinky", (0.080, -0.010, -0.040), (0.022, 0.0, 0.0), (0.018, 0.0, 0.0)),
    ("ring", (0.092, -0.008, -0.020), (0.032, 0.0, 0.0), (0.025, 0.0, 0.0)),
    ("thumb", (0.025, -0.015, 0.030), (0.025, -0.005, 0.020), (0.025, 0.0, 0.015)),
)


def _hand(side: str) -> tuple[tuple[str, str, tuple[float, float, float]], ...]:
    wrist = dict((n, p) for n, _, p in _BODY)[f"{side}_wrist"]
    mirror = 1.0 if side == "left" else -1.0
    out = []
    for finger, *steps in _FINGERS:
        pos = np.array(wrist)
        parent = f"{side}_wrist"
        for i, step in enumerate(steps, start=1):
            pos = pos + np.array(step) * (mirror, 1.0, 1.0)
            name = f"{side}_{finger}{i}"
            out.append((name, parent, tuple(float(v) for v in np.round(pos, 4))))
            parent = name
    return tuple(out)


#: Joints per model: name -> (joint count, tree of (name, parent, template position)).
MODELS: dict[str, tuple[int, tuple]] = {
    "smpl-body": (22, _BODY),
    "smpl": (24, _BODY + _SMPL_HANDS),
    "smplh": (52, _BODY + _hand("left") + _hand("right")),
    "smplx": (55, _BODY + _FACE + _hand("left") + _hand("right")),
}
_BY_JOINTS = {n: name for name, (n, _) in MODELS.items()}
_LABEL = {"smpl-body": "SMPL body (22 joints)", "smpl": "SMPL", "smplh": "SMPL-H", "smplx": "SMPL-X"}
_SPLIT_KEYS = (("root_orient", 1), ("pose_body", 21), ("pose_hand", 30), ("pose_jaw", 1), ("pose_eye", 2))

_SKELETONS: dict[str, Skeleton] = {}


def smpl_skeleton(model: str) -> Skeleton:
    """The skeleton of an SMPL-family model (``"smpl"``, ``"smplh"``, ``"smplx"``, ``"smpl-body"``).

    Joints in the model's order, every one with rotation channels ``rz ry rx`` (composition
    order :data:`EULER_ORDER`), the root ``pelvis`` also with ``tx ty tz`` first; lengths in metres.

    >>> s = smpl_skeleton("smplh")
    >>> len(s.joints), len(s.channels), s.joint_names[:4]
    (52, 159, ['pelvis', 'left_hip', 'right_hip', 'spine1'])
    """
    if model in _SKELETONS:
        return _SKELETONS[model]
    _, tree = MODELS[model]
    index = {name: i for i, (name, _, _) in enumerate(tree)}
    pos = {name: np.array(p) for name, _, p in tree}
    children = {name for _, parent, _ in tree if parent is not None for name in [parent]}
    joints, channels = [], []
    for name, parent, _ in tree:
        cols = []
        if parent is None:
            for a in "xyz":
                cols.append(len(channels))
                channels.append(Channel(name, "translation", a))
        for a in EULER_ORDER.lower():
            cols.append(len(channels))
            channels.append(Channel(name, "rotation", a))
        offset = pos[name] - pos[parent] if parent is not None else pos[name]
        joints.append(
            Joint(
                name=name,
                parent=index[parent] if parent is not None else None,
                offset=tuple(float(v) for v in np.round(offset, 4)),
                columns=tuple(cols),
                rotation_order=EULER_ORDER,
                # a leaf gets a short end site along its bone, as a BVH export would write
                end_sites=() if name in children else (tuple(float(v) for v in np.round(0.5 * offset, 4)),),
            )
        )
    skel = Skeleton(tuple(joints), tuple(channels), angle_unit="deg", length_unit="m")
    _SKELETONS[model] = skel
    return skel


# ------------------------------------------------------------------ reading


def _load(path) -> np.lib.npyio.NpzFile:
    try:
        head = _open.read_head(path, 4)
    except MotionFileError:
        raise
    if head[:2] != b"PK":
        raise ParseError(
            f"not a NumPy .npz archive (a zip file): it starts with {head!r}" if head else "the file is empty",
            path=path,
        )
    try:
        return np.load(_open.seekable(path), allow_pickle=False)
    except MotionFileError:
        raise
    except Exception as e:  # noqa: BLE001 - zipfile and numpy raise many kinds for a damaged archive
        raise ParseError(f"not a readable .npz archive ({type(e).__name__}: {e})", path=path) from None


def _array(z, key: str, path) -> np.ndarray:
    check_npy_member(z.zip, key, path)  # the declared shape, before numpy allocates it
    try:
        return z[key]
    except ValueError as e:
        if "pickle" in str(e):
            raise ParseError(f"'{key}' is a pickled object array, which fmdistance does not load", path=path) from None
        raise ParseError(f"'{key}' cannot be read: {e}", path=path) from None
    except Exception as e:  # noqa: BLE001 - a damaged member fails in many ways inside numpy and zipfile
        raise ParseError(
            f"'{key}' cannot be read, the archive is damaged ({type(e).__name__}: {e})", path=path
        ) from None


def _text(value) -> str | None:
    a = np.asarray(value)
    if a.size != 1:
        return None
    v = a.reshape(()).item()
    if isinstance(v, bytes):
        return v.decode("utf-8", "replace")
    return str(v)


def _numeric(a: np.ndarray, key: str, path) -> np.ndarray:
    if not (np.issubdtype(a.dtype, np.floating) or np.issubdtype(a.dtype, np.integer)):
        raise ParseError(f"'{key}' holds {a.dtype} values, not numbers", path=path)
    return a


def _poses(z, files: list[str], path) -> tuple[np.ndarray, str]:
    """(frames, J, 3) axis-angle rotations and the key(s) they came from."""
    if "poses" in files:
        p = _numeric(_array(z, "poses", path), "poses", path)
        if p.ndim == 2 and p.shape[1] % 3 == 0:
            p = p.reshape(p.shape[0], p.shape[1] // 3, 3)  # (not -1: a file of no frames has size 0)
        if p.ndim != 3 or p.shape[2] != 3:
            raise ParseError(
                f"'poses' has shape {p.shape}: expected (frames, 3 x joints) or (frames, joints, 3)", path=path
            )
        return p, "poses"
    parts, used = [], []
    for key, n in _SPLIT_KEYS:
        if key not in files:
            break
        a = _numeric(_array(z, key, path), key, path)
        if a.ndim != 2 or a.shape[1] != 3 * n:
            raise ParseError(f"'{key}' has shape {a.shape}: expected (frames, {3 * n})", path=path)
        parts.append(a.reshape(a.shape[0], n, 3))
        used.append(key)
    if len(used) < 2 or len({a.shape[0] for a in parts}) != 1:
        raise NotMotionError(
            f"holds no motion: no 'poses' array (the file has {', '.join(files) or 'no arrays'})"
            + (" - an AMASS shape.npz?" if "betas" in files else ""),
            path=path,
        )
    return np.concatenate(parts, axis=1), " + ".join(used)


def _frame_rate(z, files, fps, path) -> tuple[float, str, str | None, list[str]]:
    notes: list[str] = []
    found = []
    for key in FPS_KEYS:
        if key in files:
            v = _numeric(_array(z, key, path), key, path)
            if v.size != 1 or not np.isfinite(v).all() or float(v.reshape(())) <= 0:
                raise ParseError(f"'{key}' is {v.tolist()!r}: not a positive frame rate", path=path)
            found.append((key, float(v.reshape(()))))
    if len(found) == 2 and found[0][1] != found[1][1]:
        notes.append(f"'{found[0][0]}' says {found[0][1]:g} fps and '{found[1][0]}' {found[1][1]:g}: the first used")
    fps = check_fps(fps, path)
    if fps is not None:
        if found and abs(found[0][1] - fps) > 1e-6 * fps:
            notes.append(f"fps {fps:g} given overrides the file's {found[0][1]:g} ('{found[0][0]}')")
        return fps, "argument", None, notes
    if not found:
        raise MotionFileError(
            f"no frame rate: the file has neither {' nor '.join(repr(k) for k in FPS_KEYS)}; give one with "
            "fps=",
            path=path,
        )
    return found[0][1], "file", found[0][0], notes


@dataclass
class NpzTake:
    """An SMPL-family take, read but not yet converted: :meth:`blocks` turns it into channels."""

    path: Path
    model: str
    skeleton: Skeleton
    #: Axis-angle rotations (frames, J, 3) and root translation (frames, 3), as stored.
    poses: np.ndarray
    trans: np.ndarray
    fps: float
    fps_source: str
    fps_detail: str | None
    notes: list[str] = field(default_factory=list)
    metadata: dict = field(default_factory=dict)
    up_axis: str = UP_AXIS
    compression: str | None = None

    @property
    def n_frames(self) -> int:
        return int(self.poses.shape[0])

    def blocks(self, start: int = 0, size: int | None = None) -> Iterator[tuple[np.ndarray, np.ndarray]]:
        """(channels (n, K), quaternions (n, J, 4)) for frames ``start`` on, ``size`` (default
        :data:`BLOCK`) frames at a time.

        Channels are the root's ``tx ty tz`` (from ``trans``) and every joint's Euler angles in
        degrees (:data:`EULER_ORDER`); quaternions are the joints' rotations (w, x, y, z).
        """
        n_joints = self.poses.shape[1]
        size = max(int(size or BLOCK), 1)
        for a in range(start, self.n_frames, size):
            b = min(a + size, self.n_frames)
            q = axis_angle_to_quaternion(np.asarray(self.poses[a:b], dtype=np.float64))
            euler = quaternion_to_euler(q, EULER_ORDER)
            ch = np.empty((b - a, 3 + 3 * n_joints))
            ch[:, :3] = self.trans[a:b]
            ch[:, 3:] = euler.reshape(b - a, 3 * n_joints)
            yield ch, q


def open_npz(path: str | os.PathLike, fps: float | None = None) -> NpzTake:
    """Reads an SMPL-family ``.npz`` (see the module doc) without converting its rotations."""
    path = os.fsdecode(path) if isinstance(path, bytes) else path
    with _load(path) as z:
        files = list(z.files)
        poses, pose_key = _poses(z, files, path)
        n, n_joints = poses.shape[0], poses.shape[1]
        model = _BY_JOINTS.get(n_joints)
        if model is None:
            widths = ", ".join(f"{3 * j} {_LABEL[m]}" for m, (j, _) in MODELS.items())
            raise ParseError(
                f"'{pose_key}' has {n_joints} joints ({3 * n_joints} values per frame): not an SMPL-family "
                f"width ({widths})",
                path=path,
            )
        notes: list[str] = []
        if "trans" in files:
            trans = _numeric(_array(z, "trans", path), "trans", path)
            if trans.shape != (n, 3):
                raise ParseError(f"'trans' has shape {trans.shape}: expected ({n}, 3) for {n} frames", path=path)
        else:
            trans = np.zeros((n, 3))
            notes.append("no 'trans' array: the root is read as fixed at the origin")
        rate, source, detail, fps_notes = _frame_rate(z, files, fps, path)
        meta: dict = {"model": _LABEL[model], "keys": files, "poses_key": pose_key}
        declared = _text(z["surface_model_type"]) if "surface_model_type" in files else None
        if declared is not None:
            meta["surface_model_type"] = declared
            if declared.replace("-", "").lower() not in (model, model.replace("-body", "")):
                notes.append(
                    f"'surface_model_type' says {declared!r}, the pose width {_LABEL[model]}: read as {_LABEL[model]}"
                )
        if "gender" in files:
            meta["gender"] = _text(_array(z, "gender", path))
        if "betas" in files:
            betas = _array(z, "betas", path)
            if np.issubdtype(betas.dtype, np.number):
                meta["betas"] = [float(v) for v in np.ravel(betas)]
    for key, a in (("poses", poses), ("trans", trans)):
        bad = ~np.isfinite(a)
        if bad.any():
            idx = np.argwhere(bad)[0]
            where = f"frame {idx[0] + 1}" + (f", joint {MODELS[model][1][idx[1]][0]}" if key == "poses" else "")
            raise NonFiniteError(
                f"'{key}' has {int(bad.sum())} NaN or infinite value(s), the first at {where}", path=path
            )
    return NpzTake(
        path=Path(path),
        model=model,
        skeleton=smpl_skeleton(model),
        poses=poses,
        trans=np.asarray(trans, dtype=np.float64),
        fps=rate,
        fps_source=source,
        fps_detail=detail,
        notes=fps_notes + notes,
        metadata=meta,
        compression=_open.compression_of(path),
    )


def read_npz(path: str | os.PathLike, fps: float | None = None, *, skip_frames: int = 0) -> Motion:
    """Reads an AMASS / SMPL-family ``.npz`` into a :class:`~fmdistance.Motion` (see the module doc).

    Parameters
    ----------
    path : path-like
    fps : float, optional
        Frame rate; overrides ``mocap_framerate`` / ``mocap_frame_rate``, and is needed for
        a file with neither.
    skip_frames : int
        Frames to drop from the start.

    Examples
    --------
    >>> import tempfile, pathlib, numpy as np
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "take_poses.npz"
    >>> rng = np.random.default_rng(0)
    >>> np.savez(path, poses=rng.normal(0, 0.1, (30, 156)), trans=np.zeros((30, 3)), mocap_framerate=120.0,
    ...          gender="female", betas=np.zeros(16))
    >>> m = read_npz(path)
    >>> m.metadata["model"], m.fps, m.fps_detail, m.up_axis, m.quaternions.shape
    ('SMPL-H', 120.0, 'mocap_framerate', 'z', (30, 52, 4))
    """
    take = open_npz(path, fps)
    chans, quats = [], []
    for ch, q in take.blocks(skip_frames, size=max(take.n_frames, 1)):
        chans.append(ch)
        quats.append(q)
    k = len(take.skeleton.channels)
    n_joints = len(take.skeleton.joints)
    return Motion(
        channels=np.concatenate(chans) if chans else np.zeros((0, k)),
        skeleton=take.skeleton,
        fps=take.fps,
        fps_source=take.fps_source,  # type: ignore[arg-type]
        path=take.path,
        format="npz",
        warnings=list(take.notes),
        skipped_frames=skip_frames,
        up_axis=take.up_axis,
        compression=take.compression,
        fps_detail=take.fps_detail,
        metadata=take.metadata,
        quaternions=np.concatenate(quats) if quats else np.zeros((0, n_joints, 4)),
    )


def is_motion_npz(path: str | os.PathLike) -> tuple[bool, str]:
    """Whether an ``.npz`` holds a motion (``poses``, or ``root_orient`` and ``pose_body``), and if not,
    why; reads only the archive's list of arrays. A damaged or compressed file counts as a motion
    (reading it says what is wrong)."""
    if _open.compression_of(path) is not None:
        return True, ""
    try:
        with zipfile.ZipFile(path) as zf:
            files = [n[:-4] if n.endswith(".npy") else n for n in zf.namelist()]
    except (OSError, zipfile.BadZipFile):
        return True, ""
    if "poses" in files or ("root_orient" in files and "pose_body" in files):
        return True, ""
    extra = " (an AMASS shape.npz)" if "betas" in files and "poses" not in files else ""
    return False, f"not a motion{extra}: no 'poses' array, only {', '.join(files) or 'nothing'}"
