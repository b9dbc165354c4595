"""LSTM classifier (Hochreiter & Schmidhuber 1997): the paper's best NeME (L=32).

Example:
    >>> import torch
    >>> from neme.classifier.models import ModelConfig, build_model
    >>> model = build_model(ModelConfig("lstm", hidden=64, layers=1))
    >>> model(torch.zeros(8, 32, 24)).shape
    torch.Size([8, 7])

Architecture: ``input_proj`` (F -> h), an ``nn.LSTM`` stack of ``layers`` layers of width h
(batch_first; dropout between layers when ``layers > 1``), then pooling (default: the last
time step's hidden state of the top layer), LayerNorm and a Linear head.
"""

from __future__ import annotations

import torch
from torch import nn

from neme.classifier.models.common import SequenceClassifier

#: Architecture options (``ModelConfig.options``) and their defaults.
DEFAULTS: dict = {
    "pooling": "last",  # "last" (hidden state at the last frame) or "mean"
}


class LSTMClassifier(SequenceClassifier):
    """Projection, LSTM stack, pooling, LayerNorm + Linear head. See the module docstring."""

    def __init__(
        self,
        input_dim: int,
        hidden: int,
        layers: int,
        num_classes: int,
        dropout: float = 0.0,
        pooling: str = "last",
    ):
        super().__init__(input_dim, hidden, num_classes, pooling)
        self.lstm = nn.LSTM(
            hidden,
            hidden,
            num_layers=layers,
            batch_first=True,
            dropout=dropout if layers > 1 else 0.0,
        )

    def encode(self, h: torch.Tensor) -> torch.Tensor:
        return self.lstm(h)[0]


def build(config) -> LSTMClassifier:
    o = config.resolved_options()
    return LSTMClassifier(
        config.input_dim,
        config.hidden,
        config.layers,
        config.num_classes,
        config.dropout,
        o["pooling"],
    )
