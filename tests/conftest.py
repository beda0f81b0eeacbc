"""Test-session settings.

The suite runs as two pytest-xdist workers on two cores: each worker keeps
torch and OpenMP to one thread, so tiny torch batches do not thrash (they were
30x slower with two threads per worker on a loaded machine).
"""

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")


def pytest_configure(config):
    try:
        import torch
    except ImportError:  # pragma: no cover - torch is a runtime requirement
        return
    torch.set_num_threads(1)
