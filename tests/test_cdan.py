"""Tests of CDANClassifier and its pieces (issue 8).

Small MLP feature modules on 2-D toy data keep the adaptation tests fast; the
VoxNet default is exercised on tiny 16^3 grids.
"""

import pickle

import numpy as np
import pytest
import torch
from numpy.testing import assert_allclose, assert_array_equal
from sklearn.base import clone

from sklearn_mls import UNLABELED_STR, CDANClassifier
from sklearn_mls.deep._domain_loader import DomainBalancedBatchSampler, DomainDataset
from sklearn_mls.deep._layers import (
    CDANModule,
    DomainDiscriminator,
    GradientReversal,
    MLPFeatures,
    MultilinearMap,
    RandomizedMultilinearMap,
    grl_coefficient,
)
from sklearn_mls.deep._losses import cdan_loss, entropy_weights


@pytest.fixture(autouse=True, scope="module")
def _one_thread():
    # tiny tensors: torch's intra-op threads only add overhead on 2 cores
    n = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(n)


def _nuisance_shift(n=150, n_nuis=4, off=2.5, seed=0):
    """Label on x0; target shifted along nuisance axes the source never varies
    much in (a source-only net extrapolates there at random)."""
    rng = np.random.default_rng(seed)

    def make(o):
        y = rng.integers(0, 2, n)
        X = np.c_[
            np.where(y, 1.0, -1.0) + rng.normal(size=n) * 0.6,
            rng.normal(size=(n, n_nuis)) * 0.5 + o,
        ]
        return X.astype(np.float32), y

    Xs, ys = make(0.0)
    Xt, yt = make(off)
    X = np.r_[Xs, Xt]
    domain = np.r_[np.ones(n, dtype=int), -np.ones(n, dtype=int)]
    y_fit = np.r_[ys, -np.ones(n, dtype=int)]
    return X, y_fit, domain, yt


def _mlp(**kw):
    params = dict(
        module=MLPFeatures,
        module__hidden=(16, 16),
        discriminator_hidden=32,
        max_epochs=3,
        lr=0.02,
        random_state=0,
    )
    params.update(kw)
    return CDANClassifier(**params)


# --------------------------------------------------------------------- pieces
def test_gradient_reversal_and_schedule():
    x = torch.randn(5, 3, requires_grad=True)
    GradientReversal(0.3)(x).pow(2).sum().backward()
    assert_allclose(x.grad.numpy(), -0.3 * 2 * x.detach().numpy(), rtol=1e-6)
    assert grl_coefficient(0.0) == 0.0
    ps = np.linspace(0, 1, 11)
    c = np.array([grl_coefficient(p) for p in ps])
    assert np.all(np.diff(c) > 0) and 0.99 < c[-1] < 1.0
    assert_allclose(c, 2 / (1 + np.exp(-10 * ps)) - 1)
    assert grl_coefficient(5.0) == grl_coefficient(1.0)  # progress clipped


def test_multilinear_maps():
    f, g = torch.randn(4, 3), torch.softmax(torch.randn(4, 2), 1)
    h = MultilinearMap(3, 2)(f, g)
    assert h.shape == (4, 6)
    assert_allclose(h.numpy(), np.einsum("nk,nd->nkd", g, f).reshape(4, 6), 1e-6)
    gen = torch.Generator().manual_seed(0)
    rm = RandomizedMultilinearMap(3, 2, 16, generator=gen)
    assert rm(f, g).shape == (4, 16)
    # fixed matrices: buffers, not trained, saved with the weights
    assert not list(rm.parameters())
    assert set(rm.state_dict()) == {"R_f", "R_g"}
    expect = (f @ rm.R_f) * (g @ rm.R_g) / 4.0
    assert_allclose(rm(f, g).numpy(), expect.numpy(), rtol=1e-6)
    assert DomainDiscriminator(6, hidden=8)(h).shape == (4,)


def test_losses():
    logits = torch.tensor([[5.0, -5.0], [0.0, 0.0], [3.0, 0.0], [0.0, 0.0]])
    is_t = torch.tensor([False, False, True, True])
    w = entropy_weights(logits, is_t)
    assert_allclose(w[~is_t].sum(), 1.0, rtol=1e-6)
    assert_allclose(w[is_t].sum(), 1.0, rtol=1e-6)
    assert w[0] > w[1] and w[2] > w[3]  # confident samples weigh more
    d = torch.tensor([-2.0, -2.0, 2.0, 2.0])
    assert float(cdan_loss(d, is_t)) < float(cdan_loss(-d, is_t))
    assert_allclose(float(cdan_loss(d, is_t, torch.ones(4))), float(cdan_loss(d, is_t)))


def test_domain_balanced_sampler():
    is_t = np.r_[np.zeros(37, bool), np.ones(9, bool)]
    s = DomainBalancedBatchSampler(is_t, 8, random_state=0)
    batches = list(s)
    assert len(batches) == len(s) == 10  # ceil(37 / 4)
    for b in batches:
        b = np.asarray(b)
        assert b.size == 8 and is_t[b].sum() == 4  # half target in EVERY batch
    src = np.concatenate([np.asarray(b)[~is_t[b]] for b in batches])
    assert set(src) == set(range(37))  # the larger domain once per epoch
    assert batches != list(s)  # a new order each epoch
    one = DomainBalancedBatchSampler(np.ones(10, bool), 4, random_state=0)
    assert sorted(np.concatenate(list(one))) == list(range(10))
    ds = DomainDataset(np.zeros((3, 2), np.float32), np.array([0, -1, 1]), is_t[:3])
    assert ds[1][1].tolist() == [-1, 0]


# ------------------------------------------------------- proof that it adapts
def test_gradients_reach_features_reversed():
    """The adversary's gradient reaches the features, reversed and scaled by
    the coefficient; it is non-zero (a constant-output discriminator, whose
    gradient is zero, fails this)."""
    torch.manual_seed(0)
    m = CDANModule(MLPFeatures(4, hidden=(8,)), 8, 3, discriminator_hidden=16)
    m.eval()  # no dropout: two passes see the same function
    x, is_t = torch.randn(12, 4), torch.arange(12) >= 6

    def grads(reverse):
        m.zero_grad()
        f = m.features(x)
        logits = m.classifier(f)
        h = m.condition(f, logits)
        d = m.discriminator(m.grl(h) if reverse else h)
        cdan_loss(d, is_t).backward()
        feat = torch.cat([p.grad.flatten() for p in m.features.parameters()])
        disc = torch.cat([p.grad.flatten() for p in m.discriminator.parameters()])
        return feat.clone(), disc.clone()

    m.grl.coeff = 0.7
    f_rev, d_rev = grads(reverse=True)
    f_dir, d_dir = grads(reverse=False)
    assert f_dir.abs().sum() > 1e-4  # the adversary carries information
    assert_allclose(f_rev.numpy(), -0.7 * f_dir.numpy(), rtol=1e-5, atol=1e-8)
    assert_allclose(d_rev.numpy(), d_dir.numpy(), rtol=1e-6)  # D itself learns
    # the classifier gets nothing from the adversary (g is detached)
    assert all(
        p.grad is None or p.grad.abs().sum() == 0 for p in m.classifier.parameters()
    )


def test_discriminator_trains_and_history():
    X, y, d, _ = _nuisance_shift(n=80)
    net = _mlp(max_epochs=4).fit(X, y, sample_domain=d)
    h = net.history
    disc = np.array(h[:, "train_disc_loss"])
    acc = np.array(h[:, "train_domain_acc"])
    coeff = np.array(h[:, "grl_coeff"])
    assert disc.shape == acc.shape == (4,)
    assert np.ptp(disc) > 1e-3 and np.all((acc >= 0) & (acc <= 1))
    assert np.all(np.diff(coeff) > 0)  # warm-up
    assert net.adversarial_ and net.conditioning_ == "multilinear"
    p = net.domain_proba(X)
    assert p.shape == (len(X),) and np.ptp(p) > 1e-3  # not a constant output


def test_cdan_beats_source_only():
    X, y, d, yt = _nuisance_shift(seed=1)
    kw = dict(max_epochs=40, random_state=1)
    src = _mlp(adaptation="none", **kw).fit(X, y, sample_domain=d)
    cdan = _mlp(**kw).fit(X, y, sample_domain=d)
    acc_src = np.mean(src.predict(X[d < 0]) == yt)
    acc_cdan = np.mean(cdan.predict(X[d < 0]) == yt)
    assert acc_cdan >= acc_src + 0.1, (acc_src, acc_cdan)
    assert acc_cdan > 0.85


def test_zero_coefficient_is_source_only():
    """Coefficient 0: the discriminator still learns (domain accuracy is
    recorded), but features and classifier end exactly as without it."""
    X, y, d, _ = _nuisance_shift(n=60)
    # dropout in the features too: the discriminator's own dropout draws from
    # a private stream, so it does not shift the features' random masks
    kw = dict(module__dropout=0.2)
    a = _mlp(reversal_coefficient=0.0, **kw).fit(X, y, sample_domain=d)
    b = _mlp(adaptation="none", **kw).fit(X, y, sample_domain=d)
    c = _mlp(**kw).fit(X, y, sample_domain=d)
    sa, sb, sc = (n.module_.state_dict() for n in (a, b, c))
    keys = [k for k in sb if not k.startswith(("discriminator", "map"))]
    assert all(torch.equal(sa[k], sb[k]) for k in keys)
    assert not all(torch.equal(sc[k], sb[k]) for k in keys)  # warm-up does act
    assert_array_equal(a.predict_proba(X), b.predict_proba(X))
    assert (
        "train_domain_acc" in a.history[-1] and "train_domain_acc" not in b.history[-1]
    )


# ---------------------------------------------------------- modes and labels
def test_supervised_mode_and_target_only_class():
    X, y, d, yt = _nuisance_shift(n=60)
    y_sup = y.copy()
    y_sup[d < 0] = yt
    y_sup[np.flatnonzero(d < 0)[:10]] = 2  # a class that exists in target only
    unsup = _mlp().fit(X, y, sample_domain=d)
    sup = _mlp().fit(X, y_sup, sample_domain=d)
    assert_array_equal(unsup.classes_, [0, 1])
    assert_array_equal(sup.classes_, [0, 1, 2])
    assert sup.predict_proba(X).shape == (len(X), 3)
    # the full label set can be declared when target classes are unlabelled
    net = _mlp(classes=[0, 1, 2]).fit(X, y, sample_domain=d)
    assert net.predict_proba(X).shape == (len(X), 3)


def test_string_labels_and_unlabelled_marker():
    X, y, d, _ = _nuisance_shift(n=40)
    names = np.array(["car", "tree"], dtype=object)
    ys = np.where(y < 0, UNLABELED_STR, names[np.clip(y, 0, 1)]).astype(object)
    ys_before = ys.copy()
    net = _mlp(max_epochs=1).fit(X, ys, sample_domain=d)
    assert_array_equal(net.classes_, names)
    assert set(net.predict(X)) <= set(names)
    assert_array_equal(ys, ys_before)  # the marker is not overwritten in place


def test_plain_supervised_without_domains():
    X, y, d, yt = _nuisance_shift(n=50)
    yy = np.r_[y[d > 0], yt]
    net = _mlp(max_epochs=15).fit(X, yy)  # all target, all labelled
    assert not net.adversarial_
    assert "train_disc_loss" not in net.history[-1]
    assert np.mean(net.predict(X) == yy) > 0.8


def test_bad_input_errors():
    X, y, d, _ = _nuisance_shift(n=20)
    bad = y.copy()
    bad[0] = -1  # sample 0 is source
    with pytest.raises(ValueError, match=r"y\[0\].*source"):
        _mlp().fit(X, bad, sample_domain=d)
    with pytest.raises(ValueError, match="no labelled"):
        _mlp().fit(X, -np.ones_like(y), sample_domain=-np.ones_like(d))
    with pytest.raises(ValueError, match="0"):
        _mlp().fit(X, y, sample_domain=np.zeros_like(d))
    with pytest.raises(ValueError, match="adaptation"):
        _mlp(adaptation="mmd").fit(X, y, sample_domain=d)
    Xn = X.copy()
    Xn[3, 1] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        _mlp().fit(Xn, y, sample_domain=d)
    net = _mlp(max_epochs=1).fit(X, y, sample_domain=d)
    with pytest.raises(ValueError, match="features"):
        net.predict(X[:, :3])


def test_inputs_not_modified_and_repeatable():
    X, y, d, _ = _nuisance_shift(n=40)
    Xc, yc, dc = X.copy(), y.copy(), d.copy()
    a = _mlp().fit(X, y, sample_domain=d)
    assert_array_equal(X, Xc) and np.array_equal(y, yc) and np.array_equal(d, dc)
    b = clone(a).fit(X, y, sample_domain=d)
    assert_array_equal(a.predict_proba(X), b.predict_proba(X))
    c = _mlp(random_state=1).fit(X, y, sample_domain=d)
    assert not np.array_equal(a.predict_proba(X), c.predict_proba(X))
    # the caller's global RNG is untouched by a seeded fit
    torch.manual_seed(123)
    state = torch.get_rng_state()
    _mlp(max_epochs=1).fit(X, y, sample_domain=d)
    assert torch.equal(state, torch.get_rng_state())


def test_randomized_map_auto():
    X, y, d, _ = _nuisance_shift(n=20)
    net = _mlp(max_epochs=1, randomized_threshold=16, randomized_dim=24)
    net.fit(X, y, sample_domain=d)
    assert net.conditioning_ == "randomized"
    assert net.module_.discriminator.in_features == 24
    R = net.module_.map.R_f.clone()
    net.partial_fit(X, y, sample_domain=d)
    assert torch.equal(R, net.module_.map.R_f)  # made once, never trained
    dann = _mlp(max_epochs=1, adaptation="dann").fit(X, y, sample_domain=d)
    assert dann.conditioning_ == "none" and dann.module_.discriminator.in_features == 16


def test_entropy_conditioning_runs():
    X, y, d, _ = _nuisance_shift(n=40)
    a = _mlp(entropy_conditioning=True).fit(X, y, sample_domain=d)
    b = _mlp().fit(X, y, sample_domain=d)
    assert not np.array_equal(a.predict_proba(X), b.predict_proba(X))


# ----------------------------------------------------------- toolkit fitness
def test_transform_pickle_and_save_load(tmp_path):
    X, y, d, _ = _nuisance_shift(n=40)
    net = _mlp().fit(X, y, sample_domain=d)
    Z = net.transform(X)
    assert Z.shape == (len(X), 16) and Z.dtype == np.float32
    assert len(net.get_feature_names_out()) == 16
    net2 = pickle.loads(pickle.dumps(net))
    assert_array_equal(net2.predict_proba(X), net.predict_proba(X))
    net.save_params(f_params=tmp_path / "w.pt")
    other = _mlp(random_state=5).fit(X, y, sample_domain=d)
    assert not np.array_equal(other.predict_proba(X), net.predict_proba(X))
    other.load_params(f_params=tmp_path / "w.pt")
    assert_array_equal(other.predict_proba(X), net.predict_proba(X))


def _grids(n=24, g=16, seed=0):
    """Tiny occupancy grids: class 0 a vertical bar, class 1 a flat slab;
    the target's objects are shifted by a few voxels."""
    rng = np.random.default_rng(seed)
    X = np.zeros((2 * n, 1, g, g, g), np.float32)
    y = np.tile([0, 1], n)
    for i in range(2 * n):
        o = 0 if i < n else 3
        c = rng.integers(5, 9) + o // 2
        if y[i] == 0:
            X[i, 0, c : c + 2, c : c + 2, 1:14] = 1
        else:
            X[i, 0, 2:14, 2:14, o + 1 : o + 3] = 1
    d = np.r_[np.ones(n, int), -np.ones(n, int)]
    return X, y, d


def test_voxnet_default_on_grids_and_flat():
    X, y, d = _grids()
    y_fit = np.where(d < 0, -1, y)
    kw = dict(max_epochs=2, discriminator_hidden=32, random_state=0, batch_size=16)
    net = CDANClassifier(**kw).fit(X, y_fit, sample_domain=d)
    assert type(net.module_.features).__name__ == "VoxNetFeatures"
    assert net.module_.features.grid_size == 16 and net.input_shape_ == (1, 16, 16, 16)
    assert net.predict(X).shape == (len(X),)
    assert net.transform(X).shape == (len(X), 128)
    assert_array_equal(net.predict_proba(X.reshape(len(X), -1)), net.predict_proba(X))
    flat = CDANClassifier(**kw).fit(X.reshape(len(X), -1), y_fit, sample_domain=d)
    assert flat.module_.features.grid_size == 16
    with pytest.raises(ValueError, match="G\\*\\*3"):
        CDANClassifier(**kw).fit(X.reshape(len(X), -1)[:, :-1], y_fit, sample_domain=d)


def test_pipeline_after_voxel_grids_with_routing():
    sklearn = pytest.importorskip("sklearn")
    try:
        from sklearn_mls import VoxelGridTransformer
    except (ImportError, AttributeError):  # pragma: no cover
        pytest.skip("VoxelGridTransformer not available yet")
    from sklearn.pipeline import make_pipeline

    rng = np.random.default_rng(0)
    segs, y = [], []
    for i in range(32):
        if i % 2:
            pts = np.c_[rng.uniform(-0.1, 0.1, (60, 2)), rng.uniform(0, 1.8, 60)]
        else:
            pts = np.c_[rng.uniform(-1, 1, (60, 2)), rng.uniform(0, 0.3, 60)]
        segs.append(pts)
        y.append(i % 2)
    y = np.asarray(y)
    d = np.r_[np.ones(16, int), -np.ones(16, int)]
    y_fit = np.where(d < 0, -1, y)
    pipe = make_pipeline(
        VoxelGridTransformer(grid_size=16, resolution=0.15),
        CDANClassifier(max_epochs=1, discriminator_hidden=32, random_state=0),
    )
    with sklearn.config_context(enable_metadata_routing=True):
        pipe.fit(segs, y_fit, sample_domain=d)
        assert pipe[-1].adversarial_  # sample_domain reached the net
        assert pipe.predict(segs).shape == (32,)
    pipe2 = pickle.loads(pickle.dumps(pipe))
    assert_array_equal(pipe2.predict_proba(segs), pipe.predict_proba(segs))


def test_grid_search_with_target_splitter_and_scorer():
    import sklearn
    from sklearn.model_selection import GridSearchCV

    try:
        from sklearn_mls.model_selection import (
            StratifiedTargetKFold,
            make_target_scorer,
        )
    except ImportError:  # pragma: no cover
        pytest.skip("sklearn_mls.model_selection not available yet")
    X, y, d, yt = _nuisance_shift(n=40)
    y_sup = y.copy()
    y_sup[d < 0] = yt  # supervised transfer: target labelled, folded
    gs = GridSearchCV(
        _mlp(max_epochs=2),
        {"trade_off": [0.0, 1.0]},
        cv=StratifiedTargetKFold(2, shuffle=True, random_state=0),
        scoring=make_target_scorer("accuracy"),
    )
    with sklearn.config_context(enable_metadata_routing=True):
        gs.fit(X, y_sup, sample_domain=d)
    assert set(gs.cv_results_["param_trade_off"]) == {0.0, 1.0}
    assert np.all(np.isfinite(gs.cv_results_["mean_test_score"]))
    assert gs.best_estimator_.adversarial_


@pytest.mark.skipif(torch.cuda.is_available(), reason="a CUDA device is present")
def test_cuda_request_without_gpu_falls_back_to_cpu():
    X, y, d, _ = _nuisance_shift(n=40)
    net = _mlp(device="cuda")
    with pytest.warns(UserWarning, match="no CUDA device; training on the CPU"):
        net.fit(X, y, sample_domain=d)
    assert net.device == "cpu"
    assert not next(net.module_.parameters()).is_cuda
    cpu = _mlp(device="cpu").fit(X, y, sample_domain=d)
    assert_allclose(net.predict_proba(X), cpu.predict_proba(X), atol=1e-6)
    with pytest.raises(ValueError, match="not a torch device"):
        _mlp(device="gpu0").fit(X, y, sample_domain=d)


@pytest.mark.skipif(not torch.cuda.is_available(), reason="no CUDA device")
def test_cuda():  # pragma: no cover - GPU only
    X, y, d, _ = _nuisance_shift(n=40)
    net = _mlp(device="cuda").fit(X, y, sample_domain=d)
    assert next(net.module_.parameters()).is_cuda
    assert net.predict(X).shape == (len(X),)
    again = _mlp(device="cuda").fit(X, y, sample_domain=d)
    assert_allclose(again.predict_proba(X), net.predict_proba(X), atol=1e-5)


def test_lazy_grids_rotation_augmentation_and_voting():
    try:
        from sklearn_mls import VoxelGridTransformer
    except (ImportError, AttributeError):  # pragma: no cover
        pytest.skip("VoxelGridTransformer not available yet")
    rng = np.random.default_rng(0)
    segs = [
        np.c_[
            rng.uniform(-1, 1, (50, 1)),
            rng.uniform(-0.2, 0.2, (50, 1)),
            rng.uniform(0, 1.5 if i % 2 else 0.3, (50, 1)),
        ]
        for i in range(16)
    ]
    y = np.arange(16) % 2
    d = np.r_[np.ones(8, int), -np.ones(8, int)]
    lazy = VoxelGridTransformer(grid_size=12, resolution=0.25, n_rotations=4)
    G = lazy.fit_transform(segs)
    net = CDANClassifier(
        max_epochs=1, discriminator_hidden=16, random_state=0, batch_size=8
    ).fit(G, np.where(d < 0, -1, y), sample_domain=d)
    # "all": every rotated copy once per epoch, each batch half target
    n_seen = sum(b["train_batch_size"] for b in net.history[-1]["batches"])
    assert n_seen == 4 * 16 and net.input_shape_ == (1, 12, 12, 12)
    p0 = net.predict_proba(G)
    pv = net.predict_proba(G, vote=True)
    assert p0.shape == pv.shape == (16, 2) and not np.allclose(p0, pv)
    dense = np.asarray(
        VoxelGridTransformer(grid_size=12, resolution=0.25).fit_transform(segs)
    )
    assert_allclose(net.predict_proba(dense), p0, atol=1e-6)


def test_uint8_grids_give_the_float32_results():
    X, y, d = _grids()
    y_fit = np.where(d < 0, -1, y)
    kw = dict(max_epochs=2, discriminator_hidden=32, random_state=0, batch_size=16)
    X8 = X.astype(np.uint8)
    a = CDANClassifier(**kw).fit(X8, y_fit, sample_domain=d)
    b = CDANClassifier(**kw).fit(X, y_fit, sample_domain=d)
    assert_array_equal(a.predict_proba(X8), b.predict_proba(X))
    assert_array_equal(a.transform(X8), b.transform(X))
    assert_array_equal(a.domain_proba(X8), b.domain_proba(X))
    assert X8.dtype == np.uint8  # the input is not converted in place


def test_predict_leaves_torch_global_generator_untouched():
    """Inference draws nothing from torch's global generator (its loaders
    seeded their iteration from it), as the docstring promises."""
    rng = np.random.RandomState(0)
    X = rng.normal(size=(40, 4)).astype(np.float32)
    y = np.repeat(["a", "b"], 20)
    clf = CDANClassifier(
        module="mlp", module__hidden=(8,), max_epochs=1, random_state=0
    )
    clf.fit(X, y)
    torch.manual_seed(123)
    before = torch.random.get_rng_state().clone()
    clf.predict(X)
    clf.predict_proba(X)
    assert torch.equal(before, torch.random.get_rng_state())
