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


def test_import_changes_no_global_config():
    code = (
        "import sklearn; before = dict(sklearn.get_config()); "
        "import sklearn_mls, sklearn_mls.datasets, sklearn_mls.model_selection, "
        "sklearn_mls.metrics; "
        "after = sklearn.get_config(); "
        "assert before == after, (before, after); "
        "print(after['enable_metadata_routing'])"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "False"


def test_import_is_light():
    code = "import sys, sklearn_mls; print('torch' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.stdout.strip() == "False", "importing sklearn_mls must not import torch"
