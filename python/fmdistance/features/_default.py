"""The default feature set of a library (the rule lives in :mod:`fmdistance._feature_defaults`, which
imports nothing, so that a ``search`` answered from the feature cache starts without pandas)."""

from __future__ import annotations

from .._feature_defaults import DEFAULT_FEATURE_SET, MIXED_RIG_FEATURE_SET, default_feature_set, default_note

__all__ = ["DEFAULT_FEATURE_SET", "MIXED_RIG_FEATURE_SET", "default_feature_set", "default_note"]
