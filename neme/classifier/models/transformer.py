"""Encoder-only Transformer classifier (Vaswani et al. 2017) with a learned CLS token.

Example:
    >>> import torch
    >>> from neme.classifier.models import ModelConfig, build_model
    >>> model = build_model(ModelConfig("transformer", hidden=64, layers=3, window=32))
    >>> model(torch.zeros(8, 32, 24)).shape
    torch.Size([8, 7])

Architecture: ``input_proj`` (F -> h); a learned CLS token is prepended; positional embeddings
(learned, one per position up to ``max_len`` = the config's window unless set, or fixed
sinusoidal) are added; ``nn.TransformerEncoder`` of ``layers`` pre-norm (``norm_first``) layers
with ``heads`` heads, feed-forward ``ff_mult * h`` with GELU, dropout ``config.dropout``; the
CLS output (or the mean over frames) goes through LayerNorm and a Linear head.

Not causal: every frame attends to every other frame in the window.
"""

from __future__ import annotations

import math

import torch
from torch import nn

from neme.classifier.models.common import ModelConfigError, SequenceClassifier

#: Architecture options (``ModelConfig.options``) and their defaults.
DEFAULTS: dict = {
    "heads": None,  # None: 4 if h >= 64 and 4 | h, else 2 if 2 | h, else 1
    "ff_mult": 4,  # dim_feedforward = ff_mult * h
    "positional": "learned",  # "learned" or "sinusoidal"
    "max_len": None,  # longest window accepted; None: the config's window
    "pooling": "cls",  # "cls" (the CLS token's output) or "mean" over frames
    "activation": "gelu",  # "gelu" or "relu"
}


def default_heads(hidden: int) -> int:
    """4 heads for h >= 64 (when 4 divides h), 2 for smaller even h, else 1."""
    if hidden >= 64 and hidden % 4 == 0:
        return 4
    return 2 if hidden % 2 == 0 else 1


def sinusoidal_embeddings(length: int, dim: int) -> torch.Tensor:
    """(length, dim) fixed sin/cos positional embeddings (Vaswani et al. 2017)."""
    pos = torch.arange(length, dtype=torch.float32)[:, None]
    freq = torch.exp(torch.arange(0, dim, 2, dtype=torch.float32) * (-math.log(10000.0) / dim))
    pe = torch.zeros(length, dim)
    pe[:, 0::2] = torch.sin(pos * freq)
    pe[:, 1::2] = torch.cos(pos * freq)[:, : dim // 2]
    return pe


class TransformerClassifier(SequenceClassifier):
    """Projection, CLS token + positions, pre-norm TransformerEncoder, CLS pooling, head."""

    poolings = ("cls", "mean")

    def build_blocks(
        self,
        hidden: int,
        layers: int,
        dropout: float,
        heads: int | None = None,
        ff_mult: int = 4,
        positional: str = "learned",
        max_len: int = 64,
        activation: str = "gelu",
    ) -> None:
        heads = default_heads(hidden) if heads is None else heads
        if hidden % heads:
            raise ModelConfigError(f"heads={heads} does not divide hidden={hidden}")
        self.max_len = max_len
        self.cls_token = nn.Parameter(torch.randn(1, 1, hidden) * 0.02)
        if positional == "learned":
            self.pos_embedding = nn.Parameter(torch.randn(1, max_len + 1, hidden) * 0.02)
        elif positional == "sinusoidal":
            self.register_buffer(
                "pos_embedding", sinusoidal_embeddings(max_len + 1, hidden)[None], persistent=False
            )
        else:
            raise ModelConfigError(
                f"positional={positional!r} is not one of ('learned', 'sinusoidal')"
            )
        layer = nn.TransformerEncoderLayer(
            hidden,
            heads,
            dim_feedforward=ff_mult * hidden,
            dropout=dropout,
            activation=activation,
            batch_first=True,
            norm_first=True,
        )
        self.encoder = nn.TransformerEncoder(layer, layers, enable_nested_tensor=False)

    def encode(self, h: torch.Tensor) -> torch.Tensor:
        """(B, L, h) -> (B, 1 + L, h): position 0 is the CLS token's output."""
        if h.shape[1] > self.max_len:
            raise ModelConfigError(
                f"window of {h.shape[1]} frames is longer than max_len="
                f"{self.max_len} positional embeddings; rebuild with a larger "
                "window (ModelConfig.window) or options['max_len']"
            )
        h = torch.cat([self.cls_token.expand(h.shape[0], -1, -1), h], dim=1)
        return self.encoder(h + self.pos_embedding[:, : h.shape[1]])

    def pool(self, feats: torch.Tensor) -> torch.Tensor:
        return feats[:, 0] if self.pooling == "cls" else feats[:, 1:].mean(dim=1)


def build(config) -> TransformerClassifier:
    return TransformerClassifier.from_config(
        config, max_len=config.resolved_options()["max_len"] or config.window
    )
