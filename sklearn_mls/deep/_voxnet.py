"""VoxNet as a skorch classifier and feature extractor: :class:`VoxNetFeaturizer`.

Pieces, kept apart: the torch modules are in :mod:`._modules`, the datasets
with on-the-fly rotation augmentation in :mod:`._data`, the loss is
``torch.nn.CrossEntropyLoss`` (class-weighted on request); this module holds
the net class only. It customises skorch through its documented hooks
(``check_data``, ``initialize_module`` / ``initialize_criterion``,
``get_dataset``, ``get_split_datasets``, ``get_iterator``) and never
overrides ``fit``.
"""

from __future__ import annotations

import inspect
import numbers
from contextlib import contextmanager

import numpy as np
import scipy.sparse as sp
import torch
from sklearn.base import ClassNamePrefixFeaturesOutMixin, TransformerMixin
from sklearn.utils import check_random_state
from sklearn.utils.multiclass import check_classification_targets
from sklearn.utils.validation import column_or_1d
from skorch import NeuralNetClassifier
from skorch.callbacks import EarlyStopping, EpochScoring
from skorch.utils import is_dataset, to_device
from torch.utils.data import DataLoader, Subset

from ._data import VoxelDataset, as_grid_source, rotation_vote, voxel_collate
from ._device import resolve_device
from ._modules import VoxNetModule

__all__ = ["VoxNetFeaturizer"]


class _EarlyStopping(EarlyStopping):
    """skorch's EarlyStopping that stands aside when there is no validation
    set (tiny data or ``train_split=None``) instead of failing."""

    def on_epoch_end(self, net, **kwargs):
        if self.monitor not in net.history[-1]:
            return
        super().on_epoch_end(net, **kwargs)


def _valid_accuracy(net, X, y):
    """Accuracy on the (unrotated, encoded) validation set; scored on the
    cached forward pass of the validation step."""
    ds = X if is_dataset(X) else VoxelDataset(X)
    proba = NeuralNetClassifier.predict_proba(net, ds)
    return float(np.mean(proba.argmax(axis=1) == np.asarray(y)))


@contextmanager
def _torch_threads(n):
    if n is None:
        yield
        return
    old = torch.get_num_threads()
    torch.set_num_threads(max(1, int(n)))
    try:
        yield
    finally:
        torch.set_num_threads(old)


def _accepts(module_cls, name):
    try:
        sig = inspect.signature(module_cls)
    except (TypeError, ValueError):
        return False
    return name in sig.parameters or any(
        p.kind is inspect.Parameter.VAR_KEYWORD for p in sig.parameters.values()
    )


class VoxNetFeaturizer(
    ClassNamePrefixFeaturesOutMixin, TransformerMixin, NeuralNetClassifier
):
    """VoxNet 3-D CNN on occupancy grids: a classifier and a 128-d featurizer.

    A skorch :class:`~skorch.NeuralNetClassifier` with the thesis' VoxNet
    (:class:`~sklearn_mls.deep.VoxNetModule`: Conv3d 32 x 5^3 stride 2,
    Conv3d 32 x 3^3, max-pool 2, fully connected 128, output K; dropout 0.2,
    0.3, 0.4) and training defaults (Adam, lr 0.0008, batch 32, early
    stopping on the validation loss). ``predict`` / ``predict_proba``
    classify; ``transform`` returns the 128 fully connected activations (the
    features :class:`~sklearn_mls.MultiClassTrAdaBoostClassifier` boosts on).

    Parameters
    ----------
    module : torch module class or instance, default=VoxNetModule
        Must return logits; ``transform`` uses its ``features`` submodule.
        The keyword arguments ``n_classes``, ``grid_size`` and
        ``in_channels`` are set from the data when the module accepts them;
        the others are passed as ``module__<name>`` (e.g.
        ``module__n_filters=16``, ``module__dropout=0.5``).
    criterion : torch loss class, default=torch.nn.CrossEntropyLoss
    optimizer : torch optimizer class, default=torch.optim.Adam
    lr : float, default=0.0008
    max_epochs : int, default=8
        With rotation augmentation ``"all"`` one epoch visits every rotated
        copy of every training sample once.
    batch_size : int, default=32
    train_split : float, int, callable or None, default=0.2
        Internal validation split for early stopping and the epoch table: a
        fraction (stratified when every class has 2 samples or more), an
        int ``k`` (a fraction ``1 / k``), a skorch-style callable
        ``(dataset, y) -> (train, valid)``, or None (no validation, no early
        stopping). Validation samples are never rotated (no rotated copy of
        a validation sample is trained on).
    early_stopping : bool, default=True
        Stop when the validation loss has not improved for ``patience``
        epochs and restore the best epoch's weights.
    patience : int, default=3
    class_weight : "balanced", dict or None, default=None
        Weights of the cross-entropy per class (``"balanced"``:
        ``n / (K * n_k)`` over the training labels).
    augment : {"all", "random", "none"}, default="all"
        Rotation augmentation when ``X`` is a
        :class:`~sklearn_mls._voxel.LazyVoxelGrids` with ``n_rotations > 1``
        (from ``VoxelGridTransformer(n_rotations=...)``): ``"all"`` trains on
        every rotated copy each epoch (dataset item ``k`` = sample ``k % n``,
        rotation ``k // n``), ``"random"`` on one random rotation per sample
        per epoch. Copies are voxelised per batch from the points. Input
        without rotations is never augmented.
    vote : bool, default=False
        Test-time voting: ``predict`` / ``predict_proba`` average the class
        probabilities over the ``n_rotations`` rotations of lazy input.
        Overridden per call by ``predict(X, vote=...)``.
    random_state : int, RandomState or None, default=None
        Seeds the weights' initialisation, dropout (torch's global generator,
        seeded at the start of ``fit``), the shuffling (a private
        generator), the validation split and the random rotations: CPU runs
        are repeatable.
    n_threads : int, default=None
        torch intra-op CPU threads while this net trains, predicts or
        transforms (torch's global setting is restored afterwards); None
        leaves torch's setting. On a small shared machine 1 thread avoids
        OpenMP spin-wait oversubscription.
    device : str, default="cpu"
        ``"cuda"`` trains on the GPU; without one, ``fit`` warns and sets
        ``device="cpu"`` (as skorch does when it loads a CUDA net there).
    verbose : int, default=0
        1 prints skorch's epoch table.
    **kwargs
        Other skorch parameters (``callbacks``, ``iterator_train__*``,
        ``module__*``, ``optimizer__*``, ``classes``, ``warm_start`` ...).

    Attributes
    ----------
    classes_ : ndarray of shape (n_classes,)
    grid_shape_ : tuple (C, G, G, G)
        Input grid shape of the network.
    n_features_in_ : int
        Only for 2-D input (flattened grids).
    class_weight_ : ndarray or None
    module_ : torch module
    history_ : skorch History

    Notes
    -----
    Input ``X`` (see :mod:`sklearn_mls.deep._data`): grids ``(n, C, G, G,
    G)`` or ``(n, G, G, G)``; flattened grids ``(n, G^3)``, reshaped in C
    order; any other 2-D ``(n, f)`` is zero-padded to the next cube and, when
    smaller, to 12^3 (VoxNet's smallest input), so any feature matrix is
    accepted; or the lazy / sparse containers of
    :class:`~sklearn_mls.VoxelGridTransformer`.

    Thesis-sized training (8 epochs x 5,000 batches of 32 on 32^3 grids,
    18 rotations) is meant for a GPU: ``device="cuda"``.

    Examples
    --------
    >>> import numpy as np
    >>> from sklearn_mls.deep import VoxNetFeaturizer
    >>> rng = np.random.default_rng(0)
    >>> X = (rng.random((40, 1, 12, 12, 12)) > 0.8).astype(np.float32)
    >>> y = np.repeat(["car", "tree"], 20)
    >>> net = VoxNetFeaturizer(max_epochs=2, random_state=0).fit(X, y)
    >>> net.predict(X[:3]).shape, net.transform(X[:3]).shape
    ((3,), (3, 128))
    """

    def __init__(
        self,
        module=VoxNetModule,
        *,
        criterion=torch.nn.CrossEntropyLoss,
        optimizer=torch.optim.Adam,
        lr=0.0008,
        max_epochs=8,
        batch_size=32,
        train_split=0.2,
        early_stopping=True,
        patience=3,
        class_weight=None,
        augment="all",
        vote=False,
        random_state=None,
        n_threads=None,
        device="cpu",
        verbose=0,
        iterator_train=DataLoader,
        iterator_valid=DataLoader,
        dataset=VoxelDataset,
        callbacks=None,
        warm_start=False,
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
            iterator_train=iterator_train,
            iterator_valid=iterator_valid,
            dataset=dataset,
            callbacks=callbacks,
            warm_start=warm_start,
            device=device,
            verbose=verbose,
            **kwargs,
        )
        self.early_stopping = early_stopping
        self.patience = patience
        self.class_weight = class_weight
        self.augment = augment
        self.vote = vote
        self.random_state = random_state
        self.n_threads = n_threads

    # ----------------------------------------------------------- callbacks
    @property
    def _default_callbacks(self):
        cbs = [
            (name, cb) for name, cb in super()._default_callbacks if name != "valid_acc"
        ]
        cbs.insert(
            -1,
            (
                "valid_acc",
                EpochScoring(_valid_accuracy, name="valid_acc", lower_is_better=False),
            ),
        )
        if self.early_stopping:
            cbs.insert(
                -1,
                (
                    "early_stopping",
                    _EarlyStopping(
                        monitor="valid_loss", patience=self.patience, load_best=True
                    ),
                ),
            )
        return cbs

    # ------------------------------------------------------------- seeding
    def _seed(self, offset=0):
        if self.random_state is None:
            return None
        if isinstance(self.random_state, numbers.Integral):
            base = int(self.random_state)
        else:
            # a RandomState: draw once per fit, kept for this fit's pieces
            base = getattr(self, "seed_", None)
            if base is None:
                base = int(check_random_state(self.random_state).randint(2**31 - 1))
        return (base + 7919 * offset) % (2**31 - 1)

    # --------------------------------------------------------------- module
    def _data_module_kwargs(self):
        data = getattr(self, "module_data_kwargs_", None)
        if data is None:
            data = {}
            if self.classes is not None and len(self.classes):
                data["n_classes"] = len(self.classes)
        module = self.module
        if isinstance(module, torch.nn.Module):
            return {}
        return {k: v for k, v in data.items() if _accepts(module, k)}

    def initialize_module(self):
        """Build the module with the data-derived ``n_classes``, ``grid_size``
        and ``in_channels``; seeded under ``random_state``."""
        kwargs = self.get_params_for("module")
        kwargs.update(self._data_module_kwargs())
        seed = self._seed(0)
        if seed is not None:
            torch.manual_seed(seed)
        self.module_ = self.initialized_instance(self.module, kwargs)
        return self

    def initialize_criterion(self):
        """Cross-entropy, class-weighted when ``class_weight`` is set."""
        kwargs = self.get_params_for("criterion")
        w = getattr(self, "class_weight_", None)
        if w is not None and "weight" not in kwargs:
            kwargs["weight"] = torch.as_tensor(w, dtype=torch.float32)
        self.criterion_ = self.initialized_instance(self.criterion, kwargs)
        return self

    # ----------------------------------------------------------------- data
    def _expected_grid_shape(self):
        shape = getattr(self, "grid_shape_", None)
        if shape is not None:
            return shape
        feats = getattr(getattr(self, "module_", None), "features", None)
        if feats is not None and hasattr(feats, "grid_size"):
            g = feats.grid_size
            return (getattr(feats, "in_channels", 1), g, g, g)
        return None

    def _validate_X(self, X, reset):
        if isinstance(X, VoxelDataset):
            return X.X
        if not (hasattr(X, "batch") and hasattr(X, "grid_shape")):
            if sp.issparse(X):
                raise TypeError(
                    f"Sparse data was passed for {type(self).__name__}, but dense "
                    "data is required: sparse input is not supported. Use "
                    "'.toarray()', or VoxelGridTransformer(output='sparse')."
                )
            if isinstance(X, torch.Tensor):
                X = X.detach().cpu().numpy()
            X = np.asarray(X) if not hasattr(X, "__array__") else np.asarray(X)
            if np.iscomplexobj(X):
                raise ValueError("Complex data not supported.")
            if X.dtype == object:
                X = X.astype(np.float64)
            if X.ndim < 2:
                raise ValueError(
                    f"Expected 2D array or voxel grids, got {X.ndim}D array instead. "
                    "Reshape your data: flat grids as (n_samples, n_voxels)."
                )
            if X.shape[0] == 0:
                raise ValueError(
                    f"Found array with 0 sample(s) (shape={X.shape}) while a minimum "
                    "of 1 is required."
                )
            if X.ndim == 2:
                if X.shape[1] == 0:
                    raise ValueError(
                        f"Found array with 0 feature(s) (shape={X.shape}) while a "
                        "minimum of 1 is required."
                    )
                if reset:
                    self.n_features_in_ = X.shape[1]
                elif (
                    hasattr(self, "n_features_in_")
                    and X.shape[1] != self.n_features_in_
                ):
                    raise ValueError(
                        f"X has {X.shape[1]} features, but {type(self).__name__} "
                        f"is expecting {self.n_features_in_} features as input."
                    )
            elif reset and hasattr(self, "n_features_in_"):
                del self.n_features_in_
        src = as_grid_source(X)
        if reset:
            self.grid_shape_ = tuple(src.grid_shape)
        else:
            expected = self._expected_grid_shape()
            if expected is not None and tuple(src.grid_shape) != tuple(expected):
                raise ValueError(
                    f"X holds grids of shape {tuple(src.grid_shape)}, but "
                    f"{type(self).__name__} was fitted on {tuple(expected)}."
                )
        return src

    def _encode_y(self, y):
        """Positions of ``y`` in :attr:`classes_`, in the order given (a
        ``classes`` argument need not be sorted)."""
        classes = np.asarray(self.classes_)
        order = np.argsort(classes, kind="stable")
        pos = np.clip(np.searchsorted(classes[order], y), 0, len(classes) - 1)
        bad = classes[order][pos] != y
        if np.any(bad):
            raise ValueError(
                f"y contains labels not in classes_: {np.unique(y[bad])[:5]!r}."
            )
        return order[pos].astype(np.int64)

    def initialize(self):
        """skorch's ``initialize``; the next training call re-reads the data
        shape (``fit`` and a first ``partial_fit``); ``device="cuda"`` falls
        back to the CPU, with a warning, when torch sees no GPU."""
        resolve_device(self)
        super().initialize()
        self._reset_data_ = True
        return self

    def check_data(self, X, y=None):
        """No-op: the data are validated in :meth:`on_train_begin`, before the
        callbacks see them."""

    def on_train_begin(self, net, X=None, y=None, **kwargs):
        """Validate ``X`` and ``y`` at the start of training; derive the
        module's data-dependent arguments and (re)build it when they change."""
        if y is None:
            raise ValueError(
                f"{type(self).__name__} requires y to be passed, but the target y "
                "is None."
            )
        if is_dataset(X):
            raise TypeError(
                f"{type(self).__name__} takes arrays or voxel grid containers, "
                "not a torch Dataset."
            )
        reset = getattr(self, "_reset_data_", True)
        src = self._validate_X(X, reset=reset)
        y = column_or_1d(y, warn=True)
        if len(y) != len(src):
            raise ValueError(
                f"X has {len(src)} samples but y has {len(y)}: inconsistent numbers "
                "of samples."
            )
        check_classification_targets(y)
        if self.classes is None:
            self.classes_inferred_ = np.unique(y)
        y_enc = self._encode_y(y)
        k = len(self.classes_)
        cw = self.class_weight
        if cw is None:
            self.class_weight_ = None
        elif isinstance(cw, str):
            if cw != "balanced":
                raise ValueError(
                    f"class_weight must be 'balanced', a dict or None, got {cw!r}."
                )
            counts = np.bincount(y_enc, minlength=k).astype(np.float64)
            w = np.zeros(k)
            w[counts > 0] = len(y_enc) / (np.count_nonzero(counts) * counts[counts > 0])
            self.class_weight_ = w
        elif isinstance(cw, dict):
            self.class_weight_ = np.array(
                [float(cw.get(c, 1.0)) for c in self.classes_]
            )
        else:
            raise ValueError(
                f"class_weight must be 'balanced', a dict or None, got {cw!r}."
            )
        if self.augment not in ("all", "random", "none"):
            raise ValueError(
                f"augment must be 'all', 'random' or 'none', got {self.augment!r}."
            )
        if isinstance(self.random_state, np.random.RandomState):
            self.seed_ = int(self.random_state.randint(2**31 - 1))
        data_kwargs = {
            "n_classes": k,
            "grid_size": int(src.grid_shape[1]),
            "in_channels": int(src.grid_shape[0]),
        }
        rebuild = data_kwargs != getattr(self, "module_data_kwargs_", None)
        self.module_data_kwargs_ = data_kwargs
        self.initialize_criterion()
        self.criterion_ = to_device(self.criterion_, self.device)
        if rebuild:
            self.initialize_module()
            self.module_ = to_device(self.module_, self.device)
            self.initialize_optimizer()
        seed = self._seed(1)
        if seed is not None:
            torch.manual_seed(seed)
        self._fit_cache_ = (src, y_enc)
        self._reset_data_ = False
        if self.n_threads is not None:
            self._threads_before_ = torch.get_num_threads()
            torch.set_num_threads(max(1, int(self.n_threads)))

    def on_train_end(self, net, X=None, y=None, **kwargs):
        """Restore torch's thread setting (see ``n_threads``)."""
        old = getattr(self, "_threads_before_", None)
        if old is not None:
            torch.set_num_threads(old)
            self._threads_before_ = None

    def fit_loop(self, X, y=None, epochs=None, **fit_params):
        """skorch's training loop; torch's thread setting is restored also
        when training raises (skorch then skips ``on_train_end``)."""
        try:
            return super().fit_loop(X, y, epochs=epochs, **fit_params)
        finally:
            self.on_train_end(self)

    def get_dataset(self, X, y=None):
        """A :class:`~sklearn_mls.deep._data.VoxelDataset` over ``X``."""
        if is_dataset(X):
            return X
        src = self._validate_X(X, reset=False)
        y_enc = None if y is None else self._encode_y(column_or_1d(y))
        return VoxelDataset(src, y_enc)

    def _split_indices(self, y_enc):
        n = len(y_enc)
        ts = self.train_split
        if isinstance(ts, numbers.Integral) and not isinstance(ts, bool) and ts > 1:
            frac = 1.0 / ts
        elif isinstance(ts, numbers.Real) and not isinstance(ts, bool):
            frac = float(ts)
            if not 0.0 < frac < 1.0:
                raise ValueError(f"train_split must be in (0, 1), got {ts!r}.")
        else:
            raise ValueError(
                "train_split must be a fraction, an int > 1, a callable or None, "
                f"got {ts!r}."
            )
        n_valid = int(round(frac * n))
        if n < 4 or n_valid < 1 or n - n_valid < 1:
            return np.arange(n), None
        rng = np.random.default_rng(self._seed(2))
        counts = np.bincount(y_enc)
        if counts[counts > 0].min() >= 2 and n_valid >= np.count_nonzero(counts):
            from sklearn.model_selection import StratifiedShuffleSplit

            sss = StratifiedShuffleSplit(
                1, test_size=n_valid, random_state=int(rng.integers(2**31 - 1))
            )
            tr, va = next(sss.split(np.zeros(n), y_enc))
            return np.sort(tr), np.sort(va)
        perm = rng.permutation(n)
        return np.sort(perm[n_valid:]), np.sort(perm[:n_valid])

    def get_split_datasets(self, X, y=None, **fit_params):
        """Split the *samples* into train / validation, then augment the
        training part only (rotated copies of one object never straddle the
        split)."""
        cache = getattr(self, "_fit_cache_", None)
        if cache is not None:
            src, y_enc = cache
            self._fit_cache_ = None
        else:
            src = self._validate_X(X, reset=False)
            y_enc = self._encode_y(column_or_1d(y))
        aug = self.augment if src.n_rotations > 1 else "none"
        ts = self.train_split
        if ts is None or ts is False:
            tr, va = np.arange(len(src)), None
        elif callable(ts):
            ds_tr, ds_va = ts(VoxelDataset(src, y_enc), y_enc, **fit_params)
            tr = np.asarray(ds_tr.indices) if isinstance(ds_tr, Subset) else None
            va = (
                np.asarray(ds_va.indices)
                if isinstance(ds_va, Subset)
                else (None if ds_va is None else ds_va)
            )
            if tr is None:
                return ds_tr, ds_va
        else:
            tr, va = self._split_indices(y_enc)
        dataset_train = VoxelDataset(
            src[tr], y_enc[tr], augment=aug, random_state=self._seed(3)
        )
        dataset_valid = None if va is None else VoxelDataset(src[va], y_enc[va])
        return dataset_train, dataset_valid

    def get_iterator(self, dataset, training=False):
        """skorch's iterator; training shuffles (seeded under
        ``random_state``) unless ``iterator_train__shuffle`` says otherwise."""
        if training:
            kwargs = self.get_params_for("iterator_train")
            iterator = self.iterator_train
            kwargs.setdefault("shuffle", True)
            seed = self._seed(4)
            if (
                seed is not None
                and "generator" not in kwargs
                and iterator is DataLoader
            ):
                kwargs["generator"] = torch.Generator().manual_seed(seed)
        else:
            kwargs = self.get_params_for("iterator_valid")
            iterator = self.iterator_valid
        kwargs.setdefault("batch_size", self.batch_size)
        if iterator is DataLoader:
            kwargs.setdefault("collate_fn", voxel_collate)
        if kwargs["batch_size"] == -1:
            kwargs["batch_size"] = len(dataset)
        return iterator(dataset, **kwargs)

    # ------------------------------------------------------------ inference
    def predict_proba(self, X, vote=None):
        """Class probabilities ``(n, n_classes)``.

        Parameters
        ----------
        X : grids (see the class notes)
        vote : bool, default=None
            Average over the ``n_rotations`` rotations of lazy input (soft
            voting); None uses the ``vote`` parameter.
        """
        self.check_is_fitted()
        src = self._validate_X(X, reset=False)
        vote = self.vote if vote is None else vote
        n_rot = src.n_rotations if vote else 1
        with _torch_threads(self.n_threads):
            return rotation_vote(
                super().predict_proba, lambda r: VoxelDataset(src, rotation=r), n_rot
            )

    def predict(self, X, vote=None):
        """Class labels ``(n,)`` (``classes_`` entries); see :meth:`predict_proba`."""
        self.check_is_fitted()
        return self.classes_[self.predict_proba(X, vote=vote).argmax(axis=1)]

    def transform(self, X):
        """The fully connected (128-d by default) activations, eval mode.

        Parameters
        ----------
        X : grids (see the class notes); lazy input at rotation 0.

        Returns
        -------
        ndarray of float32, shape (n, module.features.out_features)
        """
        self.check_is_fitted()
        src = self._validate_X(X, reset=False)
        feats = getattr(self.module_, "features", None)
        if feats is None:
            raise AttributeError(
                f"{type(self).__name__}.transform needs a module with a `features` "
                f"submodule; {type(self.module_).__name__} has none."
            )
        self._set_training(False)
        out = []
        with torch.no_grad(), _torch_threads(self.n_threads):
            for xb, _ in self.get_iterator(VoxelDataset(src), training=False):
                out.append(feats(to_device(xb, self.device)).cpu().numpy())
        return np.concatenate(out, axis=0).astype(np.float32, copy=False)

    def fit_transform(self, X, y=None, **fit_params):
        """Fit, then return ``transform(X)``."""
        return self.fit(X, y, **fit_params).transform(X)

    @property
    def _n_features_out(self):
        feats = getattr(getattr(self, "module_", None), "features", None)
        return int(getattr(feats, "out_features", 0))

    def _get_param_names(self):
        # skorch lists every public attribute; its private bookkeeping
        # (``_params_to_validate``) is no parameter.
        return [k for k in super()._get_param_names() if not k.startswith("_")]

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.non_deterministic = False
        tags.input_tags.allow_nan = False
        tags.transformer_tags.preserves_dtype = ["float32"]
        return tags
