"""Evaluating a NeME checkpoint on labelled recordings: accuracy, macro-F1, per-class F1,
confusion matrix.

Example:
    >>> from neme.classifier.evaluate import evaluate_checkpoint
    >>> result = evaluate_checkpoint("runs/lstm_L32", ["data/demo/recordings/s02_session1.mcap"])  # doctest: +SKIP
    >>> result.report["accuracy"], result.report["macro_f1"]                                      # doctest: +SKIP
    (0.74, 0.68)

The items scored are the windows training uses (:mod:`neme.classifier.windows`): full windows of the
checkpoint's length L (no padding), every ``stride`` frames, with the checkpoint's label rule
(behaviour at the last frame) and boundary mode; windows whose last frame is unlabelled are
skipped.

**Meta-evaluation** (:func:`meta_evaluate`, paper section 3) scores a *policy* with NeME: the
same windows, but NeME reads the policy's predicted actions (a rollout aligned to the
recording, :mod:`neme.io.rollouts`) instead of the teleoperated ones, and its predictions are
compared with the recording's ground truth. Per class: meta-accuracy mA = the recall of the
class (the fraction of its windows NeME recognises in the policy's trajectory) and meta-F1 mF1
= its F1. Averages: over the four classes of the paper's table 2 (:data:`TABLE2_CLASSES`:
handwave, handshake, payload reception, standstill; the paper's "Average" columns) and over
all seven (mean recall over the classes with windows; macro-F1 as :mod:`neme.classifier.metrics`). Labels are the recording's ground truth, or its sidecar labels
(``labels="sidecar"``, :class:`neme.io.labels.LabelStore`). The prediction of a window is the
argmax of :meth:`neme.classifier.predict.Predictor.predict_proba` at its last frame (so evaluation and
the predictions file agree). Metrics: :mod:`neme.classifier.metrics`.
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np

from neme.classifier.metrics import classification_report, format_report
from neme.classifier.predict import Predictor
from neme.classifier.windows import window_ends
from neme.errors import NemeError
from neme.recording import Recording

LABEL_SOURCES = ("ground_truth", "sidecar")
#: The classes of the paper's table 2 (handwave, handshake, payload reception, standstill).
TABLE2_CLASSES: tuple[str, ...] = ("wave", "shake", "pick", "still")


class EvaluationError(NemeError, ValueError):
    """Nothing to evaluate (no labelled window), or an unknown label source."""


@dataclass(frozen=True)
class ScoredWindows:
    """The scored windows of one recording: where they end, their label, NeME's reading.

    Attributes:
        recording: the recording's id.
        ends: (W,) the frame each window ends at.
        y_true: (W,) the class id of each window's label.
        probabilities: (W, C) NeME's probabilities of each window.
        embeddings: (W, h) what NeME's head reads of each window
            (:meth:`~neme.classifier.predict.Predictor.predict_proba_embeddings`), or None
            when they were not asked for.
    """

    recording: str
    ends: np.ndarray
    y_true: np.ndarray
    probabilities: np.ndarray
    embeddings: np.ndarray | None = None


@dataclass
class EvaluationResult:
    """The overall report, one report per recording, and what was evaluated (``windows``:
    the :class:`ScoredWindows` of each recording, in order)."""

    report: dict
    per_recording: dict[str, dict] = field(default_factory=dict)
    checkpoint: dict = field(default_factory=dict)
    labels: str = "ground_truth"
    windows: list[ScoredWindows] = field(default_factory=list, repr=False)

    def to_dict(self) -> dict:
        return {
            "checkpoint": self.checkpoint,
            "labels": self.labels,
            "overall": self.report,
            "recordings": self.per_recording,
        }

    def format(self) -> str:
        lines = [
            f"checkpoint {self.checkpoint.get('name', '')} "
            f"({self.checkpoint.get('architecture', '')}, L={self.checkpoint.get('window')}); "
            f"labels: {self.labels}"
        ]
        for rid, r in self.per_recording.items():
            acc = "-" if r["accuracy"] is None else f"{r['accuracy']:.3f}"
            f1 = "-" if r["macro_f1"] is None else f"{r['macro_f1']:.3f}"
            lines.append(f"  {rid:<28} windows {r['n']:>7}  accuracy {acc}  macro-F1 {f1}")
        lines.append(format_report(self.report, "overall"))
        return "\n".join(lines)


def scored_windows(
    predictor: Predictor,
    rec: Recording,
    segments=None,
    stride: int = 1,
    embeddings: bool = False,
) -> ScoredWindows:
    """The windows of ``rec`` that evaluation scores, with NeME's probabilities (and
    embeddings) from one forward pass (``segments`` overrides the ground truth)."""
    labels = rec.frame_labels(segments)
    ends = window_ends(labels, predictor.window, stride, predictor.boundary)
    rid = rec.meta.id or ""
    if len(ends) == 0:
        empty = np.zeros((0, len(predictor.classes)), np.float32)
        emb = np.zeros((0, predictor.config.hidden), np.float32) if embeddings else None
        return ScoredWindows(rid, ends, np.zeros(0, np.int64), empty, emb)
    feats = rec.features(list(predictor.features))
    if embeddings:
        probs, emb = predictor.predict_proba_embeddings(feats)
        return ScoredWindows(rid, ends, labels[ends], probs[ends], emb[ends])
    return ScoredWindows(rid, ends, labels[ends], predictor.predict_proba(feats)[ends])


def evaluate_recordings(
    predictor: Predictor,
    recordings: Sequence[Recording],
    segments: Sequence[Iterable] | None = None,
    stride: int = 1,
    labels: str = "ground_truth",
    embeddings: bool = False,
) -> EvaluationResult:
    """Score ``predictor`` on recordings (``segments[i]`` overrides recording i's ground truth;
    ``embeddings``: keep NeME's embeddings of the windows in the result's ``windows``)."""
    y_true, y_pred, per, scored = [], [], {}, []
    for i, rec in enumerate(recordings):
        w = scored_windows(
            predictor, rec, None if segments is None else segments[i], stride, embeddings
        )
        t, p = w.y_true, w.probabilities.argmax(axis=1)
        scored.append(w)
        y_true.append(t)
        y_pred.append(p)
        per[rec.meta.id or f"recording{i}"] = classification_report(t, p, predictor.classes)
    t, p = np.concatenate(y_true), np.concatenate(y_pred)
    if len(t) == 0:
        raise EvaluationError(
            f"no labelled window of {predictor.window} frames in "
            f"{len(recordings)} recording(s) (labels: {labels})"
        )
    return EvaluationResult(
        classification_report(t, p, predictor.classes), per, predictor.identity, labels, scored
    )


@dataclass
class MetaEvaluation:
    """NeME's reading of one policy checkpoint's rollouts: per-class mA (recall) and mF1.

    ``mA`` and ``mF1`` map each behaviour to a fraction in [0, 1] (None where the class has no
    window, or for F1 when it is neither true nor predicted); ``averages`` holds
    ``mA_table2``/``mF1_table2`` (the four classes of table 2), ``mA_all``/``mF1_all`` (all
    seven) and ``accuracy`` (pooled over windows). ``windows`` holds the
    :class:`ScoredWindows` of each rollout (NeME's probabilities, for soft criteria).
    """

    report: dict
    per_recording: dict[str, dict] = field(default_factory=dict)
    neme: dict = field(default_factory=dict)
    windows: list[ScoredWindows] = field(default_factory=list, repr=False)

    @property
    def mA(self) -> dict[str, float | None]:
        return dict(self.report["per_class_recall"])

    @property
    def mF1(self) -> dict[str, float | None]:
        return dict(self.report["per_class_f1"])

    @property
    def averages(self) -> dict[str, float | None]:
        return class_averages(self.report)

    def to_dict(self) -> dict:
        return {
            "neme": self.neme,
            "mA": self.mA,
            "mF1": self.mF1,
            "averages": self.averages,
            "overall": self.report,
            "recordings": self.per_recording,
        }


def _mean(values) -> float | None:
    v = [x for x in values if x is not None]
    return float(np.mean(v)) if v else None


def class_averages(report: dict, classes: Sequence[str] = TABLE2_CLASSES) -> dict:
    """Mean mA and mF1 over ``classes`` (table 2) and over all classes of a report."""
    recall, f1 = report["per_class_recall"], report["per_class_f1"]
    return {
        "mA_table2": _mean(recall.get(c) for c in classes),
        "mF1_table2": _mean(f1.get(c) for c in classes),
        "mA_all": _mean(recall.values()),
        "mF1_all": report["macro_f1"],
        "accuracy": report["accuracy"],
    }


def meta_evaluate(
    predictor: Predictor,
    rollouts: Sequence,
    recordings: Sequence[Recording],
    stride: int = 1,
    embeddings: bool = False,
) -> MetaEvaluation:
    """NeME on each rollout vs its recording's ground truth (see the module docstring).

    Example:
        >>> # m = meta_evaluate(Predictor.from_checkpoint("data/demo/neme/lstm_L32"),
        >>> #                   [policy.load_rollout("epoch_08", r.meta.id) for r in recs], recs)
        >>> # m.mF1["wave"], m.averages["mF1_table2"]

    ``rollouts[i]`` (a :class:`neme.io.rollouts.Rollout`) must be aligned to ``recordings[i]``
    (every frame, same timestamps); a misaligned one raises
    :class:`neme.io.rollouts.RolloutAlignmentError` naming the recording and the frames.
    """
    if len(rollouts) != len(recordings):
        raise EvaluationError(f"{len(rollouts)} rollouts for {len(recordings)} recordings")
    driven = [ro.to_recording(rec) for ro, rec in zip(rollouts, recordings)]
    result = evaluate_recordings(predictor, driven, None, stride, "ground_truth", embeddings)
    return MetaEvaluation(result.report, result.per_recording, result.checkpoint, result.windows)


def evaluate_checkpoint(
    checkpoint: str | os.PathLike,
    recordings: Sequence[str | os.PathLike],
    labels: str = "ground_truth",
    stride: int = 1,
) -> EvaluationResult:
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
