"""Spatial helpers (``sklearn_mls.utils._spatial``): Morton keys, n_jobs rule."""

import joblib
import numpy as np
import pytest

from sklearn_mls import PFHExtractor, VoxelGridTransformer, estimate_normals
from sklearn_mls.utils._morton import spread_bits
from sklearn_mls.utils._spatial import _codes_numpy, _numba_kernel, n_threads


def test_one_bit_interleaving_numpy_and_compiled():
    rng = np.random.default_rng(0)
    xyz = rng.normal(size=(5000, 3)) * 50
    lo, cell = xyz.min(axis=0), 0.01
    compiled = np.empty(len(xyz), dtype=np.uint64)
    _numba_kernel()(xyz, lo, cell, compiled)
    np.testing.assert_array_equal(_codes_numpy(xyz, lo, cell), compiled)
    # x, y, z bits interleave: bit 3 * b + axis holds bit b of that axis
    v = np.array([0b1011], dtype=np.uint64)
    assert int(spread_bits(v)[0]) == 0b1000001001


def test_n_jobs_rule():
    cores = n_threads(-1)
    assert n_threads(None) == 1
    assert n_threads(1) == 1
    assert n_threads(-1) >= 1
    assert n_threads(10**6) == cores
    with joblib.parallel_config(n_jobs=2):
        assert n_threads(None) == min(2, cores)
    with pytest.raises(ValueError, match="n_jobs == 0"):
        n_threads(0)


@pytest.mark.parametrize(
    "run",
    [
        lambda X: PFHExtractor(n_jobs=0).fit(X).transform(X),
        lambda X: VoxelGridTransformer(8, 0.5, n_jobs=0).fit(X).transform(X),
        lambda X: estimate_normals(X, k=6, n_jobs=0),
    ],
)
def test_every_threaded_estimator_refuses_n_jobs_zero(run):
    # estimators refuse it at fit by name, the functions when they run
    rng = np.random.default_rng(1)
    X = [rng.normal(size=(30, 3)), rng.normal(size=(20, 3))]
    with pytest.raises(ValueError, match="n_jobs == 0|'n_jobs' parameter of"):
        run(X)
