"""NeME classifiers: shapes, scans vs their references, causality, determinism, learning,
checkpoints that never unpickle, and configuration errors."""

import json
import math

import numpy as np
import pytest
import torch

from neme.classifier.models import (
    ARCHITECTURES,
    CheckpointError,
    ModelConfig,
    ModelConfigError,
    build_model,
    default_options,
    load_checkpoint,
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

EXTRA = {
    "features": [f"f{i}" for i in range(24)],
    "mean": np.linspace(0, 1, 24),
    "std": np.ones(24, dtype=np.float32),
    "behaviours": {"wave": 0, "shake": 1},
    "window": 32,
    "data": {"sha256": "ab" * 32},
    "metrics": {"val_acc": np.float64(0.7)},
}


@pytest.mark.parametrize("architecture", ARCHITECTURES)
def test_checkpoint_round_trip_gives_identical_logits(tmp_path, architecture):
    config = ModelConfig(
        architecture,
        hidden=16,
        layers=2,
        options=({"positional": "sinusoidal"} if architecture == "transformer" else {}),
    )
    model = build_model(config, seed=0).eval()
    save_checkpoint(tmp_path / "ck", model, config, EXTRA)
    loaded, config2, extra = load_checkpoint(tmp_path / "ck")
    assert config2 == config and not loaded.training
    x = torch.randn(4, 32, 24)
    with torch.inference_mode():
        assert torch.equal(model(x), loaded(x))
    assert extra["mean"] == pytest.approx(list(np.linspace(0, 1, 24)))
    assert extra["behaviours"] == {"wave": 0, "shake": 1} and extra["metrics"]["val_acc"] == 0.7
    assert sorted(p.name for p in (tmp_path / "ck").iterdir()) == [
        "config.json",
        "model.safetensors",
    ]


@pytest.fixture
def checkpoint(tmp_path):
    config = ModelConfig("lstm", hidden=16)
    return save_checkpoint(tmp_path / "ck", build_model(config, seed=0), config, EXTRA)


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
    with pytest.raises(CheckpointError, match="do not match the config"):
        save_checkpoint(tmp_path / "a", model, ModelConfig("mamba", hidden=64))
    with pytest.raises(CheckpointError, match=r"extra\.when has type object"):
        save_checkpoint(tmp_path / "b", model, ModelConfig("mamba", hidden=16), {"when": object()})
    with pytest.raises(CheckpointError, match="not a finite number"):
        save_checkpoint(tmp_path / "c", model, ModelConfig("mamba", hidden=16), {"loss": math.nan})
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
