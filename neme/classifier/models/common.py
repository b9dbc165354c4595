"""Pieces shared by every NeME classifier: input projection, pooling, norms, causal conv, head.

Every classifier in :mod:`neme.classifier.models` has the same outer shape::

    x (B, L, F) --input_proj--> (B, L, h) --blocks--> features (B, L', h)   (L' = L, or
                                                   1 + L for the transformer: CLS first)
                --pool--> (B, h) --LayerNorm--> --Linear--> logits (B, C)

and subclasses :class:`SequenceClassifier`, which implements that skeleton; an architecture only
provides :meth:`SequenceClassifier.build_blocks` (its options are that method's keyword
arguments) and, unless it keeps its blocks in ``self.blocks``, :meth:`SequenceClassifier.encode`.
Mamba and Mamba-2 differ only in their mixer: both are a :class:`PreNormStack`.

Example:
    >>> import torch
    >>> from neme.classifier.models import ModelConfig, build_model
    >>> model = build_model(ModelConfig("mamba", hidden=16))
    >>> model.features(torch.zeros(2, 32, 24)).shape   # per-time-step outputs of the blocks
    torch.Size([2, 32, 16])
"""

from __future__ import annotations

import math
from typing import Any

import torch
import torch.nn.functional as F
from torch import nn

from neme.errors import NemeError


class ModelConfigError(NemeError, ValueError):
    """A model configuration that cannot be built; the message says which field and why."""


class SequenceClassifier(nn.Module):
    """Skeleton: ``input_proj`` (F -> h), the blocks, pooling, ``norm`` + ``head``.

    Args:
        input_dim: features per frame F.
        hidden: model width h.
        layers: number of blocks.
        num_classes: number of behaviours C.
        dropout: dropout probability inside the blocks.
        pooling: one of :attr:`poolings` (default the first); ``"last"`` (causal: the window's
            label is the behaviour of its last frame) or ``"mean"`` over time.
        **options: the architecture's options, passed to :meth:`build_blocks`.
    """

    #: The poolings :meth:`pool` knows.
    poolings: tuple[str, ...] = ("last", "mean")

    def __init__(
        self,
        input_dim: int,
        hidden: int,
        layers: int,
        num_classes: int,
        dropout: float = 0.0,
        pooling: str | None = None,
        **options: Any,
    ):
        super().__init__()
        pooling = self.poolings[0] if pooling is None else pooling
        if pooling not in self.poolings:
            raise ModelConfigError(f"pooling={pooling!r} is not one of {self.poolings}")
        self.pooling = pooling
        self.input_proj = nn.Linear(input_dim, hidden)
        self.norm = nn.LayerNorm(hidden)
        self.head = nn.Linear(hidden, num_classes)
        self.build_blocks(hidden, layers, dropout, **options)

    @classmethod
    def from_config(cls, config: Any, **overrides: Any) -> SequenceClassifier:
        """The classifier of a :class:`~neme.classifier.models.ModelConfig`: its sizes, its
        resolved options, and ``overrides`` of some of those options."""
        options = {**config.resolved_options(), **overrides}
        return cls(
            config.input_dim,
            config.hidden,
            config.layers,
            config.num_classes,
            config.dropout,
            **options,
        )

    def build_blocks(self, hidden: int, layers: int, dropout: float, **options: Any) -> None:
        """Create the architecture's modules (as attributes) from its options."""
        raise NotImplementedError

    def encode(self, h: torch.Tensor) -> torch.Tensor:
        """(B, L, h) projected inputs -> (B, L, h) per-time-step outputs of the blocks
        (by default ``self.blocks`` applied in order)."""
        for block in self.blocks:
            h = block(h)
        return h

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


class PreNormResidual(nn.Module):
    """Residual pre-norm block ``x + dropout(mixer(norm(x)))``."""

    def __init__(self, hidden: int, mixer: nn.Module, norm: str = "rms", dropout: float = 0.0):
        super().__init__()
        self.norm = make_norm(norm, hidden)
        self.mixer = mixer
        self.dropout = nn.Dropout(dropout)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return x + self.dropout(self.mixer(self.norm(x)))


class PreNormStack(SequenceClassifier):
    """Projection, ``layers`` :class:`PreNormResidual` blocks around a ``mixer_type`` module
    each, pooling, LayerNorm + Linear head. Options: ``norm`` (the blocks' pre-norm, see
    :func:`make_norm`) and the keyword arguments of ``mixer_type`` after the width."""

    #: The mixer class, called as ``mixer_type(hidden, **options)``.
    mixer_type: type[nn.Module]

    def build_blocks(
        self, hidden: int, layers: int, dropout: float, norm: str = "rms", **mixer: Any
    ) -> None:
        self.blocks = nn.ModuleList(
            PreNormResidual(hidden, self.mixer_type(hidden, **mixer), norm, dropout)
            for _ in range(layers)
        )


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
