"""Nearest-neighbour search over FMDistance feature vectors: exact (blockwise) and approximate (faiss)."""

from ._ann import APPROXIMATE_ABOVE, HNSWIndex
from ._ann import build as build_index
from ._knn import ExactIndex, MotionSearch, nearest, pairwise_sq_distances

_LAZY = {"resolve_query", "restrict_for_query", "select_skeleton"}  # they load pandas: only when used


def __getattr__(name: str):
    if name in _LAZY:
        from . import _query  # lazy: loads pandas, pyarrow

        return getattr(_query, name)
    raise AttributeError(f"module 'fmdistance.search' has no attribute {name!r}")


__all__ = [
    "APPROXIMATE_ABOVE",
    "HNSWIndex",
    "build_index",
    "ExactIndex",
    "MotionSearch",
    "nearest",
    "pairwise_sq_distances",
    "resolve_query",
    "restrict_for_query",
    "select_skeleton",
]
