"""Model configurations and the architecture registry.

Example:
    >>> import torch
    >>> from neme.classifier.models import ModelConfig, build_model
    >>> config = ModelConfig("transformer", hidden=64, layers=3, window=32,
    ...                      options={"positional": "sinusoidal"})
    >>> model = build_model(config)
    >>> model(torch.zeros(4, 32, 24)).shape
    torch.Size([4, 7])
    >>> ModelConfig.from_dict(config.to_dict()) == config
    True

Architecture options live in ``ModelConfig.options``; the defaults of each architecture are
the ``DEFAULTS`` dict of its module (also :func:`default_options`). Unknown option names are
refused, so a typo cannot silently train the default model.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import torch
from torch import nn

from neme.classifier.models import lstm, mamba, mamba2, transformer, xlstm
from neme.classifier.models.common import ModelConfigError
from neme.fields import check_fields

_MODULES = {
    "lstm": lstm,
    "transformer": transformer,
    "xlstm": xlstm,
    "mamba": mamba,
    "mamba2": mamba2,
}

#: The architectures :func:`build_model` knows, in the paper's order.
ARCHITECTURES: tuple[str, ...] = tuple(_MODULES)

#: The hyper-parameter grid of the paper (section 4); other positive values are accepted.
PAPER_HIDDEN: tuple[int, ...] = (16, 64, 128)
PAPER_LAYERS: tuple[int, ...] = (1, 3, 5)
PAPER_WINDOWS: tuple[int, ...] = (16, 32, 64)


def default_options(architecture: str) -> dict[str, Any]:
    """The documented default ``options`` of ``architecture`` (a copy)."""
    _check_architecture(architecture)
    return dict(_MODULES[architecture].DEFAULTS)


def _check_architecture(architecture: str) -> None:
    if architecture not in _MODULES:
        raise ModelConfigError(
            f"unknown architecture {architecture!r}; valid architectures: "
            f"{', '.join(ARCHITECTURES)}"
        )


@dataclass(frozen=True)
class ModelConfig:
    """Everything needed to rebuild a NeME classifier (saved in every checkpoint).

    Attributes:
        architecture: the network architecture; one of :data:`ARCHITECTURES`.
        input_dim: features per frame F (24: 21 joints + 3 walking commands).
        num_classes: behaviours C (7).
        hidden: model width h (paper grid 16, 64, 128).
        layers: number of blocks (paper grid 1, 3, 5).
        dropout: dropout probability inside the blocks.
        window: window length L in frames at 10 Hz; the input length the model is trained
            and run on, set here only (training windows, prediction and a checkpoint read it
            from the model config); the transformer's positional table is this long unless
            ``options["max_len"]`` says otherwise.
        options: architecture-specific options overriding the module's ``DEFAULTS``.
    """

    architecture: str = field(default="lstm", metadata={"choices": ARCHITECTURES})
    input_dim: int = 24
    num_classes: int = 7
    hidden: int = 64
    layers: int = 1
    dropout: float = 0.0
    window: int = 32
    options: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        _check_architecture(self.architecture)
        for name in ("input_dim", "num_classes", "hidden", "layers", "window"):
            value = getattr(self, name)
            if not isinstance(value, int) or isinstance(value, bool) or value < 1:
                raise ModelConfigError(
                    f"ModelConfig.{name}={value!r} must be a positive int "
                    f"(paper grid: hidden {PAPER_HIDDEN}, layers "
                    f"{PAPER_LAYERS}, window {PAPER_WINDOWS})"
                )
        if not 0.0 <= float(self.dropout) < 1.0:
            raise ModelConfigError(f"ModelConfig.dropout={self.dropout!r} must be in [0, 1)")
        defaults = _MODULES[self.architecture].DEFAULTS
        unknown = sorted(set(self.options) - set(defaults))
        if unknown:
            raise ModelConfigError(
                f"unknown {self.architecture} option(s) {unknown}; valid "
                f"options (with defaults): {defaults}"
            )

    def resolved_options(self) -> dict[str, Any]:
        """The module defaults updated with ``options``."""
        return {**_MODULES[self.architecture].DEFAULTS, **self.options}

    def replace(self, **changes: Any) -> ModelConfig:
        """A copy with some fields changed (``dataclasses.replace``)."""
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready dict (options fully resolved, so defaults changing later do not
        change what a saved checkpoint means)."""
        d = dataclasses.asdict(self)
        d["options"] = self.resolved_options()
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> ModelConfig:
        """Inverse of :meth:`to_dict`; unknown keys are refused with the valid ones listed."""
        check_fields(cls, d, ModelConfigError)
        d = dict(d)
        d["options"] = dict(d.get("options") or {})
        if "architecture" in d:
            _check_architecture(d["architecture"])
            defaults = _MODULES[d["architecture"]].DEFAULTS
            # store only what differs from today's defaults so equality is by meaning
            d["options"] = {
                k: v for k, v in d["options"].items() if k not in defaults or defaults[k] != v
            }
        return cls(**d)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, ModelConfig):
            return NotImplemented
        return self.to_dict() == other.to_dict()

    def __hash__(self) -> int:
        return hash(repr(sorted(self.to_dict().items(), key=lambda kv: kv[0])))


def build_model(config: ModelConfig, seed: int | None = None) -> nn.Module:
    """Build the classifier ``config`` describes: (B, L, input_dim) -> (B, num_classes).

    Args:
        config: the model configuration.
        seed: if given, ``torch.manual_seed(seed)`` is called first so the initial weights
            are a function of (config, seed).

    Raises:
        ModelConfigError: unknown architecture or option, or sizes the architecture cannot
            take (e.g. transformer heads that do not divide hidden); the message lists the
            valid values.
    """
    if not isinstance(config, ModelConfig):
        raise TypeError(f"build_model expects a ModelConfig, got {type(config).__name__}")
    _check_sizes(config)
    if seed is not None:
        torch.manual_seed(seed)
    builder: Callable[[ModelConfig], nn.Module] = _MODULES[config.architecture].build
    try:
        return builder(config)
    except (ValueError, TypeError) as exc:
        raise ModelConfigError(
            f"cannot build {config.architecture} from {config.to_dict()}: {exc}"
        ) from exc


def _divisors(n: int) -> list[int]:
    return [d for d in range(1, n + 1) if n % d == 0]


def _check_sizes(config: ModelConfig) -> None:
    o, h = config.resolved_options(), config.hidden
    arch = config.architecture
    if arch == "transformer":
        heads = o["heads"] if o["heads"] is not None else transformer.default_heads(h)
        if h % heads:
            raise ModelConfigError(
                f"transformer heads={heads} does not divide hidden={h}; "
                f"valid heads for hidden {h}: {_divisors(h)}"
            )
        max_len = o["max_len"] or config.window
        if max_len < config.window:
            raise ModelConfigError(
                f"transformer max_len={max_len} is shorter than window={config.window}"
            )
    elif arch == "xlstm":
        inner = int(round(o["proj_factor_m"] * h))
        try:
            pattern = xlstm.block_pattern(o["pattern"], config.layers)
        except ValueError as exc:
            raise ModelConfigError(str(exc)) from None
        if "m" in pattern and inner % o["heads"]:
            raise ModelConfigError(
                f"xlstm heads={o['heads']} does not divide the mLSTM width "
                f"{inner} (proj_factor_m * hidden); valid: "
                f"{_divisors(inner)}"
            )
        if "s" in pattern and h % o["slstm_heads"]:
            raise ModelConfigError(
                f"xlstm slstm_heads={o['slstm_heads']} does not divide "
                f"hidden={h}; valid: {_divisors(h)}"
            )
    elif arch == "mamba2":
        inner = o["expand"] * h
        if inner % o["headdim"]:
            raise ModelConfigError(
                f"mamba2 headdim={o['headdim']} does not divide d_inner="
                f"{inner} (expand * hidden); valid headdims: "
                f"{_divisors(inner)}"
            )
