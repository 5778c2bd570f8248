"""The two model shapes, both predicting the standardised log volume.

``PointNet``: a shared per-point MLP (Linear layers over the last axis, which ran 2 to 3
times faster here than Conv1d with BatchNorm at the same accuracy), a max-pool over the
points, and a head. ``FeatureMLP``: a small MLP over ``features.HAND_FEATURES``.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import nn


def _mlp(sizes: Sequence[int], last_relu: bool) -> nn.Sequential:
    layers: list[nn.Module] = []
    for i, (a, b) in enumerate(zip(sizes[:-1], sizes[1:])):
        layers.append(nn.Linear(a, b))
        if last_relu or i < len(sizes) - 2:
            layers.append(nn.ReLU())
    return nn.Sequential(*layers)


class PointNet(nn.Module):
    def __init__(self, widths: Sequence[int] = (32, 64, 128), head: Sequence[int] = (64, 32)):
        super().__init__()
        self.point_mlp = _mlp([3, *widths], last_relu=True)
        self.head = _mlp([widths[-1], *head, 1], last_relu=False)

    def forward(self, clouds: torch.Tensor) -> torch.Tensor:
        """(B, N, 3) -> (B,)"""
        return self.head(self.point_mlp(clouds).max(dim=1).values).squeeze(-1)


class FeatureMLP(nn.Module):
    def __init__(self, features: int, hidden: int = 32):
        super().__init__()
        self.net = _mlp([features, hidden, hidden, 1], last_relu=False)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """(B, F) -> (B,)"""
        return self.net(x).squeeze(-1)


def parameter_count(model: nn.Module) -> int:
    return sum(p.numel() for p in model.parameters())
