"""The frames of a motion file whose skeleton is already known, read quietly.

:func:`fmdistance.read` warns about what it assumed (a missing ASF, a frame rate); a caller that
has already profiled the file (the indexer) has reported that once and only needs the numbers again.
"""

from __future__ import annotations

import os

import numpy as np

from .. import _core
from ..errors import SkeletonMismatchError
from ..motion import Skeleton
from . import _native, detect_format
from .amc import amc_skeleton
from .asf import AsfSkeleton

__all__ = ["read_frames"]


def read_frames(
    path: str | os.PathLike,
    skeleton: Skeleton,
    *,
    asf: str | os.PathLike | AsfSkeleton | None = None,
    format: str | None = None,
) -> np.ndarray:
    """The frames x channels array of ``path`` as :func:`fmdistance.read` gives it, without warnings.

    Parameters
    ----------
    path : path-like
    skeleton : Skeleton
        The file's skeleton (e.g. ``profile(path).skeleton``): only its channel count is checked.
    asf, format
        As for :func:`fmdistance.read`.

    Raises
    ------
    MotionFileError
        For a file that cannot be read or parsed, or whose channels are not ``skeleton``'s.
    """
    fmt = (format or detect_format(path)).lower()
    if fmt == "amc":
        skel_asf, _notes = amc_skeleton(path, asf)
        _info, data = _native.call(path, _core.read_amc, os.fspath(path), list(skel_asf.layout))
    else:
        _header, data, _info = _native.call(path, _core.read_bvh, os.fspath(path))
    data = np.asarray(data, dtype=np.float64)
    if data.ndim != 2 or data.shape[1] != len(skeleton.channels):
        raise SkeletonMismatchError(
            f"has {data.shape[-1] if data.ndim == 2 else '?'} channels per frame, its skeleton "
            f"{len(skeleton.channels)}",
            path=path,
        )
    return data
