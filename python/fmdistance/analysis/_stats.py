"""Small numerical helpers shared by the analyses."""

from __future__ import annotations

import numpy as np

from ..evaluation import labelled_indices
from ..features import normalisation

__all__ = ["robust_z", "normalise", "labelled_indices"]

#: MAD -> standard deviation of a normal distribution.
MAD_SCALE = 1.4826
#: Mean absolute deviation -> standard deviation of a normal distribution (sqrt(pi / 2)).
MEAN_AD_SCALE = 1.2533


def robust_z(x: np.ndarray) -> np.ndarray:
    """Robust z-scores ``(x - median) / (1.4826 MAD)``.

    When more than half of the values are equal (MAD 0) the scale falls back to
    1.2533 times the mean absolute deviation from the median; when all values are
    equal every score is 0.

    Parameters
    ----------
    x : array_like of shape (n,)

    Returns
    -------
    ndarray of shape (n,)

    Examples
    --------
    >>> robust_z([1.0, 2.0, 3.0, 4.0, 100.0]).round(2).tolist()
    [-1.35, -0.67, 0.0, 0.67, 65.43]
    >>> robust_z([5.0, 5.0, 5.0]).tolist()
    [0.0, 0.0, 0.0]
    """
    x = np.asarray(x, dtype=float)
    if x.size == 0:
        return x.copy()
    med = float(np.median(x))
    dev = np.abs(x - med)
    scale = MAD_SCALE * float(np.median(dev))
    if not scale > 0:
        scale = MEAN_AD_SCALE * float(dev.mean())
    if not scale > 0:
        return np.zeros_like(x)
    return (x - med) / scale


def normalise(x: np.ndarray) -> np.ndarray:
    """Z-normalisation of feature columns with :func:`~fmdistance.features.normalisation`, the
    scaling :class:`~fmdistance.features.FMDistance` fits, so that a sweep that computes the
    features once gives the same vectors as the transformer.

    Examples
    --------
    >>> normalise(np.array([[0.0, 1.0], [2.0, 1.0]])).tolist()
    [[-1.0, 0.0], [1.0, 0.0]]
    """
    mean, scale = normalisation(x)
    return (x - mean) / scale
