"""Classification metrics in numpy: accuracy, per-class and macro F1, confusion matrix.

Example:
    >>> from neme.classifier.metrics import classification_report, format_report
    >>> r = classification_report([0, 0, 1, 2], [0, 1, 1, 2], ["wave", "shake", "pick", "walk"])
    >>> r["accuracy"], round(r["macro_f1"], 4)
    (0.75, 0.7778)
    >>> r["per_class_f1"]["walk"] is None                 # absent from y_true and y_pred
    True
    >>> r["per_class_recall"]["wave"]                      # one of the two wave items found
    0.5

Definitions (the same as scikit-learn's ``f1_score(average="macro")`` with its default
``labels=None``): F1 of class c is ``2 TP / (2 TP + FP + FN)``, 0 when c is predicted or true
but never both; **macro-F1 averages over the classes present in y_true or y_pred**; classes
in neither have no F1 (``None`` in reports, NaN in arrays) and do not count. The confusion
matrix has true classes as rows and predictions as columns. The recall of class c is
``TP / (TP + FN)``, the fraction of its items classified as c (None when c has no item); it is
the per-class (meta-)accuracy of the paper's table 2.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from neme.errors import NemeError


class MetricsError(NemeError, ValueError):
    """Inputs the metrics cannot be computed on (shapes, class ids out of range)."""


def _arrays(y_true, y_pred, num_classes: int | None) -> tuple[np.ndarray, np.ndarray, int]:
    t = np.asarray(y_true, dtype=np.int64).ravel()
    p = np.asarray(y_pred, dtype=np.int64).ravel()
    if t.shape != p.shape:
        raise MetricsError(f"y_true has {len(t)} labels but y_pred has {len(p)}")
    if num_classes is None:
        num_classes = int(max(t.max(initial=-1), p.max(initial=-1))) + 1
    for name, a in (("y_true", t), ("y_pred", p)):
        if len(a) and (a.min() < 0 or a.max() >= num_classes):
            raise MetricsError(
                f"{name} holds class ids outside 0..{num_classes - 1} "
                f"(min {a.min()}, max {a.max()}); drop unlabelled (-1) items first"
            )
    return t, p, num_classes


def confusion_matrix(y_true, y_pred, num_classes: int | None = None) -> np.ndarray:
    """(C, C) counts: row = true class, column = predicted class."""
    t, p, c = _arrays(y_true, y_pred, num_classes)
    return np.bincount(t * c + p, minlength=c * c).reshape(c, c)


def accuracy(y_true, y_pred) -> float:
    """Fraction of equal labels (NaN for no items)."""
    t, p, _ = _arrays(y_true, y_pred, None)
    return float(np.mean(t == p)) if len(t) else float("nan")


def per_class_f1(y_true, y_pred, num_classes: int | None = None) -> np.ndarray:
    """F1 of each class (C,); NaN for classes in neither y_true nor y_pred."""
    cm = confusion_matrix(y_true, y_pred, num_classes)
    tp = np.diag(cm).astype(np.float64)
    fp = cm.sum(axis=0) - tp
    fn = cm.sum(axis=1) - tp
    denom = 2 * tp + fp + fn
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(denom > 0, 2 * tp / np.where(denom > 0, denom, 1), np.nan)


def per_class_recall(y_true, y_pred, num_classes: int | None = None) -> np.ndarray:
    """Recall of each class (C,): the fraction of its items predicted as it; NaN with no item."""
    cm = confusion_matrix(y_true, y_pred, num_classes)
    support = cm.sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(support > 0, np.diag(cm) / np.where(support > 0, support, 1), np.nan)


def macro_f1(y_true, y_pred, num_classes: int | None = None) -> float:
    """Mean F1 over the classes present in y_true or y_pred (sklearn's default)."""
    f1 = per_class_f1(y_true, y_pred, num_classes)
    present = ~np.isnan(f1)
    return float(f1[present].mean()) if present.any() else float("nan")


def classification_report(y_true, y_pred, class_names: Sequence[str]) -> dict:
    """Accuracy, macro-F1, per-class F1, support and confusion matrix as a JSON-ready dict."""
    c = len(class_names)
    t, p, _ = _arrays(y_true, y_pred, c)
    cm = confusion_matrix(t, p, c)
    f1 = per_class_f1(t, p, c)
    recall = per_class_recall(t, p, c)
    nan_to_none = lambda v: None if np.isnan(v) else float(v)
    return {
        "n": int(len(t)),
        "accuracy": nan_to_none(accuracy(t, p)) if len(t) else None,
        "macro_f1": nan_to_none(macro_f1(t, p, c)),
        "per_class_f1": {name: nan_to_none(v) for name, v in zip(class_names, f1)},
        "per_class_recall": {name: nan_to_none(v) for name, v in zip(class_names, recall)},
        "support": {name: int(v) for name, v in zip(class_names, cm.sum(axis=1))},
        "classes": list(class_names),
        "confusion": cm.tolist(),
    }


def format_report(report: dict, title: str = "") -> str:
    """A readable table of a :func:`classification_report`."""
    names = report["classes"]
    fmt = lambda v: "   -" if v is None else f"{v:.3f}"
    lines = [title] if title else []
    lines.append(
        f"windows {report['n']}   accuracy {fmt(report['accuracy'])}   "
        f"macro-F1 {fmt(report['macro_f1'])}"
    )
    width = max(10, *(len(n) for n in names))
    lines.append(f"  {'class':<{width}} {'F1':>6} {'support':>8}")
    for n in names:
        lines.append(
            f"  {n:<{width}} {fmt(report['per_class_f1'][n]):>6} {report['support'][n]:>8}"
        )
    short = [n[:6] for n in names]
    lines.append("  confusion (rows true, columns predicted):")
    lines.append("  " + " " * width + " " + " ".join(f"{s:>6}" for s in short))
    for n, row in zip(names, report["confusion"]):
        lines.append(f"  {n:<{width}} " + " ".join(f"{v:>6}" for v in row))
    return "\n".join(lines)
