"""When a feature column counts as constant across a library, and the z-normalisation built on that rule."""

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


def normalisation(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(mean, scale)`` of the ``norm`` feature sets' z-normalisation, fitted on feature rows ``x``.

    The population standard deviation of each column; 1 for a column that is constant up to
    rounding (its spread at most 10 ulps of its mean, or :data:`~._spread.SPREAD_FLOOR`: float32
    noise of a file format), so that it neither blows up nor counts.
    The normalised features are ``(x - mean) / scale``.

    Examples
    --------
    >>> mean, scale = normalisation(np.array([[0.0, 1.0], [2.0, 1.0]]))
    >>> mean.tolist(), scale.tolist()
    ([1.0, 1.0], [1.0, 1.0])
    >>> normalisation(np.array([[0.0], [4.0]]))[1].tolist()
    [2.0]
    """
    x = np.asarray(x, dtype=float)
    mean = x.mean(axis=0)
    std = x.std(axis=0)
    return mean, np.where(std > constant_below(mean), std, 1.0)
