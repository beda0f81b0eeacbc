"""Shared helpers for the benchmarks: machine info, timing, results files."""

from __future__ import annotations

import json
import os
import platform
import sys
import time
from pathlib import Path

RESULTS = Path(__file__).resolve().parent / "results"
DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"

# class maps onto the classes real LiDARNet shares with each source
#: DALES (airborne) -> LiDARNet: car, pole, tree ~ bush
DALES_SHARED = {"car": "car", "pole": "pole", "tree": "tree", "bush": "tree"}
#: simulated objects -> LiDARNet: car, pedestrian, pole, tree ~ bush
SIM_SHARED = {
    "car": "car",
    "pedestrian": "pedestrian",
    "pole": "pole",
    "tree": "tree",
    "bush": "tree",
}


def machine_info():
    import numpy
    import scipy
    import sklearn

    info = {
        "date": time.strftime("%Y-%m-%d %H:%M:%S %Z"),
        "python": sys.version.split()[0],
        "platform": platform.platform(),
        "processor": platform.processor() or platform.machine(),
        "cpu_count": os.cpu_count(),
        "numpy": numpy.__version__,
        "scipy": scipy.__version__,
        "scikit-learn": sklearn.__version__,
    }
    for mod in ("numba", "torch", "skorch", "open3d", "sklearn_mls"):
        try:
            info[mod] = __import__(mod).__version__
        except Exception:  # noqa: BLE001 - optional peers
            info[mod] = None
    return info


def print_machine(info=None):
    info = info or machine_info()
    print("machine: " + ", ".join(f"{k}={v}" for k, v in info.items()))
    return info


def best_time(func, repeat=3, number=1):
    """Best wall time of ``repeat`` runs of ``number`` calls (seconds per call)."""
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(number):
            func()
        best = min(best, (time.perf_counter() - t0) / number)
    return best


def save_results(topic, results, markdown):
    RESULTS.mkdir(exist_ok=True)
    (RESULTS / f"{topic}.json").write_text(
        json.dumps(results, indent=2, default=str) + "\n"
    )
    (RESULTS / f"{topic}.md").write_text(markdown)
    print(markdown)


def peak_rss_gib():
    """Peak resident memory of this process so far, in GiB.

    Reads ``VmHWM`` from ``/proc/self/status`` (the high-water mark of this
    process's own address space, which starts afresh at ``exec``).
    ``ru_maxrss`` is the fallback off Linux; on Linux it would also count the
    parent's resident set at the ``fork`` that started a benchmark child.
    """
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) / 2**20
    except OSError:
        pass
    import resource

    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20
