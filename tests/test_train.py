"""Training (normalisation, noise, early stopping, determinism, checkpoint) and the sweep."""

from __future__ import annotations

import dataclasses
import json
import os

import numpy as np
import pytest
import torch

import neme.classifier.train as train_mod
from neme.behaviours import NAMES
from neme.classifier.datasets import PreparedData, load_dataset
from neme.classifier.models import ModelConfig, load_checkpoint
from neme.classifier.sweep import Grid, SweepConfig, run_sweep, select
from neme.classifier.train import TrainConfig, TrainError, train
from neme.classifier.windows import Normalizer, Series, WindowSet
from neme.recording import ACTION_NAMES

TINY = ModelConfig("lstm", hidden=16, layers=1)


@pytest.fixture(scope="module")
def data(small_dataset) -> PreparedData:
    return load_dataset(small_dataset)


def tiny_config(window: int = 16, **kw) -> TrainConfig:
    base = dict(
        model=TINY,
        lr=1e-3,
        epochs=1,
        patience=5,
        batch_size=128,
        sigma=0.01,
        stride=2,
        eval_stride=2,
        seed=0,
    )
    config = TrainConfig(**{**base, **kw})
    return dataclasses.replace(config, model=config.model.replace(window=window))


def random_data(shift: float = 0.0, seed: int = 0) -> PreparedData:
    rng = np.random.default_rng(seed)

    def series(n, offset):
        return [
            Series(rng.normal(size=(60, 3)) + offset, rng.integers(0, 2, 60), id=f"r{i}")
            for i in range(n)
        ]

    return PreparedData(
        {"train": series(2, 0.0), "validation": series(1, shift), "test": series(1, shift)},
        ("a", "b", "c"),
        ("x", "y"),
        {"name": "rand"},
    )


def test_checkpoint_carries_features_normalisation_and_behaviour_map(data, tmp_path):
    result = train(tiny_config(epochs=2), data, tmp_path / "ck", progress=False)
    _, ckpt, _ = load_checkpoint(result.checkpoint)
    c = ckpt.classifier
    assert ckpt.kind == train_mod.CHECKPOINT_KIND
    assert c.features == ACTION_NAMES and ckpt.model.input_dim == 24
    assert c.behaviours == NAMES and ckpt.model.num_classes == 7
    assert ckpt.window == 16 == ckpt.model.window and c.label_rule == "last_frame"
    assert len(c.normalisation.mean) == 24 and min(c.normalisation.std) > 0
    ident = c.data
    assert ident["seed"] == 11 and len(ident["manifest_sha256"]) == 64
    assert set(ident["subjects"]) == {"train", "validation", "test"}
    assert [h["epoch"] for h in c.training.history] == [1, 2]
    assert {"val_loss", "val_accuracy", "val_macro_f1"} <= set(c.training.history[0])
    for split in ("validation", "test"):
        m = c.metrics[split]
        assert 0 <= m["accuracy"] <= 1 and set(m["per_class_f1"]) == set(NAMES)
    assert c.training.config == tiny_config(epochs=2)


def test_normalisation_is_fitted_on_train_only(tmp_path):
    cfg = tiny_config(window=4, stride=1, eval_stride=1, model=TINY)
    stats = []
    for shift in (0.0, 100.0):
        d = random_data(shift)
        train(
            dataclasses.replace(cfg, features=d.features), d, tmp_path / f"c{shift}", progress=False
        )
        stats.append(load_checkpoint(tmp_path / f"c{shift}").config.classifier.normalisation)
    assert stats[0] == stats[1]
    d = random_data()
    expected = Normalizer.fit(np.concatenate([s.features for s in d.splits["train"]]))
    np.testing.assert_allclose(stats[0].mean, expected.mean, rtol=1e-6)


def test_noise_only_on_training_batches(data, tmp_path, monkeypatch):
    calls = []
    real = train_mod.add_noise

    def spy(x, sigma, gen=None):
        calls.append(sigma)
        return real(x, sigma, gen)

    monkeypatch.setattr(train_mod, "add_noise", spy)
    cfg = tiny_config(epochs=2, sigma=5.0)
    result = train(cfg, data, tmp_path / "ck", progress=False)
    n_train = len(WindowSet.from_series(data.splits["train"], cfg.window, cfg.stride))
    assert len(calls) == 2 * -(-n_train // cfg.batch_size)  # one per training batch
    # the saved test metrics are those of clean inputs: re-evaluating gives the same numbers
    from neme.classifier.evaluate import evaluate_recordings
    from neme.classifier.predict import Predictor
    from neme.workspace import Workspace

    recs = Workspace(data.identity["root"]).read_split("test")
    ev = evaluate_recordings(Predictor.from_checkpoint(result.checkpoint), recs, stride=2)
    assert ev.report["accuracy"] == pytest.approx(result.metrics["test"]["accuracy"])
    assert ev.report["confusion"] == result.metrics["test"]["confusion"]


def test_early_stopping_after_patience_keeps_best_weights(data, tmp_path, monkeypatch):
    losses = iter([1.0, 0.5, 0.6, 0.55, 0.7, 0.1, 0.1, 0.1, 0.1])
    weights = []
    real = train_mod.evaluate_windows

    def scripted(model, windows, classes):
        report = real(model, windows, classes)
        if len(weights) < 5:  # the epochs' validations; then the final val/test reports
            weights.append({k: v.clone() for k, v in model.state_dict().items()})
            report["loss"] = next(losses)
        return report

    monkeypatch.setattr(train_mod, "evaluate_windows", scripted)
    result = train(
        tiny_config(epochs=10, patience=3, lr=1e-2), data, tmp_path / "ck", progress=False
    )
    assert result.epochs_run == 5 and result.best_epoch == 2  # epochs 3, 4, 5 no better
    saved = load_checkpoint(result.checkpoint)[0].state_dict()
    for k, v in saved.items():
        assert torch.equal(v, weights[1][k]), k
    assert not all(torch.equal(v, weights[4][k]) for k, v in saved.items())
    training = load_checkpoint(result.checkpoint).config.classifier.training
    assert training.best_epoch == 2 and training.stopped_early


def test_same_seed_same_bytes(data, tmp_path):
    cfg = tiny_config(epochs=1)
    for name in ("a", "b"):
        train(cfg, data, tmp_path / name, progress=False)
    train(tiny_config(epochs=1, seed=1), data, tmp_path / "c", progress=False)
    for f in ("model.safetensors", "config.json"):
        assert (tmp_path / "a" / f).read_bytes() == (tmp_path / "b" / f).read_bytes()
    assert (tmp_path / "a" / "model.safetensors").read_bytes() != (
        tmp_path / "c" / "model.safetensors"
    ).read_bytes()


def test_bad_configs():
    with pytest.raises(TrainError, match="lr"):
        TrainConfig(lr=0)
    with pytest.raises(TrainError, match="features"):
        train(tiny_config(), random_data(), "/nonexistent/never", progress=False)


def test_selection_picks_best_validation_accuracy():
    rows = [
        dict(architecture="lstm", window=16, seed=0, val_accuracy=a, val_loss=v, slug=s)
        for a, v, s in [(0.7, 0.5, "a"), (0.8, 0.9, "b"), (0.8, 0.6, "c"), (0.9, 0.1, "d")]
    ]
    rows[3]["seed"] = 1  # not the selection seed
    rows.append(
        dict(architecture="mamba", window=16, seed=0, val_accuracy=0.2, val_loss=1, slug="m")
    )
    best = select(rows, seed=0)
    assert best[("lstm", 16)]["slug"] == "c"  # tie on accuracy: lower loss
    assert best[("mamba", 16)]["slug"] == "m"


@pytest.mark.slow
def test_sweep_is_resumable_and_tabulates(data, tmp_path):
    grid = Grid(
        "test",
        architectures=("lstm",),
        layers=(1,),
        hidden=(8, 16),
        lr=(1e-3,),
        sigma=(0.0,),
        windows=(8,),
        epochs=1,
        patience=1,
        stride=4,
        eval_stride=4,
    )
    first = run_sweep(data, tmp_path / "sw", SweepConfig(grid, (0, 1), 2), progress=False)
    assert first.trained == 3 and len(first.rows) == 3  # 2 points + 1 more seed
    done = sorted((tmp_path / "sw" / "runs").glob("*/done.json"))
    mtimes = [os.stat(p).st_mtime_ns for p in done]
    second = run_sweep(data, tmp_path / "sw", SweepConfig(grid, (0, 1), 2), progress=False)
    assert second.trained == 0
    assert [os.stat(p).st_mtime_ns for p in done] == mtimes
    sel = first.selected[("lstm", 8)]
    assert sel["val_accuracy"] == max(r["val_accuracy"] for r in first.rows if r["seed"] == 0)
    (row,) = first.table
    assert row["n_seeds"] == 2 and row["hidden"] == sel["hidden"]
    assert "LSTM" in (tmp_path / "sw" / "table1.md").read_text()
    assert (tmp_path / "sw" / "runs.csv").read_text().count("\n") == 4
    assert json.loads(done[0].read_text())["row"]["epochs_run"] == 1
