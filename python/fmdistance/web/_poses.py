"""The web app's pose JSON: joint positions of every frame, int16-encoded, with each point's body side."""

from __future__ import annotations

import base64
from typing import Any

import numpy as np

from ..errors import FMDistanceError
from ..kinematics import Poses, forward_kinematics
from ..motion import Motion


def encode_poses(poses: Poses, *, skipped_frames: int = 0) -> dict[str, Any]:
    """The JSON form of :class:`~fmdistance.kinematics.Poses` (see the module documentation).

    Examples
    --------
    >>> from fmdistance.datasets import synthetic
    >>> p = forward_kinematics(synthetic.make_motion("wave", seed=1, seconds=1.0))
    >>> d = encode_poses(p)
    >>> q = np.frombuffer(base64.b64decode(d["data"]), dtype="<i2").reshape(d["n_frames"], d["n_points"], 3)
    >>> err = np.abs(np.asarray(d["origin"]) + q * d["scale"] - p.positions).max()
    >>> bool(err <= d["scale"] / 2 + 1e-9), d["encoding"]
    (True, 'int16-le-base64')
    """
    lo, hi = poses.bounds()
    scale = float(max(np.max(hi - lo), 1e-9)) / 65534.0
    q = np.rint((poses.positions - lo) / scale) - 32767.0
    data = np.clip(q, -32767, 32767).astype("<i2")
    origin = lo + 32767.0 * scale
    return {
        "n_frames": poses.n_frames,
        "n_points": len(poses.names),
        "n_joints": poses.n_joints,
        "names": list(poses.names),
        "parents": list(poses.parents),
        "fps": poses.fps,
        "up_axis": poses.up_axis,
        "skipped_frames": int(skipped_frames),
        "bounds": [lo.tolist(), hi.tolist()],
        "origin": origin.tolist(),
        "scale": scale,
        "encoding": "int16-le-base64",
        "data": base64.b64encode(data.tobytes()).decode("ascii"),
    }


def _sides(m: Motion, poses: Poses) -> list[str]:
    """Body side of each point (left, right, centre; '' where the body map cannot tell), for colouring."""
    from ..features import body_map  # lazy: loads pandas, pyarrow

    try:
        bm = body_map(m.skeleton)
    except FMDistanceError:
        return [""] * len(poses.names)
    joints = [bm[n].side if n in bm else "" for n in poses.names[: poses.n_joints]]
    return joints + [joints[p] for p in poses.parents[poses.n_joints :]]


def _motion_poses(m: Motion, up_axis: str, skipped: int) -> dict[str, Any]:
    poses = forward_kinematics(m, up_axis=up_axis)
    return encode_poses(poses, skipped_frames=skipped) | {"sides": _sides(m, poses)}
