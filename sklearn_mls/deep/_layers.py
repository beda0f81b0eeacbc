"""Torch building blocks of CDAN (Long et al., 2018, "Conditional Adversarial
Domain Adaptation"), as used in the thesis' Chapter 5.

- :func:`grl_coefficient` and :class:`GradientReversal`: identity forward,
  gradient multiplied by ``-coefficient`` backward.
- :class:`MultilinearMap` (``h = g (x) f``, the flattened outer product) and
  :class:`RandomizedMultilinearMap` (``h = (f R_f) * (g R_g) / sqrt(d)`` with
  fixed random matrices, used when ``dim(f) * K`` is large).
- :class:`DomainDiscriminator`: ``in -> 1024 -> 1024 -> 1`` with ReLU and
  dropout, returning logits (trained with ``BCEWithLogits``).
- :class:`MLPFeatures`: a small fully connected feature extractor for tabular
  (2-D) input, a drop-in replacement of
  :class:`~sklearn_mls.deep.VoxNetFeatures`.
- :class:`CDANModule`: features + linear classifier + conditioning map +
  discriminator, the module a :class:`~sklearn_mls.CDANClassifier` trains.
"""

from __future__ import annotations

import math

import torch
from torch import nn

__all__ = [
    "CDANModule",
    "DomainDiscriminator",
    "GradientReversal",
    "MLPFeatures",
    "MultilinearMap",
    "RandomizedMultilinearMap",
    "grl_coefficient",
    "grad_reverse",
]


def grl_coefficient(progress, alpha=10.0, high=1.0):
    """Warm-up of the reversal coefficient: ``high * (2 / (1 + exp(-alpha p)) - 1)``.

    Parameters
    ----------
    progress : float
        Training progress ``p`` in ``[0, 1]`` (clipped).
    alpha : float, default=10.0
    high : float, default=1.0
        The coefficient reached at ``p -> infinity``.

    Examples
    --------
    >>> from sklearn_mls.deep._layers import grl_coefficient
    >>> grl_coefficient(0.0), round(grl_coefficient(1.0), 4)
    (0.0, 0.9999)
    """
    p = min(max(float(progress), 0.0), 1.0)
    return float(high) * (2.0 / (1.0 + math.exp(-float(alpha) * p)) - 1.0)


class _GradReverse(torch.autograd.Function):
    @staticmethod
    def forward(ctx, x, coeff):
        ctx.coeff = float(coeff)
        return x.view_as(x)

    @staticmethod
    def backward(ctx, grad_output):
        return grad_output.neg() * ctx.coeff, None


def grad_reverse(x, coeff=1.0):
    """Identity in the forward pass, gradient times ``-coeff`` backward."""
    return _GradReverse.apply(x, coeff)


class GradientReversal(nn.Module):
    """Gradient reversal layer; set ``coeff`` before each step.

    Examples
    --------
    >>> import torch
    >>> from sklearn_mls.deep._layers import GradientReversal
    >>> x = torch.ones(2, requires_grad=True)
    >>> GradientReversal(coeff=0.5)(x).sum().backward()
    >>> x.grad.tolist()
    [-0.5, -0.5]
    """

    def __init__(self, coeff=1.0):
        super().__init__()
        self.coeff = float(coeff)

    def forward(self, x):
        return grad_reverse(x, self.coeff)

    def extra_repr(self):
        return f"coeff={self.coeff}"


class MultilinearMap(nn.Module):
    """``h = vec(g f^T)``: the outer product of predictions ``g`` (n, K) and
    features ``f`` (n, d), flattened to ``(n, K * d)``."""

    def __init__(self, n_features, n_classes):
        super().__init__()
        self.n_features = int(n_features)
        self.n_classes = int(n_classes)
        self.out_features = self.n_features * self.n_classes

    def forward(self, f, g):
        return torch.bmm(g.unsqueeze(2), f.unsqueeze(1)).reshape(f.shape[0], -1)


class RandomizedMultilinearMap(nn.Module):
    """``h = (f R_f) * (g R_g) / sqrt(d)`` with fixed Gaussian ``R_f`` (d_f, d)
    and ``R_g`` (K, d), drawn once at construction and stored as buffers (they
    are saved with the weights and never trained).

    Parameters
    ----------
    n_features, n_classes : int
    out_features : int, default=1024
    generator : torch.Generator, optional
        Source of the random matrices (repeatable construction).
    """

    def __init__(self, n_features, n_classes, out_features=1024, generator=None):
        super().__init__()
        self.n_features = int(n_features)
        self.n_classes = int(n_classes)
        self.out_features = int(out_features)
        self.register_buffer(
            "R_f", torch.randn(self.n_features, self.out_features, generator=generator)
        )
        self.register_buffer(
            "R_g", torch.randn(self.n_classes, self.out_features, generator=generator)
        )

    def forward(self, f, g):
        return (f @ self.R_f) * (g @ self.R_g) / math.sqrt(self.out_features)


class DomainDiscriminator(nn.Module):
    """Domain classifier ``in -> hidden -> hidden -> 1`` (ReLU, dropout).

    Returns one logit per sample (``> 0``: target); train it with
    :class:`torch.nn.BCEWithLogitsLoss`. The thesis / CDAN size is
    ``hidden=1024``, ``dropout=0.5``.
    """

    def __init__(self, in_features, hidden=1024, dropout=0.5):
        super().__init__()
        self.in_features = int(in_features)
        self.net = nn.Sequential(
            nn.Linear(self.in_features, hidden),
            nn.ReLU(),
            nn.Dropout(dropout),
            nn.Linear(hidden, hidden),
            nn.ReLU(),
            nn.Dropout(dropout),
            nn.Linear(hidden, 1),
        )

    def forward(self, h):
        return self.net(h).squeeze(1)


class MLPFeatures(nn.Module):
    """Fully connected feature extractor for tabular input (n, in_features).

    Parameters
    ----------
    in_features : int
        Set from the training data by :class:`~sklearn_mls.CDANClassifier`
        when not given.
    hidden : tuple of int, default=(64, 64)
        Widths of the hidden layers; the last one is ``out_features``.
    dropout : float, default=0.0

    Examples
    --------
    >>> import torch
    >>> from sklearn_mls.deep._layers import MLPFeatures
    >>> MLPFeatures(5, hidden=(8, 4))(torch.zeros(3, 5)).shape
    torch.Size([3, 4])
    """

    def __init__(self, in_features, hidden=(64, 64), dropout=0.0):
        super().__init__()
        if isinstance(hidden, int):
            hidden = (hidden,)
        layers, d = [], int(in_features)
        for h in hidden:
            layers += [nn.Linear(d, int(h)), nn.ReLU()]
            if dropout:
                layers.append(nn.Dropout(float(dropout)))
            d = int(h)
        self.in_features = int(in_features)
        self.out_features = d
        self.net = nn.Sequential(*layers)

    def forward(self, x):
        if x.dtype != torch.float32:
            x = x.float()
        return self.net(x.reshape(x.shape[0], -1))


class _PendingModule(nn.Module):
    """Placeholder between ``initialize()`` and the first ``fit`` call, when
    the number of classes and the input shape are not known yet."""

    def __init__(self):
        super().__init__()
        self.placeholder = nn.Parameter(torch.zeros(1))

    def forward(self, x):  # pragma: no cover - never trained
        raise RuntimeError("CDANClassifier's module is built at fit time.")


class CDANModule(nn.Module):
    """Feature extractor + classifier + conditioning + domain discriminator.

    ``forward(x)`` returns the class logits (what skorch's ``predict_proba``
    uses); :meth:`adversarial_forward` returns logits, features and the
    discriminator's logits behind the gradient reversal layer.

    Parameters
    ----------
    features : nn.Module
        Maps a batch to ``(n, d)`` features.
    n_features : int
        ``d``.
    n_classes : int
    conditioning : {"multilinear", "randomized", "none"}
        ``"none"`` feeds ``f`` alone to the discriminator (DANN).
    randomized_dim : int, default=1024
    discriminator_hidden : int, default=1024
    discriminator_dropout : float, default=0.5
    generator : torch.Generator, optional
        For the random matrices of the randomized map.
    """

    def __init__(
        self,
        features,
        n_features,
        n_classes,
        conditioning="multilinear",
        randomized_dim=1024,
        discriminator_hidden=1024,
        discriminator_dropout=0.5,
        generator=None,
    ):
        super().__init__()
        self.features = features
        self.n_features = int(n_features)
        self.n_classes = int(n_classes)
        self.classifier = nn.Linear(self.n_features, self.n_classes)
        self.conditioning = conditioning
        if conditioning == "multilinear":
            self.map = MultilinearMap(self.n_features, self.n_classes)
            d_in = self.map.out_features
        elif conditioning == "randomized":
            self.map = RandomizedMultilinearMap(
                self.n_features, self.n_classes, randomized_dim, generator=generator
            )
            d_in = self.map.out_features
        else:
            self.map = None
            d_in = self.n_features
        self.grl = GradientReversal(0.0)
        self.discriminator = DomainDiscriminator(
            d_in, hidden=discriminator_hidden, dropout=discriminator_dropout
        )

    def forward(self, x):
        return self.classifier(self.features(x))

    def condition(self, f, logits):
        """The discriminator's input: ``T(f, g)`` with ``g`` detached."""
        if self.map is None:
            return f
        g = torch.softmax(logits, dim=1).detach()
        return self.map(f, g)

    def discriminate(self, f, logits, coeff):
        """Discriminator logits of ``T(f, g)`` behind the reversal layer."""
        self.grl.coeff = float(coeff)
        return self.discriminator(self.grl(self.condition(f, logits)))

    def adversarial_forward(self, x, coeff):
        """Return ``(class_logits, features, domain_logits)``."""
        f = self.features(x)
        logits = self.classifier(f)
        return logits, f, self.discriminate(f, logits, coeff)
