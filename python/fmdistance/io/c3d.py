"""C3D marker files (optional: ``pip install 'fmdistance[c3d]'``, which brings ``ezc3d``).

What is read
------------
* Marker trajectories (``POINT`` data): every marker becomes a joint with translation
  channels ``tx ty tz``, under a virtual root ``markers`` that has no channels.
* Labels (``POINT:LABELS``, ``LABELS2``, ...). Markers are sorted by label, so takes with
  the same marker set share a skeleton (and can be compared channel by channel)
  whatever order the files list them in. A subject prefix common to every label
  (Vicon's ``Subject:LASI``) is dropped and kept as ``metadata["subject"]``.
* Frame rate: ``POINT:RATE`` (else the header's), :attr:`Motion.fps_detail` says which.
* Units: ``POINT:UNITS`` (``mm``, ``cm``, ``m``, ``in``); positions are converted to metres,
  so takes written in mm and in m compare equal; ``metadata["unit"]`` keeps the file's.
* Vertical axis: from ``POINT:Y_SCREEN`` (the axis pointing up on screen, ``+Z``); without
  it z is assumed, with a note.
* Missing samples: a residual below 0 (ezc3d gives NaN there) or a sample at exactly
  (0, 0, 0), which some systems write for a gap, are gaps: NaN in the motion, with
  :attr:`Motion.allow_gaps` set. The profile then averages each marker's energies over
  the velocities whose frames are all present (gaps are not velocities) and records
  the fraction missing (:attr:`EnergyProfile.missing`).

Left out, with a note: points that are model outputs rather than markers (labels listed in
``POINT:ANGLES``, ``FORCES``, ``MOMENTS``, ``POWERS``, ``SCALARS``, ``REACTIONS``), unlabelled
trajectories (an empty label or Vicon's ``*12``), and analog channels.
"""

from __future__ import annotations

import contextlib
import os
import re
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from ..errors import MotionFileError, MotionFileNotFoundError, OptionalDependencyError, ParseError
from ..motion import Channel, Joint, Motion, Skeleton
from . import _open
from ._rate import check_fps

__all__ = ["read_c3d", "have_ezc3d", "ROOT_NAME", "UNITS"]

#: Name of the virtual joint the markers hang from.
ROOT_NAME = "markers"
#: Length units C3D files declare, in metres.
UNITS = {"mm": 1e-3, "cm": 1e-2, "m": 1.0, "in": 0.0254, "inch": 0.0254, "ft": 0.3048}
_MODEL_OUTPUTS = ("ANGLES", "FORCES", "MOMENTS", "POWERS", "SCALARS", "REACTIONS")
_UNLABELLED = re.compile(r"^(\*\d*)?$")


def have_ezc3d() -> bool:
    """Whether the optional ``ezc3d`` package is installed."""
    try:
        # lazy: optional (fmdistance[c3d])
        import ezc3d  # noqa: F401
    except ImportError:
        return False
    return True


def _ezc3d():
    try:
        import ezc3d  # lazy: optional (fmdistance[c3d])
    except ImportError:
        raise OptionalDependencyError(
            "reading C3D files needs the optional package ezc3d: pip install 'fmdistance[c3d]' (or pip install ezc3d)"
        ) from None
    return ezc3d


@contextlib.contextmanager
def _local_path(path) -> Iterator[str]:
    """A path ezc3d can open: the file itself, or for a compressed one a private temporary copy
    (ezc3d reads only named files), removed afterwards."""
    if _open.compression_of(path) is None:
        yield os.fspath(path)
        return
    folder = tempfile.mkdtemp(prefix="fmdistance-c3d-")
    try:
        tmp = os.path.join(folder, "take.c3d")
        with _open.open_binary(path) as src, open(tmp, "wb") as dst:
            shutil.copyfileobj(src, dst, 1 << 20)
        yield tmp
    finally:
        shutil.rmtree(folder, ignore_errors=True)


def _i8(b: int) -> int:
    return b - 256 if b > 127 else b


def check_structure(path, local: str) -> None:
    """Checks a C3D file's header, parameter section and size before ezc3d reads it.

    ezc3d reads a truncated file as a shorter take without a word, loops for ever on some and
    crashes the process on some damaged parameter sections; this walk over the 512-byte header
    and the parameter records (each record's offset to the next one must stay inside the
    section, each parameter's data inside its record) and the size the header implies turns
    those into a :class:`~fmdistance.errors.ParseError` naming the file.
    """
    size = os.path.getsize(local)
    with open(local, "rb") as f:
        head = f.read(512)
        if len(head) < 512:
            raise ParseError(f"truncated or not a C3D file: {size} bytes, shorter than the 512-byte header", path=path)
        if head[1] != 0x50:
            raise ParseError("not a C3D file (the header's second byte is not 0x50)", path=path)
        first = head[0]
        if first < 2:
            raise ParseError(f"damaged C3D header: the parameter section starts in block {first}", path=path)
        f.seek((first - 1) * 512)
        phead = f.read(4)
        if len(phead) < 4:
            raise ParseError(f"truncated: the parameter section (block {first}) is missing", path=path)
        n_blocks, processor = phead[2], phead[3]
        if processor not in (84, 85, 86):
            raise ParseError(f"damaged C3D parameter section: unknown processor type {processor}", path=path)
        end = (first - 1 + n_blocks) * 512
        if size < end:
            raise ParseError(f"truncated: the parameter section needs {end} bytes, the file has {size}", path=path)
        f.seek((first - 1) * 512)
        section = f.read(end - (first - 1) * 512)
    order = ">" if processor == 86 else "<"
    h = np.frombuffer(head[:20], dtype=f"{order}u2")
    points, analogs, frame0, frame1, data_block = int(h[1]), int(h[2]), int(h[3]), int(h[4]), int(h[8])
    scale = float(np.frombuffer(head[12:16], dtype=f"{order}f4")[0]) if processor != 85 else -1.0
    pos, steps = 4, 0
    while pos + 2 <= len(section) and steps < 100_000:
        steps += 1
        n_chars, ident = abs(_i8(section[pos])), _i8(section[pos + 1])
        if n_chars == 0:
            break
        at = pos + 2 + n_chars
        if at + 2 > len(section):
            raise ParseError(f"damaged C3D parameter section: a record runs past its end (byte {pos})", path=path)
        offset = int(np.frombuffer(section[at : at + 2], dtype=f"{order}i2")[0])
        nxt = at + offset if offset else len(section)
        if offset and not (pos < nxt <= len(section)):
            raise ParseError(f"damaged C3D parameter section: a record points outside it (byte {pos})", path=path)
        if ident > 0:  # a parameter: its data must fit in its record
            if at + 4 > len(section):
                raise ParseError(f"damaged C3D parameter section at byte {pos}", path=path)
            kind, n_dims = _i8(section[at + 2]), section[at + 3]
            if kind not in (-1, 1, 2, 4) or n_dims > 7 or at + 4 + n_dims > len(section):
                raise ParseError(f"damaged C3D parameter record at byte {pos}", path=path)
            count = int(np.prod([section[at + 4 + d] for d in range(n_dims)])) if n_dims else 1
            if at + 4 + n_dims + count * abs(kind) > nxt:
                raise ParseError(f"damaged C3D parameter record at byte {pos}: its data runs past it", path=path)
        if not offset:
            break
        pos = nxt
    frames = frame1 - frame0 + 1 if frame1 >= frame0 else 0
    width = 4 if scale < 0 else 2
    need = (data_block - 1) * 512 + frames * (4 * points + analogs) * width if data_block >= 1 else 0
    if frames and frame1 < 65535 and size < need:
        raise ParseError(
            f"truncated: the header promises {frames} frames of {points} points ({need} bytes), the file has {size}",
            path=path,
        )


#: Seconds a read may take (plus one per MB of file) before it is taken for a hang.
READ_TIMEOUT = 60.0


def _read_points(local: str) -> dict:
    """What the reader needs of a C3D file, read with ezc3d (in a child process, see :func:`_read_isolated`)."""
    ezc3d = _ezc3d()
    try:
        c = ezc3d.c3d(local)
    except (OSError, RuntimeError, ValueError, IndexError) as e:
        return {"error": str(e).replace(": iostream error", "")}
    point = {k: v["value"] for k, v in c["parameters"]["POINT"].items() if k != "__METADATA__"}
    return {
        "parameters": {"POINT": {k: {"value": v} for k, v in point.items()}},
        "points": np.asarray(c["data"]["points"], dtype=np.float64),
        "header_rate": float(c["header"]["points"]["frame_rate"]),
        "analog_channels": int(c["header"]["analogs"]["size"]),
    }


def _child(conn, local: str) -> None:
    try:
        conn.send(_read_points(local))
    except BaseException as e:  # noqa: BLE001 - said to the parent, which raises a ParseError
        conn.send({"error": f"{type(e).__name__}: {e}"})
    finally:
        conn.close()


_CONTEXT = None


def _context():
    """A multiprocessing context whose children start fast (forkserver with ezc3d preloaded)."""
    global _CONTEXT
    if _CONTEXT is None:
        import multiprocessing as mp  # lazy: loads multiprocessing

        if "forkserver" in mp.get_all_start_methods():
            _CONTEXT = mp.get_context("forkserver")
            _CONTEXT.set_forkserver_preload(["fmdistance.io.c3d", "ezc3d"])
        else:
            _CONTEXT = mp.get_context("spawn")
    return _CONTEXT


def _read_isolated(path, local: str) -> dict:
    """Reads with ezc3d in a child process, so that a damaged file that makes ezc3d crash or loop
    (it does on some) gives a :class:`~fmdistance.errors.ParseError` instead of taking the caller
    down with it. Falls back to reading here where no child can be started (a daemonic process)."""
    ctx = _context()
    recv, send = ctx.Pipe(duplex=False)
    try:
        proc = ctx.Process(target=_child, args=(send, local), daemon=True)
        proc.start()
    except (AssertionError, OSError, RuntimeError):
        recv.close()
        send.close()
        out = _read_points(local)
    else:
        send.close()
        timeout = READ_TIMEOUT + os.path.getsize(local) / 1e6
        try:
            if not recv.poll(timeout):
                proc.kill()
                raise ParseError(f"ezc3d did not finish reading in {timeout:.0f} s: a damaged C3D file?", path=path)
            try:
                out = recv.recv()
            except EOFError:
                proc.join(5)
                raise ParseError(
                    f"not a readable C3D file: ezc3d crashed reading it (exit code {proc.exitcode}): a damaged file?",
                    path=path,
                ) from None
        finally:
            recv.close()
            proc.join(5)
            if proc.is_alive():
                proc.kill()
    if "error" in out:
        raise ParseError(f"not a readable C3D file (ezc3d: {out['error']})", path=path)
    return out


def _param(params, group: str, name: str):
    try:
        return params[group][name]["value"]
    except (KeyError, TypeError):
        return None


def _strings(value) -> list[str]:
    if value is None:
        return []
    if isinstance(value, str):
        return [value.strip()]
    return [str(v).strip() for v in np.ravel(np.asarray(value, dtype=object))]


def _labels(params, n: int) -> list[str]:
    labels = _strings(_param(params, "POINT", "LABELS"))
    k = 2
    while len(labels) < n and _param(params, "POINT", f"LABELS{k}") is not None:
        labels += _strings(_param(params, "POINT", f"LABELS{k}"))
        k += 1
    labels = labels[:n]
    return labels + [""] * (n - len(labels))


def _first_number(value) -> float | None:
    if value is None:
        return None
    a = np.ravel(np.asarray(value))
    if a.size == 0:
        return None
    try:
        return float(a[0])
    except (TypeError, ValueError):
        return None


def read_c3d(path: str | os.PathLike, fps: float | None = None, *, skip_frames: int = 0) -> Motion:
    """Reads the marker trajectories of a C3D file into a :class:`~fmdistance.Motion` (module doc).

    Parameters
    ----------
    path : path-like
        A ``.c3d`` file (or a compressed one: it is unpacked to a private temporary file,
        since ezc3d reads only named files).
    fps : float, optional
        Overrides the file's ``POINT:RATE``.
    skip_frames : int
        Frames to drop from the start.

    Raises
    ------
    OptionalDependencyError
        When ezc3d is not installed.
    """
    path = os.fsdecode(path) if isinstance(path, bytes) else path
    _ezc3d()
    if not os.path.exists(path):
        raise MotionFileNotFoundError("no such file", path=path)
    with _local_path(path) as local:
        check_structure(path, local)
        c = _read_isolated(path, local)
    params = c["parameters"]
    points = c["points"]  # (4, markers, frames)
    if points.ndim != 3 or points.shape[0] < 3:
        raise ParseError(f"unexpected point data of shape {points.shape}", path=path)
    n_points = points.shape[1]
    xyz = np.ascontiguousarray(points[:3].transpose(2, 1, 0))  # (frames, markers, 3)
    notes: list[str] = []
    meta: dict = {}

    labels = _labels(params, n_points)
    outputs = {s for g in _MODEL_OUTPUTS for s in _strings(_param(params, "POINT", g))}
    keep, dropped_outputs, unlabelled = [], [], 0
    for i, lab in enumerate(labels):
        if lab in outputs and lab:
            dropped_outputs.append(lab)
        elif _UNLABELLED.match(lab):
            unlabelled += 1
        else:
            keep.append(i)
    if dropped_outputs:
        notes.append(
            f"{len(dropped_outputs)} model output point(s) (angles, forces, ...) left out, e.g. {dropped_outputs[0]}"
        )
    if unlabelled:
        notes.append(f"{unlabelled} unlabelled trajectory(ies) left out")
    names = [labels[i] for i in keep]
    prefixes = {n.rsplit(":", 1)[0] for n in names if ":" in n}
    if names and len(prefixes) == 1 and all(":" in n for n in names):
        meta["subject"] = prefixes.pop()
        names = [n.rsplit(":", 1)[1] for n in names]
    # unique names, then sorted: the same marker set gives the same skeleton in any file order
    seen: dict[str, int] = {}
    unique = []
    for n in names:
        seen[n] = seen.get(n, 0) + 1
        unique.append(n if seen[n] == 1 else f"{n}#{seen[n]}")
    if len(set(names)) != len(names):
        notes.append("repeated marker labels made unique with #2, #3, ...")
    order = sorted(range(len(keep)), key=lambda i: unique[i])
    keep = [keep[i] for i in order]
    names = [unique[i] for i in order]
    if not names:
        raise ParseError("no labelled marker trajectories", path=path)

    unit_text = (_strings(_param(params, "POINT", "UNITS")) or [""])[0].lower()
    if unit_text in UNITS:
        unit = unit_text
    else:
        unit = "mm"
        notes.append(f"POINT:UNITS is {unit_text or 'missing'!r}: mm assumed")
    meta["unit"] = unit
    y_screen = (_strings(_param(params, "POINT", "Y_SCREEN")) or [""])[0].upper()
    if len(y_screen) == 2 and y_screen[0] in "+-" and y_screen[1] in "XYZ":
        up = y_screen[1].lower()
        meta["up_from"] = "POINT:Y_SCREEN"
    else:
        up = "z"
        notes.append("the file does not say its vertical axis (POINT:Y_SCREEN): z assumed")

    rate_param = _first_number(_param(params, "POINT", "RATE"))
    if rate_param is not None and rate_param > 0:
        file_fps, detail = rate_param, "POINT:RATE"
    else:
        file_fps, detail = c["header_rate"], "header"
    fps_arg = check_fps(fps, path)
    if fps_arg is not None:
        if file_fps > 0 and abs(fps_arg - file_fps) > 1e-6 * fps_arg:
            notes.append(f"fps {fps_arg:g} given overrides the file's {file_fps:g}")
        rate, source, detail = fps_arg, "argument", None
    elif file_fps > 0 and np.isfinite(file_fps):
        rate, source = file_fps, "file"
    else:
        raise MotionFileError("the file gives no frame rate (POINT:RATE); give one with fps=", path=path)

    data = xyz[:, keep, :] * UNITS[unit]
    gone = np.all(data == 0.0, axis=2) | ~np.isfinite(data).all(axis=2)  # (frames, markers)
    data[gone] = np.nan
    data = data[skip_frames:]
    gone = gone[skip_frames:]
    if gone.any():
        with_gaps = int(gone.any(axis=0).sum())
        notes.append(
            f"gaps: {with_gaps} of {len(names)} markers have missing samples ({100 * gone.mean():.1f}% of marker "
            "samples); their energies average only the velocities whose frames are all present"
        )
        meta["missing_fraction"] = float(gone.mean())
    if c["analog_channels"]:
        meta["analog_channels"] = c["analog_channels"]
    root = ROOT_NAME if ROOT_NAME not in names else f"{ROOT_NAME}_root"
    joints = [Joint(root, None, (0.0, 0.0, 0.0))]
    channels = []
    for name in names:
        cols = []
        for a in "xyz":
            cols.append(len(channels))
            channels.append(Channel(name, "translation", a))
        joints.append(Joint(name, 0, (0.0, 0.0, 0.0), columns=tuple(cols)))
    skel = Skeleton(tuple(joints), tuple(channels), angle_unit="deg", length_unit=f"m (file: {unit})")
    return Motion(
        channels=np.ascontiguousarray(data.reshape(data.shape[0], -1)),
        skeleton=skel,
        fps=rate,
        fps_source=source,  # type: ignore[arg-type]
        path=Path(path),
        format="c3d",
        warnings=notes,
        skipped_frames=skip_frames,
        up_axis=up,
        compression=_open.compression_of(path),
        fps_detail=detail,
        metadata=meta,
        allow_gaps=True,
    )
