"""Evaluation of feature sets: leave-one-out 1-NN classification (section 4.1 of the paper)."""

from ._loo import LooResult, labelled_indices, labelled_table, leave_one_out

__all__ = ["LooResult", "leave_one_out", "labelled_indices", "labelled_table"]
