"""Utilities: validation of segments and domains, estimator discovery, checks."""

from .._domain import (
    check_sample_domain,
    source_mask,
    target_mask,
    unlabeled_mask,
)
from .._segments import check_segments
from ._progress import progress

__all__ = [
    "check_sample_domain",
    "check_segments",
    "progress",
    "source_mask",
    "target_mask",
    "unlabeled_mask",
]
