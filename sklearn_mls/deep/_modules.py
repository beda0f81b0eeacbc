"""Torch modules: the VoxNet feature extractor and classifier.

VoxNet (Maturana & Scherer, 2015) as used in the thesis: Conv3d(32, 5^3,
stride 2) - LeakyReLU - dropout, Conv3d(32, 3^3) - LeakyReLU - max-pool 2 -
dropout, fully connected 128 - ReLU - dropout, fully connected K.
"""

from __future__ import annotations

import torch
from torch import nn

__all__ = ["VoxNetFeatures", "VoxNetModule"]


def _conv_out(n, k, s):
    return (n - k) // s + 1


class VoxNetFeatures(nn.Module):
    """VoxNet's layers up to the 128-d fully connected activations.

    Parameters
    ----------
    grid_size : int, default=32
        Edge length G of the input occupancy grid ``(n, 1, G, G, G)``;
        an ``(n, G**3)`` flat input is reshaped.
    n_filters : int, default=32
    n_hidden : int, default=128
        Size of the output features (``out_features``).
    dropout : tuple of 3 float, default=(0.2, 0.3, 0.4)
        Dropout after conv1, after the pool, after the hidden layer.
    in_channels : int, default=1
    """

    def __init__(
        self,
        grid_size=32,
        n_filters=32,
        n_hidden=128,
        dropout=(0.2, 0.3, 0.4),
        in_channels=1,
    ):
        super().__init__()
        if isinstance(dropout, (int, float)):
            dropout = (float(dropout),) * 3
        self.grid_size = int(grid_size)
        self.in_channels = int(in_channels)
        g = _conv_out(self.grid_size, 5, 2)
        g = _conv_out(g, 3, 1) // 2
        if g < 1:
            raise ValueError(f"grid_size={grid_size} is too small for VoxNet (>= 12).")
        self.out_features = int(n_hidden)
        self.conv = nn.Sequential(
            nn.Conv3d(in_channels, n_filters, kernel_size=5, stride=2),
            nn.LeakyReLU(0.1),
            nn.Dropout(dropout[0]),
            nn.Conv3d(n_filters, n_filters, kernel_size=3),
            nn.LeakyReLU(0.1),
            nn.MaxPool3d(2),
            nn.Dropout(dropout[1]),
        )
        self.fc = nn.Sequential(
            nn.Flatten(),
            nn.Linear(n_filters * g**3, n_hidden),
            nn.ReLU(),
            nn.Dropout(dropout[2]),
        )

    def forward(self, x):
        if x.dim() == 2:
            x = x.reshape(x.shape[0], self.in_channels, *(self.grid_size,) * 3)
        if x.dtype != torch.float32:
            x = x.float()
        return self.fc(self.conv(x))


class VoxNetModule(nn.Module):
    """VoxNet classifier: :class:`VoxNetFeatures` followed by a linear layer.

    ``forward`` returns logits ``(n, n_classes)``; ``features(x)`` the hidden
    activations used by :class:`~sklearn_mls.VoxNetFeaturizer` ``transform``.
    """

    def __init__(
        self,
        n_classes=2,
        grid_size=32,
        n_filters=32,
        n_hidden=128,
        dropout=(0.2, 0.3, 0.4),
        in_channels=1,
    ):
        super().__init__()
        self.features = VoxNetFeatures(
            grid_size=grid_size,
            n_filters=n_filters,
            n_hidden=n_hidden,
            dropout=dropout,
            in_channels=in_channels,
        )
        self.classifier = nn.Linear(n_hidden, n_classes)

    def forward(self, x):
        return self.classifier(self.features(x))
