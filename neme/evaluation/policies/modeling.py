"""A trained policy: :class:`XBGPolicy` (network, observation, normalisers) and its checkpoints.

Example:
    >>> import tempfile
    >>> from pathlib import Path
    >>> import numpy as np
    >>> from neme.classifier.models import build_model
    >>> from neme.classifier.windows import Normalizer
    >>> from neme.evaluation.policies.configuration import PolicyConfig
    >>> from neme.evaluation.policies.modeling import (
    ...     XBGPolicy, checkpoint_name, save_policy_checkpoint)
    >>> config = PolicyConfig("image2d", hidden=8)
    >>> model = build_model(config.model_config(), seed=0)      # untrained, for the example
    >>> extra = {
    ...     "observation": config.observation.to_dict(), "window": 16, "horizon": 10,
    ...     "normalisation": {"observation": Normalizer.identity(59).to_dict(),
    ...                       "action": Normalizer.identity(24).to_dict()},
    ... }
    >>> tmp = tempfile.TemporaryDirectory()
    >>> folder = Path(tmp.name) / checkpoint_name(1)
    >>> policy = XBGPolicy.from_checkpoint(
    ...     save_policy_checkpoint(folder, model, config.model_config(), extra))
    >>> policy.checkpoint, policy.window, policy.horizon
    ('epoch_01', 16, 10)
    >>> policy.predict_from_observations(np.zeros((30, 59))).shape
    (30, 24)
    >>> tmp.cleanup()

The network is an LSTM (:mod:`neme.classifier.models`) over windows of observations
(:mod:`neme.evaluation.policies.observations`: the human's keypoints in 3-D, or on the head
camera's image plane, plus joints and motor currents) whose 24 outputs, used as a regressor,
are the normalised action ``a_t``: the 21 upper-body joint positions and the 3 walking commands.

A policy checkpoint (``checkpoints/epoch_NN/`` of a policy folder) is a
:mod:`neme.classifier.models` checkpoint, ``model.safetensors`` + ``config.json``, whose
``extra`` says ``"kind": "neme-policy"`` and holds the observation, window, horizon and both
normalisers (:func:`save_policy_checkpoint`, :meth:`XBGPolicy.from_checkpoint`).

Rollouts (:meth:`XBGPolicy.predict_actions`) are open loop and offline: the recorded
observations are replayed, and the action for frame ``t`` is the prediction made from the
window ending at ``t - horizon`` (:class:`~neme.evaluation.policies.processing.OpenLoopWindows`).
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from neme.classifier.models import ModelConfig, load_checkpoint, save_checkpoint
from neme.classifier.windows import Normalizer
from neme.evaluation.policies.episodes import check_rate
from neme.evaluation.policies.errors import PolicyError
from neme.evaluation.policies.observations import ObservationSpec, observe
from neme.evaluation.policies.processing import OpenLoopWindows, unnormalise
from neme.io import rollouts as _rollouts
from neme.recording import Recording

__all__ = [
    "CHECKPOINTS_DIR",
    "POLICY_CHECKPOINT_KIND",
    "ROLLOUT_RULE",
    "TARGET_RULE",
    "XBGPolicy",
    "checkpoint_name",
    "save_policy_checkpoint",
]

#: What ``extra["kind"]`` of a policy checkpoint says.
POLICY_CHECKPOINT_KIND = "neme-policy"
#: Sub-folder of a policy folder holding one checkpoint folder per epoch.
CHECKPOINTS_DIR = _rollouts.WEIGHTS_DIR
TARGET_RULE = "action at t + horizon from the window of frames [t - window + 1, t]"
ROLLOUT_RULE = (
    "open loop: the action at frame t is predicted from the window ending at "
    "t - horizon (frame 0 for t < horizon); windows starting before frame 0 repeat "
    "the first frame"
)


def checkpoint_name(epoch: int) -> str:
    """The checkpoint of an epoch: ``checkpoint_name(8) == "epoch_08"``."""
    return f"epoch_{epoch:02d}"


def save_policy_checkpoint(
    directory: str | os.PathLike,
    model: nn.Module,
    model_config: ModelConfig,
    extra: Mapping[str, Any],
) -> Path:
    """Write a policy checkpoint into ``directory``: the weights, and ``config.json`` whose
    ``extra`` is ``{"kind": "neme-policy", **extra}``; returns the directory.

    ``extra`` needs ``observation``, ``window``, ``horizon`` and ``normalisation``
    (``observation`` and ``action``) for :meth:`XBGPolicy.from_checkpoint` to read it back.

    Raises:
        CheckpointError: ``extra`` is not JSON-able or ``model`` does not match ``model_config``.
    """
    return save_checkpoint(
        directory, model, model_config, {"kind": POLICY_CHECKPOINT_KIND, **extra}
    )


@dataclass(frozen=True, eq=False)
class XBGPolicy:
    """A trained policy checkpoint, ready for offline rollouts (module docstring)."""

    model: nn.Module
    observation: ObservationSpec
    observation_norm: Normalizer
    action_norm: Normalizer
    window: int
    horizon: int
    name: str = ""
    checkpoint: str = ""
    extra: Mapping[str, Any] = field(default_factory=dict)

    @classmethod
    def from_checkpoint(cls, directory: str | os.PathLike) -> XBGPolicy:
        """Load ``checkpoints/epoch_NN`` of a policy folder (weights, observation, normalisers).

        >>> # XBGPolicy.from_checkpoint("data/demo/policies/xbg/checkpoints/epoch_08").horizon
        >>> # 10

        Raises:
            CheckpointError: a missing, tampered or unreadable checkpoint.
            PolicyError: a checkpoint that is not a policy's (e.g. a NeME classifier).
        """
        directory = Path(directory)
        model, _, extra = load_checkpoint(directory)
        if extra.get("kind") != POLICY_CHECKPOINT_KIND:
            raise PolicyError(
                f"{directory} is a {extra.get('kind') or 'foreign'!r} checkpoint, "
                f"not a policy's ({POLICY_CHECKPOINT_KIND!r}, written by "
                "train_policy)"
            )
        try:
            norm = extra["normalisation"]
            return cls(
                model,
                ObservationSpec.from_dict(extra["observation"]),
                Normalizer.from_dict(norm["observation"]),
                Normalizer.from_dict(norm["action"]),
                int(extra["window"]),
                int(extra["horizon"]),
                str(extra.get("policy", "")),
                directory.name,
                extra,
            )
        except KeyError as exc:
            raise PolicyError(f"{directory}: policy checkpoint lacks {exc}") from None

    def predict_from_observations(
        self, observations: np.ndarray, batch_size: int = 4096
    ) -> np.ndarray:
        """(T, F) raw observations -> (T, 24) actions, open loop (module docstring).

        >>> # policy.predict_from_observations(observe(rec, policy.observation)).shape

        Raises:
            PolicyError: ``observations`` are not (T >= 1, F) with the policy's F features.
        """
        obs = np.asarray(observations)
        if obs.ndim != 2 or obs.shape[1] != self.observation.num_features or len(obs) == 0:
            raise PolicyError(
                f"observations must be (T >= 1, {self.observation.num_features}), "
                f"got shape {obs.shape}"
            )
        windows = OpenLoopWindows.build(self.observation_norm(obs), self.window, self.horizon)
        n = len(windows)
        self.model.eval()
        out = []
        with torch.no_grad():
            for a in range(0, n, batch_size):
                out.append(self.model(windows.batch(np.arange(a, min(a + batch_size, n)))).numpy())
        return unnormalise(self.action_norm, np.concatenate(out))[windows.sources]

    def predict_actions(self, recording: Recording, batch_size: int = 4096) -> np.ndarray:
        """The (T, 24) open-loop actions for every frame of a 10 Hz recording.

        >>> # policy.predict_actions(read_recording("recordings/s07_session1.mcap")).shape

        The action at frame t only depends on observations up to ``max(t - horizon, 0)``.

        Raises:
            ObservationError: the recording lacks the human's skeleton.
            PolicyError: the recording is not at 10 Hz.
        """
        check_rate(recording, f"policy {self.name!r}")
        return self.predict_from_observations(observe(recording, self.observation), batch_size)
