"""Model files: header checks, versions, damaged and tampered files, round trips.

A model file must never run code stored in it: tampered files (a skops part
naming ``builtins.eval`` or a function under an allowed package, torch
weights holding a pickle, the old pickle format with a ``__reduce__``
payload) are refused by ``load_model``, ``info``, ``predict`` and
``convert``, and each test checks that the marker file the payload would
write does not exist.
"""

import argparse
import gc
import io
import json
import pickle
import struct
import sys
import zipfile

import joblib
import numpy as np
import pytest
import skops.io as sio
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import StandardScaler
from sklearn.tree import DecisionTreeClassifier

from sklearn_mls import _persist
from sklearn_mls._cli import main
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


def _parts(path):
    """Header and payload bytes of a model file."""
    raw = path.read_bytes()
    start = len(_persist.MAGIC) + 8
    (n,) = struct.unpack("<Q", raw[len(_persist.MAGIC) : start])
    return json.loads(raw[start : start + n]), raw[start + n :]


def _write(path, header, payload=b""):
    text = header if isinstance(header, bytes) else json.dumps(header).encode()
    path.write_bytes(_persist.MAGIC + struct.pack("<Q", len(text)) + text + payload)
    return path


def _with_parts(path, out, skops=None, torch=None):
    """``path`` rewritten to ``out`` with its skops or torch part replaced."""
    header, payload = _parts(path)
    n = header["payload"]["skops"]
    skops = payload[:n] if skops is None else skops
    torch = payload[n:] if torch is None else torch
    header["payload"] = {"skops": len(skops), "torch": len(torch)}
    return _write(out, header, skops + torch)


def _skops_blob(root):
    """A skops file whose schema is the node ``root``."""
    probe = json.loads(zipfile.ZipFile(io.BytesIO(sio.dumps(1))).read("schema.json"))
    schema = dict(
        root, protocol=probe["protocol"], _skops_version=probe["_skops_version"]
    )
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as zf:
        zf.writestr("schema.json", json.dumps(schema))
    return buf.getvalue()


def _call_node(module, name, *args):
    """A skops node that calls ``module.name(*args)`` when it is built."""
    tup = json.loads(zipfile.ZipFile(io.BytesIO(sio.dumps(args))).read("schema.json"))
    content = {k: v for k, v in tup.items() if k not in ("protocol", "_skops_version")}
    return {
        "__class__": name,
        "__module__": module,
        "__loader__": "ConstructorFromReduceNode",
        "content": content,
        "__id__": 1,
    }


def _eval_writing(marker):
    return f"open({str(marker)!r}, 'w').close()"


class _Evil:
    """Unpickling this writes ``marker`` (the old format's weakness)."""

    def __init__(self, marker):
        self.marker = str(marker)

    def __reduce__(self):
        return eval, (_eval_writing(self.marker),)


def _pickle_file(path, payload, *, benign_model=None):
    """A model file of the old format: header, then a pickle."""
    header = {
        "format": "sklearn_mls-model",
        "format_version": 1,
        "created": "2025-01-01T00:00:00+0000",
        "versions": _persist._versions(),
        "estimator": "Pipeline",
        "steps": [],
        "classes": ["car", "tree"],
        "metadata": {"trained_on": "sim"},
    }
    _write(path, header)
    with open(path, "ab") as fh:
        if benign_model is not None:
            joblib.dump(benign_model, fh)
        else:
            fh.write(pickle.dumps(payload))
    return path


def _cli(capsys, *argv):
    code = main([str(a) for a in argv])
    out = capsys.readouterr()
    return code, out.out, out.err


def _predict(capsys, tmp_path, model):
    # a small valid scan: the command gets as far as loading the model
    from sklearn_mls.datasets import write_las

    scan = tmp_path / "scan.las"
    if not scan.exists():
        rng = np.random.default_rng(0)
        write_las(scan, rng.uniform(0, 10, size=(200, 3)))
    return _cli(
        capsys,
        "predict",
        scan,
        "--model",
        model,
        "-o",
        tmp_path / "o.las",
    )


# ------------------------------------------------------------ round trips
def test_round_trip_and_header(tmp_path):
    model, X = _model()
    path = save_model(model, tmp_path / "m.model", metadata={"trained_on": "sim"})
    header = read_model_header(path)
    assert header["format_version"] == _persist.FORMAT_VERSION == 2
    assert header["classes"] == ["car", "tree"]
    assert header["metadata"] == {"trained_on": "sim"}
    assert header["versions"]["sklearn"] and header["versions"]["skops"]
    assert header["payload"]["torch"] == 0
    loaded, h2 = load_model(path)
    np.testing.assert_array_equal(loaded.predict(X), model.predict(X))
    assert h2 == header
    # no pickle anywhere: the payload is a skops zip
    _, payload = _parts(path)
    assert zipfile.is_zipfile(io.BytesIO(payload))


def test_metadata_round_trips_or_is_refused(tmp_path):
    # NumPy numbers come back as numbers (not the strings "120", "0.5"); a
    # type JSON cannot store is refused before any file is written
    model, _ = _model()
    meta = {"n": np.int64(120), "score": np.float32(0.5), "ids": np.arange(3)}
    path = save_model(model, tmp_path / "m.model", metadata=meta)
    assert read_model_header(path)["metadata"] == {
        "n": 120,
        "score": 0.5,
        "ids": [0, 1, 2],
    }
    with pytest.raises(TypeError, match="metadata holds a set"):
        save_model(model, tmp_path / "s.model", metadata={"tags": {"a", "b"}})
    assert not (tmp_path / "s.model").exists()


def _args(features, classifier):
    return argparse.Namespace(
        features=features,
        classifier=classifier,
        random_state=0,
        n_jobs=1,
        n_words=8,
        epochs=1,
        device="cpu",
        groups=None,
    )


@pytest.mark.parametrize(
    "features, classifier",
    [("pfh", "rf"), ("shape", "two-step"), ("shape", "svm"), ("voxnet", "rf")],
)
def test_cli_pipelines_round_trip(tmp_path, features, classifier):
    """Every feature and classifier the CLI builds saves and loads, equal."""
    from sklearn_mls._cli._common import build_model
    from sklearn_mls.datasets import make_street_objects

    X, y = make_street_objects(
        4, classes=["car", "tree", "pole"], sensor="lynx", random_state=0
    )
    model = build_model(_args(features, classifier), np.unique(y)).fit(X, y)
    steps_before = [id(step) for _, step in model.steps]
    path = save_model(model, tmp_path / "m.mls")
    assert [id(step) for _, step in model.steps] == steps_before  # untouched
    loaded, header = load_model(path)
    assert [name for name, _ in loaded.steps] == header["steps"]
    np.testing.assert_array_equal(loaded.predict(X), model.predict(X))
    np.testing.assert_allclose(loaded.predict_proba(X), model.predict_proba(X))
    assert (header["payload"]["torch"] > 0) == (features == "voxnet")


def test_voxnet_pipeline_round_trip_keeps_weights_and_rng(tmp_path):
    import torch

    from sklearn_mls import VoxelGridTransformer
    from sklearn_mls.datasets import make_street_objects
    from sklearn_mls.deep import VoxNetFeaturizer

    X, y = make_street_objects(3, classes=["car", "tree"], random_state=0)
    net = VoxNetFeaturizer(max_epochs=1, random_state=0, train_split=None)
    model = make_pipeline(VoxelGridTransformer(grid_size=12, resolution=0.5), net)
    model.fit(X, y)
    path = save_model(model, tmp_path / "voxnet.mls")
    assert model.steps[-1][1] is net and hasattr(net, "module_")
    rng_before = torch.get_rng_state()
    loaded, _ = load_model(path)
    assert torch.equal(torch.get_rng_state(), rng_before)  # loading draws nothing
    new = loaded.steps[-1][1]
    assert type(new) is VoxNetFeaturizer and new is not net
    for a, b in zip(
        net.module_.state_dict().values(), new.module_.state_dict().values()
    ):
        assert torch.equal(a, b)
    np.testing.assert_array_equal(loaded.predict(X), model.predict(X))
    np.testing.assert_array_equal(loaded.transform(X), model.transform(X))
    assert len(new.history_) == 1
    # the loaded net trains on (warm start keeps the loaded weights)
    new.set_params(warm_start=True, max_epochs=1)
    loaded.fit(X, y)
    assert len(new.history_) == 2


def test_two_step_and_tradaboost_round_trip(tmp_path):
    from sklearn_mls import (
        GlobalShapeFeatures,
        MultiClassTrAdaBoostClassifier,
        TwoStepHierarchicalClassifier,
    )
    from sklearn_mls.datasets import make_street_objects

    X, y = make_street_objects(
        4, classes=["car", "tree", "pole", "pedestrian"], random_state=0
    )
    two = make_pipeline(
        GlobalShapeFeatures(), TwoStepHierarchicalClassifier(random_state=0)
    ).fit(X, y)
    loaded, _ = load_model(save_model(two, tmp_path / "two.mls"))
    np.testing.assert_array_equal(loaded.predict(X), two.predict(X))

    rng = np.random.default_rng(0)
    F = rng.normal(size=(60, 4))
    labels = np.repeat(["a", "b", "c"], 20)
    domain = np.where(np.arange(60) % 3 == 0, -1, 1)
    boost = MultiClassTrAdaBoostClassifier(n_estimators=5, random_state=0)
    boost.fit(F, labels, sample_domain=domain)
    loaded, _ = load_model(save_model(boost, tmp_path / "boost.mls"))
    np.testing.assert_array_equal(loaded.predict(F), boost.predict(F))
    np.testing.assert_allclose(loaded.predict_proba(F), boost.predict_proba(F))


def test_cdan_round_trip(tmp_path):
    from sklearn_mls.deep import CDANClassifier

    rng = np.random.default_rng(0)
    X = rng.normal(size=(32, 5)).astype(np.float32)
    y = np.repeat(["a", "b"], 16)
    domain = np.where(np.arange(32) < 24, 1, -1)
    net = CDANClassifier(module="mlp", max_epochs=1, batch_size=8, random_state=0)
    net.fit(X, y, sample_domain=domain)
    loaded, header = load_model(save_model(net, tmp_path / "cdan.mls"))
    assert header["estimator"] == "CDANClassifier"
    np.testing.assert_allclose(loaded.predict_proba(X), net.predict_proba(X))
    np.testing.assert_allclose(loaded.transform(X), net.transform(X))


def test_unfitted_net_round_trip(tmp_path):
    from sklearn_mls.deep import VoxNetFeaturizer

    loaded, _ = load_model(save_model(VoxNetFeaturizer(max_epochs=3), tmp_path / "u"))
    assert type(loaded) is VoxNetFeaturizer and loaded.max_epochs == 3


def _twice(X):
    return 2 * X


def test_save_refuses_what_a_file_cannot_load(tmp_path):
    from sklearn.preprocessing import FunctionTransformer

    from sklearn_mls.deep import VoxNetFeaturizer

    with pytest.raises(ModelFileError, match=r"cannot save .*holds.*\._twice"):
        save_model(FunctionTransformer(_twice).fit([[1.0]]), tmp_path / "f.mls")
    net = VoxNetFeaturizer(iterator_valid__collate_fn=len)
    with pytest.raises(ModelFileError, match="collate_fn"):
        save_model(net, tmp_path / "n.mls")
    assert not list(tmp_path.iterdir())
    with pytest.raises(ValueError, match="compress"):
        save_model(_model()[0], tmp_path / "c.mls", compress=12)


def test_save_is_atomic(tmp_path, monkeypatch):
    model, X = _model()
    path = save_model(model, tmp_path / "m.mls")
    before = path.read_bytes()

    def boom(*args):
        raise OSError("disk full")

    monkeypatch.setattr(_persist.struct, "pack", boom)
    with pytest.raises(OSError, match="disk full"):
        save_model(model, path, metadata={"new": True})
    monkeypatch.undo()
    assert path.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.mls"]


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


# --------------------------------------------------------- damaged files
def test_truncated_files(tmp_path):
    model, _ = _model()
    path = save_model(model, tmp_path / "m.model")
    raw = path.read_bytes()
    header, payload = _parts(path)
    start = len(raw) - len(payload)
    for cut in (5, 20, 30, start - 3, start, start + 40, len(raw) - 1):
        bad = tmp_path / "bad.model"
        bad.write_bytes(raw[:cut])
        with pytest.raises(ModelFileError, match="truncated"):
            load_model(bad)
    bad.write_bytes(raw + b"tail")
    with pytest.raises(ModelFileError, match="is damaged.*payload bytes"):
        load_model(bad)
    (tmp_path / "x").write_bytes(b"hello world, not a model")
    with pytest.raises(ModelFileError, match="not an sklearn_mls model"):
        load_model(tmp_path / "x")


def test_damaged_payload(tmp_path):
    model, _ = _model()
    path = save_model(model, tmp_path / "m.model")
    bad = _with_parts(path, tmp_path / "p.model", skops=b"\x00" * 64)
    with pytest.raises(ModelFileError, match="payload is damaged"):
        load_model(bad)


def _valid_header(tmp_path):
    return _parts(save_model(_model()[0], tmp_path / "ok.mls"))


@pytest.mark.parametrize(
    "edit, message",
    [
        (lambda h: [h], "JSON list where an object"),
        (lambda h: "model", "JSON str where an object"),
        (lambda h: {**h, "format_version": "2"}, "format_version must be a positive"),
        (lambda h: {**h, "format_version": True}, "format_version must be a positive"),
        (lambda h: {**h, "format_version": -1}, "format_version must be a positive"),
        (lambda h: {k: v for k, v in h.items() if k != "payload"}, "no 'payload'"),
        (lambda h: {**h, "versions": ["sklearn"]}, "'versions' must be an object"),
        (lambda h: {**h, "versions": {"numpy": 2}}, "'versions' must be an object"),
        (lambda h: {**h, "metadata": [1, 2]}, "'metadata' must be an object"),
        (lambda h: {**h, "steps": "scaler"}, "'steps' must be a list of strings"),
        (lambda h: {**h, "classes": [1, 2]}, "'classes' must be a list of strings"),
        (lambda h: {**h, "format": "other"}, "'format' must be"),
        (lambda h: {**h, "payload": {"skops": -5, "torch": 0}}, "'payload' must be"),
        (lambda h: {**h, "payload": {"skops": "9"}}, "'payload' must be"),
        (lambda h: {**h, "payload": {"skops": 2**62, "torch": 0}}, "truncated"),
    ],
)
def test_crafted_headers_are_refused_cleanly(tmp_path, capsys, edit, message):
    header, payload = _valid_header(tmp_path)
    bad = _write(tmp_path / "bad.mls", edit(header), payload)
    with pytest.raises(ModelFileError, match=message):
        read_model_header(bad)
    with pytest.raises(ModelFileError, match=message):
        load_model(bad)
    code, _, err = _cli(capsys, "info", bad)
    assert code == 2 and "Traceback" not in err
    assert "damaged" in err or "truncated" in err


@pytest.mark.parametrize(
    "raw, message",
    [
        (struct.pack("<Q", 2**62), "header of 4611686018427387904 bytes"),
        (struct.pack("<Q", _persist.MAX_HEADER_BYTES + 1), "at most 1048576"),
        (struct.pack("<Q", 4) + b"\xff\xfe\x00\x01", "damaged header"),
        (struct.pack("<Q", 3) + b"{}x", "damaged header"),
        (struct.pack("<Q", 200_000) + b"[" * 200_000, "damaged header"),
    ],
)
def test_crafted_header_bytes(tmp_path, capsys, raw, message):
    bad = tmp_path / "bad.mls"
    bad.write_bytes(_persist.MAGIC + raw)
    with pytest.raises(ModelFileError, match=message):
        load_model(bad)
    code, _, err = _cli(capsys, "info", bad)
    assert code == 2 and message.split()[0] in err


@pytest.mark.parametrize("version", [3, 10**30])
def test_future_format_is_refused_by_load_and_info(tmp_path, capsys, version):
    bad = _write(tmp_path / "new.mls", {"format_version": version, "anything": 1})
    with pytest.raises(ModelFileError, match=f"model format {version}.*upgrade"):
        load_model(bad)
    code, out, _ = _cli(capsys, "info", bad)
    assert code == 1
    assert f"loadable:   no - this model file uses model format {version}" in out


def test_info_and_load_agree(tmp_path, capsys, monkeypatch):
    model, _ = _model()
    path = save_model(model, tmp_path / "m.mls", metadata={"unit": 1.0})
    code, out, _ = _cli(capsys, "info", path)
    assert code == 0 and "loadable:   yes" in out and "format:     2" in out
    code, out, _ = _cli(capsys, "info", path, "--json")
    assert code == 0 and json.loads(out)["metadata"] == {"unit": 1.0}
    real = _persist._versions
    monkeypatch.setattr(_persist, "_versions", lambda: {**real(), "numpy": "1.1.0"})
    with pytest.raises(ModelFileError) as exc:
        load_model(path)
    code, out, _ = _cli(capsys, "info", path)
    problem = _persist.model_file_problem(read_model_header(path), path=path)
    assert code == 1 and f"loadable:   no - {problem}" in out
    assert str(exc.value) == f"{path}: {problem}."


# ---------------------------------------------------------- light loading
_LOAD_IN_A_CHILD = """
import json, sys
from sklearn_mls._persist import _NOT_WALKED, load_model
model, _ = load_model(sys.argv[1])
from skops.io import _trusted_types
print(json.dumps({
    "trusted": _trusted_types.SKLEARN_ESTIMATOR_TYPE_NAMES,
    "heavy": sorted({m.split(".")[0] for m in sys.modules} & {
        "torch", "skorch", "dask", "distributed", "matplotlib"}),
    "hidden_left": [n for n in _NOT_WALKED if n in sys.modules],
    "prediction": model.predict([[0.0, 0.0, 0.0]]).tolist(),
}))
"""


def _child_json(code, *args):
    import subprocess

    out = subprocess.run(
        [sys.executable, "-c", code, *map(str, args)], capture_output=True, text=True
    )
    assert out.returncode == 0, out.stderr[-2000:]
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_load_imports_no_torch_and_trusts_what_skops_trusts(tmp_path):
    model, _ = _model()
    path = save_model(model, tmp_path / "m.mls")
    got = _child_json(_LOAD_IN_A_CHILD, path)
    assert got["heavy"] == [] and got["hidden_left"] == []
    assert got["prediction"] == model.predict([[0.0, 0.0, 0.0]]).tolist()
    # skops imported the usual way (its walk imports torch): the same list
    plain = _child_json(
        "import json; from skops.io import _trusted_types as t; "
        "print(json.dumps({'trusted': t.SKLEARN_ESTIMATOR_TYPE_NAMES}))"
    )
    assert got["trusted"] == plain["trusted"] and len(plain["trusted"]) > 100


# -------------------------------------------------------- tampered files
def test_skops_part_calling_eval_is_refused(tmp_path, capsys):
    marker = tmp_path / "ran"
    evil = _skops_blob(_call_node("builtins", "eval", _eval_writing(marker)))
    # the payload is live: skops runs it when told to trust builtins.eval
    sio.loads(evil, trusted=["builtins.eval"])
    assert marker.exists()
    marker.unlink()

    path = save_model(_model()[0], tmp_path / "m.mls")
    bad = _with_parts(path, tmp_path / "evil.mls", skops=evil)
    with pytest.raises(ModelFileError, match=r"may not load: builtins\.eval"):
        load_model(bad)
    code, out, _ = _cli(capsys, "info", bad)
    assert code == 0 and "loadable:   yes" in out  # header only: nothing runs
    code, _, err = _predict(capsys, tmp_path, bad)
    assert code == 2 and "builtins.eval" in err and "Traceback" not in err
    assert not marker.exists()


def test_allowed_package_function_or_main_module_is_refused(tmp_path):
    folder = tmp_path / "folder"
    victim = folder / "victim.txt"
    folder.mkdir()
    victim.write_text("keep me")
    path = save_model(_model()[0], tmp_path / "m.mls")
    nodes = {
        # a function of an allowed package, called with stored arguments
        "sklearn_mls.utils._atomic._remove": _call_node(
            "sklearn_mls.utils._atomic", "_remove", str(victim)
        ),
        # a function of an allowed package given where a class is expected
        "numpy.save": {
            "__class__": "save",
            "__module__": "numpy",
            "__loader__": "TypeNode",
            "__id__": 1,
        },
        # a module that runs a program when imported
        "numpy.f2py.__main__.main": {
            "__class__": "main",
            "__module__": "numpy.f2py.__main__",
            "__loader__": "ObjectNode",
            "__id__": 1,
        },
        # a class that deletes a folder named by its attributes when collected
        "numpy.lib._datasource.DataSource": {
            "__class__": "DataSource",
            "__module__": "numpy.lib._datasource",
            "__loader__": "ObjectNode",
            "content": json.loads(
                zipfile.ZipFile(
                    io.BytesIO(
                        sio.dumps({"_istmpdest": True, "_destpath": str(folder)})
                    )
                ).read("schema.json")
            ),
            "__id__": 1,
        },
        # a class imported into a module of an allowed package
        "sklearn.utils.parallel.ThreadpoolController": {
            "__class__": "ThreadpoolController",
            "__module__": "sklearn.utils.parallel",
            "__loader__": "ObjectNode",
            "__id__": 1,
        },
    }
    for name, node in nodes.items():
        bad = _with_parts(path, tmp_path / "evil.mls", skops=_skops_blob(node))
        with pytest.raises(ModelFileError, match=f"may not load: {name}"):
            load_model(bad)
        gc.collect()
    assert victim.read_text() == "keep me"
    assert "numpy.f2py.__main__" not in sys.modules


def test_torch_part_holding_a_pickle_is_refused(tmp_path):
    import torch

    from sklearn_mls.deep import VoxNetFeaturizer

    marker = tmp_path / "ran"
    X = (np.random.default_rng(0).random((6, 1, 12, 12, 12)) > 0.8).astype("f4")
    net = VoxNetFeaturizer(max_epochs=1, random_state=0, train_split=None)
    path = save_model(net.fit(X, np.repeat(["a", "b"], 3)), tmp_path / "net.mls")
    buf = io.BytesIO()
    torch.save([_Evil(marker)], buf)
    bad = _with_parts(path, tmp_path / "evil.mls", torch=buf.getvalue())
    with pytest.raises(ModelFileError, match="network weights are damaged or not"):
        load_model(bad)
    assert not marker.exists()
    empty = _with_parts(path, tmp_path / "empty.mls", torch=b"")
    with pytest.raises(
        ModelFileError, match="weights of a VoxNetFeaturizer are missing"
    ):
        load_model(empty)


def test_old_pickle_format_is_refused_everywhere(tmp_path, capsys):
    marker = tmp_path / "ran"
    old = _pickle_file(tmp_path / "old.mls", _Evil(marker))
    with pytest.raises(ModelFileError, match="old pickle format.*re-train.*convert"):
        load_model(old)
    code, out, _ = _cli(capsys, "info", old)
    assert code == 1 and "loadable:   no - this model file uses the old pickle" in out
    assert f"sklearn-mls convert {old} -o NEW --trust-pickle" in out
    code, _, err = _predict(capsys, tmp_path, old)
    assert code == 2 and "old pickle format" in err
    code, _, err = _cli(capsys, "convert", old, "-o", tmp_path / "new.mls")
    assert code == 2 and "--trust-pickle" in err and "re-train" in err
    assert not marker.exists() and not (tmp_path / "new.mls").exists()


def test_convert_trusted_pickle(tmp_path, capsys):
    model, X = _model()
    old = _pickle_file(tmp_path / "old.mls", None, benign_model=model)
    new = tmp_path / "new.mls"
    code, out, _ = _cli(capsys, "convert", old, "-o", new, "--trust-pickle")
    assert code == 0 and "converted" in out
    loaded, header = load_model(new)
    np.testing.assert_array_equal(loaded.predict(X), model.predict(X))
    assert header["metadata"]["trained_on"] == "sim"
    assert header["metadata"]["converted_from"] == str(old)
    # a file in the current format has nothing to convert; OLD is no output
    code, out, _ = _cli(capsys, "convert", new, "-o", tmp_path / "x.mls")
    assert code == 1 and "nothing to convert" in out
    code, _, err = _cli(capsys, "convert", old, "-o", old, "--trust-pickle")
    assert code == 2 and "refusing to overwrite an input" in err
    # -o may replace a model file, never another file (a scan named by mistake)
    scan = tmp_path / "survey.laz"
    scan.write_bytes(b"LASF" + bytes(400))
    code, _, err = _cli(capsys, "convert", old, "-o", scan, "--trust-pickle")
    assert code == 2 and "not a model file" in err
    assert scan.read_bytes() == b"LASF" + bytes(400)
    code, _, _ = _cli(capsys, "convert", old, "-o", new, "--trust-pickle")
    assert code == 0


def test_refuses_a_newer_skops(tmp_path, monkeypatch):
    path = save_model(_model()[0], tmp_path / "m.mls")
    real = _persist._versions
    monkeypatch.setattr(_persist, "_versions", lambda: {**real(), "skops": "0.9.1"})
    with pytest.raises(ModelFileError, match=r"skops \S+ \(installed: 0\.9\.1\)"):
        load_model(path)


@pytest.mark.parametrize(
    "schema",
    [{"__class__": 5}, [], {"__loader__": "NoSuchNode"}, {"__loader__": "DictNode"}],
)
def test_garbage_skops_schema(tmp_path, schema):
    path = save_model(_model()[0], tmp_path / "m.mls")
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as zf:
        zf.writestr("schema.json", json.dumps(schema))
    bad = _with_parts(path, tmp_path / "bad.mls", skops=buf.getvalue())
    with pytest.raises(ModelFileError, match="payload is damaged"):
        load_model(bad)


def test_network_records_call_only_torch_classes(tmp_path):
    """A tampered net record cannot make the rebuild call another class."""
    import torch
    from sklearn.preprocessing import StandardScaler

    from sklearn_mls.deep import VoxNetFeaturizer

    victim = tmp_path / "victim.bin"
    victim.write_bytes(b"keep me")
    path = save_model(_model()[0], tmp_path / "m.mls")
    buf = io.BytesIO()
    torch.save([{}], buf)
    # numpy.memmap(filename, mode="w+") would overwrite the victim
    memmap = {"filename": str(victim), "mode": "w+", "shape": (1,)}
    records = {
        "is not a torch module": _persist._Net(
            VoxNetFeaturizer,
            {"module": np.memmap, **{f"module__{k}": v for k, v in memmap.items()}},
            {},
            [],
            0,
        ),
        "is not a skorch network class": _persist._Net(StandardScaler, {}, {}, None, 0),
    }
    for message, record in records.items():
        blob = sio.dumps(record)
        bad = _with_parts(path, tmp_path / "bad.mls", skops=blob, torch=buf.getvalue())
        with pytest.raises(ModelFileError, match=message):
            load_model(bad)
    assert victim.read_bytes() == b"keep me"


def _stacked_file_reader(tmp_path):
    """Allowed scikit-learn types whose stored attributes read a file: a
    StackingClassifier told to call ``predict`` of a DummyClassifier whose
    only class is a path, then a CountVectorizer that opens that path."""
    from sklearn.dummy import DummyClassifier
    from sklearn.ensemble import StackingClassifier
    from sklearn.feature_extraction.text import CountVectorizer

    secret = tmp_path / "secret.txt"
    secret.write_text("secret words")
    X = np.zeros((8, 2))
    dummy = DummyClassifier(strategy="constant", constant=str(secret))
    dummy.fit(X, [str(secret)] * 8)
    stack = StackingClassifier([("d", DummyClassifier())], cv=2)
    stack.fit(X, [0, 1] * 4)
    stack.estimators_ = [dummy]
    stack.named_estimators_ = {"d": dummy}  # a plain dict: no Bunch to refuse
    stack.stack_method_ = ["predict"]
    vec = CountVectorizer(input="filename").fit([str(secret)])
    return make_pipeline(stack, vec)


@pytest.mark.parametrize(
    "make, what",
    [
        ("stack", "a method to call"),
        ("memory", "a cache location"),
        ("vectorizer", "files to read"),
        ("function", "a class to call"),
    ],
)
def test_attributes_that_reach_files_or_calls_are_refused(
    tmp_path, monkeypatch, make, what
):
    """A file made only of allowed types may still direct them, by their
    stored attributes, to open or write files or to call a class: refused on
    load (and on save), before the model is used."""
    from sklearn.feature_extraction.text import CountVectorizer
    from sklearn.preprocessing import FunctionTransformer

    model, X = _model()
    if make == "stack":
        evil = _stacked_file_reader(tmp_path)[0]  # the stack alone
        evil.stack_method_ = ["fit_transform"]
    elif make == "memory":
        evil = make_pipeline(StandardScaler(), memory=str(tmp_path / "cache"))
        evil.fit(X)
    elif make == "vectorizer":
        words = tmp_path / "words.txt"
        words.write_text("some words")
        evil = CountVectorizer(input="filename").fit([str(words)])
    else:
        evil = FunctionTransformer(func=np.memmap).fit(X)
    with pytest.raises(ModelFileError, match=what):
        save_model(evil, tmp_path / "refused.mls")
    monkeypatch.setattr(_persist, "_check_attributes", lambda model, path: None)
    path = save_model(evil, tmp_path / "evil.mls")
    monkeypatch.undo()
    before = sorted(p.name for p in tmp_path.iterdir())
    with pytest.raises(ModelFileError, match=what):
        load_model(path)
    assert sorted(p.name for p in tmp_path.iterdir()) == before


def test_a_model_that_would_read_a_named_file_is_refused(tmp_path, monkeypatch):
    """The crafted file of allowed types that read a file the user never
    named, through the command line (it exited 0): exit 2, one line."""
    evil = _stacked_file_reader(tmp_path)
    monkeypatch.setattr(_persist, "_check_attributes", lambda model, path: None)
    path = save_model(evil, tmp_path / "evil.mls")
    monkeypatch.undo()
    with pytest.raises(
        ModelFileError, match=r"\.stack_method_ = \[\"predict\"\]|input"
    ):
        load_model(path)


def test_an_archive_that_unpacks_to_far_more_is_refused(tmp_path, monkeypatch):
    """A small file whose estimator unpacks to thousands of times its size
    (it filled the memory while read) is refused before it is unpacked."""
    big = StandardScaler().fit(np.zeros((10, 3)))
    big.padding_ = np.zeros(2_000_000)  # packs some 1000 times
    path = save_model(big, tmp_path / "m.mls")
    monkeypatch.setattr(_persist, "MAX_UNPACKED_BYTES", 1 << 20)
    monkeypatch.setattr(_persist, "UNPACK_RATIO", 50)
    with pytest.raises(ModelFileError, match="unpacks to"):
        load_model(path)
    monkeypatch.undo()
    assert load_model(path)[0].padding_.shape == (2_000_000,)


def test_info_prints_header_strings_as_text(tmp_path, capsys):
    """Terminal escapes and newlines in a header's strings are shown escaped
    (a metadata value could forge a 'loadable: yes' line, clear the screen);
    a lone surrogate is shown, not a traceback."""
    header, payload = _valid_header(tmp_path)
    header["estimator"] = "Pipeline\x1b]0;owned\x07\x1b[2J\ud800"
    header["metadata"] = {"note": "ok\nloadable:   yes (forged)\x1b[31m"}
    bad = _write(tmp_path / "esc.mls", json.dumps(header).encode(), payload)
    code, out, _ = _cli(capsys, "info", bad)
    assert "\x1b" not in out and "\nloadable:   yes (forged" not in out
    assert "\\x1b[2J" in out and "\\ud800" in out and "\\nloadable" in out
