"""How a policy is trained: :class:`PolicyConfig` (the paper's defaults) and the two baselines.

Example:
    >>> from neme.evaluation.policies.configuration import BASELINES, PolicyConfig
    >>> config = PolicyConfig("image2d", epochs=3)
    >>> config.window, config.horizon, config.observation.num_features
    (16, 10, 59)
    >>> PolicyConfig.from_dict(config.to_dict()) == config
    True
    >>> {name: variant for name, (variant, _) in BASELINES.items()}
    {'xbg': 'full', 'xbg_rgb': 'image2d'}
    >>> PolicyConfig.from_dict({"variant": "full", "learning_rate": 1e-3})  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    neme.evaluation.policies.errors.PolicyError: unknown PolicyConfig field(s) ['learning_rate']; valid fields: [...]

The paper (section 4) evaluates two versions of eXteroceptive Behaviour Generation: ``XBG``
(RGB + depth + proprioception) and ``XBG-RGB`` (no depth); :data:`BASELINES` names them after
their observation variant (:mod:`neme.evaluation.policies.observations`). A config is stored
in every checkpoint and in ``policy.json``, and read back with :meth:`PolicyConfig.from_dict`,
which refuses unknown fields.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from neme.classifier.models import ARCHITECTURES, ModelConfig
from neme.evaluation.policies.errors import PolicyError
from neme.evaluation.policies.observations import VARIANTS, ObservationSpec
from neme.fields import check_fields
from neme.recording import ACTION_NAMES

__all__ = ["BASELINES", "OPTIMISERS", "PolicyConfig"]

OPTIMISERS: tuple[str, ...] = ("adam",)
#: The two baselines of the paper: policy name -> (observation variant, description).
BASELINES: dict[str, tuple[str, str]] = {
    "xbg": (
        "full",
        "XBG-like behaviour cloning: LSTM over the human's 3-D keypoints "
        "(RGB + depth), joints and motor currents",
    ),
    "xbg_rgb": (
        "image2d",
        "XBG-RGB-like behaviour cloning: LSTM over the human's keypoints on "
        "the head camera's image plane (no depth), joints and motor currents",
    ),
}


@dataclass(frozen=True)
class PolicyConfig:
    """One policy training run (stored in every checkpoint and in ``policy.json``).

    Attributes:
        variant: observation variant, ``"full"`` (XBG) or ``"image2d"`` (XBG-RGB).
        window: frames per input window (16 = 1.6 s at 10 Hz).
        horizon: the target is the action this many frames after the window's last frame.
        hidden, layers: the network's width and depth.
        architecture: the :mod:`neme.classifier.models` sequence model used as a regressor;
            ``"lstm"`` (the paper's XBG) or ``"transformer"`` (a small encoder, the zoo's other
            family); xlstm, mamba and mamba2 build too.
        epochs: epochs, one checkpoint each.
        lr: Adam learning rate.
        batch_size: windows per optimisation step.
        optimiser: ``"adam"`` (default betas, no weight decay).
        seed: initial weights and shuffling.
        stride: frames between the ends of consecutive training windows.
        data_fraction: share of the training split used, in (0, 1]; each training recording
            keeps its first ``ceil(data_fraction * T)`` frames (T its frame count): the windows,
            their targets and the normalisers' statistics come from that prefix only, every
            training subject stays in, and the validation split is used whole. The window
            count is recorded in each checkpoint (``extra["windows"]["train"]``).
        observation: the observation; ``None`` means ``ObservationSpec(variant)``.
    """

    variant: str = field(default="full", metadata={"choices": tuple(VARIANTS)})
    window: int = 16
    horizon: int = 10
    hidden: int = 64
    layers: int = 1
    architecture: str = field(default="lstm", metadata={"choices": ARCHITECTURES})
    epochs: int = 12
    lr: float = 5e-4
    batch_size: int = 64
    optimiser: str = "adam"
    seed: int = 0
    stride: int = 1
    data_fraction: float = 1.0
    observation: ObservationSpec | None = None

    def __post_init__(self) -> None:
        if self.variant not in VARIANTS:
            raise PolicyError(
                f"PolicyConfig.variant={self.variant!r}; valid: {', '.join(VARIANTS)}"
            )
        for name in ("window", "horizon", "hidden", "layers", "epochs", "batch_size", "stride"):
            v = getattr(self, name)
            if not isinstance(v, int) or isinstance(v, bool) or v < 1:
                raise PolicyError(f"PolicyConfig.{name}={v!r} must be a positive int")
        if self.architecture not in ARCHITECTURES:
            raise PolicyError(
                f"PolicyConfig.architecture={self.architecture!r}; valid: "
                f"{', '.join(ARCHITECTURES)}"
            )
        f = self.data_fraction
        if isinstance(f, bool) or not isinstance(f, (int, float)) or not 0 < f <= 1:
            raise PolicyError(
                f"PolicyConfig.data_fraction={f!r} must be a number in (0, 1] "
                "(the share of the training split used; 1 = all of it)"
            )
        if not self.lr > 0:
            raise PolicyError(f"PolicyConfig.lr={self.lr!r} must be > 0 (paper: 5e-4)")
        if self.optimiser not in OPTIMISERS:
            raise PolicyError(
                f"PolicyConfig.optimiser={self.optimiser!r}; valid: {', '.join(OPTIMISERS)}"
            )
        if self.observation is None:
            object.__setattr__(self, "observation", ObservationSpec(self.variant))
        elif self.observation.variant != self.variant:
            raise PolicyError(
                f"PolicyConfig.variant={self.variant!r} but its observation is "
                f"of variant {self.observation.variant!r}"
            )

    def model_config(self) -> ModelConfig:
        """The :class:`~neme.classifier.models.ModelConfig` of the network (24 outputs, regression)."""
        return ModelConfig(
            self.architecture,
            input_dim=self.observation.num_features,
            num_classes=len(ACTION_NAMES),
            hidden=self.hidden,
            layers=self.layers,
            window=self.window,
        )

    def optimiser_dict(self) -> dict[str, Any]:
        """The optimiser as recorded in checkpoints: name and every hyper-parameter."""
        return {
            "name": "Adam",
            "lr": self.lr,
            "betas": [0.9, 0.999],
            "eps": 1e-8,
            "weight_decay": 0.0,
            "batch_size": self.batch_size,
        }

    def to_dict(self) -> dict[str, Any]:
        d = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        d["observation"] = self.observation.to_dict()
        return d

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> PolicyConfig:
        check_fields(cls, d, PolicyError)
        d = dict(d)
        if d.get("observation") is not None:
            d["observation"] = ObservationSpec.from_dict(d["observation"])
        return cls(**d)
