"""Soft meta-evaluation: how much probability NeME gives the intended behaviour of each window.

Example:
    >>> import numpy as np
    >>> from neme.evaluation.soft import soft_scores
    >>> y = np.array([0, 0, 1])
    >>> p = np.array([[0.8, 0.2], [0.4, 0.6], [0.1, 0.9]])
    >>> s = soft_scores(y, p, ("wave", "shake"))
    >>> round(s["wave"]["p_intended"], 6), round(s["shake"]["nll"], 4)
    (60.0, 0.1054)

mA and mF1 only count NeME's argmax; these criteria read its probabilities on the same windows
(the windows of :func:`neme.classifier.evaluate.meta_evaluate`, from the same forward pass):
for the windows whose ground truth is class ``c``,

- ``p_intended``: the mean probability NeME gives ``c`` (the intended behaviour), in percent;
- ``nll``: the mean of ``-log p`` (natural log, ``p`` clipped at :data:`FLOOR`).

A class without windows has None for both.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

__all__ = ["FLOOR", "soft_scores"]

#: Probabilities are clipped at this before the log.
FLOOR = 1e-12


def soft_scores(
    y_true: np.ndarray, probabilities: np.ndarray, classes: Sequence[str]
) -> dict[str, dict[str, float | None]]:
    """Per class: ``{"p_intended": percent, "nll": nats}`` of the windows of that class."""
    y = np.asarray(y_true, dtype=np.int64)
    p = np.asarray(probabilities, dtype=np.float64)
    intended = p[np.arange(len(y)), y] if len(y) else np.zeros(0)
    n = np.bincount(y, minlength=len(classes))
    sum_p = np.bincount(y, intended, minlength=len(classes))
    sum_nll = np.bincount(y, -np.log(np.clip(intended, FLOOR, None)), minlength=len(classes))
    return {
        c: {
            "p_intended": float(100.0 * sum_p[i] / n[i]) if n[i] else None,
            "nll": float(sum_nll[i] / n[i]) if n[i] else None,
        }
        for i, c in enumerate(classes)
    }
