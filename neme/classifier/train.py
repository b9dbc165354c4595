"""Training a NeME classifier: windows, normalisation, AdamW, early stopping, checkpoint.

Example:
    >>> from neme.classifier.models import ModelConfig
    >>> from neme.classifier.train import TrainConfig, train
    >>> config = TrainConfig(ModelConfig("lstm", hidden=64, layers=1, window=32), lr=1e-3,
    ...                      sigma=0.01, seed=0)
    >>> config.window                                            # the model's window length
    32
    >>> result = train(config, "data/demo", "runs/lstm_L32")     # doctest: +SKIP
    >>> result.metrics["test"]["accuracy"]                       # doctest: +SKIP
    0.71

Protocol (paper, section 4 "Training the Neural Meta Evaluator"):

- windows of ``model.window`` frames at 10 Hz over the configured features (default the 24-dim
  action), label = behaviour at the last frame, boundary handling ``boundary``
  (:mod:`neme.classifier.windows`); training windows every ``stride`` frames, validation and test windows
  every ``eval_stride`` frames;
- normalisation (mean/std per feature) fitted on the training windows' frames only;
- Gaussian noise ``sigma`` on the normalised training inputs, fresh each batch;
- cross-entropy, AdamW (``lr``, ``weight_decay``), at most ``epochs`` epochs, early stopping
  after ``patience`` epochs without a strict improvement of the validation loss; the weights
  of the best validation loss are kept and saved;
- per epoch: training loss, validation loss, accuracy and macro-F1 (a progress bar shows them);
- final metrics of the kept weights on validation and test: accuracy, macro-F1, per-class F1,
  confusion matrix.

The checkpoint's config is a :class:`neme.classifier.models.CheckpointConfig`: the model, and
a classifier section with the features, normalisation, behaviours, data identity, metrics and
a :class:`neme.classifier.models.TrainingRecord` of this run.

Determinism: for a seed, the initial weights (``build_model(seed=)``), the shuffling and the
noise (one seeded ``torch.Generator``) are fixed, deterministic algorithms are requested and
the thread count is fixed (``threads``, 1 by default), so the same config, data and thread
count give the same checkpoint bytes. Wall-clock times are kept out of the checkpoint (they
are in :class:`TrainResult`).
"""

from __future__ import annotations

import contextlib
import dataclasses
import logging
import os
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from neme.classifier.datasets import PreparedData, load_dataset
from neme.classifier.metrics import classification_report
from neme.classifier.models import (
    CheckpointConfig,
    ClassifierSection,
    ModelConfig,
    Normalisation,
    TrainingRecord,
    build_model,
    save_checkpoint,
)
from neme.classifier.models.checkpoint import CLASSIFIER_KIND, PADDING
from neme.classifier.windows import BOUNDARY_MODES, LABEL_RULE, Normalizer, WindowSet, add_noise
from neme.errors import NemeError
from neme.fields import check_fields
from neme.recording import ACTION_NAMES

log = logging.getLogger(__name__)

#: What ``kind`` a NeME classifier checkpoint's config says.
CHECKPOINT_KIND = CLASSIFIER_KIND


class TrainError(NemeError, ValueError):
    """A training run that cannot start (bad config, empty split...)."""


@dataclass(frozen=True)
class TrainConfig:
    """One training run. The window length is the model's (``model.window``, also
    :attr:`window`); ``model.input_dim`` and ``model.num_classes`` are set from the data
    (:meth:`model_config`).

    Attributes:
        model: the classifier to train (architecture, sizes, window length).
        lr: AdamW learning rate (paper: 1e-2, 1e-3, 1e-4).
        epochs: at most this many epochs.
        patience: stop after this many epochs without a better validation loss.
        batch_size: training windows per step.
        sigma: Gaussian input noise (normalised units); paper: 0, 0.1, 0.01.
        stride: frames between training windows.
        eval_stride: frames between validation/test windows.
        boundary: windows across a label boundary: keep (default), drop, pure; see
            :data:`neme.classifier.windows.BOUNDARY_MODES`.
        seed: initial weights, shuffling and noise.
        features: the input features by name (default the 24-dim action).
        weight_decay: AdamW weight decay.
    """

    model: ModelConfig = field(default_factory=ModelConfig)
    lr: float = 1e-3
    epochs: int = 30
    patience: int = 5
    batch_size: int = 256
    sigma: float = 0.0
    stride: int = 1
    eval_stride: int = 1
    boundary: str = field(default="keep", metadata={"choices": BOUNDARY_MODES})
    seed: int = 0
    features: tuple[str, ...] = ACTION_NAMES
    weight_decay: float = 1e-2

    def __post_init__(self) -> None:
        object.__setattr__(self, "features", tuple(self.features))
        for name in ("epochs", "patience", "batch_size", "stride", "eval_stride"):
            v = getattr(self, name)
            if not isinstance(v, int) or isinstance(v, bool) or v < 1:
                raise TrainError(f"TrainConfig.{name}={v!r} must be a positive int")
        if not self.lr > 0:
            raise TrainError(f"TrainConfig.lr={self.lr!r} must be > 0 (paper: 1e-2, 1e-3, 1e-4)")
        if self.sigma < 0:
            raise TrainError(f"TrainConfig.sigma={self.sigma!r} must be >= 0 (paper: 0, 0.1, 0.01)")
        if self.weight_decay < 0:
            raise TrainError(f"TrainConfig.weight_decay={self.weight_decay!r} must be >= 0")
        if self.boundary not in BOUNDARY_MODES:
            raise TrainError(
                f"TrainConfig.boundary={self.boundary!r}; valid: {', '.join(BOUNDARY_MODES)}"
            )

    @property
    def window(self) -> int:
        """The window length L in frames (``model.window``)."""
        return self.model.window

    def model_config(self, num_features: int, num_classes: int) -> ModelConfig:
        """The model to build for data with ``num_features`` features and ``num_classes``."""
        return self.model.replace(input_dim=num_features, num_classes=num_classes)

    def to_dict(self) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        d["model"] = self.model.to_dict()
        d["features"] = list(self.features)
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> TrainConfig:
        """Inverse of :meth:`to_dict`; unknown keys are refused with the valid ones listed.

        A dict of the earlier layout, with its own ``window``, is read with that window
        as the model's (training used it for both)."""
        d = dict(d)
        window = d.pop("window", None)
        check_fields(cls, d, TrainError)
        if "model" in d:
            d["model"] = ModelConfig.from_dict(d["model"])
        if window is not None:
            d["model"] = d.get("model", ModelConfig()).replace(window=int(window))
        if "features" in d:
            d["features"] = tuple(d["features"])
        return cls(**d)


@dataclass
class TrainResult:
    """What a run produced: the checkpoint directory, the per-epoch history (with seconds),
    the final metrics, the best and last epochs, and the wall time."""

    checkpoint: Path
    history: list[dict]
    metrics: dict
    best_epoch: int
    epochs_run: int
    seconds: float


@contextlib.contextmanager
def deterministic_torch(threads: int | None = 1) -> Iterator[None]:
    """Fix the thread count and request deterministic algorithms; restore both afterwards."""
    old_threads = torch.get_num_threads()
    old_det = torch.are_deterministic_algorithms_enabled()
    old_warn = torch.is_deterministic_algorithms_warn_only_enabled()
    try:
        if threads:
            torch.set_num_threads(int(threads))
        torch.use_deterministic_algorithms(True, warn_only=True)
        yield
    finally:
        torch.set_num_threads(old_threads)
        torch.use_deterministic_algorithms(old_det, warn_only=old_warn)


def epoch_bar(epochs: int, desc: str, progress: bool = True) -> Any:
    """A progress bar over the epochs ``1 .. epochs``, shown only if ``progress``; iterate it."""
    from tqdm.auto import tqdm

    return tqdm(range(1, epochs + 1), desc=desc, unit="epoch", disable=not progress, leave=False)


def train_epoch(
    model: nn.Module,
    optimiser: torch.optim.Optimizer,
    loss_fn: Callable[[torch.Tensor, torch.Tensor], torch.Tensor],
    batch: Callable[[np.ndarray], tuple[torch.Tensor, torch.Tensor]],
    size: int,
    batch_size: int,
    generator: torch.Generator,
) -> float:
    """One epoch over ``size`` training windows in an order drawn from ``generator``;
    returns the mean loss per window.

    ``batch(index)`` gives the inputs and targets of the windows ``index``; it may draw from
    ``generator`` too (noise), after the order is drawn.

    >>> model = nn.Linear(3, 1)
    >>> x, y = torch.randn(40, 3, generator=torch.Generator().manual_seed(0)), torch.zeros(40, 1)
    >>> opt = torch.optim.SGD(model.parameters(), lr=0.1)
    >>> gen = torch.Generator().manual_seed(0)
    >>> losses = [train_epoch(model, opt, nn.MSELoss(), lambda i: (x[i], y[i]), 40, 8, gen)
    ...           for _ in range(3)]
    >>> losses[2] < losses[0]
    True
    """
    model.train()
    perm = torch.randperm(size, generator=generator).numpy()
    total, count = 0.0, 0
    for a in range(0, len(perm), batch_size):
        idx = perm[a : a + batch_size]
        x, y = batch(idx)
        loss = loss_fn(model(x), y)
        optimiser.zero_grad(set_to_none=True)
        loss.backward()
        optimiser.step()
        total += float(loss.detach()) * len(idx)
        count += len(idx)
    return total / count


def predict_logits(model: nn.Module, windows: WindowSet, batch_size: int = 4096) -> np.ndarray:
    """Logits (W, C) of every window, in eval mode without gradients."""
    was_training = model.training
    model.eval()
    out = []
    with torch.inference_mode():
        for a in range(0, len(windows), batch_size):
            idx = np.arange(a, min(a + batch_size, len(windows)))
            out.append(model(torch.from_numpy(windows.batch(idx))).float().numpy())
    model.train(was_training)
    if not out:
        return np.zeros((0, 0), np.float32)
    return np.concatenate(out)


def _cross_entropy(logits: np.ndarray, labels: np.ndarray) -> float:
    z = logits - logits.max(axis=1, keepdims=True)
    logp = z - np.log(np.exp(z).sum(axis=1, keepdims=True))
    return float(-logp[np.arange(len(labels)), labels].mean())


def evaluate_windows(model: nn.Module, windows: WindowSet, classes: tuple[str, ...]) -> dict:
    """Cross-entropy ``loss`` plus :func:`neme.classifier.metrics.classification_report` of the windows."""
    logits = predict_logits(model, windows)
    report = classification_report(windows.labels, logits.argmax(axis=1), classes)
    report["loss"] = _cross_entropy(logits.astype(np.float64), windows.labels)
    return report


def _prepare(config: TrainConfig, data: PreparedData) -> tuple[dict[str, WindowSet], Normalizer]:
    raw = {}
    for split in ("train", "validation", "test"):
        stride = config.stride if split == "train" else config.eval_stride
        raw[split] = WindowSet.from_series(
            data.splits[split], config.window, stride, config.boundary
        )
        if len(raw[split]) == 0:
            raise TrainError(
                f"the {split} split has no labelled window of {config.window} "
                f"frames (boundary {config.boundary!r}); use a shorter window or "
                "more data"
            )
    # fitted on the training split only (all frames covered by a training window, once each)
    norm = Normalizer.fit(
        WindowSet.from_series(
            data.splits["train"], config.window, 1, config.boundary
        ).covered_frames()
    )
    return {k: w.normalized(norm) for k, w in raw.items()}, norm


def train(
    config: TrainConfig,
    data: PreparedData | str | os.PathLike,
    out_dir: str | os.PathLike,
    progress: bool = True,
    threads: int | None = 1,
) -> TrainResult:
    """Train ``config`` on ``data`` (a dataset folder or :class:`PreparedData`), save the
    best-validation-loss weights as a checkpoint in ``out_dir`` and return the result.

    Raises:
        TrainError: bad config, features that do not match the data, a split without windows.
    """
    t_start = time.perf_counter()
    if not isinstance(data, PreparedData):
        data = load_dataset(data, config.features, progress=progress)
    if tuple(config.features) != tuple(data.features):
        raise TrainError(
            f"TrainConfig.features ({len(config.features)}: "
            f"{list(config.features)[:3]}...) differ from the data's features "
            f"({len(data.features)}: {list(data.features)[:3]}...); pass "
            "features=data.features"
        )
    model_config = config.model_config(len(data.features), len(data.classes))
    with deterministic_torch(threads):
        windows, norm = _prepare(config, data)
        gen = torch.Generator().manual_seed(config.seed)
        model = build_model(model_config, seed=config.seed)
        opt = torch.optim.AdamW(model.parameters(), lr=config.lr, weight_decay=config.weight_decay)
        loss_fn = nn.CrossEntropyLoss()
        tr = windows["train"]
        labels = torch.from_numpy(tr.labels)
        best_loss, best_state, best_epoch, bad = float("inf"), None, 0, 0
        history: list[dict] = []
        seconds: list[float] = []

        def batch(idx: np.ndarray) -> tuple[torch.Tensor, torch.Tensor]:
            return add_noise(torch.from_numpy(tr.batch(idx)), config.sigma, gen), labels[idx]

        bar = epoch_bar(
            config.epochs, f"train {model_config.architecture} L={config.window}", progress
        )
        for epoch in bar:
            t0 = time.perf_counter()
            train_loss = train_epoch(model, opt, loss_fn, batch, len(tr), config.batch_size, gen)
            val = evaluate_windows(model, windows["validation"], data.classes)
            row = {
                "epoch": epoch,
                "train_loss": train_loss,
                "val_loss": val["loss"],
                "val_accuracy": val["accuracy"],
                "val_macro_f1": val["macro_f1"],
            }
            history.append(row)
            seconds.append(time.perf_counter() - t0)
            if val["loss"] < best_loss:
                best_loss, best_epoch, bad = val["loss"], epoch, 0
                best_state = {k: v.detach().clone() for k, v in model.state_dict().items()}
            else:
                bad += 1
            bar.set_postfix(
                loss=f"{row['train_loss']:.3f}",
                val_loss=f"{val['loss']:.3f}",
                val_acc=f"{val['accuracy']:.3f}",
                best=best_epoch,
            )
            log.debug("epoch %d: %s", epoch, row)
            if bad >= config.patience:
                log.info(
                    "early stop at epoch %d: no validation-loss improvement for %d epochs "
                    "(best epoch %d)",
                    epoch,
                    config.patience,
                    best_epoch,
                )
                break
        bar.close()
        model.load_state_dict(best_state)
        model.eval()
        metrics = {
            split: evaluate_windows(model, windows[split], data.classes)
            for split in ("validation", "test")
        }
    checkpoint = CheckpointConfig(
        model_config,
        ClassifierSection(
            features=tuple(data.features),
            behaviours=tuple(data.classes),
            normalisation=Normalisation.from_normalizer(norm),
            boundary=config.boundary,
            label_rule=LABEL_RULE,
            padding=PADDING,
            rate_hz=data.identity.get("rate_hz"),
            data=dict(data.identity),
            metrics=metrics,
            training=TrainingRecord(
                config=config,
                history=tuple(history),
                best_epoch=best_epoch,
                epochs_run=len(history),
                stopped_early=len(history) < config.epochs,
                windows={k: len(w) for k, w in windows.items()},
                torch=torch.__version__,
            ),
        ),
        kind=CHECKPOINT_KIND,
    )
    out = save_checkpoint(out_dir, model, checkpoint)
    for row, s in zip(history, seconds):
        row["seconds"] = s
    return TrainResult(
        Path(out), history, metrics, best_epoch, len(history), time.perf_counter() - t_start
    )
