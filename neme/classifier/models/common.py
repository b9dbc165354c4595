"""Pieces shared by every NeME classifier: input projection, pooling, norms, causal conv, head.

Every classifier in :mod:`neme.classifier.models` has the same outer shape::

    x (B, L, F) --input_proj--> (B, L, h) --blocks--> features (B, L', h)   (L' = L, or
                                                   1 + L for the transformer: CLS first)
                --pool--> (B, h) --LayerNorm--> --Linear--> logits (B, C)

and subclasses :class:`SequenceClassifier`, which implements that skeleton; an architecture only
provides :meth:`SequenceClassifier.encode` (the blocks).

Example:
    >>> import torch
    >>> from neme.classifier.models import ModelConfig, build_model
    >>> model = build_model(ModelConfig("mamba", hidden=16))
    >>> model.features(torch.zeros(2, 32, 24)).shape   # per-time-step outputs of the blocks
    torch.Size([2, 32, 16])
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import nn

from neme.errors import NemeError


class ModelConfigError(NemeError, ValueError):
    """A model configuration that cannot be built; the message says which field and why."""


POOLINGS = ("last", "mean")


class SequenceClassifier(nn.Module):
    """Skeleton: ``input_proj`` (F -> h), ``encode`` (architecture), pooling, ``norm`` + ``head``.

    Args:
        input_dim: features per frame F.
        hidden: model width h.
        num_classes: number of behaviours C.
        pooling: ``"last"`` (causal: the window's label is the behaviour of its last frame) or
            ``"mean"`` over time.
    """

    def __init__(self, input_dim: int, hidden: int, num_classes: int, pooling: str = "last"):
        super().__init__()
        if pooling not in POOLINGS:
            raise ModelConfigError(f"pooling={pooling!r} is not one of {POOLINGS}")
        self.pooling = pooling
        self.input_proj = nn.Linear(input_dim, hidden)
        self.norm = nn.LayerNorm(hidden)
        self.head = nn.Linear(hidden, num_classes)

    def encode(self, h: torch.Tensor) -> torch.Tensor:
        """(B, L, h) projected inputs -> (B, L, h) per-time-step outputs of the blocks."""
        raise NotImplementedError

    def features(self, x: torch.Tensor) -> torch.Tensor:
        """(B, L, F) windows -> (B, L', h) per-time-step outputs of the last block
        (L' = L; the transformer puts its CLS token first, L' = 1 + L)."""
        if x.dim() != 3 or x.shape[-1] != self.input_proj.in_features:
            raise ModelConfigError(
                f"expected windows of shape (batch, length, "
                f"{self.input_proj.in_features}), got {tuple(x.shape)}"
            )
        return self.encode(self.input_proj(x))

    def pool(self, feats: torch.Tensor) -> torch.Tensor:
        """(B, L, h) -> (B, h): the last time step, or the mean over time."""
        return feats[:, -1] if self.pooling == "last" else feats.mean(dim=1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """(B, L, F) float32 windows -> (B, C) logits."""
        return self.head(self.norm(self.pool(self.features(x))))


class RMSNorm(nn.Module):
    """Root-mean-square norm with a learned scale (Zhang & Sennrich 2019), as in Mamba."""

    def __init__(self, dim: int, eps: float = 1e-5):
        super().__init__()
        self.eps = eps
        self.weight = nn.Parameter(torch.ones(dim))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return x * torch.rsqrt(x.pow(2).mean(-1, keepdim=True) + self.eps) * self.weight


def make_norm(kind: str, dim: int) -> nn.Module:
    """``"rms"`` -> :class:`RMSNorm`, ``"layer"`` -> :class:`torch.nn.LayerNorm`."""
    if kind == "rms":
        return RMSNorm(dim)
    if kind == "layer":
        return nn.LayerNorm(dim)
    raise ModelConfigError(f"norm={kind!r} is not one of ('rms', 'layer')")


class CausalConv1d(nn.Module):
    """Depthwise causal convolution over time on (B, L, D): output t sees inputs <= t only."""

    def __init__(self, channels: int, kernel_size: int, bias: bool = True):
        super().__init__()
        self.kernel_size = kernel_size
        self.conv = nn.Conv1d(channels, channels, kernel_size, groups=channels, bias=bias)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = F.pad(x.transpose(1, 2), (self.kernel_size - 1, 0))
        return self.conv(x).transpose(1, 2)


def inverse_softplus(x: torch.Tensor) -> torch.Tensor:
    """y such that softplus(y) == x (x > 0)."""
    return x + torch.log(-torch.expm1(-x))


def init_dt_bias(n: int, dt_min: float, dt_max: float, floor: float) -> torch.Tensor:
    """Mamba's dt-bias init: dt ~ exp(U(log dt_min, log dt_max)) clamped at ``floor``, then
    the bias is softplus^-1(dt) so that softplus(bias) starts at dt."""
    lo, hi = math.log(dt_min), math.log(dt_max)
    dt = torch.exp(torch.rand(n) * (hi - lo) + lo).clamp(min=floor)
    return inverse_softplus(dt)
