"""Per-frame behaviour probabilities from a NeME checkpoint (causal sliding window).

Example:
    >>> from neme.io.mcap import read_recording
    >>> from neme.classifier.predict import Predictor, predictions_path
    >>> predictor = Predictor.from_checkpoint("runs/lstm_L32")           # doctest: +SKIP
    >>> preds = predictor.predict_recording(read_recording("s01_session1.mcap"))  # doctest: +SKIP
    >>> preds.probabilities.shape            # (frames, behaviours)           # doctest: +SKIP
    (2400, 7)
    >>> preds.write_csv(predictions_path("s01_session1.mcap", "runs/lstm_L32"))  # doctest: +SKIP

Frame t's probabilities are the softmax of the model on the window of the L frames ending at
t (``[t - L + 1, t]``): nothing after t is used. The first L - 1 frames have no full window:
the recording is left-padded by repeating its first frame L - 1 times, so every frame gets a
row (the rows before frame L - 1 are less reliable; evaluation only uses full windows).
Features are taken by name from the recording and normalised with the checkpoint's
training statistics (its :class:`neme.classifier.models.ClassifierSection`).

The predictions file (``<recording file>.<checkpoint name>.predictions.csv``, beside the
recording) is UTF-8 CSV: one comment line ``# neme.predictions {json}`` with the checkpoint
identity, then a header and one row per frame: ``t_s`` (the recording's timestamp, seconds,
written to round-trip exactly), ``predicted`` (behaviour name), ``confidence`` (its
probability), and ``p_<behaviour>`` for each behaviour in class-id order. See data/README.md.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch
from torch import nn

from neme.classifier.models import CheckpointConfig, load_checkpoint
from neme.errors import NemeError
from neme.io.atomic import atomic_file

PREDICTIONS_FORMAT = "neme.predictions"
PREDICTIONS_VERSION = 1
SUFFIX = ".predictions.csv"


def bf16_supported() -> bool:
    """Whether this CPU runs bfloat16 natively (AVX-512 BF16 / AMX) through oneDNN."""
    try:
        return bool(torch.ops.mkldnn._is_mkldnn_bf16_supported())
    except (AttributeError, RuntimeError):
        return False


class PredictionError(NemeError, ValueError):
    """A checkpoint or recording that cannot be predicted on, or a bad predictions file."""


def checkpoint_identity(directory: str | os.PathLike, config: CheckpointConfig) -> dict:
    """Name, weights SHA-256, architecture and training data of a checkpoint (JSON-ready)."""
    directory = Path(directory)
    section = config.classifier
    data = section.data if section is not None else {}
    return {
        "name": directory.resolve().name,
        "path": str(directory.resolve()),
        "weights_sha256": config.weights.sha256 if config.weights is not None else None,
        "architecture": config.model.architecture,
        "hidden": config.model.hidden,
        "layers": config.model.layers,
        "window": config.window,
        "features": list(section.features) if section is not None else [],
        "data": {k: data.get(k) for k in ("name", "seed", "manifest_sha256") if k in data},
    }


@dataclass(frozen=True)
class Predictions:
    """Per-frame probabilities (T, C) of one recording, with its timestamps and the checkpoint."""

    timestamps: np.ndarray
    probabilities: np.ndarray
    classes: tuple[str, ...]
    checkpoint: dict = field(default_factory=dict)
    recording_id: str = ""

    @property
    def predicted(self) -> np.ndarray:
        """Class id per frame (argmax)."""
        return self.probabilities.argmax(axis=1)

    @property
    def confidence(self) -> np.ndarray:
        return self.probabilities.max(axis=1)

    def to_frame(self):
        import pandas as pd

        p = self.probabilities.astype(np.float64)
        df = pd.DataFrame(
            {
                "t_s": self.timestamps,
                "predicted": np.asarray(self.classes, dtype=object)[self.predicted],
                "confidence": np.round(p.max(axis=1), 6),
            }
        )
        for i, name in enumerate(self.classes):
            df[f"p_{name}"] = np.round(p[:, i], 6)
        return df

    def header(self) -> dict:
        return {
            "format": PREDICTIONS_FORMAT,
            "version": PREDICTIONS_VERSION,
            "recording_id": self.recording_id,
            "classes": list(self.classes),
            "frames": int(len(self.timestamps)),
            "checkpoint": self.checkpoint,
            "causal": True,
            "padding": "first frame repeated L-1 times",
        }

    def write_csv(self, path: str | os.PathLike, overwrite: bool = True) -> Path:
        """Write the predictions file atomically; returns its path."""
        buf = io.StringIO()
        buf.write(f"# {PREDICTIONS_FORMAT} {json.dumps(self.header(), sort_keys=True)}\n")
        self.to_frame().to_csv(buf, index=False, lineterminator="\n")
        with atomic_file(path, "w", overwrite=overwrite) as f:
            f.write(buf.getvalue())
        return Path(path)


def read_predictions(path: str | os.PathLike) -> Predictions:
    """Read a predictions file written by :meth:`Predictions.write_csv`."""
    import pandas as pd

    path = Path(path)
    with open(path, encoding="utf-8") as f:
        first = f.readline()
    prefix = f"# {PREDICTIONS_FORMAT} "
    if not first.startswith(prefix):
        raise PredictionError(
            f"{path} is not a NeME predictions file (its first line should start with {prefix!r})"
        )
    try:
        header = json.loads(first[len(prefix) :])
    except json.JSONDecodeError as exc:
        raise PredictionError(f"{path}: bad header line: {exc}") from None
    df = pd.read_csv(path, skiprows=1)
    classes = tuple(header["classes"])
    missing = [c for c in ["t_s"] + [f"p_{n}" for n in classes] if c not in df.columns]
    if missing:
        raise PredictionError(f"{path} lacks column(s) {missing}")
    probs = df[[f"p_{n}" for n in classes]].to_numpy(np.float32)
    return Predictions(
        df["t_s"].to_numpy(np.float64),
        probs,
        classes,
        header.get("checkpoint", {}),
        header.get("recording_id", ""),
    )


def predictions_path(recording_path: str | os.PathLike, checkpoint: str | os.PathLike) -> Path:
    """``<recording file>.<checkpoint name>.predictions.csv`` beside the recording."""
    rec = Path(recording_path)
    return rec.with_name(f"{rec.name}.{Path(checkpoint).resolve().name}{SUFFIX}")


class Predictor:
    """A loaded checkpoint ready to classify windows; see the module docstring.

    ``batch_size`` windows go through the model at a time (a strided view of the padded,
    normalised frames, so windows are not copied before the model's input projection).
    ``precision="bfloat16"`` runs the model under CPU autocast in bfloat16 (about twice as
    fast where the CPU has AMX/AVX-512 BF16; probabilities then differ from float32 by up to
    about 1e-2, so evaluation keeps the default ``"float32"``); ``"auto"`` picks bfloat16
    where :func:`bf16_supported`, else float32. The precision used is in :attr:`precision`
    and in the predictions file's header. :attr:`checkpoint` is the typed config
    (:class:`neme.classifier.models.CheckpointConfig`); :attr:`config` its model config.
    """

    def __init__(
        self,
        model: nn.Module,
        checkpoint: CheckpointConfig,
        identity: dict | None = None,
        batch_size: int = 1024,
        precision: str = "float32",
    ):
        if precision == "auto":
            precision = "bfloat16" if bf16_supported() else "float32"
        if precision not in ("float32", "bfloat16"):
            raise PredictionError(
                f"precision must be 'float32', 'bfloat16' or 'auto', not {precision!r}"
            )
        self.precision = precision
        section = checkpoint.classifier
        if section is None:
            where = (identity or {}).get("path", "the checkpoint")
            raise PredictionError(
                f"{where} is a {checkpoint.kind!r} checkpoint without a classifier section (features, "
                "behaviours, normalisation): it was not written by neme.classifier.train "
                "(retrain or re-save it with neme train)"
            )
        self.model = model.eval()
        self.checkpoint = checkpoint
        self.config = checkpoint.model
        self.features: tuple[str, ...] = section.features
        self.classes: tuple[str, ...] = section.behaviours
        self.window = checkpoint.window
        self.boundary = section.boundary
        self.normalizer = section.normalisation.normalizer()
        self.identity = identity or {}
        self.batch_size = int(batch_size)

    @classmethod
    def from_checkpoint(
        cls, directory: str | os.PathLike, batch_size: int = 1024, precision: str = "float32"
    ) -> Predictor:
        model, config, _ = load_checkpoint(directory)
        return cls(model, config, checkpoint_identity(directory, config), batch_size, precision)

    def predict_proba(self, features: np.ndarray) -> np.ndarray:
        """Probabilities (T, C) for raw features (T, F); row t from the window ending at t."""
        return self._forward(features, embeddings=False)[0]

    def predict_proba_embeddings(self, features: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Probabilities (T, C) and embeddings (T, h) from one forward pass.

        A window's embedding is what the model's head reads: the last block's outputs pooled
        over the window and layer-normalised, ``model.norm(model.pool(model.features(x)))``
        (:class:`neme.classifier.models.common.SequenceClassifier`); the probabilities are the
        softmax of the head on it, the same as :meth:`predict_proba`'s.

        Raises:
            PredictionError: a model without that structure (not a ``SequenceClassifier``).
        """
        return self._forward(features, embeddings=True)

    def _forward(self, features: np.ndarray, embeddings: bool) -> tuple:
        from neme.classifier.models.common import SequenceClassifier

        if embeddings and not isinstance(self.model, SequenceClassifier):
            raise PredictionError(
                f"{self.identity.get('path', 'the checkpoint')}: a "
                f"{type(self.model).__name__} has no embedding before its head "
                "(expected a neme.classifier.models SequenceClassifier)"
            )
        x = np.asarray(features)
        if x.ndim != 2 or x.shape[1] != len(self.features):
            raise PredictionError(
                f"features of shape {x.shape} do not match the checkpoint's "
                f"{len(self.features)} features"
            )
        if len(x) == 0:
            h = self.config.hidden
            return np.zeros((0, len(self.classes)), np.float32), np.zeros((0, h), np.float32)
        z = self.normalizer(x)
        L = self.window
        padded = torch.from_numpy(np.concatenate([np.repeat(z[:1], L - 1, axis=0), z]))
        windows = padded.unfold(0, L, 1).transpose(1, 2)  # (T, L, F) strided view
        out = torch.empty((len(x), len(self.classes)), dtype=torch.float32)
        emb = None
        autocast = (
            torch.autocast("cpu", dtype=torch.bfloat16)
            if self.precision == "bfloat16"
            else contextlib.nullcontext()
        )
        m = self.model
        with torch.inference_mode(), autocast:
            for a in range(0, len(x), self.batch_size):
                b = min(a + self.batch_size, len(x))
                if embeddings:
                    e = m.norm(m.pool(m.features(windows[a:b])))
                    if emb is None:
                        emb = torch.empty((len(x), e.shape[1]), dtype=torch.float32)
                    emb[a:b] = e.float()
                    logits = m.head(e)
                else:
                    logits = m(windows[a:b])
                out[a:b] = torch.softmax(logits.float(), dim=1)
        return out.numpy(), None if emb is None else emb.numpy()

    def predict_recording(self, recording, segments=None) -> Predictions:
        """Predictions for every frame of a :class:`neme.recording.Recording`."""
        try:
            feats = recording.features(list(self.features))
        except ValueError as exc:
            raise PredictionError(
                f"recording {recording.meta.id!r} lacks a checkpoint feature: {exc}"
            ) from exc
        return Predictions(
            recording.timestamps,
            self.predict_proba(feats),
            self.classes,
            {**self.identity, "precision": self.precision},
            recording.meta.id,
        )


def predict_file(
    checkpoint: str | os.PathLike,
    recording_path: str | os.PathLike,
    out: str | os.PathLike | None = None,
    precision: str = "auto",
) -> tuple[Predictions, Path]:
    """Read a recording (10 Hz), predict every frame, write the predictions file
    (``precision="auto"``: bfloat16 where the CPU supports it natively, see :class:`Predictor`)."""
    from neme.io.mcap import read_recording

    predictor = Predictor.from_checkpoint(checkpoint, precision=precision)
    preds = predictor.predict_recording(read_recording(recording_path))
    path = Path(out) if out else predictions_path(recording_path, checkpoint)
    return preds, preds.write_csv(path)
