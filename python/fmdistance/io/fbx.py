"""FBX reader (binary and ASCII, FBX 6.1 to 7.7) built on ufbx (``pip install fmdistance[fbx]``).

What is read
------------
Animation stacks
    Every stack (take) is an entry: :func:`fbx_takes` lists them, ``read("walk.fbx#Run")``
    (or ``stack="Run"``) picks one; without a name the first is read, with a note naming the
    others. A file with no stack, or stacks that animate nothing, raises
    :class:`~fmdistance.errors.NotMotionError` ("no animation").
Skeleton
    The bones (``LimbNode``) of the node hierarchy, each one's parent the nearest bone above
    it; the nodes that carry them (an armature, a null) are folded into the world transform.
    A file with no bones uses every node that is not a mesh, camera or light. ufbx evaluates
    each frame, so pre/post rotations, pivots, offsets and inherit modes (scale inheritance)
    are applied as the file means them.
Frames
    Sampled from the stack's start to its stop at the file's frame rate; trailing frames that
    only hold the last pose (a baked scene range longer than the take) are dropped with a note.
Frame rate
    The file's time mode (``GlobalSettings``, including a custom rate); when the file leaves
    it at the default, the spacing of the animation keys. :attr:`Motion.fps_detail` says which.
Units and axes
    Positions are converted to metres from the file's ``UnitScaleFactor`` and to a right-handed
    Y-up frame (X right, Z front) from its ``UpAxis``/``FrontAxis``/``CoordAxis``;
    :attr:`Motion.metadata` (``unit``, ``axes``) and ``info`` say what the file had.

Rotations are relative to the rest pose (the bind pose where the file has one, else the
nodes' own transforms), as in a BVH (see :mod:`fmdistance.io._world`); each joint's Euler
channels are in its FBX rotation order, and :attr:`Motion.quaternions` holds the rotations
themselves (the quaternion energies and the cross-rig sets do not depend on the order).

Bounds
------
One limit bounds the memory, the readers' shared one (:func:`fmdistance.io.max_array_bytes`,
``$FMDISTANCE_MAX_ARRAY_MB``; ``max_array_bytes=`` per call). The file's bytes (decompressed, for
a ``.fbx.gz``) are held up to it. Binary FBX arrays are zlib-compressed inside the file; before
ufbx reads anything, the array headers are walked and a file whose arrays would inflate past the
limit in all is refused (:class:`~fmdistance.errors.TooLargeError`), as are truncated records and
absurd counts (an ASCII file's ``*count`` is not trusted by ufbx: it reads the values there are).
The sampled transforms (frames x joints) are checked against it before they are allocated. ufbx
then runs in a child process (:mod:`fmdistance.io._ufbx_worker`: the Python binding 0.0.5 can crash
when the garbage collector frees its objects), whose address space is capped
(:func:`worker_memory_cap`: a base for the interpreter plus a few times the limit and the file);
a crash or an allocation failure there is an error for that file, not for the caller.

The rest pose
-------------
The bind pose when the file has one, else the nodes' own transforms. Exporters differ in what
those are: Blender writes each bone's pose at the current frame, and no bind pose for a skeleton
without a skinned mesh. Its exports of a BVH thus hold the BVH's first frame (CMU's bind frame)
as rest, not the BVH's zero pose, which is in no part of the file: world positions, the
quaternion energy of each joint and the cross-rig sets are the BVH's, while each Euler channel
is the BVH's rotation relative to that first frame (tests/test_fbx_gltf.py checks both).
"""

from __future__ import annotations

import json
import os
import struct
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import (
    MotionFileError,
    NonFiniteError,
    NotMotionError,
    OptionalDependencyError,
    ParseError,
    TooLargeError,
    UnsupportedFormatError,
)
from ..motion import Motion, Note
from . import _limits, _open
from ._rate import MAX_FPS, MIN_FPS, check_fps, fps_from_frame_time
from ._world import motion_from_world, orthonormal

__all__ = ["read_fbx", "fbx_takes", "is_fbx", "MAX_JOINT_FRAMES", "TAKE_SEP", "worker_memory_cap"]

#: Largest frames x joints sampled from one stack (bounds the memory of the evaluated poses).
MAX_JOINT_FRAMES = 5_000_000
#: Separates a file from a take's name: ``walk.fbx#Run``.
TAKE_SEP = "#"

_BINARY_MAGIC = b"Kaydara FBX Binary  \x00"
_ELEM = {b"f": 4, b"d": 8, b"l": 8, b"i": 4, b"b": 1}
_SCALAR = {b"Y": 2, b"C": 1, b"I": 4, b"F": 4, b"D": 8, b"L": 8}
# ufbx CoordinateAxis: +X, -X, +Y, -Y, +Z, -Z
_AXIS_VEC = {0: (1, 0, 0), 1: (-1, 0, 0), 2: (0, 1, 0), 3: (0, -1, 0), 4: (0, 0, 1), 5: (0, 0, -1)}
_AXIS_NAME = {0: "+X", 1: "-X", 2: "+Y", 3: "-Y", 4: "+Z", 5: "-Z"}
# ufbx RotationOrder XYZ.. (X applied first) -> composition order (R = Rz Ry Rx: "ZYX")
_ORDERS = {0: "ZYX", 1: "YZX", 2: "XZY", 3: "ZXY", 4: "YXZ", 5: "XYZ"}


def is_fbx(head: bytes) -> bool:
    """Whether a file's first bytes are those of an FBX file (binary magic, or an ASCII header)."""
    if head.startswith(_BINARY_MAGIC[:18]):
        return True
    text = head.lstrip(b"\xef\xbb\xbf \t\r\n")
    return text.startswith(b"; FBX") or b"FBXHeaderExtension" in head[:1024]


def _ufbx():
    try:
        import ufbx  # lazy: optional (fmdistance[fbx])
    except ImportError:
        raise OptionalDependencyError(
            "reading .fbx files needs the ufbx package: pip install 'fmdistance[fbx]'"
        ) from None
    return ufbx


def split_take(path: str | os.PathLike) -> tuple[str, str | None]:
    """``("walk.fbx", "Run")`` for ``"walk.fbx#Run"`` when ``walk.fbx#Run`` itself is no file."""
    p = os.fspath(path)
    if TAKE_SEP in p and not os.path.exists(p):
        base, _, take = p.rpartition(TAKE_SEP)
        return base, take
    return p, None


def _read_limited(path, limit: int) -> bytes:
    """The file's (decompressed) bytes, refused once over ``limit`` (the readers' shared limit)."""
    with _open.open_binary(path) as f:
        return _limits.read_limited(f, path, "the FBX file", limit)


def check_binary_arrays(data: bytes, path, max_array_bytes: int) -> int:
    """Walks a binary FBX's records without inflating anything; returns the decompressed bytes
    its arrays declare. Raises :class:`ParseError` for truncated records and absurd sizes, and
    :class:`~fmdistance.errors.TooLargeError` when the arrays would inflate past ``max_array_bytes``."""
    if not data.startswith(_BINARY_MAGIC):
        return 0
    if len(data) < 27:
        raise ParseError("a truncated FBX file: the header ends early", path=path)
    version = struct.unpack_from("<I", data, 23)[0]
    wide = version >= 7500
    head = struct.Struct("<QQQB" if wide else "<IIIB")
    size = len(data)
    total = 0
    pos = 27
    ends: list[int] = []  # the ends of the records whose children are being walked
    while True:
        if ends and pos >= ends[-1]:
            pos = ends.pop()
            continue
        limit = ends[-1] if ends else size
        if pos + head.size > limit:
            if not ends:
                break  # the footer
            raise ParseError(f"a truncated FBX record at byte {pos}", path=path)
        end, nprops, plen, nlen = head.unpack_from(data, pos)
        if end == 0:  # the null record closing a list of children
            if not ends:
                break
            pos = ends.pop()
            continue
        if end > size or end <= pos:
            raise ParseError(
                f"a truncated or corrupt FBX record at byte {pos} (it says it ends at byte {end}, the file has {size})",
                path=path,
            )
        if nprops > plen:
            raise ParseError(f"an FBX record at byte {pos} declares {nprops} properties in {plen} bytes", path=path)
        p = pos + head.size + nlen
        stop = p + plen
        if stop > end:
            raise ParseError(f"an FBX record at byte {pos} has properties past its end", path=path)
        for _ in range(nprops):
            if p >= stop:
                raise ParseError(f"an FBX record at byte {pos} has fewer properties than it declares", path=path)
            t = data[p : p + 1]
            p += 1
            if t in _SCALAR:
                p += _SCALAR[t]
            elif t in (b"S", b"R"):
                if p + 4 > stop:
                    raise ParseError(f"a truncated FBX property at byte {p}", path=path)
                p += 4 + struct.unpack_from("<I", data, p)[0]
            elif t in _ELEM:
                if p + 12 > stop:
                    raise ParseError(f"a truncated FBX array at byte {p}", path=path)
                count, enc, clen = struct.unpack_from("<III", data, p)
                want = count * _ELEM[t]
                total += want
                if want > max_array_bytes or total > max_array_bytes:
                    raise TooLargeError(
                        f"FBX arrays would inflate to over {max_array_bytes:,} bytes (an array of {count:,} values "
                        f"at byte {p}): refused (max_array_bytes; {_limits._HOW})",
                        path=path,
                    )
                if enc == 0 and clen != want:
                    raise ParseError(f"an FBX array at byte {p} says {count:,} values in {clen:,} bytes", path=path)
                p += 12 + clen
            else:
                raise ParseError(f"an unknown FBX property type {t!r} at byte {p - 1}", path=path)
            if p > stop:
                raise ParseError(f"a truncated FBX property ending past byte {stop}", path=path)
        if stop < end:  # nested records, closed by a null record
            ends.append(end)
            pos = stop
        else:
            pos = end
    return total


@dataclass(frozen=True)
class FbxTake:
    """One animation stack of a file: its name, start and stop (seconds)."""

    name: str
    start: float
    stop: float


#: Address space the worker's interpreter, NumPy and ufbx take before reading anything (bytes).
WORKER_BASE_BYTES = 1 << 30
_WORKER = Path(__file__).with_name("_ufbx_worker.py")


def worker_memory_cap(max_array_bytes: int, file_bytes: int) -> int:
    """The address space (bytes) the ufbx worker may take: :data:`WORKER_BASE_BYTES`, twice the
    array limit (the inflated arrays and the sampled transforms, with their copy on the way
    out) and four times the file (its bytes, ufbx's parse of them)."""
    return WORKER_BASE_BYTES + 2 * int(max_array_bytes) + 4 * int(file_bytes)


def _limit(max_array_bytes: int | None) -> int:
    return _limits.max_array_bytes() if max_array_bytes is None else max(int(max_array_bytes), 8)


def _bytes(path, max_array_bytes: int) -> bytes:
    data = _read_limited(path, max_array_bytes)
    if not data.strip():
        raise ParseError("an empty FBX file", path=path)
    if not is_fbx(data[:1024]):
        raise UnsupportedFormatError("not an FBX file (neither the binary magic nor an ASCII FBX header)", path=path)
    check_binary_arrays(data, path, max_array_bytes)
    return data


def _run_worker(path, data: bytes, opts: dict) -> tuple[dict, dict]:
    """Runs ufbx on ``data`` in a child process (see :mod:`fmdistance.io._ufbx_worker`)."""
    _ufbx()  # the clear message when it is not installed
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1", MKL_NUM_THREADS="1")
    opts = dict(opts, max_memory=worker_memory_cap(opts["max_array_bytes"], len(data)))
    payload = json.dumps(opts).encode() + b"\n" + data
    try:
        done = subprocess.run(
            [sys.executable, "-P", str(_WORKER)], input=payload, capture_output=True, env=env, check=False
        )
    except OSError as e:
        raise MotionFileError(f"cannot start the FBX reader process: {e}", path=path) from None
    out = done.stdout
    line, _, rest = out.partition(b"\n")
    try:
        head = json.loads(line) if line else None
    except ValueError:
        head = None
    if done.returncode != 0 and head is None and b"MemoryError" in done.stderr:
        raise TooLargeError(f"reading it needs more memory than the reader allows; {_limits._HOW}", path=path)
    if done.returncode != 0 or head is None:
        why = done.stderr.decode(errors="replace").strip().splitlines()[-1:] or [f"exit status {done.returncode}"]
        raise ParseError(f"ufbx could not read it (the reader process failed: {why[0]})", path=path)
    kind = head.get("error")
    if kind == "not_motion":
        raise NotMotionError(head["message"], path=path)
    if kind == "unsupported":
        raise UnsupportedFormatError(head["message"], path=path)
    if kind == "no_stack":
        raise MotionFileError(head["message"], path=path)
    if kind in ("memory", "too_large"):
        raise TooLargeError(f"{head['message']}; {_limits._HOW}", path=path)
    if kind is not None:
        raise ParseError(head["message"], path=path)
    arrays, at = {}, 0
    for name, shape in head.get("arrays", []):
        n = int(np.prod(shape)) * 8
        if at + n > len(rest):
            raise ParseError("the FBX reader process sent back fewer values than it said", path=path)
        arrays[name] = np.frombuffer(rest, dtype=np.float64, count=n // 8, offset=at).reshape(shape).copy()
        at += n
    return head, arrays


def fbx_takes(path: str | os.PathLike, *, max_array_bytes: int | None = None) -> list[FbxTake]:
    """The animation stacks of an FBX file (an empty list when it has none)."""
    p = Path(split_take(path)[0])
    limit = _limit(max_array_bytes)
    head, _ = _run_worker(p, _bytes(p, limit), {"mode": "takes", "max_array_bytes": limit})
    return [FbxTake(t["name"], t["start"], t["stop"]) for t in head["takes"]]


def may_hold_several_takes(path: str | os.PathLike) -> bool:
    """Whether an FBX file may hold more than one animation stack, from its bytes alone (FBX 7: the
    stacks' class names, ``AnimStack``); True when unsure (FBX 6, unreadable). Lets the scanner skip
    the ufbx worker for the usual file of one take."""
    try:
        data = _read_limited(Path(split_take(path)[0]), _limits.max_array_bytes())
    except MotionFileError:
        return True
    if data.startswith(_BINARY_MAGIC) and len(data) >= 27:
        if struct.unpack_from("<I", data, 23)[0] < 7000:
            return True
        return data.count(b"\x00\x01AnimStack") > 1
    head = data[:1024]
    if b"FBX 6" in head or b"FBXVersion: 6" in data[:4096]:
        return True
    return data.count(b'"AnimStack::') > 1


def _axes(codes: list[int]) -> tuple[np.ndarray, str]:
    try:
        right, up, front = (_AXIS_VEC[c] for c in codes)
    except KeyError:
        return np.eye(3), "unknown (taken as Y up)"
    a = np.array([right, up, front], dtype=np.float64)
    if abs(abs(np.linalg.det(a)) - 1) > 1e-9:
        return np.eye(3), "inconsistent (taken as Y up)"
    hand = "right-handed" if np.linalg.det(a) > 0 else "left-handed"
    return a, f"{hand}, right/up/front {'/'.join(_AXIS_NAME[c] for c in codes)}"


def meta_rest(head: dict) -> str:
    """What the rest pose is, said in ``info``."""
    return "the bind pose" if head["bind_pose"] else "the nodes' own transforms (no bind pose in the file)"


def read_fbx(
    path: str | os.PathLike,
    fps: float | None = None,
    *,
    stack: str | int | None = None,
    skip_frames: int = 0,
    max_array_bytes: int | None = None,
    keep_held: bool = False,
) -> Motion:
    """Reads one animation stack of an FBX file into a :class:`~fmdistance.Motion`.

    Parameters
    ----------
    path : path-like
        An ``.fbx`` (binary or ASCII, optionally compressed), or ``file.fbx#stack``.
    fps : float, optional
        Sampling rate; overrides the file's time mode.
    stack : str or int, optional
        The stack's name or position (default: the one named after ``#``, else the first).
    skip_frames : int
        Frames to drop from the start.
    max_array_bytes : int, optional
        The memory limit for this file (bytes): the file's bytes, its arrays once inflated and the
        sampled transforms are each refused past it (default :func:`fmdistance.io.max_array_bytes`).
    keep_held : bool
        Keep trailing frames that only hold the last pose.
    """
    base, take = split_take(path)
    if stack is None:
        stack = take
    p = Path(base)
    fps = check_fps(fps, p)
    limit = _limit(max_array_bytes)
    data = _bytes(p, limit)
    opts = {"mode": "read", "stack": stack, "fps": fps, "min_fps": MIN_FPS, "max_fps": MAX_FPS,
            "max_joint_frames": MAX_JOINT_FRAMES, "max_array_bytes": limit}  # fmt: skip
    head, arrays = _run_worker(p, data, opts)
    names = [t["name"] for t in head["takes"]]
    chosen = int(head["chosen"])
    notes: list = []
    if stack is None and len(names) > 1:
        others = ", ".join(repr(n) for n in names[1:])
        notes.append(Note(f"{len(names)} animation stacks: read {names[0]!r}; the others ({others}) as "
                          f"{p.name}{TAKE_SEP}NAME", kind="takes"))  # fmt: skip
    if fps is not None:
        rate, src, detail = float(fps), "argument", None
    else:
        rate, _snapped = fps_from_frame_time(1.0 / float(head["raw_fps"]))
        src, detail = "file", head["fps_detail"]
    world, rest = arrays["world"], arrays["rest"]
    rot, pos = np.swapaxes(world[..., :3, :], -1, -2), world[..., 3, :]
    rest_rot, rest_pos = np.swapaxes(rest[:, :3, :], -1, -2), rest[:, 3, :]
    a, axes_text = _axes(head["axes"])
    unit = float(head["unit_meters"])
    if not (np.isfinite(unit) and unit > 0):
        raise ParseError(f"the file's unit ({unit!r} m per unit, from UnitScaleFactor) cannot be right", path=p)
    bad = ~np.isfinite(rest).all(axis=(1, 2))
    if bad.any():
        name = head["names"][int(np.argmax(bad))]
        why = f"joint {name!r} has a non-finite (NaN or inf) rest transform (the rest: {meta_rest(head)})"
        raise NonFiniteError(why, path=p)
    # unit and axes: P' = unit A P, R' = A R A^T (a proper rotation even for a left-handed file)
    try:
        if np.isfinite(rot).all():  # else the Motion names the joint and frame
            rot = a @ orthonormal(rot) @ a.T
        rest_rot = a @ orthonormal(rest_rot) @ a.T
    except np.linalg.LinAlgError:
        why = "a joint's transform has no rotation in it (a degenerate or overflowing matrix)"
        raise ParseError(why, path=p) from None
    pos = unit * pos @ a.T
    rest_pos = unit * rest_pos @ a.T
    unit_text = f"{unit:g} m per file unit" + (" (centimetres)" if abs(unit - 0.01) < 1e-12 else "")
    version = int(head["version"])
    meta = {
        "unit": f"{unit_text}, converted to metres",
        "axes": f"{axes_text}, converted to right-handed Y up",
        "fbx_version": f"{version // 1000}.{(version % 1000) // 100}",
        "fbx_encoding": "ASCII" if head["ascii"] else "binary",
        "creator": head["creator"],
        "take": names[chosen],
        "takes": names,
        "rest": meta_rest(head),
    }
    parents = [None if q < 0 else int(q) for q in head["parents"]]
    orders = head["orders"]
    return motion_from_world(
        names=head["names"], parents=parents, rot=rot, pos=pos, rest_rot=rest_rot, rest_pos=rest_pos, fps=rate,
        fps_source=src, fps_detail=detail, path=p, fmt="fbx", euler_orders=[_ORDERS.get(o, "ZYX") for o in orders],
        length_unit="metres", metadata=meta, warnings=notes, skip_frames=skip_frames, keep_held=keep_held,
    )  # fmt: skip
