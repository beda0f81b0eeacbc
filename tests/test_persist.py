"""Model files: header, version checks, damaged files."""

import json

import numpy as np
import pytest
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import StandardScaler
from sklearn.tree import DecisionTreeClassifier

from sklearn_mls import _persist
from sklearn_mls._persist import (
    ModelFileError,
    load_model,
    read_model_header,
    save_model,
)


def _model():
    X = np.random.default_rng(0).normal(size=(20, 3))
    y = np.array(["car", "tree"])[np.arange(20) % 2]
    return make_pipeline(StandardScaler(), DecisionTreeClassifier(random_state=0)).fit(
        X, y
    ), X


def test_round_trip_and_header(tmp_path):
    model, X = _model()
    path = save_model(model, tmp_path / "m.model", metadata={"trained_on": "sim"})
    header = read_model_header(path)
    assert header["classes"] == ["car", "tree"]
    assert header["metadata"] == {"trained_on": "sim"}
    assert header["versions"]["sklearn"] and header["versions"]["sklearn_mls"]
    loaded, h2 = load_model(path)
    np.testing.assert_array_equal(loaded.predict(X), model.predict(X))
    assert h2 == header


def test_refuses_incompatible_versions(tmp_path, monkeypatch):
    model, _ = _model()
    path = save_model(model, tmp_path / "m.model")
    real = _persist._versions
    monkeypatch.setattr(_persist, "_versions", lambda: {**real(), "sklearn": "0.99.0"})
    with pytest.raises(
        ModelFileError, match=r"saved with sklearn .*installed: 0\.99\.0"
    ):
        load_model(path)
    loaded, _ = load_model(path, check_versions=False)
    assert hasattr(loaded, "predict")


@pytest.mark.parametrize("cut", [5, 20, 60])
def test_damaged_files(tmp_path, cut):
    model, _ = _model()
    path = save_model(model, tmp_path / "m.model")
    raw = path.read_bytes()
    bad = tmp_path / "bad.model"
    bad.write_bytes(raw[:cut])
    with pytest.raises(ModelFileError):
        load_model(bad)
    (tmp_path / "x").write_bytes(b"hello world, not a model")
    with pytest.raises(ModelFileError, match="not an sklearn_mls model"):
        load_model(tmp_path / "x")


def test_damaged_payload(tmp_path):
    model, _ = _model()
    path = save_model(model, tmp_path / "m.model")
    raw = path.read_bytes()
    n = len(_persist.MAGIC) + 8 + len(json.dumps(read_model_header(path)).encode())
    (tmp_path / "p.model").write_bytes(raw[: n + 40])
    with pytest.raises(ModelFileError, match="payload"):
        load_model(tmp_path / "p.model")
