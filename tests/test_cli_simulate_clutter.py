"""``sklearn-mls simulate``: the background-clutter class ``other``."""

import numpy as np

from sklearn_mls._cli import main
from sklearn_mls.datasets import CLASSES, load_object_folder


def _classes(folder):
    _, y = load_object_folder(folder, return_X_y=True)
    return sorted(np.unique(y)), y


def test_objects_include_clutter_by_default(tmp_path):
    out = tmp_path / "objects"
    args = ["simulate", "objects", "-o", str(out), "--n-per-class", "1"]
    assert main([*args, "--n-other", "3", "--format", "npy", "-q"]) == 0
    classes, y = _classes(out)
    assert classes == sorted([*CLASSES, "other"])
    assert np.sum(y == "other") == 3


def test_no_clutter_and_explicit_classes(tmp_path):
    out = tmp_path / "plain"
    args = ["simulate", "objects", "-o", str(out), "--n-per-class", "1"]
    assert main([*args, "--no-clutter", "--format", "npy", "-q"]) == 0
    assert "other" not in _classes(out)[0]
    out = tmp_path / "picked"
    args = ["simulate", "objects", "-o", str(out), "--n-per-class", "2"]
    assert main([*args, "--classes", "pole,other", "--format", "npy", "-q"]) == 0
    assert _classes(out)[0] == ["other", "pole"]


def test_clutter_user_errors(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    args = ["simulate", "objects", "-o", "o", "-q"]
    assert main([*args, "--n-other", "-1"]) == 2
    assert "--n-other" in capsys.readouterr().err
    assert main([*args, "--classes", "other", "--no-clutter"]) == 2
    assert "clutter" in capsys.readouterr().err


def test_clutter_outnumbers_each_class_by_default(tmp_path):
    out = tmp_path / "objects"
    args = ["simulate", "objects", "-o", str(out), "--n-per-class", "1"]
    assert main([*args, "--classes", "car,other", "--format", "npy", "-q"]) == 0
    _, y = _classes(out)
    assert np.sum(y == "car") == 1 and np.sum(y == "other") == 5
