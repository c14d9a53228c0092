"""Writers for BVH and ASF/AMC, so generated or edited motions become real files.

Files are written atomically: to a temporary file beside the target, then renamed.
"""

from __future__ import annotations

import contextlib
import os
import stat
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import IO

import numpy as np

from ..motion import Motion, Skeleton

__all__ = ["write_bvh", "write_amc", "atomic_write"]


@contextlib.contextmanager
def atomic_write(path: str | os.PathLike, mode: str = "w") -> Iterator[IO]:
    """Opens a temporary file beside ``path`` and renames it over ``path`` on success."""
    target = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
    try:
        # mkstemp makes the file private (0600): give it the target's mode, or the usual 0644
        try:
            mode_bits = stat.S_IMODE(os.stat(target).st_mode)
        except OSError:
            mode_bits = 0o644
        os.chmod(tmp, mode_bits)
        with os.fdopen(fd, mode, newline="\n" if "b" not in mode else None) as f:
            yield f
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, target)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def _children(skel: Skeleton) -> dict[int | None, list[int]]:
    kids: dict[int | None, list[int]] = {}
    for i, j in enumerate(skel.joints):
        kids.setdefault(j.parent, []).append(i)
    return kids


def _bvh_columns(skel: Skeleton, i: int) -> list[tuple[int, str]]:
    """(column, BVH channel name) of joint i: translations x, y, z, then rotations in composition order."""
    j = skel.joints[i]
    trans = {skel.channels[c].axis: c for c in j.columns if skel.channels[c].kind == "translation"}
    rot = {skel.channels[c].axis: c for c in j.columns if skel.channels[c].kind == "rotation"}
    out = [(trans[a], f"{a.upper()}position") for a in "xyz" if a in trans]
    out += [(rot[a.lower()], f"{a.upper()}rotation") for a in j.rotation_order]
    return out


def write_bvh(path: str | os.PathLike, motion: Motion, *, precision: int = 6) -> Path:
    """Writes a motion as BVH (angles in degrees); channel lengths other than angles and
    translations (ASF ``l``) are left out."""
    skel = motion.skeleton
    kids = _children(skel)
    order: list[int] = []
    lines: list[str] = ["HIERARCHY"]

    def emit(i: int, depth: int) -> None:
        j = skel.joints[i]
        pad = "\t" * depth
        lines.append(f"{pad}{'ROOT' if j.parent is None else 'JOINT'} {j.name}")
        lines.append(f"{pad}{{")
        lines.append(f"{pad}\tOFFSET " + " ".join(f"{v:.6f}" for v in j.offset))
        cols = _bvh_columns(skel, i)
        order.extend(c for c, _ in cols)
        lines.append(f"{pad}\tCHANNELS {len(cols)}" + "".join(f" {n}" for _, n in cols))
        for k in kids.get(i, []):
            emit(k, depth + 1)
        for e in j.end_sites:
            off = " ".join(f"{v:.6f}" for v in e)
            lines.extend([f"{pad}\tEnd Site", f"{pad}\t{{", f"{pad}\t\tOFFSET {off}", f"{pad}\t}}"])
        lines.append(f"{pad}}}")

    for r in kids.get(None, []):
        emit(r, 0)
    data = motion.channels[:, order]
    if skel.angle_unit == "rad":
        rot = np.array([skel.channels[c].kind == "rotation" for c in order])
        data = data.copy()
        data[:, rot] = np.degrees(data[:, rot])
    lines += ["MOTION", f"Frames: {motion.n_frames}", f"Frame Time: {1.0 / motion.fps:.10g}"]
    with atomic_write(path) as f:
        f.write("\n".join(lines) + "\n")
        np.savetxt(f, data, fmt=f"%.{precision}f", delimiter=" ")
    return Path(path)


_DOF = {"translation": "t", "rotation": "r", "length": "l"}


def write_amc(path: str | os.PathLike, motion: Motion, *, precision: int = 6) -> Path:
    """Writes a motion as AMC (one line per joint with channels, in the skeleton's column order)."""
    skel = motion.skeleton
    bones = [(j.name, list(j.columns)) for j in skel.joints if j.columns]
    fmt = f"%.{precision}f"
    with atomic_write(path) as f:
        f.write("# AMC written by fmdistance\n:FULLY-SPECIFIED\n")
        f.write(":DEGREES\n" if skel.angle_unit == "deg" else ":RADIANS\n")
        for i, row in enumerate(motion.channels, start=1):
            f.write(f"{i}\n")
            for name, cols in bones:
                f.write(name + " " + " ".join(fmt % v for v in row[cols]) + "\n")
    return Path(path)
