"""Losses of CDAN: the weighted domain-adversarial loss and CDAN+E's
entropy weights (Long et al., 2018; the thesis' Chapter 5)."""

from __future__ import annotations

import torch
from torch.nn import functional as F

__all__ = ["cdan_loss", "domain_accuracy", "entropy", "entropy_weights"]


def entropy(probas, eps=1e-12):
    """Shannon entropy ``H(g) = -sum_k g_k log g_k`` of each row of ``probas``."""
    return -(probas * torch.log(probas + eps)).sum(dim=1)


def entropy_weights(logits, is_target):
    """CDAN+E sample weights ``w = 1 + exp(-H(g))``, normalised per domain.

    Confident (low-entropy) samples weigh more. As in the authors' code, the
    weights of each domain are divided by their sum, so source and target
    contribute equally whatever their counts; the result sums to 2 when both
    domains are present (the loss divides by that sum). ``g`` is detached.

    Parameters
    ----------
    logits : tensor (n, K)
    is_target : bool tensor (n,)

    Returns
    -------
    weights : tensor (n,)
    """
    with torch.no_grad():
        w = 1.0 + torch.exp(-entropy(torch.softmax(logits, dim=1)))
        out = torch.zeros_like(w)
        for mask in (is_target, ~is_target):
            s = w[mask].sum()
            if s > 0:
                out[mask] = w[mask] / s
    return out


def cdan_loss(domain_logits, is_target, weights=None):
    """Binary cross-entropy of the domain discriminator (target = 1).

    Parameters
    ----------
    domain_logits : tensor (n,)
        The discriminator's logits of ``T(f, g)`` (behind the reversal layer).
    is_target : bool tensor (n,)
    weights : tensor (n,), optional
        CDAN+E weights (:func:`entropy_weights`); the loss is their weighted
        mean. ``None``: the plain mean (CDAN).

    Examples
    --------
    >>> import torch
    >>> from sklearn_mls.deep._losses import cdan_loss
    >>> round(float(cdan_loss(torch.zeros(4), torch.tensor([0, 0, 1, 1]).bool())), 4)
    0.6931
    """
    target = is_target.to(domain_logits.dtype)
    if weights is None:
        return F.binary_cross_entropy_with_logits(domain_logits, target)
    per = F.binary_cross_entropy_with_logits(domain_logits, target, reduction="none")
    return (weights * per).sum() / weights.sum().clamp_min(1e-12)


def domain_accuracy(domain_logits, is_target):
    """Fraction of samples whose domain the discriminator gets right."""
    with torch.no_grad():
        return ((domain_logits > 0) == is_target).float().mean()
