"""Tests of VoxNetFeaturizer and the voxel datasets (tiny grids, few epochs)."""

import pickle
import tracemalloc

import numpy as np
import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("skorch")

from numpy.testing import assert_array_equal  # noqa: E402
from sklearn.base import clone  # noqa: E402
from sklearn.model_selection import GridSearchCV  # noqa: E402
from sklearn.pipeline import make_pipeline  # noqa: E402

from sklearn_mls import SegmentArray, VoxelGridTransformer  # noqa: E402
from sklearn_mls.deep import VoxNetFeaturizer  # noqa: E402
from sklearn_mls.deep._data import (  # noqa: E402
    VoxelDataset,
    as_grid_source,
    flat_grid_size,
    make_voxel_loader,
)

G = 12
FAST = dict(
    max_epochs=2,
    lr=0.003,
    module__n_filters=4,
    module__n_hidden=16,
    random_state=0,
)


@pytest.fixture(autouse=True)
def _one_torch_thread():
    # the CI / dev machine is small and shared: one thread avoids spin-wait
    # oversubscription (seconds per tiny batch otherwise)
    old = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(old)


def _objects(n_per_class=12, seed=0):
    """Poles (tall, thin) and boxes (low, wide), in metres."""
    rng = np.random.default_rng(seed)
    segs, y = [], []
    for _ in range(n_per_class):
        h = rng.uniform(1.5, 2.2)
        pole = np.column_stack(
            [rng.normal(0, 0.05, 200), rng.normal(0, 0.05, 200), rng.uniform(0, h, 200)]
        )
        box = rng.uniform([-0.8, -0.5, 0], [0.8, 0.5, 0.6], size=(200, 3))
        segs += [pole + rng.uniform(-20, 20, 3), box + rng.uniform(-20, 20, 3)]
        y += ["pole", "box"]
    return SegmentArray.from_list(segs), np.array(y)


@pytest.fixture(scope="module")
def objects():
    return _objects()


@pytest.fixture(scope="module")
def grids(objects):
    segs, y = objects
    return VoxelGridTransformer(G, 0.2).fit_transform(segs), y


# ----------------------------------------------------------------- datasets
def test_dataset_all_rotations_index_mapping(objects):
    segs, y = objects
    lazy = VoxelGridTransformer(G, 0.2, n_rotations=18).fit_transform(segs)
    ds = VoxelDataset(lazy, np.arange(len(segs)), augment="all")
    n = len(segs)
    assert len(ds) == 18 * n
    idx, rot = ds.locate([0, n - 1, n, 5 * n + 3])
    np.testing.assert_array_equal(idx, [0, n - 1, 0, 3])
    np.testing.assert_array_equal(rot, [0, 0, 1, 5])
    x, t = ds[5 * n + 3]
    np.testing.assert_array_equal(x.numpy(), lazy.batch([3], 5)[0])
    assert int(t) == 3


def test_dataset_random_rotations_are_seeded(objects):
    segs, _ = objects
    lazy = VoxelGridTransformer(G, 0.2, n_rotations=18).fit_transform(segs)
    a = VoxelDataset(lazy, augment="random", random_state=1).locate(np.arange(24))[1]
    b = VoxelDataset(lazy, augment="random", random_state=1).locate(np.arange(24))[1]
    np.testing.assert_array_equal(a, b)
    assert len(np.unique(a)) > 3 and a.max() < 18
    assert len(VoxelDataset(lazy, augment="random")) == len(segs)


def test_augmentation_memory_is_one_batch():
    """The dataset keeps the points; a batch allocates ~batch * G^3 floats."""
    rng = np.random.default_rng(0)
    segs = SegmentArray.from_list([rng.normal(size=(300, 3)) for _ in range(100)])
    g, n_rot, bs = 16, 18, 8
    lazy = VoxelGridTransformer(g, 0.3, n_rotations=n_rot).fit_transform(segs)
    ds = VoxelDataset(lazy, np.zeros(100, dtype=np.int64), augment="all")
    loader = make_voxel_loader(ds, batch_size=bs, shuffle=True, random_state=0)
    it = iter(loader)
    next(it)  # warm up (compilation, loader machinery)
    full = len(ds) * g**3 * 4  # 1800 grids materialised: 29.5 MB
    batch = bs * g**3 * 4  # 131 kB
    tracemalloc.start()
    xb, _ = next(it)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    assert tuple(xb.shape) == (bs, 1, g, g, g)
    assert peak < 4 * batch + 200_000, peak
    assert peak < full / 50
    # and the dataset object itself holds no grids
    assert len(pickle.dumps(ds)) < 2 * segs.points.nbytes + 50_000


def test_loader_batches_match_direct_voxelisation(objects):
    segs, _ = objects
    lazy = VoxelGridTransformer(G, 0.2, n_rotations=4).fit_transform(segs)
    ds = VoxelDataset(lazy, augment="all")
    xb, _ = next(iter(make_voxel_loader(ds, batch_size=len(ds))))
    n = len(segs)
    for r in range(4):
        np.testing.assert_array_equal(
            xb[r * n : (r + 1) * n].numpy(), lazy.batch(np.arange(n), r)
        )


def test_flat_input_reshape_rule():
    assert flat_grid_size(5) == (2, 12)
    assert flat_grid_size(12**3) == (12, 12)
    assert flat_grid_size(16**3) == (16, 16)
    assert flat_grid_size(16**3 + 1) == (17, 17)
    X = np.arange(2 * 5, dtype=float).reshape(2, 5)
    b = as_grid_source(X).batch([1])
    assert b.shape == (1, 1, 12, 12, 12)
    np.testing.assert_array_equal(b[0, 0, :2, :2, :2].ravel(), [5, 6, 7, 8, 9, 0, 0, 0])
    assert b.sum() == 35
    with pytest.raises(ValueError, match="NaN"):
        as_grid_source(np.full((2, 8), np.nan))


# --------------------------------------------------------------- estimator
def test_fit_predict_transform_shapes(grids):
    X, y = grids
    net = VoxNetFeaturizer(**FAST).fit(X, y)
    assert set(net.predict(X)) <= {"box", "pole"}
    assert net.predict_proba(X).shape == (len(X), 2)
    np.testing.assert_allclose(net.predict_proba(X).sum(1), 1, rtol=1e-5)
    f = net.transform(X)
    assert f.shape == (len(X), 16) and f.dtype == np.float32
    assert net.get_feature_names_out()[0] == "voxnetfeaturizer0"
    assert net.grid_shape_ == (1, G, G, G)
    default = VoxNetFeaturizer(max_epochs=1, random_state=0).fit(X[:8], y[:8])
    assert default.transform(X[:3]).shape == (3, 128)  # VoxNet's 128-d layer


@pytest.mark.skipif(torch.cuda.is_available(), reason="a CUDA device is present")
def test_cuda_request_without_gpu_falls_back_to_cpu(grids):
    X, y = grids
    net = VoxNetFeaturizer(**FAST, device="cuda")
    with pytest.warns(UserWarning, match="no CUDA device; training on the CPU"):
        net.fit(X, y)
    assert net.device == "cpu"
    cpu = VoxNetFeaturizer(**FAST).fit(X, y)
    np.testing.assert_allclose(net.predict_proba(X), cpu.predict_proba(X), atol=1e-6)


def test_transform_is_eval_mode_and_batched(grids):
    X, y = grids
    net = VoxNetFeaturizer(**FAST, module__dropout=0.5).fit(X, y)
    f1 = net.transform(X)
    np.testing.assert_allclose(net.transform(X), f1)  # no dropout noise
    net.set_params(batch_size=5)
    np.testing.assert_allclose(net.transform(X), f1, rtol=1e-5, atol=1e-6)


def test_flat_grids_equal_5d_grids(grids):
    X, y = grids
    a = VoxNetFeaturizer(**FAST).fit(X, y)
    b = VoxNetFeaturizer(**FAST).fit(X.reshape(len(X), -1), y)
    assert b.n_features_in_ == G**3
    np.testing.assert_allclose(
        a.predict_proba(X), b.predict_proba(X.reshape(len(X), -1)), rtol=1e-5
    )
    with pytest.raises(ValueError, match="features"):
        b.predict(X.reshape(len(X), -1)[:, :100])


def test_reproducible_under_random_state(grids):
    X, y = grids
    p1 = VoxNetFeaturizer(**FAST).fit(X, y).predict_proba(X)
    p2 = VoxNetFeaturizer(**FAST).fit(X, y).predict_proba(X)
    np.testing.assert_array_equal(p1, p2)
    p3 = VoxNetFeaturizer(**{**FAST, "random_state": 1}).fit(X, y).predict_proba(X)
    assert not np.allclose(p1, p3)
    # refitting the same instance is idempotent
    net = VoxNetFeaturizer(**FAST)
    np.testing.assert_array_equal(net.fit(X, y).predict_proba(X), p1)
    np.testing.assert_array_equal(net.fit(X, y).predict_proba(X), p1)


def test_pickle_and_clone(grids):
    X, y = grids
    net = VoxNetFeaturizer(**FAST, class_weight="balanced").fit(X, y)
    back = pickle.loads(pickle.dumps(net))
    np.testing.assert_array_equal(back.predict_proba(X), net.predict_proba(X))
    np.testing.assert_array_equal(back.transform(X), net.transform(X))
    c = clone(net)
    assert c.get_params()["module__n_hidden"] == 16
    assert c.get_params()["class_weight"] == "balanced"
    assert not hasattr(c, "classes_inferred_")


def test_class_weight_balanced():
    rng = np.random.default_rng(0)
    X = (rng.random((20, 1, G, G, G)) > 0.9).astype(np.float32)
    y = np.array(["a"] * 15 + ["b"] * 5)
    net = VoxNetFeaturizer(**FAST, class_weight="balanced").fit(X, y)
    np.testing.assert_allclose(net.class_weight_, [20 / 30, 20 / 10])
    np.testing.assert_allclose(net.criterion_.weight.numpy(), [2 / 3, 2.0])
    net = VoxNetFeaturizer(**FAST, class_weight={"b": 3.0}).fit(X, y)
    np.testing.assert_allclose(net.criterion_.weight.numpy(), [1.0, 3.0])
    assert VoxNetFeaturizer(**FAST).fit(X, y).criterion_.weight is None


def test_early_stopping_and_no_validation(grids):
    X, y = grids
    # labels unrelated to the grids: the validation loss stops improving
    y_noise = np.random.default_rng(0).permutation(y)
    net = VoxNetFeaturizer(**{**FAST, "max_epochs": 30, "lr": 0.05}, patience=2)
    net.fit(X, y_noise)
    assert len(net.history) < 30
    assert "valid_loss" in net.history[-1] and "valid_acc" in net.history[-1]
    net = VoxNetFeaturizer(**FAST, train_split=None).fit(X, y)
    assert len(net.history) == 2 and "valid_loss" not in net.history[-1]


def test_rotation_augmentation_and_voting(objects):
    segs, y = objects
    vt = VoxelGridTransformer(G, 0.2, n_rotations=4)
    lazy = vt.fit_transform(segs)
    net = VoxNetFeaturizer(**FAST, train_split=0.25, batch_size=8).fit(lazy, y)
    n_train = len(segs) - 6
    assert net.history[-1, "train_batch_count"] == int(np.ceil(4 * n_train / 8))
    assert net.history[-1, "valid_batch_count"] == 1  # 6 unrotated samples
    # validation samples are not among the (rotated) training samples
    tr, va = net.get_split_datasets(lazy, y)
    assert len(tr) == 4 * n_train and len(va) == 6 and tr.augment == "all"
    # voting = mean of the per-rotation probabilities
    per_rot = [
        super(VoxNetFeaturizer, net).predict_proba(VoxelDataset(lazy, rotation=r))
        for r in range(4)
    ]
    np.testing.assert_allclose(
        net.predict_proba(lazy, vote=True), np.mean(per_rot, 0), rtol=1e-5
    )
    np.testing.assert_allclose(net.predict_proba(lazy), per_rot[0], rtol=1e-6)
    voter = clone(net).set_params(vote=True)
    voter.fit(lazy, y)
    assert voter.predict(lazy).shape == (len(segs),)
    rnd = VoxNetFeaturizer(**FAST, augment="random", train_split=None).fit(lazy, y)
    assert rnd.history[-1, "train_batch_count"] == int(np.ceil(len(segs) / 32))


def test_pipeline_fit_predict_pickle_save_load(objects, tmp_path):
    segs, y = objects
    pipe = make_pipeline(
        VoxelGridTransformer(G, 0.2, n_rotations=2),
        VoxNetFeaturizer(**{**FAST, "max_epochs": 4}),
    )
    pipe.fit(segs, y)
    pred = pipe.predict(segs)
    assert pred.shape == (len(segs),)
    assert pipe.score(segs, y) >= 0.5
    back = pickle.loads(pickle.dumps(pipe))
    np.testing.assert_array_equal(back.predict_proba(segs), pipe.predict_proba(segs))
    net = pipe[-1]
    f = tmp_path / "voxnet.pt"
    net.save_params(f_params=f)
    fresh = VoxNetFeaturizer(
        **FAST, classes=list(net.classes_), module__grid_size=G
    ).initialize()
    fresh.load_params(f_params=f)
    grids = pipe[0].transform(segs)
    np.testing.assert_allclose(fresh.predict_proba(grids), net.predict_proba(grids))
    np.testing.assert_array_equal(fresh.predict(grids), pred)


def test_grid_search_over_module_params_and_lr(grids):
    X, y = grids
    gs = GridSearchCV(
        VoxNetFeaturizer(**{**FAST, "max_epochs": 1}, train_split=None),
        {"module__n_filters": [2, 4], "lr": [0.001, 0.01]},
        cv=2,
    )
    gs.fit(X, y)
    assert len(gs.cv_results_["params"]) == 4
    assert gs.best_estimator_.module_.features.conv[0].out_channels in (2, 4)
    assert gs.predict(X).shape == (len(X),)


def test_bad_input_errors(grids):
    X, y = grids
    with pytest.raises(ValueError, match="requires y"):
        VoxNetFeaturizer(**FAST).fit(X, None)
    with pytest.raises(ValueError, match="NaN"):
        VoxNetFeaturizer(**FAST).fit(np.full(X.shape, np.nan, np.float32), y)
    net = VoxNetFeaturizer(**FAST).fit(X, y)
    with pytest.raises(ValueError, match="grids of shape"):
        net.predict(np.zeros((2, 1, 14, 14, 14), np.float32))
    with pytest.raises(ValueError, match="augment"):
        VoxNetFeaturizer(**FAST, augment="sometimes").fit(X, y)


def test_sparse_input_and_thread_setting(objects):
    segs, y = objects
    sp = VoxelGridTransformer(G, 0.2, output="sparse").fit_transform(segs)
    dense = VoxelGridTransformer(G, 0.2).fit_transform(segs)
    torch.set_num_threads(2)
    a = VoxNetFeaturizer(**FAST, n_threads=1).fit(sp, y)
    assert torch.get_num_threads() == 2  # restored after fit
    b = VoxNetFeaturizer(**FAST).fit(dense, y)
    np.testing.assert_allclose(a.predict_proba(sp), b.predict_proba(dense), rtol=1e-5)
    assert torch.get_num_threads() == 2


def test_uint8_grids_give_the_float32_results(objects):
    segs, y = objects
    g8 = VoxelGridTransformer(G, 0.2).fit_transform(segs)
    g32 = VoxelGridTransformer(G, 0.2, dtype="float32").fit_transform(segs)
    assert g8.dtype == np.uint8 and g32.dtype == np.float32
    assert_array_equal(g8, g32)
    a = VoxNetFeaturizer(**FAST).fit(g8, y)
    b = VoxNetFeaturizer(**FAST).fit(g32, y)
    assert_array_equal(a.predict_proba(g8), b.predict_proba(g32))
    assert_array_equal(a.transform(g8), b.transform(g32))
    assert_array_equal(a.predict(g32), b.predict(g8))


def test_classes_argument_in_any_order():
    """``classes`` need not be sorted (it raised 'y contains labels not in
    classes_' for ['tree', 'car', 'bike']); y is encoded by position in it."""
    rng = np.random.default_rng(0)
    X = (rng.random((12, 1, G, G, G)) > 0.8).astype(np.float32)
    y = np.repeat(["car", "tree"], 6)
    net = VoxNetFeaturizer(**FAST, classes=["tree", "car", "bike"]).fit(X, y)
    assert list(net.classes_) == ["tree", "car", "bike"]
    np.testing.assert_array_equal(
        net._encode_y(np.array(["car", "bike", "tree"])), [1, 2, 0]
    )
    assert set(net.predict(X)) <= {"tree", "car", "bike"}
    with pytest.raises(ValueError, match="not in classes_"):
        VoxNetFeaturizer(**FAST, classes=["tree", "bike"]).fit(X, y)


def test_torch_threads_restored_when_training_raises():
    """n_threads is torch's global setting for the fit only, also when the
    fit raises (skorch skips on_train_end then: it stayed at 1)."""
    import torch
    from skorch.callbacks import Callback

    class Boom(Callback):
        def on_epoch_end(self, net, **kw):
            raise RuntimeError("boom")

    before = torch.get_num_threads()
    torch.set_num_threads(2)  # a setting the fit's n_threads=1 changes
    try:
        rng = np.random.default_rng(0)
        X = (rng.random((8, 1, G, G, G)) > 0.8).astype(np.float32)
        net = VoxNetFeaturizer(**{**FAST, "n_threads": 1, "callbacks": [Boom()]})
        with pytest.raises(RuntimeError, match="boom"):
            net.fit(X, np.repeat(["car", "tree"], 4))
        assert torch.get_num_threads() == 2
    finally:
        torch.set_num_threads(before)
