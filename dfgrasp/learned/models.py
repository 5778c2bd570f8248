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
    """With ``normalise``, each cloud is re-centred on its footprint and divided by its scale
    ``s`` (the largest distance of a point from the footprint centre, at the table), the head
    also sees ``log s``, and the output is a residual over the cube of the scale: the
    standardised log volume is ``head(...) + 3 log s / target_std``, so the network learns
    the shape and takes the size from ``s``. Without it, raw centred coordinates go in."""

    def __init__(self, widths: Sequence[int] = (32, 64, 128), head: Sequence[int] = (64, 32),
                 normalise: bool = False, head_features: int = 0):
        super().__init__()
        self.normalise = normalise
        self.head_features = head_features
        self.point_mlp = _mlp([3, *widths], last_relu=True)
        self.head = _mlp([widths[-1] + int(normalise) + head_features, *head, 1], last_relu=False)
        if normalise:  # the std of the standardised target: set before training, saved with it
            self.register_buffer("target_std", torch.ones(()))

    def forward(self, clouds: torch.Tensor, features: torch.Tensor | None = None) -> torch.Tensor:
        """(B, N, 3) clouds and, with ``head_features``, (B, F) standardised hand features of
        the same clouds, which the head sees beside the pooled feature -> (B,)"""
        if (features is None) != (self.head_features == 0):
            raise ValueError(f"this PointNet's head takes {self.head_features} hand features, "
                             f"got {None if features is None else features.shape[-1]}")
        side = [] if features is None else [features]
        if not self.normalise:
            pooled = self.point_mlp(clouds).max(dim=1).values
            return self.head(torch.cat([pooled, *side], dim=-1)).squeeze(-1)
        xy = clouds[..., :2] - clouds[..., :2].mean(dim=1, keepdim=True)
        x = torch.cat([xy, clouds[..., 2:]], dim=-1)
        scale = x.norm(dim=-1).amax(dim=1).clamp_min(1e-3)
        pooled = self.point_mlp(x / scale[:, None, None]).max(dim=1).values
        log_s = scale.log()
        residual = self.head(torch.cat([pooled, log_s[:, None], *side], dim=-1)).squeeze(-1)
        return residual + 3 * log_s / self.target_std


class FeatureMLP(nn.Module):
    def __init__(self, features: int, hidden: int = 32):
        super().__init__()
        self.net = _mlp([features, hidden, hidden, 1], last_relu=False)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """(B, F) -> (B,)"""
        return self.net(x).squeeze(-1)


def parameter_count(model: nn.Module) -> int:
    return sum(p.numel() for p in model.parameters())
