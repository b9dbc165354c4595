"""The classifier half of NeME (paper section 3): windows, data, models, training, sweeps,
evaluation and prediction.

Example:
    >>> from neme.classifier import ModelConfig, TrainConfig
    >>> TrainConfig(ModelConfig("lstm", hidden=64, layers=1, window=32)).window
    32
    >>> # result = train(config, load_dataset("data/demo"), "runs/lstm_L32")   # a checkpoint folder

Modules, one concept each: :mod:`~neme.classifier.windows` (labelled windows of length L),
:mod:`~neme.classifier.datasets` (a data root's splits as series), :mod:`~neme.classifier.models`
(LSTM, Transformer, xLSTM, Mamba, Mamba-2; checkpoints), :mod:`~neme.classifier.train`,
:mod:`~neme.classifier.sweep` (the table-1 grid), :mod:`~neme.classifier.evaluate` (accuracy,
macro-F1, meta-evaluation), :mod:`~neme.classifier.predict` (causal per-frame probabilities)
and :mod:`~neme.classifier.metrics`. The names below load their module on first use, so that
importing the package does not import PyTorch.
"""

from __future__ import annotations

_LAZY = {
    "Series": "windows",
    "WindowSet": "windows",
    "Normalizer": "windows",
    "WindowError": "windows",
    "PreparedData": "datasets",
    "load_dataset": "datasets",
    "load_basic_motions": "datasets",
    "DatasetLoadError": "datasets",
    "ARCHITECTURES": "models",
    "ModelConfig": "models",
    "ModelConfigError": "models",
    "build_model": "models",
    "load_checkpoint": "models",
    "save_checkpoint": "models",
    "CheckpointError": "models",
    "TrainConfig": "train",
    "TrainResult": "train",
    "TrainError": "train",
    "train": "train",
    "Grid": "sweep",
    "SweepResult": "sweep",
    "SweepError": "sweep",
    "run_sweep": "sweep",
    "EvaluationResult": "evaluate",
    "EvaluationError": "evaluate",
    "MetaEvaluation": "evaluate",
    "evaluate_checkpoint": "evaluate",
    "evaluate_recordings": "evaluate",
    "meta_evaluate": "evaluate",
    "Predictor": "predict",
    "Predictions": "predict",
    "PredictionError": "predict",
    "predict_file": "predict",
    "read_predictions": "predict",
    "classification_report": "metrics",
    "MetricsError": "metrics",
}

__all__ = sorted(_LAZY)


def __getattr__(name: str):
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(f"neme.classifier.{_LAZY[name]}"), name)
    raise AttributeError(f"module 'neme.classifier' has no attribute {name!r}")
