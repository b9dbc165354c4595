"""A policy's arrays: normalisers, training windows with their horizon targets, open-loop windows.

Example:
    >>> import numpy as np
    >>> from neme.evaluation.policies.processing import (
    ...     OpenLoopWindows, TrainingWindows, fit_normalisers)
    >>> rng = np.random.default_rng(0)
    >>> obs, act = [rng.normal(size=(30, 5))], [rng.normal(size=(30, 24))]
    >>> obs_norm, act_norm = fit_normalisers(obs, act)
    >>> windows = TrainingWindows.build(obs, act, 4, 2, obs_norm, act_norm)
    >>> len(windows), windows.ends[:3].tolist()     # ends 3 .. 27: a target 2 frames later
    (25, [3, 4, 5])
    >>> x, y = windows.batch(np.array([0, 1]))
    >>> tuple(x.shape), tuple(y.shape)
    ((2, 4, 5), (2, 24))
    >>> rollout = OpenLoopWindows.build(obs_norm(obs[0][:6]), window=4, horizon=2)
    >>> len(rollout), rollout.sources.tolist()     # frame t is predicted from frame t - 2
    (4, [0, 0, 0, 1, 2, 3])

Training windows (:class:`TrainingWindows`) hold ``window`` frames ``[t - window + 1, t]`` of
one recording, are complete (no padding) and have their target, the action at ``t + horizon``,
inside the recording. Observations and actions are standardised per feature with statistics of
the training frames (:func:`fit_normalisers`); :func:`unnormalise` maps a prediction back.

Open-loop windows (:class:`OpenLoopWindows`) serve an offline rollout: the action for frame
``t`` comes from the window ending at ``t - horizon``, i.e. from observations up to
``t - horizon`` only. Windows that would start before the first frame are left-padded by
repeating the first frame; for the first ``horizon`` frames (no observation ``horizon`` frames
back yet) the window of the first frame alone is used.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import torch

from neme.classifier.windows import Normalizer

__all__ = ["OpenLoopWindows", "TrainingWindows", "fit_normalisers", "unnormalise"]


def fit_normalisers(
    observations: Sequence[np.ndarray], actions: Sequence[np.ndarray]
) -> tuple[Normalizer, Normalizer]:
    """The observation and action normalisers of the training frames (all recordings together)."""
    return Normalizer.fit(np.concatenate(observations)), Normalizer.fit(np.concatenate(actions))


def unnormalise(norm: Normalizer, y: np.ndarray) -> np.ndarray:
    """Undo ``norm`` on (N, F) values, in float64: ``y * std + mean``."""
    return np.asarray(y).astype(np.float64) * norm.std + norm.mean


@dataclass(frozen=True)
class TrainingWindows:
    """Normalised frames of several recordings plus window ends and target rows into them.

    Attributes:
        obs: (N, F) float32 normalised observations of every recording, end to end.
        act: (N, 24) float32 normalised actions, same rows.
        ends: (W,) the row of every window's last frame; its target is ``ends + horizon``.
        window, horizon: frames per window, frames from a window's end to its target.
    """

    obs: np.ndarray
    act: np.ndarray
    ends: np.ndarray
    window: int
    horizon: int

    @classmethod
    def build(
        cls,
        observations: Sequence[np.ndarray],
        actions: Sequence[np.ndarray],
        window: int,
        horizon: int,
        obs_norm: Normalizer,
        act_norm: Normalizer,
        stride: int = 1,
    ) -> TrainingWindows:
        """Every window of every recording (one (T, F) observation and (T, 24) action array
        each) ending ``stride`` frames after the previous one."""
        offsets = np.cumsum([0] + [len(a) for a in actions])
        ends = [
            off + np.arange(window - 1, len(a) - horizon, stride)
            for off, a in zip(offsets, actions)
        ]
        return cls(
            obs_norm(np.concatenate(observations)),
            act_norm(np.concatenate(actions)),
            np.concatenate(ends).astype(np.int64),
            window,
            horizon,
        )

    def __len__(self) -> int:
        return len(self.ends)

    def batch(self, index: np.ndarray) -> tuple[torch.Tensor, torch.Tensor]:
        """The windows ``index`` (B, window, F) and their targets (B, 24)."""
        e = self.ends[index]
        x = self.obs[e[:, None] + np.arange(1 - self.window, 1)]
        return torch.from_numpy(x), torch.from_numpy(self.act[e + self.horizon])

    def baseline_loss(self) -> float:
        """MSE of always predicting the training mean (0 once normalised)."""
        return float(np.mean(self.act[self.ends + self.horizon].astype(np.float64) ** 2))


@dataclass(frozen=True)
class OpenLoopWindows:
    """The windows of one recording's rollout and, per frame, the window predicting it.

    Attributes:
        padded: (window - 1 + T, F) normalised observations, the first frame repeated in front:
            the window ending at frame ``e`` is ``padded[e : e + window]``.
        window, horizon: frames per window, frames from a window's end to the frame it acts on.
    """

    padded: np.ndarray
    window: int
    horizon: int

    @classmethod
    def build(cls, x: np.ndarray, window: int, horizon: int) -> OpenLoopWindows:
        """The open-loop windows of (T, F) normalised observations."""
        return cls(np.concatenate([np.repeat(x[:1], window - 1, axis=0), x]), window, horizon)

    @property
    def frames(self) -> int:
        """T, the recording's frame count."""
        return len(self.padded) - self.window + 1

    def __len__(self) -> int:
        """The windows ending at frames ``0 .. T - 1 - horizon``, at least frame 0's."""
        return max(self.frames - self.horizon, 1)

    @property
    def sources(self) -> np.ndarray:
        """(T,) for every frame ``t``, the window ``max(t - horizon, 0)`` whose prediction is
        its action."""
        return np.maximum(np.arange(self.frames) - self.horizon, 0)

    def batch(self, index: np.ndarray) -> torch.Tensor:
        """The windows ending at frames ``index``: (B, window, F)."""
        return torch.from_numpy(self.padded[np.asarray(index)[:, None] + np.arange(self.window)])
