"""Checkpoints: safetensors weights + a JSON config; loading never unpickles.

Example:
    >>> import tempfile, torch
    >>> from neme.classifier.models import ModelConfig, build_model, save_checkpoint, load_checkpoint
    >>> model = build_model(ModelConfig("lstm", hidden=16), seed=0)
    >>> d = tempfile.mkdtemp()
    >>> _ = save_checkpoint(d, model, ModelConfig("lstm", hidden=16),
    ...                 {"features": ["f%d" % i for i in range(24)], "window": 32})
    >>> model2, config, extra = load_checkpoint(d)
    >>> extra["window"]
    32

A checkpoint is a directory with two files:

- ``model.safetensors``: the ``state_dict`` (``safetensors.torch.save_file``);
- ``config.json``: ``{"format": "neme-checkpoint", "version": 1, "model": <ModelConfig>,
  "weights": {"file": "model.safetensors", "sha256": ...}, "extra": {...}}`` where ``extra``
  is whatever the training code passes (feature names, normalisation mean/std, behaviour
  map, window length, data identity, metrics); numpy arrays and tensors become lists, dict
  keys become strings, NaN/inf are refused (JSON cannot hold them).

Both files are written to a temporary name, fsynced and moved into place with
``os.replace``; the config (which carries the weights' SHA-256) is written last, so a
half-written checkpoint is detected on load.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from neme.classifier.models.registry import ModelConfig, ModelConfigError, build_model
from neme.errors import NemeError

WEIGHTS = "model.safetensors"
CONFIG = "config.json"
FORMAT = "neme-checkpoint"
VERSION = 1
#: Files that may hold pickles; a checkpoint directory containing one is refused.
PICKLE_SUFFIXES = (".pt", ".pth", ".pkl", ".pickle", ".ckpt", ".bin", ".joblib", ".npy", ".npz")


class CheckpointError(NemeError, ValueError):
    """A checkpoint directory that cannot be saved or loaded; the message says why."""


def _jsonable(value: Any, where: str) -> Any:
    if isinstance(value, dict):
        return {str(k): _jsonable(v, f"{where}.{k}") for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v, f"{where}[{i}]") for i, v in enumerate(value)]
    if isinstance(value, torch.Tensor):
        value = value.detach().cpu().numpy()
    if isinstance(value, np.ndarray):
        return _jsonable(value.tolist(), where)
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, Path):
        return str(value)
    if isinstance(value, float) and not math.isfinite(value):
        raise CheckpointError(f"extra{where} = {value} is not a finite number; JSON cannot hold it")
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    raise CheckpointError(
        f"extra{where} has type {type(value).__name__}, which is not JSON "
        "(use dicts, lists, str, numbers, numpy arrays or tensors)"
    )


def _write_atomic(path: Path, data: bytes) -> None:
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def _fresh_model(config: ModelConfig) -> nn.Module:
    """Build ``config`` without touching the caller's global RNG stream."""
    with torch.random.fork_rng(devices=[]):
        return build_model(config)


def save_checkpoint(
    directory: str | os.PathLike,
    model: nn.Module,
    config: ModelConfig,
    extra: dict[str, Any] | None = None,
) -> Path:
    """Write ``model.safetensors`` and ``config.json`` into ``directory`` (created if needed).

    Returns the directory. Raises :class:`CheckpointError` if ``extra`` is not JSON-able or
    the model's weights are not those of ``config``.
    """
    from safetensors.torch import save

    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    expected = _fresh_model(config).state_dict()
    state = {k: v.detach().cpu().contiguous() for k, v in model.state_dict().items()}
    _check_state(state, expected, f"model passed to save_checkpoint for {config.architecture}")
    blob = save(state, metadata={"format": FORMAT})
    meta = {
        "format": FORMAT,
        "version": VERSION,
        "model": config.to_dict(),
        "weights": {"file": WEIGHTS, "sha256": hashlib.sha256(blob).hexdigest()},
        "extra": _jsonable(dict(extra or {}), ""),
    }
    text = json.dumps(meta, indent=2, sort_keys=False, allow_nan=False) + "\n"
    _write_atomic(directory / WEIGHTS, blob)
    _write_atomic(directory / CONFIG, text.encode())
    return directory


def _check_state(state: dict, expected: dict, what: str) -> None:
    missing = sorted(set(expected) - set(state))
    unexpected = sorted(set(state) - set(expected))
    shapes = [
        f"{k}: {tuple(state[k].shape)} != {tuple(v.shape)}"
        for k, v in expected.items()
        if k in state and tuple(state[k].shape) != tuple(v.shape)
    ]
    if missing or unexpected or shapes:
        raise CheckpointError(
            f"{what}: weights do not match the config: missing {missing[:5]}, "
            f"unexpected {unexpected[:5]}, shape mismatches (found != "
            f"expected) {shapes[:5]}"
        )


def load_checkpoint(directory: str | os.PathLike) -> tuple[nn.Module, ModelConfig, dict]:
    """Load ``(model, config, extra)`` from a checkpoint directory; the model is in eval mode.

    Only ``safetensors`` and ``json`` parsers run: nothing is unpickled. Refused, with a
    :class:`CheckpointError` saying what to do: a missing directory or file, a directory
    holding pickle-capable files (``*.pt``, ``*.pkl``, ...), a config that is not a NeME
    checkpoint or names an unknown architecture, weights whose SHA-256 differs from the
    config's (tampered or half-written), weights whose names or shapes do not match the
    config.
    """
    from safetensors.torch import load

    directory = Path(directory)
    if not directory.is_dir():
        raise CheckpointError(f"checkpoint directory {directory} does not exist")
    pickles = sorted(p.name for p in directory.iterdir() if p.suffix.lower() in PICKLE_SUFFIXES)
    if pickles:
        raise CheckpointError(
            f"refusing to load {directory}: it contains pickle-capable "
            f"file(s) {pickles}; NeME never unpickles. Load them yourself only "
            "if you trust their source, then re-save with save_checkpoint"
        )
    for name in (CONFIG, WEIGHTS):
        if not (directory / name).is_file():
            raise CheckpointError(
                f"checkpoint {directory} has no {name} (a NeME checkpoint "
                f"holds {CONFIG} and {WEIGHTS}, written by save_checkpoint)"
            )
    try:
        meta = json.loads((directory / CONFIG).read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise CheckpointError(f"{directory / CONFIG} is not valid JSON: {exc}") from exc
    if not isinstance(meta, dict) or meta.get("format") != FORMAT:
        raise CheckpointError(
            f'{directory / CONFIG} is not a NeME checkpoint config (expected "format": "{FORMAT}")'
        )
    if meta.get("version") != VERSION:
        raise CheckpointError(
            f"{directory / CONFIG} has version {meta.get('version')!r}; "
            f"this NeME reads version {VERSION}"
        )
    try:
        config = ModelConfig.from_dict(meta["model"])
    except (KeyError, TypeError, ModelConfigError) as exc:
        raise CheckpointError(f"{directory / CONFIG}: bad model config: {exc}") from exc
    blob = (directory / WEIGHTS).read_bytes()
    digest = hashlib.sha256(blob).hexdigest()
    if digest != (meta.get("weights") or {}).get("sha256"):
        raise CheckpointError(
            f"{directory / WEIGHTS} does not match the SHA-256 recorded in "
            f"{CONFIG} (the weights or the config were modified, or the "
            "save was interrupted); re-save the checkpoint"
        )
    try:
        state = load(blob)
    except Exception as exc:
        raise CheckpointError(f"{directory / WEIGHTS} is not a safetensors file: {exc}") from exc
    try:
        model = _fresh_model(config)
    except ModelConfigError as exc:
        raise CheckpointError(f"{directory / CONFIG}: {exc}") from exc
    _check_state(state, model.state_dict(), str(directory / WEIGHTS))
    model.load_state_dict(state, strict=True)
    model.eval()
    return model, config, meta.get("extra", {})
