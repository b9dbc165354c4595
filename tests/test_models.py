"""NeME classifiers: shapes, scans vs their references, causality, determinism, learning,
checkpoints that never unpickle, and configuration errors."""

import dataclasses
import hashlib
import json
import math

import numpy as np
import pytest
import torch

from neme.classifier.models import (
    ARCHITECTURES,
    CheckpointConfig,
    CheckpointError,
    ClassifierSection,
    ModelConfig,
    ModelConfigError,
    Normalisation,
    TrainingRecord,
    build_model,
    default_options,
    load_checkpoint,
    read_checkpoint_config,
    save_checkpoint,
)
from neme.classifier.models.mamba import (
    selective_scan_parallel,
    selective_scan_recurrent,
    selective_scan_sequential,
)
from neme.classifier.models.mamba2 import ssd_chunked, ssd_sequential
from neme.classifier.models.xlstm import mlstm_parallel, mlstm_sequential

RECURRENT = ("lstm", "xlstm", "mamba", "mamba2")
LENGTHS = (1, 5, 16, 17, 33, 64)


@pytest.fixture(autouse=True)
def _threads():
    torch.set_num_threads(2)


@pytest.mark.parametrize("architecture", ARCHITECTURES)
@pytest.mark.parametrize("layers", [1, 3])
@pytest.mark.parametrize("hidden", [16, 64])
def test_every_architecture_maps_windows_to_seven_logits(architecture, layers, hidden):
    model = build_model(ModelConfig(architecture, hidden=hidden, layers=layers, window=64), seed=0)
    proj = model.input_proj
    assert isinstance(proj, torch.nn.Linear)
    assert (proj.in_features, proj.out_features) == (24, hidden)
    for length in (16, 32, 64):
        x = torch.randn(3, length, 24)
        logits = model(x)
        assert logits.shape == (3, 7) and logits.dtype == torch.float32
        assert torch.isfinite(logits).all()
    logits.sum().backward()
    assert proj.weight.requires_grad and proj.weight.grad.abs().sum() > 0


# -- parallel / chunked scans equal their sequential references --------------------------------


@pytest.mark.parametrize("length", LENGTHS)
def test_mlstm_parallel_form_equals_the_sequential_recurrence(length):
    g = torch.Generator().manual_seed(length)
    q, k, v = (torch.randn(2, 3, length, 8, generator=g, dtype=torch.float64) for _ in range(3))
    i_pre = 3 * torch.randn(2, 3, length, generator=g, dtype=torch.float64)
    f_pre = 3 * torch.randn(2, 3, length, generator=g, dtype=torch.float64)
    torch.testing.assert_close(
        mlstm_parallel(q, k, v, i_pre, f_pre),
        mlstm_sequential(q, k, v, i_pre, f_pre),
        atol=1e-10,
        rtol=1e-9,
    )


@pytest.mark.parametrize("length", LENGTHS)
@pytest.mark.parametrize("scan", [selective_scan_parallel, selective_scan_recurrent])
def test_mamba_scans_equal_the_sequential_recurrence(length, scan):
    g = torch.Generator().manual_seed(length)
    x = torch.randn(2, length, 6, generator=g)
    dt = 2 * torch.rand(2, length, 6, generator=g)  # includes very fast decays
    a = -16 * torch.rand(6, 4, generator=g)
    b, c = torch.randn(2, length, 4, generator=g), torch.randn(2, length, 4, generator=g)
    d = torch.randn(6, generator=g)
    torch.testing.assert_close(
        scan(x, dt, a, b, c, d), selective_scan_sequential(x, dt, a, b, c, d), atol=1e-5, rtol=1e-5
    )


@pytest.mark.parametrize("length", LENGTHS)
@pytest.mark.parametrize("chunk", [4, 16])
def test_mamba2_ssd_chunks_equal_the_sequential_recurrence(length, chunk):
    g = torch.Generator().manual_seed(length)
    x = torch.randn(2, length, 3, 5, generator=g)
    dt = 2 * torch.rand(2, length, 3, generator=g)
    a = -16 * torch.rand(3, generator=g)
    b, c = torch.randn(2, length, 4, generator=g), torch.randn(2, length, 4, generator=g)
    torch.testing.assert_close(
        ssd_chunked(x, dt, a, b, c, chunk), ssd_sequential(x, dt, a, b, c), atol=1e-5, rtol=1e-5
    )


@pytest.mark.parametrize(
    "architecture,option,reference",
    [
        ("xlstm", "mlstm_mode", "sequential"),
        ("mamba", "scan", "sequential"),
        ("mamba", "scan", "parallel"),
        ("mamba2", "scan", "sequential"),
    ],
)
def test_whole_model_with_reference_scan_gives_the_same_logits(architecture, option, reference):
    fast = build_model(ModelConfig(architecture, hidden=16, layers=2, window=37), seed=3)
    slow = build_model(
        ModelConfig(architecture, hidden=16, layers=2, window=37, options={option: reference}),
        seed=3,
    )
    x = torch.randn(4, 37, 24)
    torch.testing.assert_close(fast(x), slow(x), atol=1e-5, rtol=1e-5)


# -- causality, determinism, batch independence -------------------------------------------------


@pytest.mark.parametrize(
    "architecture,options",
    [("lstm", {}), ("xlstm", {"pattern": "ms"}), ("mamba", {}), ("mamba2", {})],
)
def test_recurrent_models_are_causal(architecture, options):
    model = build_model(
        ModelConfig(architecture, hidden=16, layers=2, window=37, options=options), seed=0
    ).eval()
    x = torch.randn(2, 37, 24)
    for t in (0, 15, 20):
        changed = x.clone()
        changed[:, t + 1 :] = torch.randn_like(changed[:, t + 1 :]) * 5
        before, after = model.features(x), model.features(changed)
        torch.testing.assert_close(before[:, : t + 1], after[:, : t + 1], atol=1e-6, rtol=0)
        assert not torch.allclose(before[:, t + 1 :], after[:, t + 1 :])


@pytest.mark.parametrize(
    "architecture,options",
    [
        ("lstm", {}),
        ("xlstm", {"pattern": "m"}),
        ("xlstm", {"pattern": "s"}),
        ("mamba", {}),
        ("mamba2", {}),
    ],
)
def test_the_last_frame_logits_depend_on_the_first_frame(architecture, options):
    """The recurrence / scan carries information across the whole window (the causal convs
    alone reach only 4 frames back), and gradients flow back through it."""
    model = build_model(
        ModelConfig(architecture, hidden=16, layers=1, window=32, options=options), seed=0
    )
    x = torch.randn(2, 32, 24, requires_grad=True)
    model(x).sum().backward()
    assert x.grad[:, 0].abs().sum().item() > 0  # exactly 0 if only the convs reached back


@pytest.mark.parametrize("architecture", ARCHITECTURES)
def test_same_seed_same_weights_and_outputs(architecture):
    config = ModelConfig(architecture, hidden=16, layers=2, dropout=0.1)
    x = torch.randn(5, 32, 24)
    outs, states = [], []
    for _ in range(2):
        model = build_model(config, seed=7)
        torch.manual_seed(11)  # dropout masks in training mode
        outs.append(model.train()(x))
        states.append(model.state_dict())
    assert states[0].keys() == states[1].keys()
    assert all(torch.equal(states[0][k], states[1][k]) for k in states[0])
    assert torch.equal(outs[0], outs[1])
    other = build_model(config, seed=8).state_dict()
    assert not torch.equal(other["input_proj.weight"], states[0]["input_proj.weight"])


@pytest.mark.parametrize("architecture", ARCHITECTURES)
def test_a_window_logits_do_not_depend_on_the_rest_of_the_batch(architecture):
    model = build_model(ModelConfig(architecture, hidden=16, layers=2), seed=0).eval()
    x = torch.randn(6, 32, 24)
    with torch.inference_mode():
        torch.testing.assert_close(model(x)[2:3], model(x[2:3]), atol=1e-5, rtol=1e-5)


# -- learning --------------------------------------------------------------------------------


def _sines(n=64, length=16, seed=0):
    """Three classes: 24 channels of sines of frequency 0.3, 0.8 or 1.6 rad/frame with random
    phase and amplitude, plus noise."""
    g = np.random.default_rng(seed)
    y = np.arange(n) % 3
    omega = np.array([0.3, 0.8, 1.6])[y]
    t = np.arange(length)
    phase = g.uniform(0, 2 * np.pi, (n, 1, 24))
    amp = g.uniform(0.5, 1.5, (n, 1, 24))
    x = amp * np.sin(omega[:, None, None] * t[None, :, None] + phase)
    x = x + 0.05 * g.standard_normal(x.shape)
    return torch.tensor(x, dtype=torch.float32), torch.tensor(y)


@pytest.mark.parametrize(
    "architecture,options",
    [
        ("lstm", {}),
        ("transformer", {}),
        ("xlstm", {"pattern": "ms"}),
        ("mamba", {}),
        ("mamba2", {}),
    ],
)
def test_each_model_overfits_a_tiny_three_class_problem(architecture, options):
    x, y = _sines()
    layers = 2 if architecture == "xlstm" else 1  # xlstm: one mLSTM and one sLSTM block
    model = build_model(
        ModelConfig(
            architecture, num_classes=3, hidden=16, layers=layers, window=16, options=options
        ),
        seed=0,
    )
    opt = torch.optim.AdamW(model.parameters(), lr=1e-2)
    acc = 0.0
    for step in range(300):
        opt.zero_grad()
        logits = model(x)
        torch.nn.functional.cross_entropy(logits, y).backward()
        opt.step()
        acc = (logits.argmax(-1) == y).float().mean().item()
        if acc >= 0.95 and step >= 10:
            break
    assert acc >= 0.95, f"{architecture} reached only {acc:.2f} train accuracy"


# -- checkpoints ---------------------------------------------------------------------------------

BEHAVIOURS = ("wave", "shake", "pick", "walk", "pick_walk", "still", "pick_still")


def classifier_config(model: ModelConfig, trained: bool = True) -> CheckpointConfig:
    from neme.classifier.train import TrainConfig

    training = TrainingRecord(
        config=TrainConfig(model, lr=1e-2, sigma=0.1),
        history=({"epoch": 1, "train_loss": 1.5, "val_loss": np.float64(1.25)},),
        best_epoch=1,
        epochs_run=1,
        windows={"train": 10, "validation": 4, "test": 4},
        torch=torch.__version__,
    )
    return CheckpointConfig(
        model,
        ClassifierSection(
            features=tuple(f"f{i}" for i in range(24)),
            behaviours=BEHAVIOURS,
            normalisation=Normalisation(np.linspace(0, 1, 24), np.ones(24, dtype=np.float32)),
            rate_hz=10.0,
            data={"name": "demo", "manifest_sha256": "ab" * 32},
            metrics={"test": {"accuracy": np.float64(0.7), "confusion": np.eye(2, dtype=int)}},
            training=training if trained else None,
        ),
    )


@pytest.mark.parametrize("architecture", ARCHITECTURES)
def test_checkpoint_round_trip_gives_identical_logits(tmp_path, architecture):
    config = ModelConfig(
        architecture,
        hidden=16,
        layers=2,
        options=({"positional": "sinusoidal"} if architecture == "transformer" else {}),
    )
    model = build_model(config, seed=0).eval()
    save_checkpoint(tmp_path / "ck", model, classifier_config(config))
    loaded, ckpt, _ = load_checkpoint(tmp_path / "ck")
    assert ckpt.model == config and not loaded.training
    x = torch.randn(4, 32, 24)
    with torch.inference_mode():
        assert torch.equal(model(x), loaded(x))
    assert ckpt.classifier.normalisation.mean == pytest.approx(list(np.linspace(0, 1, 24)))
    assert ckpt.classifier.behaviours == BEHAVIOURS
    assert ckpt.classifier.metrics["test"] == {"accuracy": 0.7, "confusion": [[1, 0], [0, 1]]}
    assert sorted(p.name for p in (tmp_path / "ck").iterdir()) == [
        "config.json",
        "model.safetensors",
    ]


@pytest.mark.parametrize("trained", [True, False])
def test_a_checkpoint_config_round_trips_equal_through_config_json(tmp_path, trained):
    config = classifier_config(ModelConfig("lstm", hidden=16, window=16), trained)
    directory = save_checkpoint(tmp_path / "ck", build_model(config.model, seed=0), config)
    loaded = read_checkpoint_config(directory)
    assert loaded == config and loaded.window == 16
    assert (
        loaded.weights.sha256
        == hashlib.sha256((directory / "model.safetensors").read_bytes()).hexdigest()
    )
    assert CheckpointConfig.from_dict(loaded.to_dict()) == loaded
    on_disk = json.loads((directory / "config.json").read_text())
    assert on_disk["version"] == 2 and on_disk["kind"] == "neme-classifier"
    assert "extra" not in on_disk and "window" not in on_disk["classifier"]
    if trained:
        assert loaded.classifier.training.config.window == 16
        assert loaded.classifier.training.config.lr == 1e-2


def _write_version_1(directory, model_config: ModelConfig, extra: dict) -> None:
    """A checkpoint exactly as the untyped layout wrote it: real weights, config.json by hand."""
    from safetensors.torch import save

    directory.mkdir(parents=True)
    blob = save(
        {k: v.contiguous() for k, v in build_model(model_config, seed=0).state_dict().items()}
    )
    (directory / "model.safetensors").write_bytes(blob)
    meta = {
        "format": "neme-checkpoint",
        "version": 1,
        "model": model_config.to_dict(),
        "weights": {"file": "model.safetensors", "sha256": hashlib.sha256(blob).hexdigest()},
        "extra": extra,
    }
    (directory / "config.json").write_text(json.dumps(meta, indent=2))


#: The ``extra`` of a classifier checkpoint of the untyped layout, as ``neme train`` wrote it.
V1_EXTRA = {
    "kind": "neme-classifier",
    "features": [f"f{i}" for i in range(24)],
    "normalisation": {
        "mean": [0.5] * 24,
        "std": [2.0] * 24,
        "std_floor": 0.001,
        "fitted_on": "train windows' frames",
    },
    "behaviours": list(BEHAVIOURS),
    "window": 16,
    "rate_hz": 10.0,
    "label_rule": "last_frame",
    "boundary": "drop",
    "padding": "first frame repeated (prediction of the first L-1 frames)",
    "data": {"name": "e_ds", "seed": 3, "manifest_sha256": "3c" * 32},
    "windows": {"train": 4738, "validation": 2369, "test": 2369},
    "train_config": {
        "model": {
            "architecture": "lstm",
            "input_dim": 24,
            "num_classes": 7,
            "hidden": 16,
            "layers": 1,
            "dropout": 0.0,
            "window": 32,
            "options": {},
        },
        "lr": 0.001,
        "epochs": 2,
        "patience": 5,
        "batch_size": 256,
        "sigma": 0.01,
        "window": 16,
        "stride": 2,
        "eval_stride": 2,
        "boundary": "drop",
        "seed": 0,
        "features": [f"f{i}" for i in range(24)],
        "weight_decay": 0.01,
    },
    "history": [
        {"epoch": 1, "train_loss": 1.58, "val_loss": 1.29, "val_accuracy": 0.7, "val_macro_f1": 0.3}
    ],
    "best_epoch": 1,
    "epochs_run": 1,
    "stopped_early": False,
    "metrics": {"test": {"n": 2369, "accuracy": 0.685}},
    "torch": "2.5.1",
}


def test_a_checkpoint_of_the_untyped_layout_still_loads(tmp_path):
    model_config = ModelConfig("lstm", hidden=16, window=16)
    _write_version_1(tmp_path / "v1", model_config, V1_EXTRA)
    model, ckpt, extra = load_checkpoint(tmp_path / "v1")
    c = ckpt.classifier
    assert ckpt.kind == "neme-classifier" and ckpt.window == 16 and ckpt.model == model_config
    assert c.features == tuple(V1_EXTRA["features"]) and c.behaviours == BEHAVIOURS
    assert c.normalisation == Normalisation((0.5,) * 24, (2.0,) * 24)
    assert c.boundary == "drop" and c.data["seed"] == 3 and c.metrics["test"]["accuracy"] == 0.685
    assert c.training.windows["train"] == 4738 and c.training.history[0]["val_loss"] == 1.29
    # the old train config had its own window: it becomes the model's
    assert c.training.config.window == 16 and c.training.config.model.window == 16
    assert c.training.config.boundary == "drop" and c.training.config.lr == 0.001
    assert extra == {**V1_EXTRA, "train_config": c.training.config.to_dict()}
    # and it predicts like a new checkpoint
    from neme.classifier.predict import Predictor

    p = Predictor.from_checkpoint(tmp_path / "v1")
    assert p.window == 16 and p.classes == BEHAVIOURS and p.boundary == "drop"
    assert p.predict_proba(np.zeros((20, 24))).shape == (20, 7)
    # re-saved, it is the same config in the typed layout
    save_checkpoint(tmp_path / "v2", model, ckpt)
    assert read_checkpoint_config(tmp_path / "v2") == ckpt


def test_an_untyped_layout_with_a_partial_extra_still_loads(tmp_path):
    extra = {k: V1_EXTRA[k] for k in ("features", "normalisation", "behaviours", "window")}
    _write_version_1(tmp_path / "v1", ModelConfig("lstm", hidden=16, window=16), extra)
    c = load_checkpoint(tmp_path / "v1").config.classifier
    assert c.boundary == "keep" and c.training is None and c.data == {}


@pytest.mark.parametrize(
    "edit, where, key",
    [
        (lambda m: m.update(learning_rate=0.1), r"config\.json", "learning_rate"),
        (lambda m: m["classifier"].update(windw=3), r"config\.json: classifier", "windw"),
        (
            lambda m: m["classifier"]["normalisation"].update(median=[0] * 24),
            r"config\.json: classifier\.normalisation",
            "median",
        ),
        (
            lambda m: m["classifier"]["training"].update(epochz=3),
            r"config\.json: classifier\.training",
            "epochz",
        ),
        (
            lambda m: m["classifier"]["training"]["config"].update(lerning_rate=3),
            r"config\.json: classifier\.training\.config",
            "lerning_rate",
        ),
    ],
)
def test_an_unknown_key_is_refused_naming_the_file_and_the_key(tmp_path, edit, where, key):
    config = classifier_config(ModelConfig("lstm", hidden=16))
    directory = save_checkpoint(tmp_path / "ck", build_model(config.model, seed=0), config)
    _edit_config(directory, edit)
    path = str(directory / "config.json")
    with pytest.raises(CheckpointError, match=rf"{where}.*unknown .*\['{key}'\]") as refused:
        load_checkpoint(directory)
    assert path in str(refused.value)


def test_an_unknown_key_of_the_untyped_layout_is_refused_naming_the_file_and_the_key(tmp_path):
    _write_version_1(
        tmp_path / "v1", ModelConfig("lstm", hidden=16, window=16), {**V1_EXTRA, "windw": 3}
    )
    with pytest.raises(CheckpointError, match=r"config\.json: extra: unknown .*\['windw'\]"):
        load_checkpoint(tmp_path / "v1")
    _write_version_1(tmp_path / "w", ModelConfig("lstm", hidden=16, window=32), V1_EXTRA)
    with pytest.raises(CheckpointError, match="window 16 differs from the model's window 32"):
        load_checkpoint(tmp_path / "w")


def test_another_kinds_section_is_kept_as_written(tmp_path):
    config = ModelConfig("lstm", hidden=16, input_dim=74, num_classes=24)
    extra = {"kind": "neme-policy", "horizon": 10, "normalisation": {"action": {"mean": [0.0]}}}
    directory = save_checkpoint(tmp_path / "p", build_model(config, seed=0), config, extra)
    _, ckpt, back = load_checkpoint(directory)
    assert ckpt.kind == "neme-policy" and ckpt.classifier is None and back == extra
    assert json.loads((directory / "config.json").read_text())["extra"] == extra
    with pytest.raises(CheckpointError, match="cannot hold a classifier section"):
        dataclasses.replace(classifier_config(ModelConfig("lstm")), kind="neme-policy")


def test_a_classifier_section_must_match_the_model():
    with pytest.raises(CheckpointError, match=r"24 features.*input_dim 3"):
        classifier_config(ModelConfig("lstm", input_dim=3))


@pytest.fixture
def checkpoint(tmp_path):
    config = ModelConfig("lstm", hidden=16)
    return save_checkpoint(
        tmp_path / "ck", build_model(config, seed=0), classifier_config(config, trained=False)
    )


def _edit_config(directory, edit):
    path = directory / "config.json"
    meta = json.loads(path.read_text())
    edit(meta)
    path.write_text(json.dumps(meta))


def test_a_checkpoint_holding_a_pickle_is_refused(checkpoint):
    torch.save({"x": 1}, checkpoint / "optimizer.pt")
    with pytest.raises(
        CheckpointError,
        match=r"pickle-capable file\(s\) \['optimizer.pt'\].*"
        "never unpickles",
    ):
        load_checkpoint(checkpoint)


def test_a_pickle_disguised_as_safetensors_is_refused_not_unpickled(checkpoint):
    torch.save(
        build_model(ModelConfig("lstm", hidden=16)).state_dict(), checkpoint / "model.safetensors"
    )
    with pytest.raises(CheckpointError, match="SHA-256"):
        load_checkpoint(checkpoint)
    import hashlib

    digest = hashlib.sha256((checkpoint / "model.safetensors").read_bytes()).hexdigest()
    _edit_config(checkpoint, lambda m: m["weights"].update(sha256=digest))
    with pytest.raises(CheckpointError, match="not a safetensors file"):
        load_checkpoint(checkpoint)


def test_a_tampered_config_is_refused(checkpoint):
    _edit_config(checkpoint, lambda m: m["model"].update(hidden=64))
    with pytest.raises(CheckpointError, match=r"do not match the config.*shape mismatches"):
        load_checkpoint(checkpoint)
    _edit_config(checkpoint, lambda m: m["model"].update(hidden=16, architecture="gru"))
    with pytest.raises(
        CheckpointError,
        match="unknown architecture 'gru'; valid architectures: "
        "lstm, transformer, xlstm, mamba, mamba2",
    ):
        load_checkpoint(checkpoint)
    _edit_config(checkpoint, lambda m: m.update(format="something-else"))
    with pytest.raises(CheckpointError, match="not a NeME checkpoint"):
        load_checkpoint(checkpoint)


def test_tampered_weights_and_missing_files_are_refused(checkpoint):
    blob = bytearray((checkpoint / "model.safetensors").read_bytes())
    blob[-1] ^= 0xFF
    (checkpoint / "model.safetensors").write_bytes(bytes(blob))
    with pytest.raises(CheckpointError, match="does not match the SHA-256"):
        load_checkpoint(checkpoint)
    (checkpoint / "config.json").unlink()
    with pytest.raises(CheckpointError, match="has no config.json"):
        load_checkpoint(checkpoint)
    with pytest.raises(CheckpointError, match="does not exist"):
        load_checkpoint(checkpoint / "nope")


def test_saving_refuses_weights_of_another_config_and_non_json_extra(tmp_path):
    model = build_model(ModelConfig("mamba", hidden=16))
    config = ModelConfig("mamba", hidden=16)
    with pytest.raises(CheckpointError, match="do not match the config"):
        save_checkpoint(tmp_path / "a", model, ModelConfig("mamba", hidden=64))
    with pytest.raises(CheckpointError, match=r"extra\.when has type object"):
        save_checkpoint(tmp_path / "b", model, config, {"kind": "other", "when": object()})
    with pytest.raises(CheckpointError, match="not a finite number"):
        save_checkpoint(tmp_path / "c", model, config, {"kind": "other", "loss": math.nan})
    with pytest.raises(CheckpointError, match=r"unknown classifier key\(s\) \['when'\]"):
        save_checkpoint(tmp_path / "d", model, config, {"when": 1})
    assert not (tmp_path / "b" / "config.json").exists()


def test_saving_and_loading_do_not_disturb_the_callers_rng(tmp_path):
    config = ModelConfig("mamba2", hidden=16)
    model = build_model(config, seed=0)
    torch.manual_seed(5)
    expected = torch.rand(3)
    torch.manual_seed(5)
    load_checkpoint(save_checkpoint(tmp_path / "ck", model, config))
    assert torch.equal(torch.rand(3), expected)


# -- configuration -------------------------------------------------------------------------------


def test_config_json_round_trip_and_clear_errors():
    config = ModelConfig("xlstm", hidden=128, layers=5, window=64, options={"pattern": "mlstm"})
    again = ModelConfig.from_dict(json.loads(json.dumps(config.to_dict())))
    assert again == config and hash(again) == hash(config)
    assert again != config.replace(layers=3)
    assert config.to_dict()["options"]["heads"] == default_options("xlstm")["heads"]
    with pytest.raises(
        ModelConfigError, match="valid architectures: lstm, transformer, xlstm, mamba, mamba2"
    ):
        ModelConfig("s4")
    with pytest.raises(ModelConfigError, match=r"unknown mamba option\(s\) \['d_stat'\]"):
        ModelConfig("mamba", options={"d_stat": 8})
    with pytest.raises(ModelConfigError, match=r"hidden=0 must be a positive int"):
        ModelConfig("lstm", hidden=0)
    with pytest.raises(ModelConfigError, match=r"valid heads for hidden 64: \[1, 2, 4, 8, 16"):
        build_model(ModelConfig("transformer", hidden=64, options={"heads": 3}))
    with pytest.raises(ModelConfigError, match=r"valid headdims: \[1, 2, 4, 8, 16, 32\]"):
        build_model(ModelConfig("mamba2", hidden=16, options={"headdim": 12}))
    with pytest.raises(ModelConfigError, match="pattern='msx'"):
        build_model(ModelConfig("xlstm", layers=3, options={"pattern": "msx"}))


def test_transformer_refuses_windows_longer_than_its_positions():
    model = build_model(ModelConfig("transformer", hidden=16, window=32))
    with pytest.raises(ValueError, match="longer than max_len=32"):
        model(torch.zeros(1, 33, 24))
