"""Prediction: causal windows, padding, one row per frame, the predictions file, the CLI."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from neme.classifier.models import ModelConfig, build_model, save_checkpoint
from neme.classifier.predict import PredictionError, Predictor, predictions_path, read_predictions
from neme.classifier.windows import Normalizer
from neme.cli import main
from neme.recording import ACTION_NAMES

L = 8


@pytest.fixture(scope="module")
def checkpoint(tmp_path_factory):
    d = tmp_path_factory.mktemp("ckpt") / "lstm_tiny"
    config = ModelConfig("lstm", hidden=16, window=L)
    rng = np.random.default_rng(0)
    norm = Normalizer(rng.normal(size=24) * 0.1, np.abs(rng.normal(size=24)) + 0.5)
    save_checkpoint(
        d,
        build_model(config, seed=0),
        config,
        {
            "features": list(ACTION_NAMES),
            "window": L,
            "normalisation": norm.to_dict(),
            "behaviours": ["wave", "shake", "pick", "walk", "pick_walk", "still", "pick_still"],
            "boundary": "keep",
        },
    )
    return d


def test_causal_frame_t_ignores_later_frames(checkpoint):
    p = Predictor.from_checkpoint(checkpoint, batch_size=16)
    x = np.random.default_rng(1).normal(size=(60, 24))
    a = p.predict_proba(x)
    y = x.copy()
    y[31:] += 5.0
    b = p.predict_proba(y)
    np.testing.assert_allclose(a[:31], b[:31], atol=1e-6)
    assert not np.allclose(a[31:], b[31:], atol=1e-3)
    np.testing.assert_allclose(a.sum(axis=1), 1, atol=1e-5)


def test_rows_are_the_windows_ending_at_each_frame_with_first_frame_padding(checkpoint):
    p = Predictor.from_checkpoint(checkpoint)
    x = np.random.default_rng(2).normal(size=(20, 24))
    probs = p.predict_proba(x)
    z = torch.from_numpy(p.normalizer(x))
    padded = torch.cat([z[:1].repeat(L - 1, 1), z])
    manual = torch.stack([padded[t : t + L] for t in range(20)])  # window ending at frame t
    with torch.inference_mode():
        expected = torch.softmax(p.model(manual), dim=1).numpy()
    np.testing.assert_allclose(probs, expected, atol=1e-5)
    with pytest.raises(PredictionError, match="features"):
        p.predict_proba(x[:, :5])


def test_predictions_file_one_row_per_frame_with_the_recordings_timestamps(
    checkpoint, small_dataset, tmp_path
):
    from neme.io.mcap import read_recording

    rec_path = sorted((small_dataset / "recordings").glob("*.mcap"))[0]
    rec = read_recording(rec_path)
    out = tmp_path / "p.csv"
    assert (
        main(
            ["predict", str(checkpoint), str(rec_path), "--out", str(out), "--precision", "float32"]
        )
        == 0
    )
    preds = read_predictions(out)
    assert len(preds.timestamps) == len(rec)
    np.testing.assert_array_equal(preds.timestamps, rec.timestamps)
    direct = Predictor.from_checkpoint(checkpoint).predict_recording(rec)
    np.testing.assert_allclose(preds.probabilities, direct.probabilities, atol=1e-6)
    assert preds.checkpoint["name"] == "lstm_tiny" and preds.checkpoint["window"] == L
    assert preds.checkpoint["precision"] == "float32"
    header = out.read_text().splitlines()[1].split(",")
    assert header[:3] == ["t_s", "predicted", "confidence"] and header[3] == "p_wave"
    assert (
        predictions_path(rec_path, checkpoint).name == f"{rec_path.name}.lstm_tiny.predictions.csv"
    )


def test_evaluate_cli_json(checkpoint, small_dataset, capsys):
    assert (
        main(
            [
                "evaluate",
                str(checkpoint),
                "--dataset",
                str(small_dataset),
                "--split",
                "test",
                "--json",
            ]
        )
        == 0
    )
    doc = json.loads(capsys.readouterr().out)
    assert doc["overall"]["n"] > 0 and 0 <= doc["overall"]["accuracy"] <= 1
    assert len(doc["overall"]["confusion"]) == 7


def test_cli_errors_are_messages(tmp_path, capsys):
    assert main(["predict", str(tmp_path / "missing"), str(tmp_path / "x.mcap")]) == 2
    assert "does not exist" in capsys.readouterr().err


def test_bfloat16_precision_is_close_to_float32(checkpoint):
    x = np.random.default_rng(3).normal(size=(64, 24))
    a = Predictor.from_checkpoint(checkpoint).predict_proba(x)
    b = Predictor.from_checkpoint(checkpoint, precision="bfloat16").predict_proba(x)
    np.testing.assert_allclose(a, b, atol=3e-2)
    with pytest.raises(PredictionError, match="precision"):
        Predictor.from_checkpoint(checkpoint, precision="int8")


def test_the_predictor_reads_the_typed_checkpoint_config(checkpoint):
    p = Predictor.from_checkpoint(checkpoint)
    assert p.checkpoint.classifier.features == ACTION_NAMES == p.features
    assert p.window == L == p.checkpoint.window == p.config.window
    assert p.identity["weights_sha256"] == p.checkpoint.weights.sha256
    assert p.identity["window"] == L and p.boundary == "keep"


def test_a_checkpoint_without_a_classifier_section_is_refused(tmp_path):
    config = ModelConfig("lstm", hidden=8, window=L)
    save_checkpoint(tmp_path / "bare", build_model(config, seed=0), config, {"window": L})
    with pytest.raises(PredictionError, match="without a classifier section.*neme train"):
        Predictor.from_checkpoint(tmp_path / "bare")
