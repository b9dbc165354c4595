"""UEA BasicMotions (shipped inside aeon): the NeME LSTM protocol reaches >= 0.9 test accuracy.

Published methods reach 0.975-1.0. Same protocol as NeME: validation held out of the train
split for early stopping (2 series per class), normalisation on the train split, Gaussian
input noise, AdamW, best-validation weights; each 100-step series is one window (L = 100,
boundary "pure"), the LSTM with mean pooling over time.
"""

from __future__ import annotations

import pytest

pytest.importorskip("aeon")
pytestmark = pytest.mark.slow  # a real training run of 30 epochs

from neme.classifier.datasets import load_basic_motions
from neme.classifier.models import ModelConfig
from neme.classifier.train import TrainConfig, train


def test_lstm_on_basic_motions(tmp_path):
    data = load_basic_motions(validation_per_class=2, seed=0)
    assert [len(data.splits[s]) for s in ("train", "validation", "test")] == [32, 8, 40]
    assert data.classes == ("badminton", "running", "standing", "walking")
    config = TrainConfig(
        ModelConfig("lstm", hidden=64, layers=1, window=100, options={"pooling": "mean"}),
        lr=1e-2,
        epochs=30,
        patience=5,
        batch_size=8,
        sigma=0.1,
        boundary="pure",
        seed=0,
        features=data.features,
    )
    result = train(config, data, tmp_path / "bm", progress=False, threads=2)
    acc = result.metrics["test"]["accuracy"]
    print(f"BasicMotions test accuracy {acc:.3f} (best epoch {result.best_epoch})")
    assert result.metrics["test"]["n"] == 40
    assert acc >= 0.9
