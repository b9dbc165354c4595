"""The classifier half of NeME (paper section 3): windows, data, models, training, sweeps,
evaluation and prediction.

Example:
    >>> from neme.classifier import ModelConfig, TrainConfig
    >>> TrainConfig(ModelConfig("lstm", hidden=64, layers=1, window=32)).window
    32
    >>> from neme.classifier.train import train  # (the module neme.classifier.train is its home)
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

from neme._lazy import lazy_exports

_LAZY = {
    "Series": "neme.classifier.windows",
    "WindowSet": "neme.classifier.windows",
    "Normalizer": "neme.classifier.windows",
    "WindowError": "neme.classifier.windows",
    "PreparedData": "neme.classifier.datasets",
    "load_dataset": "neme.classifier.datasets",
    "load_basic_motions": "neme.classifier.datasets",
    "DatasetLoadError": "neme.classifier.datasets",
    "ARCHITECTURES": "neme.classifier.models",
    "ModelConfig": "neme.classifier.models",
    "ModelConfigError": "neme.classifier.models",
    "build_model": "neme.classifier.models",
    "load_checkpoint": "neme.classifier.models",
    "save_checkpoint": "neme.classifier.models",
    "CheckpointError": "neme.classifier.models",
    "CheckpointConfig": "neme.classifier.models",
    "ClassifierSection": "neme.classifier.models",
    "read_checkpoint_config": "neme.classifier.models",
    "TrainConfig": "neme.classifier.train",
    "TrainResult": "neme.classifier.train",
    "TrainError": "neme.classifier.train",
    "Grid": "neme.classifier.sweep",
    "SweepResult": "neme.classifier.sweep",
    "SweepError": "neme.classifier.sweep",
    "SweepConfig": "neme.classifier.sweep",
    "run_sweep": "neme.classifier.sweep",
    "EvaluationResult": "neme.classifier.evaluate",
    "EvaluationError": "neme.classifier.evaluate",
    "MetaEvaluation": "neme.classifier.evaluate",
    "evaluate_checkpoint": "neme.classifier.evaluate",
    "evaluate_recordings": "neme.classifier.evaluate",
    "meta_evaluate": "neme.classifier.evaluate",
    "Predictor": "neme.classifier.predict",
    "Predictions": "neme.classifier.predict",
    "PredictionError": "neme.classifier.predict",
    "predict_file": "neme.classifier.predict",
    "read_predictions": "neme.classifier.predict",
    "classification_report": "neme.classifier.metrics",
    "MetricsError": "neme.classifier.metrics",
}

__all__ = sorted(_LAZY)
__getattr__ = lazy_exports("neme.classifier", _LAZY)
