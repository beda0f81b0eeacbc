"""Public names and import-time behaviour."""

import subprocess
import sys

import pytest

import sklearn_mls
import sklearn_mls.datasets
import sklearn_mls.deep
import sklearn_mls.metrics
import sklearn_mls.model_selection


@pytest.mark.parametrize(
    "module",
    [
        sklearn_mls,
        sklearn_mls.datasets,
        sklearn_mls.deep,
        sklearn_mls.metrics,
        sklearn_mls.model_selection,
    ],
    ids=lambda m: m.__name__,
)
def test_all_names_resolve(module):
    for name in module.__all__:
        assert getattr(module, name) is not None, f"{module.__name__}.{name}"


def _python(code):
    """The stripped standard output of ``code`` run in a fresh interpreter
    (which must succeed)."""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    return out.stdout.strip()


def test_import_changes_no_global_config():
    code = (
        "import sklearn; before = dict(sklearn.get_config()); "
        "import sklearn_mls, sklearn_mls.datasets, sklearn_mls.model_selection, "
        "sklearn_mls.metrics; "
        "after = sklearn.get_config(); "
        "assert before == after, (before, after); "
        "print(after['enable_metadata_routing'])"
    )
    assert _python(code) == "False"


def test_import_is_light():
    code = "import sys, sklearn_mls; print('torch' in sys.modules)"
    assert _python(code) == "False", "importing sklearn_mls must not import torch"


def test_scene_estimators_do_not_import_sklearn_metrics():
    # the scorer helpers (all of sklearn.metrics) load only for model
    # selection; segmenting a scan needs none of it, unless scikit-learn's
    # own base imports it
    code = (
        "import sys, sklearn.base, sklearn.utils.validation; "
        "before = 'sklearn.metrics' in sys.modules; "
        "import sklearn_mls._scene, sklearn_mls.datasets._io; "
        "print(before or 'sklearn.metrics' not in sys.modules)"
    )
    assert _python(code) == "True"
    from sklearn.metrics._scorer import _BaseScorer

    from sklearn_mls.utils._sklearn import _BaseScorer as loaded

    assert loaded is _BaseScorer
