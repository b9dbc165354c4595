"""CI-MSE: the policy's action error on the task-critical interval of each cue.

Example:
    >>> import numpy as np
    >>> from neme.evaluation.action_error import ci_sums
    >>> labels = np.array([-1, 0, 0, 1, 1])          # frame labels (class ids; -1 unlabelled)
    >>> ref, pred = np.zeros((5, 2)), np.ones((5, 2))
    >>> sums, counts = ci_sums(pred, ref, labels, np.array([2.0, 1.0]), ("still", "wave"))
    >>> sums.tolist(), counts.tolist()               # still is not task-critical
    ([0.0, 1.25], [0, 2])

The task-critical interval runs from each cue to the end of the robot's response. The
recordings mark no cue (the synthetic world's ground truth is behaviour segments only), so
the interval is the frames of each ground-truth segment of a behaviour other than ``still``
(:data:`NOT_CRITICAL`): the response as annotated, the reaction delay before it excluded.

On those frames, the squared error of the rollout's 24-dim action against the teleoperated
action, each dimension divided by its scale (:func:`action_scale`: the standard deviation of
that dimension over all frames of the reference recordings being scored, so the number is
the same for every policy scored on them, whatever its training; dimensions that do not vary
there, e.g. the walking commands of recordings without a walk, are left out), averaged over
the dimensions. Per class: the mean over every frame of that class's segments in all
recordings (:func:`ci_sums` gives the sums and counts to pool).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

__all__ = ["NOT_CRITICAL", "action_scale", "ci_sums"]

#: Behaviours that answer no cue: no task-critical interval.
NOT_CRITICAL: tuple[str, ...] = ("still",)
#: A dimension whose standard deviation is below this does not vary (left out).
MIN_SCALE = 1e-6


def action_scale(actions: Sequence[np.ndarray]) -> np.ndarray:
    """Per-dimension std of the reference actions (all recordings' frames together); ``inf``
    where a dimension does not vary, so that its error counts 0 (and it is left out)."""
    std = np.concatenate([np.asarray(a, np.float64) for a in actions]).std(axis=0)
    return np.where(std > MIN_SCALE, std, np.inf)


def ci_sums(
    predicted: np.ndarray,
    reference: np.ndarray,
    labels: np.ndarray,
    scale: np.ndarray,
    classes: Sequence[str],
) -> tuple[np.ndarray, np.ndarray]:
    """Per class: the sum over the class's critical frames of the normalised squared error
    (mean over the varying dimensions), and the number of those frames."""
    labels = np.asarray(labels, dtype=np.int64)
    critical = np.array([c not in NOT_CRITICAL for c in classes])
    mask = labels >= 0
    mask[mask] = critical[labels[mask]]
    varying = np.isfinite(scale)
    err = ((np.asarray(predicted) - np.asarray(reference)) / scale)[:, varying] ** 2
    per_frame = err.mean(axis=1) if varying.any() else np.zeros(len(labels))
    sums = np.bincount(labels[mask], per_frame[mask], minlength=len(classes))
    counts = np.bincount(labels[mask], minlength=len(classes))
    return sums, counts
