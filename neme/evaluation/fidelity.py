"""Fréchet distance between NeME's embeddings of a policy's rollouts and of the teleoperation.

Example:
    >>> import numpy as np
    >>> from neme.evaluation.fidelity import frechet_distance
    >>> mu, cov = np.zeros(2), np.eye(2)
    >>> round(frechet_distance(mu, cov, mu + [3.0, 4.0], cov), 6)   # |mu1 - mu2|^2
    25.0

For each class, a Gaussian is fitted to NeME's embeddings
(:meth:`neme.classifier.predict.Predictor.predict_proba_embeddings`, what its head reads) of
the scored windows of that class in the rollouts, another to those of the teleoperated
recordings' windows of that class, and

    FD = |mu1 - mu2|^2 + Tr(S1 + S2 - 2 (S1 S2)^(1/2))

(:func:`scipy.linalg.sqrtm`, real part; clipped at 0 against round-off). Covariances are the
unbiased sample covariances plus ``ridge * I`` (:data:`RIDGE`): with fewer windows than
embedding dimensions a covariance is singular and the square root of the product is then
ill-conditioned, so a small ridge (small next to embeddings that are layer-normalised, O(1)
per dimension) keeps it stable while moving FD by far less than its differences between
checkpoints. A class with fewer than :data:`MIN_WINDOWS` windows on either side has no FD
(None).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy import linalg

__all__ = ["MIN_WINDOWS", "RIDGE", "class_fd", "fit_gaussian", "frechet_distance"]

#: Added to the diagonal of every covariance (see the module docstring).
RIDGE = 1e-6
#: Fewest windows of a class, on each side, for its FD.
MIN_WINDOWS = 2


def fit_gaussian(x: np.ndarray, ridge: float = RIDGE) -> tuple[np.ndarray, np.ndarray]:
    """Mean (d,) and covariance (d, d) of samples (n >= 2, d), ``ridge`` on the diagonal."""
    x = np.asarray(x, dtype=np.float64)
    return x.mean(axis=0), np.cov(x, rowvar=False).reshape(x.shape[1], x.shape[1]) + ridge * np.eye(
        x.shape[1]
    )


def frechet_distance(mu1: np.ndarray, s1: np.ndarray, mu2: np.ndarray, s2: np.ndarray) -> float:
    """The Fréchet distance between N(mu1, s1) and N(mu2, s2) (module docstring)."""
    covmean = linalg.sqrtm(np.asarray(s1) @ np.asarray(s2))
    d = np.asarray(mu1) - np.asarray(mu2)
    fd = d @ d + np.trace(s1) + np.trace(s2) - 2.0 * np.trace(np.real(covmean))
    return float(max(fd, 0.0))


def class_fd(
    embeddings: np.ndarray,
    labels: np.ndarray,
    reference: np.ndarray,
    reference_labels: np.ndarray,
    classes: Sequence[str],
    ridge: float = RIDGE,
) -> dict[str, float | None]:
    """Per class, the FD between the embeddings of its windows (``labels == class id``) and
    the reference embeddings of its windows."""
    labels, reference_labels = np.asarray(labels), np.asarray(reference_labels)
    out: dict[str, float | None] = {}
    for i, c in enumerate(classes):
        a, b = embeddings[labels == i], reference[reference_labels == i]
        if min(len(a), len(b)) < MIN_WINDOWS:
            out[c] = None
            continue
        out[c] = frechet_distance(*fit_gaussian(a, ridge), *fit_gaussian(b, ridge))
    return out
