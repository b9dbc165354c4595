"""Checkpoints: safetensors weights + a typed JSON config; loading never unpickles.

Example:
    >>> import tempfile
    >>> from neme.classifier.models import (CheckpointConfig, ClassifierSection, ModelConfig,
    ...     Normalisation, build_model, load_checkpoint, save_checkpoint)
    >>> model_config = ModelConfig("lstm", hidden=16, window=32)
    >>> config = CheckpointConfig(model_config, ClassifierSection(
    ...     features=tuple(f"f{i}" for i in range(24)),
    ...     behaviours=("wave", "shake", "pick", "walk", "pick_walk", "still", "pick_still"),
    ...     normalisation=Normalisation((0.0,) * 24, (1.0,) * 24)))
    >>> d = save_checkpoint(tempfile.mkdtemp(), build_model(model_config, seed=0), config)
    >>> model, loaded, _ = load_checkpoint(d)
    >>> loaded == config, loaded.window, loaded.classifier.behaviours[0]
    (True, 32, 'wave')

A checkpoint is a directory with two files:

- ``model.safetensors``: the ``state_dict`` (``safetensors.torch.save_file``);
- ``config.json``: :meth:`CheckpointConfig.to_dict`, ``{"format": "neme-checkpoint",
  "version": 2, "kind": "neme-classifier", "model": <ModelConfig>, "weights": {"file":
  "model.safetensors", "sha256": ...}, "classifier": <ClassifierSection>}``. The classifier
  section holds the feature set, the normalisation statistics, the behaviours in class-id
  order, the window rule, the training data identity, the metrics and how the weights were
  trained (:class:`TrainingRecord`); the window length is the model's (``model.window``).
  It is read back strictly: an unknown key is refused, naming the file and the key.

Checkpoints of another kind (a policy's) pass their :class:`ModelConfig` and a JSON-able
dict to :func:`save_checkpoint`; the dict is kept as written in ``"extra"`` and handed back as
the third item of :func:`load_checkpoint`.

Version 1 files (``"extra"`` holding the classifier's settings as an untyped dict) are still
read: :meth:`CheckpointConfig.from_extra` maps that layout onto the typed one, and
:meth:`CheckpointConfig.to_extra` gives it back. Numpy arrays and tensors become lists, dict
keys become strings, NaN/inf are refused (JSON cannot hold them).

Both files are written atomically (:func:`neme.io.atomic.atomic_file`); the config (which
carries the weights' SHA-256) is written last, so a half-written checkpoint is detected on load.
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import json
import math
import os
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np
import torch
from torch import nn

from neme.classifier.models.registry import ModelConfig, build_model
from neme.classifier.windows import BOUNDARY_MODES, LABEL_RULE, STD_FLOOR, Normalizer
from neme.errors import NemeError
from neme.fields import check_fields
from neme.io.atomic import atomic_file

if TYPE_CHECKING:
    from neme.classifier.train import TrainConfig

WEIGHTS = "model.safetensors"
CONFIG = "config.json"
FORMAT = "neme-checkpoint"
#: The layout written; version 1 (untyped ``extra``) is still read.
VERSION = 2
READABLE_VERSIONS = (1, 2)
#: The ``kind`` of a NeME classifier checkpoint.
CLASSIFIER_KIND = "neme-classifier"
#: How the first L - 1 frames of a recording are predicted (:mod:`neme.classifier.predict`).
PADDING = "first frame repeated (prediction of the first L-1 frames)"
#: Files that may hold pickles; a checkpoint directory containing one is refused.
PICKLE_SUFFIXES = (".pt", ".pth", ".pkl", ".pickle", ".ckpt", ".bin", ".joblib", ".npy", ".npz")


class CheckpointError(NemeError, ValueError):
    """A checkpoint directory that cannot be saved or loaded; the message says why."""


def _jsonable(value: Any, where: str) -> Any:
    if isinstance(value, Mapping):
        return {str(k): _jsonable(v, f"{where}.{k}" if where else str(k)) for k, v in value.items()}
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
        raise CheckpointError(f"{where} = {value} is not a finite number; JSON cannot hold it")
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    raise CheckpointError(
        f"{where} has type {type(value).__name__}, which is not JSON "
        "(use dicts, lists, str, numbers, numpy arrays or tensors)"
    )


def _names(value: Any, what: str) -> tuple[str, ...]:
    if isinstance(value, (str, Mapping)) or not isinstance(value, Sequence):
        raise CheckpointError(f"{what} must be a list of names, not {type(value).__name__}")
    if not all(isinstance(v, str) for v in value):
        raise CheckpointError(f"{what} must be a list of names (strings)")
    return tuple(value)


def _require(d: Mapping[str, Any], keys: Sequence[str], where: str) -> None:
    missing = [k for k in keys if k not in d]
    if missing:
        raise CheckpointError(f"{where} lacks {missing}; re-save the checkpoint with neme train")


@contextlib.contextmanager
def _wrapped(where: str) -> Iterator[None]:
    """Re-raise a config error from a nested reader as a :class:`CheckpointError` at ``where``."""
    try:
        yield
    except CheckpointError:
        raise
    except (NemeError, TypeError, ValueError, KeyError) as exc:
        raise CheckpointError(f"{where}: {exc}") from exc


@dataclass(frozen=True)
class Normalisation:
    """Per-feature mean and std of the training frames (:class:`neme.classifier.windows.Normalizer`).

    >>> n = Normalisation((0.0, 1.0), (1.0, 2.0))
    >>> n.normalizer()([[1.0, 3.0]]).tolist()
    [[1.0, 1.0]]
    """

    mean: tuple[float, ...]
    std: tuple[float, ...]
    std_floor: float = STD_FLOOR
    fitted_on: str = "train windows' frames"

    def __post_init__(self) -> None:
        object.__setattr__(self, "mean", tuple(float(v) for v in self.mean))
        object.__setattr__(self, "std", tuple(float(v) for v in self.std))
        if len(self.mean) != len(self.std):
            raise CheckpointError(
                f"normalisation has {len(self.mean)} means but {len(self.std)} stds"
            )

    @classmethod
    def from_normalizer(cls, normalizer: Normalizer) -> Normalisation:
        return cls(tuple(normalizer.mean), tuple(normalizer.std), float(normalizer.std_floor))

    def normalizer(self) -> Normalizer:
        return Normalizer(np.asarray(self.mean), np.asarray(self.std), self.std_floor)

    def to_dict(self) -> dict[str, Any]:
        return {
            "mean": list(self.mean),
            "std": list(self.std),
            "std_floor": self.std_floor,
            "fitted_on": self.fitted_on,
        }

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], where: str = "normalisation") -> Normalisation:
        check_fields(cls, d, CheckpointError, where)
        _require(d, ("mean", "std"), where)
        with _wrapped(where):
            return cls(**d)


@dataclass(frozen=True)
class TrainingRecord:
    """How the weights were trained: the run's :class:`~neme.classifier.train.TrainConfig`, the
    per-epoch history, the kept (best validation loss) epoch and the windows per split."""

    config: TrainConfig | None = None
    history: tuple[dict[str, Any], ...] = ()
    best_epoch: int = 0
    epochs_run: int = 0
    stopped_early: bool = False
    windows: dict[str, int] = field(default_factory=dict)
    torch: str = ""

    def __post_init__(self) -> None:
        # JSON values from here on, so a config equals itself read back from config.json
        history = _jsonable(list(self.history), "training.history")
        object.__setattr__(self, "history", tuple(history))
        object.__setattr__(self, "windows", _jsonable(dict(self.windows), "training.windows"))

    def to_dict(self) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        d["config"] = None if self.config is None else self.config.to_dict()
        d["history"] = [dict(h) for h in self.history]
        return d

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], where: str = "training") -> TrainingRecord:
        from neme.classifier.train import TrainConfig

        check_fields(cls, d, CheckpointError, where)
        d = dict(d)
        with _wrapped(f"{where}.config"):
            if d.get("config") is not None:
                d["config"] = TrainConfig.from_dict(d["config"])
        with _wrapped(where):
            return cls(**d)


@dataclass(frozen=True)
class ClassifierSection:
    """What a NeME classifier needs beside its weights to predict, and what it was trained on.

    Attributes:
        features: the input features by name, in column order (the feature set).
        behaviours: the behaviours in class-id order.
        normalisation: the training frames' statistics, applied before the model.
        boundary: how training windows across a label boundary were handled
            (:data:`neme.classifier.windows.BOUNDARY_MODES`).
        label_rule: the label of a window (:data:`neme.classifier.windows.LABEL_RULE`).
        padding: how frames before the first full window are predicted.
        rate_hz: the frame rate the model was trained at.
        data: the training data identity (name, seed, manifest SHA-256, splits...).
        metrics: the kept weights' metrics per split (accuracy, macro-F1, confusion...).
        training: how the weights were trained (:class:`TrainingRecord`).
    """

    features: tuple[str, ...]
    behaviours: tuple[str, ...]
    normalisation: Normalisation
    boundary: str = "keep"
    label_rule: str = LABEL_RULE
    padding: str = PADDING
    rate_hz: float | None = None
    data: dict[str, Any] = field(default_factory=dict)
    metrics: dict[str, Any] = field(default_factory=dict)
    training: TrainingRecord | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "features", _names(self.features, "classifier.features"))
        object.__setattr__(self, "behaviours", _names(self.behaviours, "classifier.behaviours"))
        # JSON values from here on, so a config equals itself read back from config.json
        object.__setattr__(self, "data", _jsonable(dict(self.data), "classifier.data"))
        object.__setattr__(self, "metrics", _jsonable(dict(self.metrics), "classifier.metrics"))
        if not isinstance(self.normalisation, Normalisation):
            raise CheckpointError("classifier.normalisation must be a Normalisation")
        if len(self.normalisation.mean) != len(self.features):
            raise CheckpointError(
                f"classifier.normalisation has {len(self.normalisation.mean)} means for "
                f"{len(self.features)} features"
            )
        if self.boundary not in BOUNDARY_MODES:
            raise CheckpointError(
                f"classifier.boundary={self.boundary!r}; valid: {', '.join(BOUNDARY_MODES)}"
            )

    def to_dict(self) -> dict[str, Any]:
        return {
            "features": list(self.features),
            "behaviours": list(self.behaviours),
            "normalisation": self.normalisation.to_dict(),
            "boundary": self.boundary,
            "label_rule": self.label_rule,
            "padding": self.padding,
            "rate_hz": self.rate_hz,
            "data": self.data,
            "metrics": self.metrics,
            "training": None if self.training is None else self.training.to_dict(),
        }

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], where: str = "classifier") -> ClassifierSection:
        check_fields(cls, d, CheckpointError, where)
        _require(d, ("features", "behaviours", "normalisation"), where)
        d = dict(d)
        d["normalisation"] = Normalisation.from_dict(d["normalisation"], f"{where}.normalisation")
        if d.get("training") is not None:
            d["training"] = TrainingRecord.from_dict(d["training"], f"{where}.training")
        with _wrapped(where):
            return cls(**d)


@dataclass(frozen=True)
class WeightsRecord:
    """The weights file of a checkpoint and its SHA-256 (written by :func:`save_checkpoint`)."""

    file: str = WEIGHTS
    sha256: str = ""

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], where: str = "weights") -> WeightsRecord:
        check_fields(cls, d, CheckpointError, where)
        return cls(**d)


#: The keys ``extra`` held in a version 1 classifier checkpoint, by the typed field they map to.
_V1_SECTION = ("features", "behaviours", "boundary", "label_rule", "padding", "rate_hz", "data")
_V1_TRAINING = ("history", "best_epoch", "epochs_run", "stopped_early", "windows", "torch")
_V1_KEYS = frozenset(
    {"kind", "window", "normalisation", "metrics", "train_config", *_V1_SECTION, *_V1_TRAINING}
)


@dataclass(frozen=True)
class CheckpointConfig:
    """A checkpoint's ``config.json``, typed: the model, the kind and the kind's section.

    Attributes:
        model: rebuilds the network; ``model.window`` is the window length L.
        classifier: a NeME classifier's section (``kind == "neme-classifier"``); ``None``
            for a bare model or a checkpoint of another kind.
        kind: what the checkpoint is (``"neme-classifier"``, ``"neme-policy"``...).
        extra: the JSON section of a kind without a typed section (a policy's), as written.
        weights: the weights file and its SHA-256, set by :func:`save_checkpoint` (not part of
            equality: it describes the file, not the configuration).
        format, version: the file format, checked on load.
    """

    model: ModelConfig
    classifier: ClassifierSection | None = None
    kind: str = CLASSIFIER_KIND
    extra: dict[str, Any] = field(default_factory=dict)
    weights: WeightsRecord | None = field(default=None, compare=False)
    format: str = FORMAT
    version: int = VERSION

    def __post_init__(self) -> None:
        if not isinstance(self.model, ModelConfig):
            raise CheckpointError(
                f"CheckpointConfig.model must be a ModelConfig, not {self.model!r}"
            )
        if not isinstance(self.kind, str) or not self.kind:
            raise CheckpointError(
                f"CheckpointConfig.kind must be a non-empty str, not {self.kind!r}"
            )
        object.__setattr__(self, "extra", dict(self.extra))
        c = self.classifier
        if c is None:
            return
        if self.kind != CLASSIFIER_KIND:
            raise CheckpointError(
                f"a {self.kind!r} checkpoint cannot hold a classifier section "
                f"(kind must be {CLASSIFIER_KIND!r})"
            )
        if self.extra:
            raise CheckpointError(
                f"a classifier checkpoint keeps its settings in the classifier section, not in "
                f"extra (got extra keys {sorted(self.extra)})"
            )
        if len(c.features) != self.model.input_dim or len(c.behaviours) != self.model.num_classes:
            raise CheckpointError(
                f"classifier section ({len(c.features)} features, {len(c.behaviours)} "
                f"behaviours) does not match the model (input_dim {self.model.input_dim}, "
                f"num_classes {self.model.num_classes})"
            )

    @property
    def window(self) -> int:
        """The window length L in frames (the model's)."""
        return self.model.window

    def replace(self, **changes: Any) -> CheckpointConfig:
        """A copy with some fields changed (``dataclasses.replace``)."""
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        """The JSON-ready ``config.json`` (sections that are not set are left out)."""
        d: dict[str, Any] = {
            "format": self.format,
            "version": self.version,
            "kind": self.kind,
            "model": self.model.to_dict(),
        }
        if self.weights is not None:
            d["weights"] = dataclasses.asdict(self.weights)
        if self.classifier is not None:
            d["classifier"] = self.classifier.to_dict()
        if self.extra:
            d["extra"] = self.extra
        return _jsonable(d, "")

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], where: str = CONFIG) -> CheckpointConfig:
        """Inverse of :meth:`to_dict`, strict; a version 1 layout goes through
        :meth:`from_extra`. Raises :class:`CheckpointError` naming ``where`` and the key."""
        if not isinstance(d, Mapping) or d.get("format") != FORMAT:
            raise CheckpointError(
                f'{where} is not a NeME checkpoint config (expected "format": "{FORMAT}")'
            )
        if d.get("version") not in READABLE_VERSIONS:
            raise CheckpointError(
                f"{where} has version {d.get('version')!r}; this NeME reads versions "
                f"{list(READABLE_VERSIONS)} (a newer NeME wrote it: upgrade NeME)"
            )
        _require(d, ("model",), where)
        with _wrapped(f"{where}: bad model config"):
            model = ModelConfig.from_dict(d["model"])
        if d["version"] == 1:
            check_fields(_V1Layout, d, CheckpointError, where)
            config = cls.from_extra(model, d.get("extra") or {}, f"{where}: extra")
        else:
            check_fields(cls, d, CheckpointError, where)
            section = d.get("classifier")
            with _wrapped(where):
                config = cls(
                    model,
                    None
                    if section is None
                    else ClassifierSection.from_dict(section, f"{where}: classifier"),
                    d.get("kind", CLASSIFIER_KIND),
                    d.get("extra") or {},
                )
        if d.get("weights") is not None:
            config = config.replace(
                weights=WeightsRecord.from_dict(d["weights"], f"{where}: weights")
            )
        return config

    @classmethod
    def from_extra(
        cls, model: ModelConfig, extra: Mapping[str, Any], where: str = "extra"
    ) -> CheckpointConfig:
        """The typed config of a version 1 layout: ``model`` plus the untyped ``extra`` dict.

        ``extra["kind"]`` (default ``"neme-classifier"``) picks the kind. A classifier's keys
        (``features``, ``behaviours``, ``normalisation``, ``window``, ``train_config``...) map
        onto :class:`ClassifierSection`; an unknown key is refused. Another kind keeps
        ``extra`` as written.

        >>> from neme.classifier.models import ModelConfig
        >>> c = CheckpointConfig.from_extra(ModelConfig(input_dim=2, num_classes=2, window=16),
        ...     {"features": ["a", "b"], "behaviours": ["wave", "still"], "window": 16,
        ...      "normalisation": {"mean": [0, 0], "std": [1, 1]}})
        >>> c.window, c.classifier.features
        (16, ('a', 'b'))
        >>> CheckpointConfig.from_extra(ModelConfig(), {"kind": "neme-policy", "horizon": 10}).extra
        {'kind': 'neme-policy', 'horizon': 10}
        """
        if not isinstance(extra, Mapping):
            raise CheckpointError(f"{where} must be a JSON object, not {type(extra).__name__}")
        kind = extra.get("kind", CLASSIFIER_KIND)
        if kind != CLASSIFIER_KIND:
            with _wrapped(where):
                return cls(model, None, kind, _jsonable(dict(extra), "extra"))
        unknown = sorted(set(extra) - _V1_KEYS)
        if unknown:
            raise CheckpointError(
                f"{where}: unknown classifier key(s) {unknown}; valid keys: {sorted(_V1_KEYS)}"
            )
        if "window" in extra and int(extra["window"]) != model.window:
            raise CheckpointError(
                f"{where}: window {extra['window']} differs from the model's window {model.window}"
            )
        if set(extra) <= {"kind", "window"}:
            return cls(model, None, kind)  # a bare model
        _require(extra, ("features", "behaviours", "normalisation"), where)
        training = None
        if "train_config" in extra or any(k in extra for k in _V1_TRAINING):
            training = TrainingRecord.from_dict(
                {
                    "config": extra.get("train_config"),
                    **{k: extra[k] for k in _V1_TRAINING if k in extra},
                },
                f"{where} (training)",
            )
        with _wrapped(where):
            section = ClassifierSection(
                **{k: extra[k] for k in _V1_SECTION if k in extra},
                normalisation=Normalisation.from_dict(
                    extra["normalisation"], f"{where}: normalisation"
                ),
                metrics=dict(extra.get("metrics") or {}),
                training=training,
            )
            return cls(model, section, kind)

    def to_extra(self) -> dict[str, Any]:
        """The version 1 ``extra`` dict of this config (the inverse of :meth:`from_extra`)."""
        if self.classifier is None:
            return {"kind": self.kind, **self.extra}
        c = self.classifier.to_dict()
        t = c.pop("training") or {}
        out = {"kind": self.kind, "window": self.window, **c}
        if t.get("config") is not None:
            out["train_config"] = t["config"]
        out.update({k: t[k] for k in _V1_TRAINING if k in t})
        return out


@dataclass(frozen=True)
class _V1Layout:
    """The top-level keys of a version 1 ``config.json``."""

    format: str = FORMAT
    version: int = 1
    model: dict = field(default_factory=dict)
    weights: dict = field(default_factory=dict)
    extra: dict = field(default_factory=dict)


class LoadedCheckpoint(NamedTuple):
    """What :func:`load_checkpoint` returns: the model (eval mode), its typed config, and the
    version 1 ``extra`` view of it (:meth:`CheckpointConfig.to_extra`, for callers that still
    read the untyped layout)."""

    model: nn.Module
    config: CheckpointConfig
    extra: dict[str, Any]


def _fresh_model(config: ModelConfig) -> nn.Module:
    """Build ``config`` without touching the caller's global RNG stream."""
    with torch.random.fork_rng(devices=[]):
        return build_model(config)


def save_checkpoint(
    directory: str | os.PathLike,
    model: nn.Module,
    config: CheckpointConfig | ModelConfig,
    extra: Mapping[str, Any] | None = None,
) -> Path:
    """Write ``model.safetensors`` and ``config.json`` into ``directory`` (created if needed).

    ``config`` is a :class:`CheckpointConfig`; a checkpoint of a kind without a typed section
    passes its :class:`ModelConfig` and its section as ``extra`` (version 1 layout, mapped by
    :meth:`CheckpointConfig.from_extra`). Returns the directory.

    Raises:
        CheckpointError: ``extra`` is not JSON-able or not a valid section, or the model's
            weights are not those of the config.
    """
    from safetensors.torch import save

    if isinstance(config, ModelConfig):
        config = CheckpointConfig.from_extra(config, dict(extra or {}))
    elif extra is not None:
        raise CheckpointError(
            "save_checkpoint takes extra only with a ModelConfig; a CheckpointConfig holds "
            "its sections itself"
        )
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    expected = _fresh_model(config.model).state_dict()
    state = {k: v.detach().cpu().contiguous() for k, v in model.state_dict().items()}
    _check_state(
        state, expected, f"model passed to save_checkpoint for {config.model.architecture}"
    )
    blob = save(state, metadata={"format": FORMAT})
    meta = config.replace(
        weights=WeightsRecord(WEIGHTS, hashlib.sha256(blob).hexdigest()),
        format=FORMAT,
        version=VERSION,
    ).to_dict()
    text = json.dumps(meta, indent=2, sort_keys=False, allow_nan=False) + "\n"
    with atomic_file(directory / WEIGHTS, "wb") as f:
        f.write(blob)
    with atomic_file(directory / CONFIG, "w") as f:
        f.write(text)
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


def _checked_directory(directory: Path) -> None:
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


def read_checkpoint_config(directory: str | os.PathLike) -> CheckpointConfig:
    """The typed ``config.json`` of a checkpoint directory, without loading the weights.

    Raises:
        CheckpointError: not JSON, not a NeME checkpoint, a version this NeME cannot read, or
            a key that is not a field (the message names the file and the key).
    """
    path = Path(directory) / CONFIG
    try:
        meta = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise CheckpointError(f"checkpoint {Path(directory)} has no {CONFIG}") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise CheckpointError(f"{path} is not valid JSON: {exc}") from exc
    return CheckpointConfig.from_dict(meta, str(path))


def load_checkpoint(directory: str | os.PathLike) -> LoadedCheckpoint:
    """Load ``(model, config, extra)`` from a checkpoint directory; the model is in eval mode.

    ``config`` is the typed :class:`CheckpointConfig`; ``extra`` its version 1 view
    (:meth:`CheckpointConfig.to_extra`). Only ``safetensors`` and ``json`` parsers run: nothing
    is unpickled. Refused, with a :class:`CheckpointError` saying what to do: a missing
    directory or file, a directory holding pickle-capable files (``*.pt``, ``*.pkl``, ...), a
    config that is not a NeME checkpoint, has an unknown key or names an unknown architecture,
    weights whose SHA-256 differs from the config's (tampered or half-written), weights whose
    names or shapes do not match the config.
    """
    from safetensors.torch import load

    directory = Path(directory)
    _checked_directory(directory)
    config = read_checkpoint_config(directory)
    blob = (directory / WEIGHTS).read_bytes()
    digest = hashlib.sha256(blob).hexdigest()
    if config.weights is None or digest != config.weights.sha256:
        raise CheckpointError(
            f"{directory / WEIGHTS} does not match the SHA-256 recorded in "
            f"{CONFIG} (the weights or the config were modified, or the "
            "save was interrupted); re-save the checkpoint"
        )
    try:
        state = load(blob)
    except Exception as exc:
        raise CheckpointError(f"{directory / WEIGHTS} is not a safetensors file: {exc}") from exc
    with _wrapped(str(directory / CONFIG)):
        model = _fresh_model(config.model)
    _check_state(state, model.state_dict(), str(directory / WEIGHTS))
    model.load_state_dict(state, strict=True)
    model.eval()
    return LoadedCheckpoint(model, config, config.to_extra())
