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
Binary FBX arrays are zlib-compressed inside the file; before ufbx reads anything, the
array headers are walked and a file whose arrays would inflate past ``max_array_bytes``
(default :data:`MAX_ARRAY_BYTES`) is refused, as are truncated records and absurd counts.
"""

from __future__ import annotations

import math
import os
import struct
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import MotionFileError, NotMotionError, OptionalDependencyError, ParseError, UnsupportedFormatError
from ..motion import Motion, Note
from . import _open
from ._rate import MAX_FPS, MIN_FPS, check_fps, fps_from_frame_time
from ._world import motion_from_world, orthonormal

__all__ = ["read_fbx", "fbx_takes", "is_fbx", "MAX_ARRAY_BYTES", "MAX_FILE_BYTES", "MAX_JOINT_FRAMES", "TAKE_SEP"]

#: Largest total of decompressed array data a binary FBX may declare (bytes); settable per call.
MAX_ARRAY_BYTES = 1 << 30
#: Largest FBX file read (bytes).
MAX_FILE_BYTES = 4 << 30
#: Largest frames x joints sampled from one stack (bounds the memory of the evaluated poses).
MAX_JOINT_FRAMES = 20_000_000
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
        import ufbx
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
    with _open.open_binary(path) as f:
        data = f.read(limit + 1)
    if len(data) > limit:
        raise MotionFileError(f"larger than {limit >> 20} MB: refused (fbx.MAX_FILE_BYTES)", path=path)
    return data


def check_binary_arrays(data: bytes, path, max_array_bytes: int) -> int:
    """Walks a binary FBX's records without inflating anything; returns the decompressed bytes
    its arrays declare. Raises :class:`ParseError` for truncated records and absurd sizes."""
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
                    raise ParseError(
                        f"FBX arrays would inflate to over {max_array_bytes:,} bytes (an array of {count:,} values "
                        f"at byte {p}): refused (raise max_array_bytes to read it)",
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


def _load(path, max_array_bytes: int):
    ufbx = _ufbx()
    data = _read_limited(path, MAX_FILE_BYTES)
    if not data.strip():
        raise ParseError("an empty FBX file", path=path)
    if not is_fbx(data[:1024]):
        raise UnsupportedFormatError("not an FBX file (neither the binary magic nor an ASCII FBX header)", path=path)
    check_binary_arrays(data, path, max_array_bytes)
    try:
        return ufbx.load_memory(
            data, ignore_geometry=True, ignore_embedded=True, load_external_files=False, node_depth_limit=1000
        )
    except ufbx.TruncatedFileError:
        raise ParseError("a truncated FBX file", path=path) from None
    except ufbx.UnsupportedVersionError as e:
        raise UnsupportedFormatError(f"an FBX version ufbx does not read ({e})", path=path) from None
    except ufbx.UnrecognizedFileFormatError:
        raise UnsupportedFormatError("not an FBX file ufbx recognises", path=path) from None
    except ufbx.UfbxError as e:
        raise ParseError(f"cannot be read as FBX: {type(e).__name__}: {e}", path=path) from None


def fbx_takes(path: str | os.PathLike, *, max_array_bytes: int = MAX_ARRAY_BYTES) -> list[FbxTake]:
    """The animation stacks of an FBX file (an empty list when it has none)."""
    scene = _load(path, max_array_bytes)

    def takes(scene) -> list[FbxTake]:
        stacks = list(scene.anim_stacks)
        return [FbxTake(str(s.name), float(s.time_begin), float(s.time_end)) for s in stacks]

    return _with_scene(scene, takes, scene)


def _matrix(m) -> tuple[np.ndarray, np.ndarray]:
    a = np.asarray(m, dtype=np.float64)  # rows: the matrix's columns c0 c1 c2 c3
    return a[:3].T, a[3]


def _axes(settings) -> tuple[np.ndarray, str]:
    ax = settings.axes
    try:
        right, up, front = (_AXIS_VEC[int(a)] for a in (ax.right, ax.up, ax.front))
    except KeyError:
        return np.eye(3), "unknown (taken as Y up)"
    a = np.array([right, up, front], dtype=np.float64)
    if abs(abs(np.linalg.det(a)) - 1) > 1e-9:
        return np.eye(3), "inconsistent (taken as Y up)"
    hand = "right-handed" if np.linalg.det(a) > 0 else "left-handed"
    names = "/".join(_AXIS_NAME[int(v)] for v in (ax.right, ax.up, ax.front))
    return a, f"{hand}, right/up/front {names}"


def _rate(scene, ufbx) -> tuple[float, str]:
    settings = scene.settings
    mode = settings.time_mode
    if int(mode) != int(ufbx.TimeMode.DEFAULT):
        fps = float(settings.frames_per_second)
        label = mode.name.lstrip("E").lower() if hasattr(mode, "name") else str(mode)
        return fps, f"FBX time mode ({label}: {fps:.6g} fps)"
    times: set[float] = set()
    for curve in scene.anim_curves:
        for k in curve.keyframes:
            times.add(round(float(k.time), 9))
            if len(times) > 100_000:
                break
    t = np.array(sorted(times))
    steps = np.diff(t)
    steps = steps[steps > 0]
    if len(steps):
        return 1.0 / float(np.median(steps)), "FBX key spacing (the time mode is the default)"
    return float(settings.frames_per_second), "FBX default time mode (no keys to measure)"


def _joints(all_nodes: list, ufbx) -> list:
    bone = int(ufbx.ElementType.BONE)
    nodes = [n for n in all_nodes if not n.is_root]
    picked = [n for n in nodes if int(n.attrib_type) == bone]
    if not picked:
        skip = {int(ufbx.ElementType.MESH), int(ufbx.ElementType.CAMERA), int(ufbx.ElementType.LIGHT)}
        picked = [n for n in nodes if int(n.attrib_type) not in skip]
    return picked


def read_fbx(
    path: str | os.PathLike,
    fps: float | None = None,
    *,
    stack: str | int | None = None,
    skip_frames: int = 0,
    max_array_bytes: int = MAX_ARRAY_BYTES,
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
    max_array_bytes : int
        Refuse a binary file whose arrays would inflate past this many bytes.
    keep_held : bool
        Keep trailing frames that only hold the last pose.
    """
    ufbx = _ufbx()
    base, take = split_take(path)
    if stack is None:
        stack = take
    p = Path(base)
    fps = check_fps(fps, p)
    scene = _load(p, int(max_array_bytes))
    return _with_scene(scene, _read_scene, scene, ufbx, p, fps, stack, skip_frames, keep_held)


def _with_scene(scene, fn, *args):
    """``fn(*args)``, then the scene freed once no wrapper of it is left (ufbx 0.0.5 can crash when a
    wrapper outlives its scene): an error's traceback, which holds ``fn``'s locals, is dropped first."""
    err: BaseException | None = None
    out = None
    try:
        out = fn(*args)
    except BaseException as e:  # re-raised below, after the scene is freed
        err = e
        err.__traceback__ = None
    if err is None:
        scene.free()
        return out
    scene.free()
    raise err


def _read_scene(scene, ufbx, path: Path, fps, stack, skip_frames: int, keep_held: bool) -> Motion:
    # Every wrapper the binding hands out is kept until the scene is freed (ufbx 0.0.5 can crash
    # when a wrapper of a live scene is dropped and the element wrapped again): one list of each.
    stacks = list(scene.anim_stacks)
    n_curves = len(scene.anim_curves)
    all_nodes = list(scene.nodes)
    nodes = [n for n in all_nodes if not n.is_root]
    if not stacks or n_curves == 0:
        what = f"{len(nodes)} nodes, {len(scene.meshes)} meshes"
        raise NotMotionError(f"no animation: the file holds {what} and no animation stack that moves them", path=path)
    names = [str(s.name) for s in stacks]
    notes: list = []
    if stack is None:
        chosen = 0
        if len(stacks) > 1:
            others = ", ".join(repr(n) for n in names[1:])
            notes.append(
                Note(f"{len(stacks)} animation stacks: read {names[0]!r}; the others ({others}) as "
                     f"{path.name}{TAKE_SEP}NAME", kind="takes")
            )  # fmt: skip
    elif isinstance(stack, int) or (isinstance(stack, str) and stack not in names and stack.isdigit()):
        chosen = int(stack)
        if not 0 <= chosen < len(stacks):
            raise MotionFileError(f"no animation stack {chosen} (the file has {len(stacks)})", path=path)
    elif stack in names:
        chosen = names.index(stack)
    else:
        raise MotionFileError(f"no animation stack {stack!r} (the file has {', '.join(map(repr, names))})", path=path)
    st = stacks[chosen]
    anim = st.anim
    begin, end = float(st.time_begin), float(st.time_end)
    if not (math.isfinite(begin) and math.isfinite(end)) or end < begin:
        raise ParseError(f"animation stack {names[chosen]!r} has a bad time span ({begin} to {end} s)", path=path)
    if fps is not None:
        rate, src, detail = float(fps), "argument", None
        step = 1.0 / rate
    else:
        raw, detail = _rate(scene, ufbx)
        if not (math.isfinite(raw) and MIN_FPS <= raw <= MAX_FPS):
            raise ParseError(f"the file's frame rate {raw!r} fps cannot be right: give the rate (--fps)", path=path)
        rate, _snapped = fps_from_frame_time(1.0 / raw)
        src = "file"
        step = 1.0 / raw  # samples on the keys themselves (a custom 120.0005 fps is 120 fps, keyed at 120.0005)
    joints = _joints(all_nodes, ufbx)
    if not joints:
        raise NotMotionError("no animation: the file holds no node to animate", path=path)
    n_frames = int(math.floor((end - begin) / step + 1e-6)) + 1
    if n_frames * len(joints) > MAX_JOINT_FRAMES:
        raise ParseError(
            f"stack {names[chosen]!r} spans {n_frames:,} frames of {len(joints)} joints at {rate:g} fps: over "
            f"fbx.MAX_JOINT_FRAMES ({MAX_JOINT_FRAMES:,})",
            path=path,
        )
    ids = [int(n.element_id) for n in all_nodes]
    index = {e: i for i, e in enumerate(ids)}
    parent_of = []
    for n in all_nodes:
        up = n.parent
        parent_of.append(None if up is None else index.get(int(up.element_id)))
        del up
    pick = [index[int(n.element_id)] for n in joints]
    slot = {i: k for k, i in enumerate(pick)}
    parents: list[int | None] = []
    for i in pick:
        up = parent_of[i]
        while up is not None and up not in slot:
            up = parent_of[up]
        parents.append(None if up is None else slot[up])
    a, axes_text = _axes(scene.settings)
    unit = float(scene.settings.unit_meters) or 1.0
    rot = np.empty((n_frames, len(joints), 3, 3))
    pos = np.empty((n_frames, len(joints), 3))
    rest_rot = np.empty((len(joints), 3, 3))
    rest_pos = np.empty((len(joints), 3))
    bind = {}
    poses = list(scene.poses)
    bone_poses = [list(pose.bone_poses) if pose.is_bind_pose else [] for pose in poses]
    bone_nodes = [[bp.bone_node for bp in bps] for bps in bone_poses]
    for bps, bns in zip(bone_poses, bone_nodes, strict=True):
        for bp, bn in zip(bps, bns, strict=True):
            if bn is not None:
                bind.setdefault(int(bn.element_id), bp.bone_to_world)
    for k, i in enumerate(pick):
        r, t = _matrix(bind.get(ids[i], all_nodes[i].node_to_world))
        rest_rot[k], rest_pos[k] = r, t
    for f in range(n_frames):
        ev = scene.evaluate(anim, begin + f * step)
        evn = list(ev.nodes)
        try:
            for k, i in enumerate(pick):
                rot[f, k], pos[f, k] = _matrix(evn[i].node_to_world)
        finally:
            ev.free()
        del evn
    # unit and axes: P' = unit A P, R' = A R A^T (a proper rotation even for a left-handed file)
    if np.isfinite(rot).all():  # else the Motion names the joint and frame
        rot = a @ orthonormal(rot) @ a.T
    rest_rot = a @ orthonormal(rest_rot) @ a.T
    pos = unit * pos @ a.T
    rest_pos = unit * rest_pos @ a.T
    order = [_ORDERS.get(int(n.rotation_order), "ZYX") for n in joints]
    unit_text = f"{unit:g} m per file unit" + (" (centimetres)" if abs(unit - 0.01) < 1e-12 else "")
    md = scene.metadata
    version = int(md.version)
    meta = {
        "unit": f"{unit_text}, converted to metres",
        "axes": f"{axes_text}, converted to right-handed Y up",
        "fbx_version": f"{version // 1000}.{(version % 1000) // 100}",
        "fbx_encoding": "ASCII" if md.ascii else "binary",
        "creator": str(md.creator),
        "take": names[chosen],
        "takes": names,
    }
    return motion_from_world(
        names=[str(n.name) for n in joints], parents=parents, rot=rot, pos=pos, rest_rot=rest_rot,
        rest_pos=rest_pos, fps=rate, fps_source=src, fps_detail=detail, path=path, fmt="fbx", euler_orders=order,
        length_unit="metres", metadata=meta, warnings=notes, skip_frames=skip_frames, keep_held=keep_held,
    )  # fmt: skip
