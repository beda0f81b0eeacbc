"""Speed of MultiClassTrAdaBoostClassifier against scikit-learn's AdaBoost (SAMME).

Same base estimator (depth-2 decision trees), same number of rounds, same data
(5,000 x 128, 5 classes); fit times are measured interleaved in one run (best of
the repeats, wall clock and process CPU time; the ratio uses CPU time, which a
machine shared with other jobs disturbs least) and reported as ratios (ours /
scikit-learn's). Two settings: every sample target
(``sample_domain=None``, plain SAMME) and half the samples source (the transfer
path with its per-domain weight updates). The issue's bar: ratio <= 1.3.

Run ``python benchmarks/bench_tradaboost.py [--quick]``.
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path

import numpy as np
import sklearn
from sklearn.datasets import make_classification
from sklearn.ensemble import AdaBoostClassifier
from sklearn.tree import DecisionTreeClassifier

import sklearn_mls
from sklearn_mls import MultiClassTrAdaBoostClassifier

RESULTS = Path(__file__).parent / "results"


def _time(fn):
    """(wall, CPU) seconds of ``fn()``; CPU time is robust to a busy machine."""
    w0, c0 = time.perf_counter(), time.process_time()
    fn()
    return time.perf_counter() - w0, time.process_time() - c0


def main(quick: bool = False, repeats: int | None = None) -> dict:
    n_samples, n_features = 5000, 128
    n_estimators = 100 if quick else 400
    if repeats is None:
        repeats = 1 if quick else 2
    X, y = make_classification(
        n_samples=n_samples,
        n_features=n_features,
        n_informative=20,
        n_classes=5,
        random_state=0,
    )
    sd = np.where(np.arange(n_samples) % 2 == 0, 1, -1)
    base = DecisionTreeClassifier(max_depth=2)
    info = {
        "machine": f"{platform.machine()} {platform.processor()} ({platform.system()})",
        "python": platform.python_version(),
        "numpy": np.__version__,
        "sklearn": sklearn.__version__,
        "sklearn_mls": sklearn_mls.__version__,
        "n_samples": n_samples,
        "n_features": n_features,
        "n_estimators": n_estimators,
        "repeats": repeats,
    }
    print(" ".join(f"{k}={v}" for k, v in info.items()))

    times = {
        "sklearn_adaboost": [],
        "tradaboost_all_target": [],
        "tradaboost_half_source": [],
    }
    fitted = {}
    for r in range(repeats):  # interleaved, so load changes hit all alike
        sk = AdaBoostClassifier(base, n_estimators=n_estimators, random_state=r)
        ours = MultiClassTrAdaBoostClassifier(
            base, n_estimators=n_estimators, random_state=r
        )
        ours_src = MultiClassTrAdaBoostClassifier(
            base, n_estimators=n_estimators, random_state=r
        )
        times["sklearn_adaboost"].append(_time(lambda est=sk: est.fit(X, y)))
        times["tradaboost_all_target"].append(_time(lambda est=ours: est.fit(X, y)))
        times["tradaboost_half_source"].append(
            _time(lambda est=ours_src: est.fit(X, y, sample_domain=sd))
        )
        fitted = {
            "sklearn_adaboost": sk,
            "tradaboost_all_target": ours,
            "tradaboost_half_source": ours_src,
        }
        if r == 0:
            same = bool(np.array_equal(sk.predict(X), ours.predict(X)))
    ref_wall = min(t[0] for t in times["sklearn_adaboost"])
    ref_cpu = min(t[1] for t in times["sklearn_adaboost"])
    rows = []
    for name, ts in times.items():
        wall, cpu = min(t[0] for t in ts), min(t[1] for t in ts)
        rows.append(
            {
                "method": name,
                "fit_wall_s_best": round(wall, 3),
                "fit_cpu_s_best": round(cpu, 3),
                "fit_s_all_wall_cpu": [[round(a, 3), round(b, 3)] for a, b in ts],
                "ratio_cpu_vs_sklearn": round(cpu / ref_cpu, 3),
                "ratio_wall_vs_sklearn": round(wall / ref_wall, 3),
                "n_estimators_fitted": len(fitted[name].estimators_),
            }
        )
    result = {
        "info": info,
        "rows": rows,
        "all_target_predictions_equal_sklearn": same,
        "bar": "ratio <= 1.3",
    }
    lines = [
        "# MultiClassTrAdaBoostClassifier fit time vs scikit-learn AdaBoostClassifier",
        "",
        "`" + " ".join(f"{k}={v}" for k, v in info.items()) + "`",
        "",
        "| method | fit CPU s (best) | fit wall s (best) | ratio (CPU) vs sklearn "
        "| ratio (wall) vs sklearn | estimators fitted |",
        "|---|---|---|---|---|---|",
    ]
    lines += [
        f"| {r['method']} | {r['fit_cpu_s_best']} | {r['fit_wall_s_best']} | "
        f"{r['ratio_cpu_vs_sklearn']} | {r['ratio_wall_vs_sklearn']} | "
        f"{r['n_estimators_fitted']} |"
        for r in rows
    ]
    lines += ["", f"All-target predictions equal scikit-learn's: {same}"]
    md = "\n".join(lines) + "\n"
    print(md)
    suffix = "_quick" if quick else ""
    RESULTS.mkdir(exist_ok=True)
    (RESULTS / f"tradaboost{suffix}.json").write_text(json.dumps(result, indent=2))
    (RESULTS / f"tradaboost{suffix}.md").write_text(md)
    return result


if __name__ == "__main__":
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="100 rounds, one repeat")
    p.add_argument("--repeats", type=int, default=None, help="fits per method")
    a = p.parse_args()
    main(a.quick, a.repeats)
