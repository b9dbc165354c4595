"""Evaluating a NeME checkpoint on labelled recordings: accuracy, macro-F1, per-class F1,
confusion matrix.

Example:
    >>> from neme.evaluate import evaluate_checkpoint
    >>> result = evaluate_checkpoint("runs/lstm_L32", ["data/demo/recordings/s02_session1.mcap"])  # doctest: +SKIP
    >>> result.report["accuracy"], result.report["macro_f1"]                                      # doctest: +SKIP
    (0.74, 0.68)

The items scored are the windows training uses (:mod:`neme.windows`): full windows of the
checkpoint's length L (no padding), every ``stride`` frames, with the checkpoint's label rule
(behaviour at the last frame) and boundary mode; windows whose last frame is unlabelled are
skipped. Labels are the recording's ground truth, or its sidecar labels
(``labels="sidecar"``, :class:`neme.io.labels.LabelStore`). The prediction of a window is the
argmax of :meth:`neme.predict.Predictor.predict_proba` at its last frame (so evaluation and
the predictions file agree). Metrics: :mod:`neme.metrics`.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable, Sequence

import numpy as np

from neme.metrics import classification_report, format_report
from neme.predict import Predictor
from neme.recording import Recording
from neme.windows import window_ends

LABEL_SOURCES = ("ground_truth", "sidecar")


class EvaluationError(ValueError):
    """Nothing to evaluate (no labelled window), or an unknown label source."""


@dataclass
class EvaluationResult:
    """The overall report, one report per recording, and what was evaluated."""

    report: dict
    per_recording: dict[str, dict] = field(default_factory=dict)
    checkpoint: dict = field(default_factory=dict)
    labels: str = "ground_truth"

    def to_dict(self) -> dict:
        return {"checkpoint": self.checkpoint, "labels": self.labels, "overall": self.report,
                "recordings": self.per_recording}

    def format(self) -> str:
        lines = [f"checkpoint {self.checkpoint.get('name', '')} "
                 f"({self.checkpoint.get('architecture', '')}, L={self.checkpoint.get('window')}); "
                 f"labels: {self.labels}"]
        for rid, r in self.per_recording.items():
            acc = "-" if r["accuracy"] is None else f"{r['accuracy']:.3f}"
            f1 = "-" if r["macro_f1"] is None else f"{r['macro_f1']:.3f}"
            lines.append(f"  {rid:<28} windows {r['n']:>7}  accuracy {acc}  macro-F1 {f1}")
        lines.append(format_report(self.report, "overall"))
        return "\n".join(lines)


def _label_windows(predictor: Predictor, rec: Recording, segments, stride: int
                   ) -> tuple[np.ndarray, np.ndarray]:
    labels = rec.frame_labels(segments)
    ends = window_ends(labels, predictor.window, stride,
                       predictor.extra.get("boundary", "keep"))
    if len(ends) == 0:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    probs = predictor.predict_proba(rec.features(list(predictor.features)))
    return labels[ends], probs[ends].argmax(axis=1)


def evaluate_recordings(predictor: Predictor, recordings: Sequence[Recording],
                        segments: Sequence[Iterable] | None = None, stride: int = 1,
                        labels: str = "ground_truth") -> EvaluationResult:
    """Score ``predictor`` on recordings (``segments[i]`` overrides recording i's ground truth)."""
    y_true, y_pred, per = [], [], {}
    for i, rec in enumerate(recordings):
        t, p = _label_windows(predictor, rec, None if segments is None else segments[i], stride)
        y_true.append(t)
        y_pred.append(p)
        per[rec.meta.id or f"recording{i}"] = classification_report(t, p, predictor.classes)
    t, p = np.concatenate(y_true), np.concatenate(y_pred)
    if len(t) == 0:
        raise EvaluationError(f"no labelled window of {predictor.window} frames in "
                              f"{len(recordings)} recording(s) (labels: {labels})")
    return EvaluationResult(classification_report(t, p, predictor.classes), per,
                            predictor.identity, labels)


def evaluate_checkpoint(checkpoint: str | os.PathLike, recordings: Sequence[str | os.PathLike],
                        labels: str = "ground_truth", stride: int = 1) -> EvaluationResult:
    """Read recordings (10 Hz) and score the checkpoint on them."""
    from neme.io.labels import LabelStore
    from neme.io.mcap import read_recording

    if labels not in LABEL_SOURCES:
        raise EvaluationError(f"unknown label source {labels!r}; valid: {', '.join(LABEL_SOURCES)}")
    if not recordings:
        raise EvaluationError("no recordings to evaluate")
    predictor = Predictor.from_checkpoint(checkpoint)
    recs = [read_recording(p) for p in recordings]
    segments = None
    if labels == "sidecar":
        segments = [LabelStore(p).load().segments for p in recordings]
    return evaluate_recordings(predictor, recs, segments, stride, labels)


def dataset_split_paths(root: str | os.PathLike, split: str = "test") -> list[Path]:
    """The recording files of one split of a dataset folder (by subject, from dataset.json)."""
    from neme.synth import load_manifest

    root = Path(root)
    manifest = load_manifest(root)
    if split not in manifest["splits"]:
        raise EvaluationError(f"dataset {root} has no split {split!r}; splits: "
                              f"{', '.join(manifest['splits'])}")
    subjects = set(manifest["splits"][split])
    return [root / r["path"] for r in sorted(manifest["recordings"], key=lambda r: r["id"])
            if r["subject"] in subjects]
