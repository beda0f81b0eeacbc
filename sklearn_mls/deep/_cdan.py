"""CDANClassifier: end-to-end deep transfer with a conditional domain
adversarial network (Long et al., 2018) over VoxNet features, the thesis'
Chapter 5.

The pieces live apart (skada's ``deep`` layout): gradient reversal, the
(randomized) multilinear map and the discriminator in ``_layers``, the
adversarial loss and CDAN+E weights in ``_losses``, the domain-balanced loader
in ``_domain_loader``; this module is the skorch net that ties them.
"""

from __future__ import annotations

import contextlib
import inspect
import numbers

import numpy as np
import torch
from sklearn.base import TransformerMixin
from sklearn.utils import check_random_state
from sklearn.utils.multiclass import check_classification_targets
from sklearn.utils.validation import check_array, column_or_1d
from skorch import NeuralNetClassifier
from skorch.callbacks import EpochTimer, PassthroughScoring, PrintLog
from skorch.dataset import unpack_data
from skorch.utils import to_device, to_numpy, to_tensor
from torch import nn
from torch.utils.data import Subset

from .._domain import DomainAwareMixin, check_sample_domain, unlabeled_mask
from ..utils._sklearn import Interval, StrOptions, validate_parameter_constraints
from ._data import rotation_vote
from ._device import resolve_device
from ._domain_loader import DomainDataset, _is_grid_source, make_domain_loader
from ._layers import CDANModule, MLPFeatures, _PendingModule, grl_coefficient
from ._losses import cdan_loss, domain_accuracy, entropy_weights
from ._modules import VoxNetFeatures

__all__ = ["CDANClassifier"]

_FEATURE_MODULES = {"voxnet": VoxNetFeatures, "mlp": MLPFeatures}
_EPOCH_KEYS = ("cls_loss", "disc_loss", "domain_acc", "grl_coeff")


def _is_target_of(dataset):
    """Domain flags of a DomainDataset or a Subset of one (``None`` else)."""
    if isinstance(dataset, DomainDataset):
        return dataset.is_target if dataset.target is not None else None
    if isinstance(dataset, Subset):
        inner = _is_target_of(dataset.dataset)
        return None if inner is None else inner[np.asarray(dataset.indices)]
    return None


class CDANClassifier(DomainAwareMixin, TransformerMixin, NeuralNetClassifier):
    """Conditional domain adversarial network (CDAN, CDAN+E) as a skorch net.

    A feature extractor ``f = F(x)`` (VoxNet by default) and a linear
    classifier ``g = softmax(G(f))`` are trained on the labelled samples while
    a domain discriminator ``D`` learns to tell source from target samples
    from the conditioning ``h = T(f, g)``: the multilinear map ``g (x) f``, or
    its randomized approximation when ``dim(f) * K`` exceeds
    ``randomized_threshold``. ``D`` sits behind a gradient reversal layer, so
    the features are pushed to make the domains indistinguishable, class by
    class. Every training batch holds source and target samples.

    Fit with ``fit(X, y, sample_domain=...)``: positive domains are source,
    negative ones target. Unsupervised transfer: target labels are
    ``-1`` (or :data:`~sklearn_mls.UNLABELED_STR`); supervised transfer: the
    labelled target samples enter the classification loss too. Without
    ``sample_domain`` every sample is target and labelled: plain supervised
    training (no adversary).

    Parameters
    ----------
    module : nn.Module class or instance, or {"voxnet", "mlp"}, \
            default=VoxNetFeatures
        The feature extractor, configured with ``module__*``; ``"voxnet"`` is
        :class:`~sklearn_mls.deep.VoxNetFeatures`, ``"mlp"``
        ``sklearn_mls.deep._layers.MLPFeatures`` (tabular input). It maps a batch
        to ``(n, d)`` features and tells ``d`` by an ``out_features``
        attribute (else it is found by a dry run). Constructor arguments
        ``grid_size`` / ``in_channels`` / ``in_features`` that are not given
        are set from the training data.
    criterion : default=torch.nn.CrossEntropyLoss
        Classification loss on logits (``criterion__weight`` for class
        weights).
    optimizer : default=torch.optim.SGD
    lr : float, default=0.01
    momentum : float, default=0.9
        Passed to the optimizer when it accepts it (SGD).
    weight_decay : float, default=5e-4
        Passed to the optimizer when it accepts it.
    max_epochs : int, default=10
    batch_size : int, default=32
        Per batch, ``batch_size // 2`` target and the rest source samples.
    adaptation : {"cdan", "dann", "none"}, default="cdan"
        ``"dann"`` conditions the discriminator on ``f`` alone; ``"none"``
        trains the same network without the discriminator (source-only when
        the target samples are unlabelled).
    entropy_conditioning : bool, default=False
        CDAN+E: weight each sample's adversarial loss by ``1 + exp(-H(g))``.
    randomized : {"auto"} or bool, default="auto"
        Use the randomized multilinear map; ``"auto"``: when
        ``dim(f) * n_classes > randomized_threshold``.
    randomized_dim : int, default=1024
        Output size of the randomized map.
    randomized_threshold : int, default=4096
    discriminator_hidden : int, default=1024
    discriminator_dropout : float, default=0.5
    trade_off : float, default=1.0
        Weight of the adversarial loss.
    reversal_coefficient : "warmup" or float, default="warmup"
        ``"warmup"``: ``2 / (1 + exp(-reversal_alpha * p)) - 1`` over the
        training progress ``p`` in [0, 1] (batches done / batches planned in
        this fit); a float fixes it (``0`` leaves the features untouched by
        the adversary: exactly ``adaptation="none"``'s weights).
    reversal_alpha : float, default=10.0
    augment : {"all", "random", "none"}, default="all"
        Rotation augmentation when ``X`` is a lazy container of
        :class:`~sklearn_mls.VoxelGridTransformer` with ``n_rotations > 1``
        (grids made per batch, exactly, by ``deep._data.VoxelDataset``):
        ``"all"`` visits every rotated copy once per epoch (the thesis'
        18-fold augmentation), ``"random"`` one random rotation per sample
        and epoch. Dense arrays are never augmented.
    vote : bool, default=False
        Test-time voting: on such a container, ``predict_proba`` averages
        over all its rotations (overridden per call by ``vote=``).
    train_split : default=None
        skorch's internal validation split (only ``valid_loss`` is scored).
    classes : array-like, optional
        The full label set, e.g. to keep target-only classes in the output
        layer (the thesis' label-set mismatch).
    random_state : int, RandomState or None, default=None
        Seeds weight init, random map, dropout and batch order: CPU runs are
        repeatable. Global RNG states are left untouched.
    device : str, default="cpu"
        ``"cuda"`` to train on a GPU; without one, ``fit`` warns and sets
        ``device="cpu"`` (as skorch does when it loads a CUDA net there).
    verbose : int, default=0
        ``1`` prints skorch's epoch table (with the domain metrics).
    **kwargs
        Any other skorch ``NeuralNet`` argument (``callbacks``,
        ``iterator_train__num_workers``, ``module__*``, ...).

    Attributes
    ----------
    module_ : CDANModule
        ``features``, ``classifier``, ``map``, ``grl``, ``discriminator``.
    classes_ : ndarray
    n_features_in_ : int
        Number of values per sample (``G**3`` for a grid).
    input_shape_ : tuple
        Shape of one training sample.
    conditioning_ : {"multilinear", "randomized", "none"}
    adversarial_ : bool
        Whether the last fit trained the adversary (both domains present).
    history_ : skorch History
        Per epoch ``train_loss``, ``train_cls_loss``, ``train_disc_loss``,
        ``train_domain_acc`` (the discriminator's accuracy) and ``grl_coeff``.

    Examples
    --------
    >>> import numpy as np
    >>> from sklearn_mls import CDANClassifier
    >>> from sklearn_mls.deep._layers import MLPFeatures
    >>> rng = np.random.default_rng(0)
    >>> X = rng.normal(size=(40, 4)).astype("float32")
    >>> y = (X[:, 0] > 0).astype(int)
    >>> domain = np.r_[np.ones(20, int), -np.ones(20, int)]
    >>> y_fit = np.where(domain < 0, -1, y)  # unlabelled target
    >>> net = CDANClassifier(MLPFeatures, module__hidden=(8,), max_epochs=2,
    ...                      discriminator_hidden=16, random_state=0)
    >>> net.fit(X, y_fit, sample_domain=domain).predict(X[:3]).shape
    (3,)
    """

    _cdan_parameter_constraints = {
        "momentum": [Interval(numbers.Real, 0, None, closed="left")],
        "weight_decay": [Interval(numbers.Real, 0, None, closed="left")],
        "adaptation": [StrOptions({"cdan", "dann", "none"})],
        "entropy_conditioning": ["boolean"],
        "randomized": [StrOptions({"auto"}), "boolean"],
        "randomized_dim": [Interval(numbers.Integral, 1, None, closed="left")],
        "randomized_threshold": [Interval(numbers.Integral, 0, None, closed="left")],
        "discriminator_hidden": [Interval(numbers.Integral, 1, None, closed="left")],
        "discriminator_dropout": [Interval(numbers.Real, 0, 1, closed="left")],
        "trade_off": [Interval(numbers.Real, 0, None, closed="left")],
        "reversal_coefficient": [
            StrOptions({"warmup"}),
            Interval(numbers.Real, 0, None, closed="left"),
        ],
        "reversal_alpha": [Interval(numbers.Real, 0, None, closed="left")],
        "augment": [StrOptions({"all", "random", "none"})],
        "vote": ["boolean"],
        "max_epochs": [Interval(numbers.Integral, 0, None, closed="left")],
        "batch_size": [Interval(numbers.Integral, 2, None, closed="left")],
        "lr": [Interval(numbers.Real, 0, None, closed="neither")],
        "random_state": ["random_state"],
    }

    def __init__(
        self,
        module=VoxNetFeatures,
        *,
        criterion=nn.CrossEntropyLoss,
        optimizer=torch.optim.SGD,
        lr=0.01,
        momentum=0.9,
        weight_decay=5e-4,
        max_epochs=10,
        batch_size=32,
        adaptation="cdan",
        entropy_conditioning=False,
        randomized="auto",
        randomized_dim=1024,
        randomized_threshold=4096,
        discriminator_hidden=1024,
        discriminator_dropout=0.5,
        trade_off=1.0,
        reversal_coefficient="warmup",
        reversal_alpha=10.0,
        augment="all",
        vote=False,
        train_split=None,
        classes=None,
        random_state=None,
        device="cpu",
        verbose=0,
        **kwargs,
    ):
        super().__init__(
            module,
            criterion=criterion,
            optimizer=optimizer,
            lr=lr,
            max_epochs=max_epochs,
            batch_size=batch_size,
            train_split=train_split,
            classes=classes,
            device=device,
            verbose=verbose,
            **kwargs,
        )
        self.momentum = momentum
        self.weight_decay = weight_decay
        self.adaptation = adaptation
        self.entropy_conditioning = entropy_conditioning
        self.randomized = randomized
        self.randomized_dim = randomized_dim
        self.randomized_threshold = randomized_threshold
        self.discriminator_hidden = discriminator_hidden
        self.discriminator_dropout = discriminator_dropout
        self.trade_off = trade_off
        self.reversal_coefficient = reversal_coefficient
        self.reversal_alpha = reversal_alpha
        self.augment = augment
        self.vote = vote
        self.random_state = random_state

    # ------------------------------------------------------------------ setup
    @property
    def _default_callbacks(self):
        return [
            ("epoch_timer", EpochTimer()),
            ("train_loss", PassthroughScoring(name="train_loss", on_train=True)),
            ("valid_loss", PassthroughScoring(name="valid_loss")),
            ("print_log", PrintLog()),
        ]

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.input_tags.allow_nan = False
        tags.target_tags.required = True
        return tags

    def _seed(self, offset):
        base = getattr(self, "_seed_base_", None)
        return None if base is None else (int(base) + int(offset)) % (2**63 - 1)

    def _cuda_devices(self):
        dev = torch.device(self.device)
        if dev.type != "cuda":
            return []
        return [dev.index if dev.index is not None else torch.cuda.current_device()]

    @contextlib.contextmanager
    def _rng(self, seed):
        """Run a block on private RNG state seeded with ``seed`` (no-op when
        ``seed`` is None); the caller's global RNG state is restored."""
        if seed is None:
            yield
            return
        devices = self._cuda_devices()
        with torch.random.fork_rng(devices=devices):
            torch.random.default_generator.manual_seed(seed)
            for d in devices:
                with torch.cuda.device(d):
                    torch.cuda.manual_seed(seed)
            yield

    def initialize(self):
        resolve_device(self)
        self._fresh_init_ = True
        return super().initialize()

    def initialize_module(self):
        """Build :class:`CDANModule` from the feature module and the data spec.

        Before the first ``fit`` (number of classes and input shape unknown)
        ``module_`` is a placeholder; ``partial_fit`` builds the real one.
        """
        spec = getattr(self, "_spec_", None)
        if spec is None:
            self.module_ = _PendingModule()
            return self
        n_classes, input_shape = spec
        kwargs = self.get_params_for("module")
        with self._rng(self._seed(0)):
            features = self._build_features(self.module, kwargs, input_shape)
            n_feat = getattr(features, "out_features", None)
            if n_feat is None:
                with torch.no_grad():
                    was = features.training
                    features.eval()
                    n_feat = int(features(torch.zeros((2, *input_shape))).shape[1])
                    features.train(was)
            n_feat = int(n_feat)
            if self.adaptation == "dann":
                cond = "none"
            elif self.randomized == "auto":
                too_big = n_feat * n_classes > self.randomized_threshold
                cond = "randomized" if too_big else "multilinear"
            else:
                cond = "randomized" if self.randomized else "multilinear"
            gen = torch.Generator()
            seed1 = self._seed(1)
            if seed1 is None:
                seed1 = int(torch.randint(0, 2**62, (1,)))
            gen.manual_seed(seed1)
            self.module_ = CDANModule(
                features,
                n_features=n_feat,
                n_classes=n_classes,
                conditioning=cond,
                randomized_dim=self.randomized_dim,
                discriminator_hidden=self.discriminator_hidden,
                discriminator_dropout=self.discriminator_dropout,
                generator=gen,
            )
        self.conditioning_ = cond
        return self

    @staticmethod
    def _build_features(module, kwargs, input_shape):
        if isinstance(module, str):
            if module not in _FEATURE_MODULES:
                raise ValueError(
                    f"module={module!r} is not one of {sorted(_FEATURE_MODULES)} "
                    "nor an nn.Module class or instance."
                )
            module = _FEATURE_MODULES[module]
        if isinstance(module, nn.Module):
            return type(module)(**kwargs) if kwargs else module
        kwargs = dict(kwargs)
        try:
            params = inspect.signature(module).parameters
        except (TypeError, ValueError):  # pragma: no cover - builtins
            params = {}
        n_values = int(np.prod(input_shape))
        if "in_features" in params and "in_features" not in kwargs:
            kwargs["in_features"] = n_values
        if len(input_shape) >= 4:
            if "grid_size" in params and "grid_size" not in kwargs:
                kwargs["grid_size"] = int(input_shape[-1])
            if "in_channels" in params and "in_channels" not in kwargs:
                kwargs["in_channels"] = int(input_shape[0])
        elif len(input_shape) == 3:
            if "grid_size" in params and "grid_size" not in kwargs:
                kwargs["grid_size"] = int(input_shape[-1])
        elif "grid_size" in params and "grid_size" not in kwargs:
            g = round(n_values ** (1.0 / 3.0))
            if g**3 != n_values:
                raise ValueError(
                    f"X has {n_values} features per sample, which is not a G**3 "
                    f"voxel grid for {getattr(module, '__name__', module)}; pass "
                    "grids (n, 1, G, G, G) or a tabular feature module such as "
                    "sklearn_mls.deep._layers.MLPFeatures."
                )
            kwargs["grid_size"] = g
        return module(**kwargs)

    def initialize_optimizer(self, triggered_directly=None):
        named_parameters = self.get_all_learnable_params()
        args, kwargs = self.get_params_for_optimizer("optimizer", named_parameters)
        try:
            accepted = inspect.signature(self.optimizer).parameters
        except (TypeError, ValueError):  # pragma: no cover
            accepted = {}
        for name in ("momentum", "weight_decay"):
            if name in accepted and name not in kwargs:
                kwargs[name] = getattr(self, name)
        self.optimizer_ = self.optimizer(*args, **kwargs)
        return self

    def _rebuild(self):
        with self._current_init_context("module"):
            self.initialize_module()
            self.module_ = to_device(self.module_, self.device)
        with self._current_init_context("criterion"):
            self.initialize_criterion()
            self.criterion_ = to_device(self.criterion_, self.device)
        with self._current_init_context("optimizer"):
            self.initialize_optimizer()

    # ------------------------------------------------------------ validation
    def _check_X(self, X, reset):
        if _is_grid_source(X):
            shape = tuple(int(s) for s in X.grid_shape)
            if len(X) < 1:
                raise ValueError("X holds no sample.")
            if reset:
                self.input_shape_ = shape
                self.n_features_in_ = int(np.prod(shape))
            elif shape != self.input_shape_:
                raise ValueError(
                    f"X has grids of shape {shape}, but {type(self).__name__} "
                    f"is expecting {self.input_shape_}."
                )
            return X
        if isinstance(X, torch.Tensor):
            X = X.detach().cpu().numpy()
        if hasattr(X, "toarray") and not hasattr(X, "ndim"):
            X = X.toarray()
        is_nd = getattr(X, "ndim", None) is not None and X.ndim > 2
        if not is_nd and not hasattr(X, "shape"):
            arr = np.asarray(X) if not isinstance(X, (list, tuple)) else None
            is_nd = arr is not None and arr.ndim > 2
        # compact uint8 grids (VoxelGridTransformer's default) stay uint8:
        # DomainDataset gives float32 samples, batch by batch
        Xc = check_array(
            X,
            dtype=(np.float32, np.uint8) if is_nd else np.float32,
            allow_nd=is_nd,
            ensure_min_samples=1,
            input_name="X",
            estimator=self,
        )
        if reset:
            self.input_shape_ = tuple(int(s) for s in Xc.shape[1:])
            self.n_features_in_ = int(np.prod(self.input_shape_))
            return Xc
        shape = tuple(int(s) for s in Xc.shape[1:])
        if shape != self.input_shape_:
            if int(np.prod(shape)) != self.n_features_in_:
                raise ValueError(
                    f"X has {int(np.prod(shape))} features, but "
                    f"{type(self).__name__} is expecting {self.n_features_in_} "
                    f"features as input (one sample of shape {shape} given, "
                    f"{self.input_shape_} fitted)."
                )
            Xc = Xc.reshape((Xc.shape[0], *self.input_shape_))
        return Xc

    def _get_param_names(self):
        # skorch lists its private ``_params_to_validate`` set as a parameter;
        # it is rebuilt from the constructor's kwargs, so leave it out
        return [k for k in super()._get_param_names() if k != "_params_to_validate"]

    def _encode_targets(self, y, sample_domain, n, known_classes=None):
        if y is None:
            raise ValueError(
                f"{type(self).__name__} requires y to be passed, but the target y "
                "is None."
            )
        y = column_or_1d(y, warn=True)
        if y.shape[0] != n:
            raise ValueError(f"X has {n} samples but y has {y.shape[0]}.")
        sd = check_sample_domain(sample_domain, n)
        is_target = sd < 0
        if sample_domain is None:
            unl = np.zeros(n, dtype=bool)
        else:
            marker = unlabeled_mask(y)
            bad = np.flatnonzero(marker & ~is_target)
            if bad.size:
                raise ValueError(
                    f"y[{bad[0]}] is the unlabelled marker but sample {bad[0]} is "
                    f"a source sample (sample_domain={sd[bad[0]]}); source samples "
                    "must be labelled."
                )
            unl = marker & is_target
        labelled = y[~unl]
        if labelled.size == 0:
            raise ValueError("y holds no labelled sample: nothing to classify.")
        check_classification_targets(labelled)
        if self.classes is not None:
            known_classes = self.classes
        if known_classes is not None:
            classes = np.asarray(known_classes)
            order = np.argsort(classes, kind="stable")
            pos = np.searchsorted(classes[order], labelled)
            pos = np.clip(pos, 0, classes.size - 1)
            found = classes[order][pos] == labelled
            if not np.all(found):
                bad = labelled[~found][0]
                raise ValueError(
                    f"y contains {bad!r}, not among the classes {list(classes)}."
                )
            codes = order[pos]
        else:
            classes, codes = np.unique(labelled, return_inverse=True)
        y_enc = np.full(n, -1, dtype=np.int64)
        y_enc[~unl] = codes
        return classes, y_enc, is_target

    # ---------------------------------------------------------------- fitting
    def check_data(self, X, y=None):
        # targets are encoded (label, domain) pairs; classes_ set in partial_fit
        pass

    def partial_fit(self, X, y=None, classes=None, sample_domain=None, **fit_params):
        """Fit (more) epochs; ``sample_domain`` as in :meth:`fit`.

        ``fit(X, y, sample_domain=...)`` (skorch's ``fit``) re-initialises
        the net and ends here; skorch hands extra fit arguments on as
        ``fit_params``, and ``sample_domain`` is taken out of them and stored
        in the dataset, so every batch knows each sample's domain.
        """
        validate_parameter_constraints(
            self._cdan_parameter_constraints,
            {k: getattr(self, k) for k in self._cdan_parameter_constraints},
            caller_name=type(self).__name__,
        )
        unexpected = sorted(set(fit_params) - {"_routing_method"})
        if unexpected:
            raise TypeError(
                f"{type(self).__name__}.fit got unexpected fit parameter(s) "
                f"{unexpected} (sample_weight is not supported; use "
                "criterion__weight for class weights)."
            )
        fresh = getattr(self, "_fresh_init_", False) or not self.initialized_
        if not fresh and getattr(self, "_spec_", None) is not None:
            Xc = self._check_X(X, reset=False)
            known = self.classes_
        else:
            Xc = self._check_X(X, reset=True)
            known = None
        classes_, y_enc, is_target = self._encode_targets(
            y, sample_domain, len(Xc), known_classes=known
        )
        self.classes_inferred_ = classes_
        n_classes = len(self.classes_)
        self.adversarial_ = bool(
            self.adaptation != "none" and is_target.any() and (~is_target).any()
        )
        if fresh:
            rs = self.random_state
            if rs is None:
                self._seed_base_ = None
            elif isinstance(rs, numbers.Integral):
                self._seed_base_ = int(rs)
            else:
                self._seed_base_ = int(check_random_state(rs).randint(2**31 - 1))
        if not self.initialized_:
            self.initialize()
        spec = (n_classes, self.input_shape_)
        if fresh or getattr(self, "_spec_", None) != spec:
            self._spec_ = spec
            self._rebuild()
        self._fresh_init_ = False
        dataset = DomainDataset(
            Xc, y_enc, is_target, augment=self.augment, random_state=self._seed(5)
        )
        return super().partial_fit(dataset, None, classes=classes, **fit_params)

    def fit_loop(self, X, y=None, epochs=None, **fit_params):
        with self._rng(self._seed(2)):
            seed = self._seed(3)
            self._disc_seed_ = (
                int(torch.randint(0, 2**62, (1,))) if seed is None else seed
            )
            return super().fit_loop(X, y, epochs, **fit_params)

    def get_dataset(self, X, y=None):
        if isinstance(X, (DomainDataset, Subset)):
            return X
        if isinstance(X, torch.utils.data.Dataset):
            return super().get_dataset(X, y)
        return DomainDataset(X, y)

    def get_iterator(self, dataset, training=False):
        is_target = _is_target_of(dataset) if training else None
        if is_target is None:
            loader = super().get_iterator(dataset, training=training)
            if not training and getattr(loader, "generator", None) is None:
                # a loader seeds its iteration from torch's global generator
                # unless it has its own: inference leaves the global one be
                loader.generator = torch.Generator().manual_seed(0)
            return loader
        kwargs = self.get_params_for("iterator_train")
        batch_size = kwargs.pop("batch_size", self.batch_size)
        seed = self._seed(4)
        if seed is None:
            seed = int(torch.randint(0, 2**62, (1,)))
        loader = make_domain_loader(
            dataset, batch_size, random_state=seed, is_target=is_target, **kwargs
        )
        epochs = self.max_epochs
        self._step_ = 0
        self._total_steps_ = max(1, epochs * len(loader))
        return loader

    def _current_coefficient(self):
        if self.reversal_coefficient == "warmup":
            p = getattr(self, "_step_", 0) / getattr(self, "_total_steps_", 1)
            return grl_coefficient(p, self.reversal_alpha)
        return float(self.reversal_coefficient)

    def get_loss(self, y_pred, y_true, X=None, training=False):
        """Classification loss on the labelled samples (source and, in
        supervised transfer, target) plus ``trade_off`` times the domain
        adversarial loss when ``y_pred`` carries the discriminator's output
        (a ``(logits, features, domain_logits)`` tuple)."""
        y_true = to_tensor(y_true, device=self.device)
        if y_true.dim() == 2:
            labels, is_target = y_true[:, 0], y_true[:, 1].bool()
        else:
            labels, is_target = y_true, None
        domain_logits = None
        if isinstance(y_pred, tuple):
            logits, _, domain_logits = y_pred
        else:
            logits = y_pred
        lab = labels >= 0
        if bool(lab.any()):
            cls = self.criterion_(logits[lab], labels[lab])
        else:
            cls = logits.sum() * 0.0
        parts = {"cls_loss": float(cls.detach())}
        total = cls
        if domain_logits is not None:
            w = (
                entropy_weights(logits, is_target)
                if self.entropy_conditioning
                else None
            )
            adv = cdan_loss(domain_logits, is_target, w)
            total = total + self.trade_off * adv
            parts["disc_loss"] = float(adv.detach())
            parts["domain_acc"] = float(domain_accuracy(domain_logits, is_target))
        self._loss_parts_ = parts
        return total

    def train_step_single(self, batch, **fit_params):
        """One step: features and logits of the mixed batch, the
        discriminator on ``T(f, g)`` behind the reversal layer (its dropout on
        a private, seeded RNG stream), loss, backward."""
        self._set_training(True)
        Xi, yi = unpack_data(batch)
        x = to_tensor(Xi, device=self.device)
        yt = to_tensor(yi, device=self.device)
        is_target = yt[:, 1].bool() if yt.dim() == 2 else None
        adversarial = (
            self.adversarial_
            and is_target is not None
            and bool(is_target.any())
            and bool((~is_target).any())
        )
        coeff = self._current_coefficient()
        module = self.module_
        f = module.features(x)
        logits = module.classifier(f)
        if adversarial:
            step = getattr(self, "_step_", 0)
            with self._rng((self._disc_seed_ + step) % (2**63 - 1)):
                d_logits = module.discriminate(f, logits, coeff)
            y_pred = (logits, f, d_logits)
        else:
            y_pred = logits
        loss = self.get_loss(y_pred, yt, X=Xi, training=True)
        loss.backward()
        self._step_ = getattr(self, "_step_", 0) + 1
        parts = dict(self._loss_parts_)
        if adversarial:
            parts["grl_coeff"] = coeff
        for key, val in parts.items():
            self.history.record_batch(key, val)
        return {"loss": loss, "y_pred": logits}

    def on_epoch_end(self, net, dataset_train=None, dataset_valid=None, **kwargs):
        batches = [b for b in self.history[-1]["batches"] if "train_batch_size" in b]
        for key in _EPOCH_KEYS:
            vals = [(b[key], b["train_batch_size"]) for b in batches if key in b]
            if not vals:
                continue
            v, w = np.array(vals, dtype=float).T
            name = key if key == "grl_coeff" else "train_" + key
            self.history.record(name, float(np.average(v, weights=w)))

    # ------------------------------------------------------------- inference
    def _check_fitted_cdan(self):
        self.check_is_fitted(["module_", "input_shape_"])

    def predict_proba(self, X, vote=None):
        """Class probabilities (softmax of the logits) of any samples.

        ``vote``: average over the rotations of a lazy grid container
        (``None``: the ``vote`` parameter).
        """
        self._check_fitted_cdan()
        Xc = self._check_X(X, reset=False)
        vote = self.vote if vote is None else vote
        n_rot = int(getattr(Xc, "n_rotations", 1)) if _is_grid_source(Xc) else 1
        return rotation_vote(
            super().predict_proba,
            lambda r: DomainDataset(Xc, rotation=r),
            n_rot if vote and n_rot > 1 else 1,
        )

    def predict(self, X, vote=None):
        """Class labels (from ``classes_``) of any samples."""
        proba = self.predict_proba(X, vote=vote)
        return self.classes_[np.argmax(proba, axis=1)]

    def _evaluate_batches(self, X, fn):
        """``fn`` (tensor in, tensor out) of each batch of ``X`` in evaluation
        mode, without gradients; a list of NumPy arrays."""
        self._check_fitted_cdan()
        Xc = self._check_X(X, reset=False)
        iterator = self.get_iterator(self.get_dataset(Xc), training=False)
        self._set_training(False)
        out = []
        with torch.no_grad():
            for batch in iterator:
                xb, _ = unpack_data(batch)
                out.append(to_numpy(fn(to_tensor(xb, self.device))))
        return out

    def transform(self, X):
        """The adapted features ``f = F(x)``, shape ``(n, d)``."""
        out = self._evaluate_batches(X, lambda xb: self.module_.features(xb))
        n_feat = self.module_.n_features
        return np.concatenate(out, 0) if out else np.empty((0, n_feat), np.float32)

    def domain_proba(self, X):
        """The discriminator's probability that each sample is target."""

        def target_proba(xb):
            f = self.module_.features(xb)
            d = self.module_.discriminate(f, self.module_.classifier(f), 0.0)
            return torch.sigmoid(d)

        out = self._evaluate_batches(X, target_proba)
        return np.concatenate(out, 0) if out else np.empty(0, np.float32)

    def get_feature_names_out(self, input_features=None):
        """Names of the :meth:`transform` columns."""
        self._check_fitted_cdan()
        prefix = type(self).__name__.lower()
        return np.asarray(
            [f"{prefix}{i}" for i in range(self.module_.n_features)], dtype=object
        )
