"""When a feature column counts as constant across a library (the z-normalisation's rule)."""

from __future__ import annotations

import numpy as np

#: A column whose spread across the library is below this is constant: float32 storage (FBX, glTF)
#: leaves about 1e-11 of log energy where another exporter of the same take writes exact zeros (a
#: clavicle or finger that never moves), and no two motions differ by so little in any feature.
SPREAD_FLOOR = 1e-6


def constant_below(mean: np.ndarray) -> np.ndarray:
    """The spread (standard deviation) at or below which a column of this mean is constant: 10 ulps of
    the mean, and at least :data:`SPREAD_FLOOR`.

    >>> constant_below(np.array([0.0, 1.0])).tolist()
    [1e-06, 1e-06]
    """
    return np.maximum(10 * np.finfo(float).eps * np.maximum(np.abs(mean), 1.0), SPREAD_FLOOR)
