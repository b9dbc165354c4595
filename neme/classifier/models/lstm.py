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

    def build_blocks(self, hidden: int, layers: int, dropout: float) -> None:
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
    return LSTMClassifier.from_config(config)
