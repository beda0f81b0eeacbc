"""Argument handling shared by the simulators (objects and street scenes).

Examples
--------
>>> import numpy as np
>>> from sklearn_mls.datasets._sim_params import check_flag, seed_from
>>> seed_from(7)
7
>>> seed_from(np.random.RandomState(0)) == seed_from(np.random.RandomState(0))
True
>>> check_flag("clutter", True)
True
"""

from __future__ import annotations

import numbers

import numpy as np

__all__ = ["check_flag", "seed_from"]


def seed_from(random_state):
    """One non-negative int seed from ``random_state``.

    ``None`` draws fresh entropy; an int is used as is; a ``RandomState`` or
    a ``Generator`` gives one draw (and advances).
    """
    if random_state is None:
        return int(np.random.SeedSequence().entropy % (2**63))
    if isinstance(random_state, np.random.RandomState):
        return int(random_state.randint(0, 2**31 - 1))
    if isinstance(random_state, np.random.Generator):
        return int(random_state.integers(0, 2**63 - 1))
    if isinstance(random_state, numbers.Integral) and not isinstance(
        random_state, bool
    ):
        if random_state < 0:
            raise ValueError(
                f"random_state must be a non-negative int, got {random_state}."
            )
        return int(random_state)
    raise ValueError(
        "random_state must be None, an int, a RandomState or a Generator, "
        f"got {random_state!r}."
    )


def check_flag(name, value):
    """``value`` as a bool; a clear error unless it is True or False."""
    if not isinstance(value, (bool, np.bool_)):
        raise ValueError(f"{name} must be True or False, got {value!r}.")
    return bool(value)
