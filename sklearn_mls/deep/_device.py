"""Device choice of the nets: the GPU when asked for and present, else the CPU."""

from __future__ import annotations

import warnings

import torch

__all__ = ["resolve_device"]


def resolve_device(net):
    """Fall back to the CPU when ``net.device`` asks for CUDA and none is present.

    Nets train on the GPU when ``device="cuda"`` and one is
    present, on the CPU otherwise. Like skorch when it unpickles a CUDA net on
    a machine without one, the fallback warns and sets ``net.device`` to
    ``"cpu"``, since skorch moves every tensor to ``net.device``.
    """
    device = net.device
    if device is None:
        return
    try:
        kind = torch.device(device).type
    except (RuntimeError, TypeError) as exc:
        raise ValueError(
            f"{type(net).__name__}: device={device!r} is not a torch device ({exc})."
        ) from None
    if kind == "cuda" and not torch.cuda.is_available():
        warnings.warn(
            f"{type(net).__name__}: device={device!r} but torch sees no CUDA "
            "device; training on the CPU (device='cpu').",
            UserWarning,
            stacklevel=3,
        )
        net.device = "cpu"
