"""Fixed-length windows over labelled frame sequences, normalisation and noise augmentation.

Example:
    >>> import numpy as np
    >>> from neme.classifier.windows import Series, WindowSet
    >>> x = np.arange(20, dtype=float).reshape(10, 2)
    >>> labels = np.array([0, 0, 0, 0, 1, 1, 1, 1, 1, 1])
    >>> ws = WindowSet.from_series([Series(x, labels, id="r1")], length=4, stride=2)
    >>> ws.ends.tolist(), ws.labels.tolist()        # last frames 3, 5, 7, 9
    ([3, 5, 7, 9], [0, 1, 1, 1])
    >>> ws.batch(np.array([0])).shape                # (windows, L, features)
    (1, 4, 2)

Conventions (the same for training, evaluation and prediction):

- **Window**: frames ``[e - L + 1, e]`` of one series (a recording); ``e`` is the window's *end*.
  Windows never span two series. Ends start at ``L - 1`` and advance by ``stride`` (anchored at
  the start of each series).
- **Label rule** (:data:`LABEL_RULE` = ``"last_frame"``): the label of a window is the behaviour
  at its last frame. This is causal and matches sliding prediction, where frame t is classified
  from the window ending at t. Windows whose last frame is unlabelled (-1) are dropped.
- **Boundaries** (``boundary=``): ``"keep"`` (default) keeps windows that cross a label
  boundary (they are what a causal evaluator sees at the start of a behaviour), labelled by
  their last frame; ``"drop"`` drops windows holding a frame labelled with a *different*
  behaviour than the last frame (unlabelled frames are tolerated); ``"pure"`` keeps only
  windows whose L frames all carry the last frame's label.
- **Normalisation** (:class:`Normalizer`): per-feature mean and standard deviation over the
  frames covered by the *training* windows (each frame counted once), the std floored at
  :data:`STD_FLOOR` so a constant feature maps to 0 instead of dividing by zero.
- **Noise augmentation** (:func:`add_noise`): Gaussian noise of std ``sigma`` added to the
  normalised training inputs, fresh for every batch; never to validation, test or prediction.

Windows are never materialised all at once: a :class:`WindowSet` holds the concatenated frames
and the window ends, and :meth:`WindowSet.batch` gathers a batch with one fancy index
(:meth:`WindowSet.windows` gathers all of them from a strided view).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np
import torch

from neme.errors import NemeError

LABEL_RULE = "last_frame"
BOUNDARY_MODES: tuple[str, ...] = ("keep", "drop", "pure")
#: Lower bound of the normalisation std (features are rad, m/s, rad/s: 1e-3 is far below any
#: motion that matters, so only constant features are affected).
STD_FLOOR = 1e-3


class WindowError(NemeError, ValueError):
    """Windows that cannot be made (bad length, stride, boundary mode or shapes)."""


@dataclass(frozen=True)
class Series:
    """One labelled sequence of frames: ``features`` (T, F) and per-frame ``labels`` (T,), -1
    where unlabelled; ``id``/``subject`` say where it came from, ``timestamps`` (T,) seconds."""

    features: np.ndarray
    labels: np.ndarray
    id: str = ""
    subject: str = ""
    timestamps: np.ndarray | None = None

    def __post_init__(self) -> None:
        x = np.asarray(self.features)
        y = np.asarray(self.labels)
        if x.ndim != 2:
            raise WindowError(f"series {self.id!r}: features must be (T, F), got shape {x.shape}")
        if y.shape != (len(x),):
            raise WindowError(
                f"series {self.id!r}: labels of shape {y.shape} do not match {len(x)} frames"
            )
        object.__setattr__(self, "features", x)
        object.__setattr__(self, "labels", y.astype(np.int64))

    def __len__(self) -> int:
        return len(self.features)


def _check(length: int, stride: int, boundary: str) -> None:
    if not isinstance(length, (int, np.integer)) or length < 1:
        raise WindowError(
            f"window length must be a positive int, got {length!r} (paper: 16, 32, 64)"
        )
    if not isinstance(stride, (int, np.integer)) or stride < 1:
        raise WindowError(f"window stride must be a positive int, got {stride!r}")
    if boundary not in BOUNDARY_MODES:
        raise WindowError(f"unknown boundary mode {boundary!r}; valid: {', '.join(BOUNDARY_MODES)}")


def _windowed_count(cum: np.ndarray, ends: np.ndarray, length: int) -> np.ndarray:
    """Sum over frames ``[e - L + 1, e]`` from a cumulative sum with a leading 0 (axis -1)."""
    return cum[..., ends + 1] - cum[..., ends + 1 - length]


def window_ends(
    labels: np.ndarray, length: int, stride: int = 1, boundary: str = "keep"
) -> np.ndarray:
    """Indices of the last frames of the windows kept in one series (see the module docstring).

    Vectorised: the boundary tests are differences of cumulative per-class counts.
    """
    _check(length, stride, boundary)
    labels = np.asarray(labels, dtype=np.int64)
    n = len(labels)
    if n < length:
        return np.zeros(0, dtype=np.int64)
    ends = np.arange(length - 1, n, stride, dtype=np.int64)
    last = labels[ends]
    ends, last = ends[last >= 0], last[last >= 0]
    if boundary == "keep" or len(ends) == 0:
        return ends
    # count of frames equal to the last frame's label inside each window
    classes = int(labels.max()) + 1
    onehot = np.zeros((classes, n + 1), dtype=np.int64)
    labelled = labels >= 0
    onehot[labels[labelled], np.flatnonzero(labelled) + 1] = 1
    cum = np.cumsum(onehot, axis=1)
    same = _windowed_count(cum, ends, length)[last, np.arange(len(ends))]
    if boundary == "pure":
        keep = same == length
    else:  # drop: no frame of another behaviour (unlabelled frames are fine)
        cum_labelled = np.concatenate([[0], np.cumsum(labelled)])
        keep = _windowed_count(cum_labelled, ends, length) == same
    return ends[keep]


@dataclass(frozen=True)
class Normalizer:
    """Per-feature ``(x - mean) / std``; fit it on training frames only."""

    mean: np.ndarray
    std: np.ndarray
    std_floor: float = STD_FLOOR

    @classmethod
    def fit(cls, frames: np.ndarray, std_floor: float = STD_FLOOR) -> Normalizer:
        frames = np.asarray(frames, dtype=np.float64)
        if frames.ndim != 2 or len(frames) == 0:
            raise WindowError(f"cannot fit a normaliser on frames of shape {frames.shape}")
        return cls(frames.mean(axis=0), np.maximum(frames.std(axis=0), std_floor), std_floor)

    @classmethod
    def identity(cls, features: int) -> Normalizer:
        return cls(np.zeros(features), np.ones(features), 0.0)

    def __call__(self, x: np.ndarray) -> np.ndarray:
        return ((np.asarray(x, dtype=np.float64) - self.mean) / self.std).astype(np.float32)

    def to_dict(self) -> dict:
        return {
            "mean": [float(v) for v in self.mean],
            "std": [float(v) for v in self.std],
            "std_floor": float(self.std_floor),
            "fitted_on": "train windows' frames",
        }

    @classmethod
    def from_dict(cls, d: dict) -> Normalizer:
        return cls(
            np.asarray(d["mean"], dtype=np.float64),
            np.asarray(d["std"], dtype=np.float64),
            float(d.get("std_floor", STD_FLOOR)),
        )


@dataclass(frozen=True)
class WindowSet:
    """The windows of several series: ``frames`` (N, F) float32 (normalised if a normaliser was
    given), window ``ends`` (W,) into ``frames``, ``labels`` (W,), ``series`` (W,) the index of
    the series each window comes from, ``length`` L."""

    frames: np.ndarray
    ends: np.ndarray
    labels: np.ndarray
    series: np.ndarray
    length: int
    ids: tuple[str, ...] = field(default=())

    @classmethod
    def from_series(
        cls,
        series: Sequence[Series],
        length: int,
        stride: int = 1,
        boundary: str = "keep",
        normalizer: Normalizer | None = None,
    ) -> WindowSet:
        _check(length, stride, boundary)
        if not series:
            raise WindowError("no series to cut windows from")
        widths = {s.features.shape[1] for s in series}
        if len(widths) != 1:
            raise WindowError(f"series have different feature counts {sorted(widths)}")
        offsets = np.cumsum([0] + [len(s) for s in series])
        ends, labels, owner = [], [], []
        for i, s in enumerate(series):
            e = window_ends(s.labels, length, stride, boundary)
            ends.append(e + offsets[i])
            labels.append(s.labels[e])
            owner.append(np.full(len(e), i, dtype=np.int64))
        frames = np.concatenate([s.features for s in series]).astype(np.float32)
        if normalizer is not None:
            frames = normalizer(frames)
        return cls(
            frames,
            np.concatenate(ends),
            np.concatenate(labels),
            np.concatenate(owner),
            int(length),
            tuple(s.id for s in series),
        )

    def __len__(self) -> int:
        return len(self.ends)

    @property
    def num_features(self) -> int:
        return self.frames.shape[1]

    def covered_frames(self) -> np.ndarray:
        """The frames inside at least one window (each once), e.g. to fit a normaliser."""
        mark = np.zeros(len(self.frames) + 1, dtype=np.int64)
        np.add.at(mark, self.ends - self.length + 1, 1)
        np.add.at(mark, self.ends + 1, -1)
        return self.frames[np.cumsum(mark[:-1]) > 0]

    def normalized(self, normalizer: Normalizer) -> WindowSet:
        """The same windows over normalised frames (frames must be raw)."""
        return WindowSet(
            normalizer(self.frames), self.ends, self.labels, self.series, self.length, self.ids
        )

    def batch(self, index: np.ndarray) -> np.ndarray:
        """Windows ``index`` as a (B, L, F) float32 array (one gather)."""
        rows = self.ends[np.asarray(index)][:, None] + np.arange(1 - self.length, 1)
        return self.frames[rows]

    def windows(self) -> np.ndarray:
        """All windows as a (W, L, F) array, gathered from the strided view of the frames."""
        view = np.lib.stride_tricks.sliding_window_view(self.frames, self.length, axis=0)
        return (
            view[self.ends - self.length + 1].transpose(0, 2, 1)
            if len(self)
            else np.zeros((0, self.length, self.num_features), np.float32)
        )


def add_noise(
    x: torch.Tensor, sigma: float, generator: torch.Generator | None = None
) -> torch.Tensor:
    """``x + N(0, sigma^2)`` (a new tensor); ``x`` itself when ``sigma == 0``."""
    if sigma < 0:
        raise WindowError(f"noise sigma must be >= 0, got {sigma}")
    if sigma == 0:
        return x
    return x + sigma * torch.randn(x.shape, generator=generator, dtype=x.dtype)


def class_counts(labels: Iterable[int], num_classes: int) -> np.ndarray:
    """Windows per class (length ``num_classes``)."""
    return np.bincount(
        np.asarray(list(labels) if not isinstance(labels, np.ndarray) else labels, dtype=np.int64),
        minlength=num_classes,
    )
