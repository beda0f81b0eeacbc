"""The segment rules of ConnectedComponentSegmenter (``segment_rules``)."""

import numpy as np

from sklearn_mls import ConnectedComponentSegmenter
from sklearn_mls._components import segment_rules


def test_segment_rules_size_refinement_extent_and_numbering():
    seg = ConnectedComponentSegmenter(min_points=500, refine_min_points=100)
    # components: kept, too small, oversized (refined), too wide after all
    coarse = (
        np.array([600, 50, 700, 900]),
        np.array([2.0, 1.0, 10.0, 5.0]),
        np.array([5, 0, 3, 9]),
    )
    seg.set_params(max_extent=4.0)
    # parts: two of component 2 (one too small), one of component 0 (ignored)
    fine = (
        np.array([150, 50, 300]),
        np.array([1.0, 0.5, 1.0]),
        np.array([4, 3, 5]),
        np.array([2, 2, 0]),
    )
    rank, fine_rank, refined, n = segment_rules(seg, coarse, fine)
    assert refined.tolist() == [False, False, True, False]
    # alive: component 0 (first point 5) and part 0 (first point 4)
    assert n == 2
    assert rank.tolist() == [1, -1, -1, -1]
    assert fine_rank.tolist() == [0, -1, -1]


def test_segment_rules_without_refinement_or_limits():
    seg = ConnectedComponentSegmenter(min_points=2, refine=False, max_extent=None)
    coarse = (np.array([3, 1, 2]), np.array([50.0, 0.0, 1.0]), np.array([7, 1, 2]))
    rank, fine_rank, refined, n = segment_rules(seg, coarse)
    assert (rank.tolist(), fine_rank.size, refined.any(), n) == (
        [1, -1, 0],
        0,
        False,
        2,
    )
