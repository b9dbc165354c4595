"""NeME sequence classifiers: LSTM, Transformer, xLSTM, Mamba, Mamba-2 (plain PyTorch, CPU).

Example:
    >>> import torch
    >>> from neme.classifier.models import ModelConfig, build_model
    >>> model = build_model(ModelConfig("mamba2", hidden=64, layers=1, window=32), seed=0)
    >>> model(torch.zeros(8, 32, 24)).shape      # (batch, length, features) -> logits
    torch.Size([8, 7])

Every model maps float32 windows (B, L, F) to logits (B, C) through an input projection
``input_proj`` (nn.Linear F -> h), ``layers`` blocks of width h, pooling and a
LayerNorm + Linear head; ``model.features(x)`` gives the per-time-step block outputs.
Models are deterministic on CPU for a given seed (no non-deterministic op is used).
"""

from neme.classifier.models.checkpoint import (
    CheckpointConfig,
    CheckpointError,
    ClassifierSection,
    LoadedCheckpoint,
    Normalisation,
    TrainingRecord,
    load_checkpoint,
    read_checkpoint_config,
    save_checkpoint,
)
from neme.classifier.models.common import SequenceClassifier
from neme.classifier.models.registry import (
    ARCHITECTURES,
    ModelConfig,
    ModelConfigError,
    build_model,
    default_options,
)

__all__ = [
    "ARCHITECTURES",
    "CheckpointConfig",
    "CheckpointError",
    "ClassifierSection",
    "LoadedCheckpoint",
    "ModelConfig",
    "ModelConfigError",
    "Normalisation",
    "SequenceClassifier",
    "TrainingRecord",
    "build_model",
    "default_options",
    "load_checkpoint",
    "read_checkpoint_config",
    "save_checkpoint",
]
