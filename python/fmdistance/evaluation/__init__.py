"""Evaluation of feature sets: leave-one-out 1-NN classification (section 4.1 of the paper), and the
honest protocols beyond it (:mod:`._protocol`: neighbours from other groups, leave-one-group-out fits)."""

from ._dtw import RerankResult, dtw_to, parse_rerank, rerank_dtw, rerank_leave_one_out
from ._loo import (
    LooResult,
    labelled_indices,
    labelled_table,
    learned_neighbours,
    leave_one_out,
    masked_nearest,
    query_ms,
)
from ._protocol import Protocol, group_codes, resolve_protocol

__all__ = [
    "LooResult", "leave_one_out", "labelled_indices", "labelled_table", "Protocol", "resolve_protocol",
    "group_codes", "learned_neighbours", "masked_nearest", "query_ms", "rerank_dtw", "rerank_leave_one_out",
    "RerankResult", "parse_rerank", "dtw_to",
]  # fmt: skip
