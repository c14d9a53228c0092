"""glTF 2.0 reader (``.gltf`` with its buffers, ``.glb``): pure Python and NumPy.

What is read
------------
Skeleton
    The joints of the file's skins (all skins, in file order), each one's parent the nearest
    joint above it in the node tree; a file with no skin uses the node tree of its scene
    (nodes with a mesh, camera or light and no children left out). Nodes above the top
    joints (an armature) are folded into the world transform.
Animations
    Every animation is an entry: :func:`gltf_takes` lists them, ``read("walk.glb#Run")`` (or
    ``animation="Run"``, or its number) picks one; without a name the first is read, with a
    note naming the others. Channels of ``translation``, ``rotation`` and ``scale`` are
    evaluated (``weights``, morph targets, are not motion of the skeleton); samplers ``STEP``,
    ``LINEAR`` (slerp for rotations) and ``CUBICSPLINE`` (Hermite, tangents scaled by the key
    interval), quaternions normalised.
Frame rate
    From the key times: the median spacing of the keys; frames are sampled from the first key
    to the last at that rate (:attr:`Motion.fps_detail` says so).
Units and axes
    glTF's own: metres, Y up, right-handed (nothing to convert).

Rotations are relative to the rest pose, as in a BVH (see :mod:`fmdistance.io._world`): the
skins' bind pose where they give ``inverseBindMatrices`` (each joint's world matrix at bind is
the inverse of its matrix), as an FBX bind pose is, else the nodes' own transforms
(:attr:`Motion.metadata` ``rest`` says which); the Euler channels are in composition order
:data:`EULER_ORDER`.

Bounds
------
Every accessor is checked against its buffer view and buffer before it is read, so absurd
counts are refused without allocating; the file, its buffers and every array taken from them are
held to the readers' shared limit (:func:`fmdistance.io.max_array_bytes`,
:class:`~fmdistance.errors.TooLargeError` past it). External buffers must lie in the file's folder (no
``..``, no absolute path: no path traversal), ``data:`` URIs are capped at
:data:`MAX_DATA_URI_BYTES`, and NaN or infinite keys are refused.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np

from ..errors import MotionFileError, NonFiniteError, NotMotionError
from ..motion import Motion, Note
from ..rotations import quaternion_to_matrix
from . import _limits
from ._gltf_doc import (  # noqa: F401
    _COMPONENTS,
    _GLB_MAGIC,
    _NORM,
    _WIDTH,
    MAX_DATA_URI_BYTES,
    MAX_FILE_BYTES,
    _data_uri,
    _Doc,
    _external,
    _load,
)
from ._rate import MAX_FPS, MIN_FPS, check_fps, fps_from_frame_time
from ._world import matrix_to_quaternion, motion_from_world, orthonormal
from .fbx import split_take

__all__ = ["read_gltf", "gltf_takes", "is_gltf", "EULER_ORDER", "MAX_DATA_URI_BYTES", "MAX_FILE_BYTES"]

#: Composition order of the Euler channels (``R = Rz Ry Rx``).
EULER_ORDER = "ZYX"
#: Largest frames x joints sampled from one animation.
MAX_JOINT_FRAMES = 5_000_000


def is_gltf(head: bytes) -> bool:
    """Whether a file's first bytes are a GLB header or glTF JSON (an ``"asset"`` object)."""
    if head.startswith(_GLB_MAGIC):
        return True
    text = head.lstrip(b"\xef\xbb\xbf \t\r\n")
    return text.startswith(b"{") and b'"asset"' in head


def gltf_takes(path: str | os.PathLike) -> list[str]:
    """The names of a glTF file's animations (``animation_N`` for an unnamed one)."""
    doc = _load(Path(path))
    return [_anim_name(a, i) for i, a in enumerate(doc.list("animations"))]


def _anim_name(a, i: int) -> str:
    name = a.get("name") if isinstance(a, dict) else None
    return name if isinstance(name, str) and name else f"animation_{i}"


# --------------------------------------------------------------------------- math


def _quat_matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) of glTF quaternions (..., 4) ``[x, y, z, w]``."""
    return quaternion_to_matrix(np.roll(q, 1, axis=-1))  # [w, x, y, z]


def _slerp(a: np.ndarray, b: np.ndarray, u: np.ndarray) -> np.ndarray:
    dot = np.einsum("ni,ni->n", a, b)
    b = np.where(dot[:, None] < 0, -b, b)
    dot = np.abs(dot)
    theta = np.arccos(np.clip(dot, -1.0, 1.0))
    small = theta < 1e-6
    s = np.where(small, 1.0, np.sin(theta))
    wa = np.where(small, 1 - u, np.sin((1 - u) * theta) / s)
    wb = np.where(small, u, np.sin(u * theta) / s)
    out = wa[:, None] * a + wb[:, None] * b
    return out / np.linalg.norm(out, axis=1, keepdims=True)


def sample(times: np.ndarray, values: np.ndarray, interpolation: str, t: np.ndarray, *, rotation: bool) -> np.ndarray:
    """A glTF sampler (keys ``times``, outputs ``values``) evaluated at ``t``, clamped at the ends.

    ``values`` is (keys, width), or (3 keys, width) for ``CUBICSPLINE`` (in-tangent, value,
    out-tangent per key). Rotations are normalised quaternions.

    >>> k = np.array([0.0, 1.0]); v = np.array([[0.0], [2.0]])
    >>> sample(k, v, "LINEAR", np.array([0.25, 2.0]), rotation=False).ravel().tolist()
    [0.5, 2.0]
    >>> sample(k, v, "STEP", np.array([0.75]), rotation=False).ravel().tolist()
    [0.0]
    """
    n = len(times)
    if interpolation == "CUBICSPLINE":
        tin, val, tout = values[0::3], values[1::3], values[2::3]
    else:
        val = values
    if n == 1:
        out = np.repeat(val[:1], len(t), axis=0)
        return out / np.linalg.norm(out, axis=1, keepdims=True) if rotation else out
    k = np.clip(np.searchsorted(times, t, side="right") - 1, 0, n - 2)
    t0, t1 = times[k], times[k + 1]
    dt = t1 - t0
    u = np.clip((t - t0) / np.where(dt > 0, dt, 1.0), 0.0, 1.0)
    if interpolation == "STEP":
        out = np.where((u >= 1.0)[:, None], val[k + 1], val[k])
    elif interpolation == "CUBICSPLINE":
        u2, u3 = u * u, u * u * u
        h00, h10 = 2 * u3 - 3 * u2 + 1, u3 - 2 * u2 + u
        h01, h11 = -2 * u3 + 3 * u2, u3 - u2
        d = dt[:, None]
        out = (
            h00[:, None] * val[k]
            + h10[:, None] * d * tout[k]
            + h01[:, None] * val[k + 1]
            + h11[:, None] * d * tin[k + 1]
        )
    elif rotation:
        out = _slerp(val[k], val[k + 1], u)
    else:
        out = val[k] + u[:, None] * (val[k + 1] - val[k])
    if rotation:
        out = out / np.linalg.norm(out, axis=1, keepdims=True)
    return out


# --------------------------------------------------------------------------- reading


def _trs(node: dict, doc: _Doc, i: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    if "matrix" in node:
        m = np.asarray(node["matrix"], dtype=np.float64)
        if m.shape != (16,) or not np.isfinite(m).all():
            raise doc.fail(f"node {i} has a matrix that is not 16 finite numbers")
        m = m.reshape(4, 4).T  # column-major
        s = np.linalg.norm(m[:3, :3], axis=0)
        r = m[:3, :3] / np.where(s > 0, s, 1.0)
        if np.linalg.det(r) < 0:
            s[0], r[:, 0] = -s[0], -r[:, 0]

        w, x, y, z = matrix_to_quaternion(r)
        return m[:3, 3].copy(), np.array([x, y, z, w]), s
    try:
        t = np.asarray(node.get("translation", [0, 0, 0]), dtype=np.float64)
        q = np.asarray(node.get("rotation", [0, 0, 0, 1]), dtype=np.float64)
        s = np.asarray(node.get("scale", [1, 1, 1]), dtype=np.float64)
    except (TypeError, ValueError):
        raise doc.fail(f"node {i} has a translation, rotation or scale that is not numbers") from None
    if (
        t.shape != (3,)
        or q.shape != (4,)
        or s.shape != (3,)
        or not (np.isfinite(t).all() and np.isfinite(q).all() and np.isfinite(s).all())
    ):
        raise doc.fail(f"node {i} has a bad translation, rotation or scale")
    if np.linalg.norm(q) == 0:
        raise doc.fail(f"node {i} has a zero rotation quaternion")
    return t, q, s


def _bind_pose(doc: _Doc, path: Path) -> dict[int, np.ndarray]:
    """Each skin joint's world matrix (4, 4) at bind, from the skins' ``inverseBindMatrices``
    (a joint of several skins: the first); skins without them give none (the nodes' own
    transforms are the rest)."""
    bind: dict[int, np.ndarray] = {}
    for si, s in enumerate(doc.list("skins")):
        if not isinstance(s, dict) or s.get("inverseBindMatrices") is None:
            continue
        js = s.get("joints", [])
        ibm = doc.accessor(s["inverseBindMatrices"])
        if not isinstance(js, list) or ibm.shape != (len(js), 16):
            raise doc.fail(f"skin {si} has {ibm.shape[0]} inverse bind matrices of {ibm.shape[1]} values for "
                           f"{len(js) if isinstance(js, list) else 'no list of'} joints")  # fmt: skip
        if not np.isfinite(ibm).all():
            raise NonFiniteError(f"skin {si} has a NaN or infinite inverse bind matrix", path=path)
        for j, m in zip(js, ibm.reshape(-1, 4, 4).transpose(0, 2, 1), strict=True):  # column-major
            if j in bind:
                continue
            if abs(np.linalg.det(m[:3, :3])) < 1e-12:
                raise doc.fail(f"skin {si} has a singular inverse bind matrix for node {j}")
            bind[j] = np.linalg.inv(m)
    return bind


def read_gltf(
    path: str | os.PathLike,
    fps: float | None = None,
    *,
    animation: str | int | None = None,
    skip_frames: int = 0,
    keep_held: bool = False,
    max_data_uri_bytes: int = MAX_DATA_URI_BYTES,
) -> Motion:
    """Reads one animation of a glTF 2.0 file (``.gltf`` or ``.glb``) into a :class:`~fmdistance.Motion`.

    Parameters
    ----------
    path : path-like
        A ``.gltf`` (buffers beside it or in data URIs) or ``.glb``, or ``file.glb#animation``.
    fps : float, optional
        Sampling rate; overrides the one from the key times.
    animation : str or int, optional
        The animation's name or position (default: the one after ``#``, else the first).
    skip_frames : int
        Frames to drop from the start.
    keep_held : bool
        Keep trailing frames that only hold the last pose.
    max_data_uri_bytes : int
        Refuse a ``data:`` URI buffer longer than this.
    """
    base, take = split_take(path)
    if animation is None:
        animation = take
    p = Path(base)
    fps = check_fps(fps, p)
    doc = _load(p, max_data_uri_bytes)
    nodes = doc.list("nodes")
    anims = doc.list("animations")
    names = [_anim_name(a, i) for i, a in enumerate(anims)]
    if not anims:
        meshes = len(doc.list("meshes"))
        raise NotMotionError(
            f"no animation: the file holds {len(nodes)} nodes, {meshes} meshes and no animation", path=p
        )
    notes: list = []
    if animation is None:
        chosen = 0
        if len(anims) > 1:
            others = ", ".join(repr(n) for n in names[1:])
            notes.append(
                Note(
                    f"{len(anims)} animations: read {names[0]!r}; the others ({others}) as {p.name}#NAME", kind="takes"
                )
            )
    elif isinstance(animation, int) or (animation not in names and str(animation).isdigit()):
        chosen = int(animation)
        if not 0 <= chosen < len(anims):
            raise MotionFileError(f"no animation {chosen} (the file has {len(anims)})", path=p)
    elif animation in names:
        chosen = names.index(animation)
    else:
        raise MotionFileError(f"no animation {animation!r} (the file has {', '.join(map(repr, names))})", path=p)
    anim = anims[chosen]
    if not isinstance(anim, dict):
        raise doc.fail(f"animation {chosen} is not an object")

    # the node tree
    parent: list[int | None] = [None] * len(nodes)
    for i in range(len(nodes)):
        node = doc.item("nodes", i)
        for c in node.get("children", []):
            doc.item("nodes", c)
            if parent[c] is not None or c == i:
                raise doc.fail(f"node {c} has two parents (or is its own): the node tree is not a tree")
            parent[c] = i
    order: list[int] = []  # parents first; a cycle leaves nodes out
    kids: dict[int | None, list[int]] = {}
    for i, pa in enumerate(parent):
        kids.setdefault(pa, []).append(i)
    stack = list(reversed(kids.get(None, [])))
    while stack:
        i = stack.pop()
        order.append(i)
        stack.extend(reversed(kids.get(i, [])))
    if len(order) != len(nodes):
        raise doc.fail("the node tree has a cycle")

    # the skeleton
    joints: list[int] = []
    for s in doc.list("skins"):
        for j in s.get("joints", []) if isinstance(s, dict) else []:
            doc.item("nodes", j)
            if j not in joints:
                joints.append(j)
    if not joints:
        joints = [i for i in order if not (kids.get(i) is None and any(k in nodes[i] for k in ("mesh", "camera")))]
    bind = _bind_pose(doc, p)
    rank = {n: r for r, n in enumerate(order)}
    joints.sort(key=rank.__getitem__)
    slot = {n: k for k, n in enumerate(joints)}
    jparents: list[int | None] = []
    for n in joints:
        up = parent[n]
        while up is not None and up not in slot:
            up = parent[up]
        jparents.append(None if up is None else slot[up])

    # the samplers
    samplers = anim.get("samplers", [])
    channels = anim.get("channels", [])
    if not isinstance(samplers, list) or not isinstance(channels, list):
        raise doc.fail(f"animation {names[chosen]!r} has bad samplers or channels")
    tracks = []
    lo, hi, steps = math.inf, -math.inf, []
    for c in channels:
        target = c.get("target", {}) if isinstance(c, dict) else {}
        what, node = target.get("path"), target.get("node")
        if what not in ("translation", "rotation", "scale") or node is None:
            continue
        doc.item("nodes", node)
        si = c.get("sampler")
        if not isinstance(si, int) or not 0 <= si < len(samplers) or not isinstance(samplers[si], dict):
            raise doc.fail(f"animation {names[chosen]!r} has a channel with no sampler {si!r}")
        s = samplers[si]
        interp = s.get("interpolation", "LINEAR")
        if interp not in ("STEP", "LINEAR", "CUBICSPLINE"):
            raise doc.fail(f"sampler {si} has an unknown interpolation {interp!r}")
        times = doc.accessor(s.get("input"))[:, 0]
        values = doc.accessor(s.get("output"))
        width = 4 if what == "rotation" else 3
        per = 3 if interp == "CUBICSPLINE" else 1
        if len(times) == 0 or values.shape != (len(times) * per, width):
            raise doc.fail(
                f"sampler {si} has {len(times)} key times and {values.shape[0]} values of width {values.shape[1]} "
                f"(expected {len(times) * per} of width {width})"
            )
        if not (np.isfinite(times).all() and np.isfinite(values).all()):
            raise NonFiniteError(f"sampler {si} (node {node} {what}) has a NaN or infinite key", path=p)
        if np.any(np.diff(times) <= 0):
            raise doc.fail(f"sampler {si} has key times that do not increase")
        if what == "rotation" and np.any(np.linalg.norm(values[per // 2 :: per], axis=1) == 0):
            raise doc.fail(f"sampler {si} has a zero rotation quaternion")
        tracks.append((node, what, times, values, interp))
        lo, hi = min(lo, float(times[0])), max(hi, float(times[-1]))
        if len(times) > 1:
            steps.append(np.diff(times))
    if not tracks:
        raise NotMotionError(
            f"no animation: animation {names[chosen]!r} moves no node (no translation, rotation or scale)", path=p
        )
    if fps is not None:
        rate, src, detail, step = float(fps), "argument", None, 1.0 / float(fps)
    else:
        if not steps:
            raise doc.fail("every sampler has one key: no frame rate can be told from the key times (give --fps)")
        step = float(np.median(np.concatenate(steps)))
        raw = 1.0 / step
        if not MIN_FPS <= raw <= MAX_FPS:
            raise doc.fail(f"the key times say {raw:.6g} fps, which cannot be right: give the rate (--fps)")
        rate, _ = fps_from_frame_time(step)
        src, detail = "file", f"glTF key times (median spacing {step:.6g} s)"
    n_frames = int(math.floor((hi - lo) / step + 1e-6)) + 1
    if n_frames * max(len(joints), 1) > MAX_JOINT_FRAMES:
        raise doc.fail(f"animation {names[chosen]!r} spans {n_frames:,} frames of {len(joints)} joints: over the limit")
    need = set()
    for j in joints:
        n = j
        while n is not None and n not in need:
            need.add(n)
            n = parent[n]
    _limits.check_array_bytes(  # the world matrices of the joints and the nodes above them
        f"animation {names[chosen]!r} sampled at {n_frames:,} frames", (n_frames, len(need), 4, 4), 8, p
    )
    t = lo + np.arange(n_frames) * step
    longest = max((tr[2] for tr in tracks), key=len)
    gaps = np.diff(longest)
    if (
        fps is None and len(longest) == n_frames and longest[0] == lo and longest[-1] == hi
        and np.abs(gaps - step).max() < 0.01 * step
    ):  # fmt: skip
        t = longest.copy()  # every frame keyed (a baked take): sample on the keys, not a drifting grid

    # local transforms of every node over the frames, then world ones down the tree
    rest = [_trs(doc.item("nodes", i), doc, i) for i in range(len(nodes))]
    loc_t = {i: np.broadcast_to(rest[i][0], (n_frames, 3)) for i in range(len(nodes))}
    loc_q = {i: np.broadcast_to(rest[i][1], (n_frames, 4)) for i in range(len(nodes))}
    loc_s = {i: np.broadcast_to(rest[i][2], (n_frames, 3)) for i in range(len(nodes))}
    for node, what, times, values, interp in tracks:
        v = sample(times, values, interp, t, rotation=what == "rotation")
        {"translation": loc_t, "rotation": loc_q, "scale": loc_s}[what][node] = v
    world_m: dict[int, np.ndarray] = {}
    rest_m: dict[int, np.ndarray] = {}
    for i in order:
        if i not in need:
            continue
        m = np.zeros((n_frames, 4, 4))
        m[:, :3, :3] = _quat_matrix(loc_q[i]) * loc_s[i][:, None, :]
        m[:, :3, 3] = loc_t[i]
        m[:, 3, 3] = 1.0
        r = np.eye(4)
        r[:3, :3] = _quat_matrix(rest[i][1]) * rest[i][2][None, :]
        r[:3, 3] = rest[i][0]
        pa = parent[i]
        world_m[i] = m if pa is None else world_m[pa] @ m
        rest_m[i] = r if pa is None else rest_m[pa] @ r

    w = np.stack([world_m[j] for j in joints], axis=1)
    rw = np.stack([bind.get(j, rest_m[j]) for j in joints], axis=0)
    rot = w[..., :3, :3]
    if np.isfinite(rot).all():
        rot = orthonormal(rot)
    meta = {
        "unit": "metres (glTF)",
        "axes": "right-handed Y up (glTF)",
        "generator": str(doc.json["asset"].get("generator", "")),
        "take": names[chosen],
        "takes": names,
        "skeleton": "skin joints" if doc.list("skins") else "node tree (no skin)",
        "rest": "the skins' bind pose (inverse bind matrices)" if bind else "the nodes' own transforms",
    }
    return motion_from_world(
        names=[str(nodes[j].get("name") or f"node_{j}") for j in joints], parents=jparents, rot=rot,
        pos=w[..., :3, 3], rest_rot=orthonormal(rw[:, :3, :3]), rest_pos=rw[:, :3, 3], fps=rate, fps_source=src,
        fps_detail=detail, path=p, fmt="gltf", euler_orders=[EULER_ORDER] * len(joints), length_unit="metres",
        metadata=meta, warnings=notes, skip_frames=skip_frames, keep_held=keep_held,
    )  # fmt: skip
