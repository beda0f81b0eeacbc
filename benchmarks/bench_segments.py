"""SegmentArray at scale: from_list + one CV split on 100,000 segments.

Measures time and peak memory (tracemalloc) of building a SegmentArray from a
list of arrays and taking one KFold train/test split with scikit-learn's
indexing, against the same operations on a plain Python list of arrays (the
peer, measured in the same run). Also 1,000,000-segment indexing and pickling.

Run: ``python benchmarks/bench_segments.py [--quick]``
"""

from __future__ import annotations

import argparse
import pickle
import sys
import time
import tracemalloc
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import print_machine, save_results  # noqa: E402
from sklearn.model_selection import KFold  # noqa: E402

from sklearn_mls import SegmentArray  # noqa: E402
from sklearn_mls.utils._sklearn import _safe_indexing  # noqa: E402


def _measure(func):
    tracemalloc.start()
    t0 = time.perf_counter()
    out = func()
    dt = time.perf_counter() - t0
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    return out, dt, peak / 2**20


def main(quick=False):
    info = print_machine()
    n = 20_000 if quick else 100_000
    rng = np.random.default_rng(0)
    lens = rng.integers(50, 400, n)
    flat = rng.normal(size=(int(lens.sum()), 3))
    blocks = np.split(flat, np.cumsum(lens)[:-1])
    train, test = next(KFold(5, shuffle=True, random_state=0).split(np.empty(n)))

    def ours():
        seg = SegmentArray.from_list(blocks)
        return _safe_indexing(seg, train), _safe_indexing(seg, test)

    def peer():
        lst = [b.copy() for b in blocks]
        return _safe_indexing(lst, train), _safe_indexing(lst, test)

    _, t_ours, m_ours = _measure(ours)
    _, t_peer, m_peer = _measure(peer)

    big = 1_000_000
    seg = SegmentArray(np.zeros((big * 4, 3), np.float32), np.arange(big + 1) * 4)
    t0 = time.perf_counter()
    sub = seg[np.arange(0, big, 2)]
    t_index = time.perf_counter() - t0
    t0 = time.perf_counter()
    blob = pickle.dumps(seg, protocol=5)
    back = pickle.loads(blob)
    t_pickle = time.perf_counter() - t0
    assert len(back) == big and len(sub) == big // 2

    results = {
        "machine": info,
        "n_segments": n,
        "n_points": int(lens.sum()),
        "segmentarray_from_list_plus_split_s": t_ours,
        "segmentarray_peak_MiB": m_ours,
        "list_copy_plus_split_s": t_peer,
        "list_peak_MiB": m_peer,
        "million_segments_index_half_s": t_index,
        "million_segments_pickle_roundtrip_s": t_pickle,
        "million_segments_pickle_bytes": len(blob),
    }
    md = (
        f"# SegmentArray at scale ({info['date']})\n\n"
        f"{n:,} segments, {int(lens.sum()):,} points (float64 xyz); one 5-fold split.\n\n"
        "| operation | time (s) | peak memory (MiB) |\n|:--|--:|--:|\n"
        f"| SegmentArray.from_list + train/test indexing | {t_ours:.3f} | {m_ours:.0f} |\n"
        f"| peer: list of arrays (copy) + train/test indexing | {t_peer:.3f} | {m_peer:.0f} |\n"
        f"| 1,000,000 segments: index every 2nd | {t_index:.3f} | |\n"
        f"| 1,000,000 segments: pickle round trip ({len(blob) / 2**20:.0f} MiB) | {t_pickle:.3f} | |\n"
    )
    save_results("segments_quick" if quick else "segments", results, md)
    return results


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--quick", action="store_true")
    main(ap.parse_args().quick)
