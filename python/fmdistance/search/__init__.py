"""Exact nearest-neighbour search over FMDistance feature vectors."""

from ._knn import ExactIndex, MotionSearch, nearest, pairwise_sq_distances
from ._query import resolve_query, restrict_for_query, select_skeleton

__all__ = [
    "ExactIndex",
    "MotionSearch",
    "nearest",
    "pairwise_sq_distances",
    "resolve_query",
    "restrict_for_query",
    "select_skeleton",
]
