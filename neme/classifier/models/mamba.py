"""Mamba classifier (Gu & Dao 2023): selective state-space blocks in plain PyTorch (CPU).

Example:
    >>> import torch
    >>> from neme.classifier.models import ModelConfig, build_model
    >>> model = build_model(ModelConfig("mamba", hidden=64, layers=3))
    >>> model(torch.zeros(8, 32, 24)).shape
    torch.Size([8, 7])

Block: ``x + Mixer(RMSNorm(x))``. Mixer (d_inner = expand * h, expand 2): ``in_proj`` to
(x, z) of 2 * d_inner; causal depthwise conv1d on x (kernel ``d_conv`` 4) + SiLU; ``x_proj``
to (dt, B, C) with dt of rank ``dt_rank`` (ceil(h / 16)); ``dt = softplus(dt_proj(dt))``
with the paper's dt-bias init (dt ~ logU(dt_min, dt_max)); ``A = -exp(A_log)`` with the
S4D-real init A_n = -(n + 1), n < d_state (16); the selective scan

    h_t = exp(dt_t A) h_{t-1} + dt_t B_t x_t,   y_t = C_t h_t + D x_t;

gating ``y * SiLU(z)``; ``out_proj`` back to h.

Scans (option ``scan``), all the same recurrence (tests assert they agree):

- ``"recurrent"`` (default), :func:`selective_scan_recurrent`: a loop over time that keeps only
  the (B, D, N) state, fused with ``addcmul``/``bmm``. Fastest on CPU: measured at h=64, L=32,
  2 threads it is ~4x faster than the parallel scan in training and ~10x in inference, because
  Mamba-1's state is per (channel, state) and any vectorised-over-time form has to materialise
  (B, L, D, N) tensors several times (memory-bound), which the CUDA kernel avoids in SRAM.
- ``"parallel"``, :func:`selective_scan_parallel`: vectorised over time, a Hillis-Steele
  associative scan of log2(L) passes (exact and stable for any dt: it only multiplies
  decays <= 1, no exp(-cumsum) that could overflow). The form to use on parallel hardware.
- ``"sequential"``, :func:`selective_scan_sequential`: the plain step-by-step reference.
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from neme.classifier.models.common import (
    CausalConv1d,
    ModelConfigError,
    PreNormStack,
    init_dt_bias,
)

#: Architecture options (``ModelConfig.options``) and their defaults.
DEFAULTS: dict = {
    "d_state": 16,  # SSM state size N
    "d_conv": 4,  # causal conv kernel
    "expand": 2,  # d_inner = expand * hidden
    "dt_rank": None,  # None: ceil(hidden / 16)
    "dt_min": 0.001,  # dt init range (log-uniform)
    "dt_max": 0.1,
    "dt_init_floor": 1e-4,
    "norm": "rms",  # block pre-norm: "rms" or "layer"
    "scan": "recurrent",  # "recurrent" (fused loop), "parallel" (associative scan) or
    # "sequential" (plain reference); see the module docstring
    "pooling": "last",  # "last" or "mean"
}


def linear_scan(a: Tensor, b: Tensor) -> Tensor:
    """h_t = a_t * h_{t-1} + b_t along dim 1 with h_0 = 0, by a Hillis-Steele scan.

    Composes (a, b) pairs over windows of 1, 2, 4, ... steps: log2(L) vectorised passes.
    """
    length, k = a.shape[1], 1
    while k < length:
        b = torch.cat([b[:, :k], torch.addcmul(b[:, k:], a[:, k:], b[:, :-k])], dim=1)
        if 2 * k < length:  # a is not needed after the last pass
            a = torch.cat([a[:, :k], a[:, k:] * a[:, :-k]], dim=1)
        k *= 2
    return b


def selective_scan_parallel(
    x: Tensor, dt: Tensor, a: Tensor, b: Tensor, c: Tensor, d: Tensor
) -> Tensor:
    """Selective scan. x, dt: (B, L, D); a: (D, N); b, c: (B, L, N); d: (D,) -> y (B, L, D)."""
    decay = torch.exp(dt[..., None] * a)  # (B, L, D, N)
    inp = (dt * x)[..., None] * b[:, :, None, :]  # dt_t B_t x_t
    h = linear_scan(decay, inp)
    return torch.einsum("bldn,bln->bld", h, c) + x * d


def selective_scan_sequential(
    x: Tensor, dt: Tensor, a: Tensor, b: Tensor, c: Tensor, d: Tensor
) -> Tensor:
    """Step-by-step reference of :func:`selective_scan_parallel`."""
    h = x.new_zeros(x.shape[0], x.shape[2], a.shape[1])
    ys = []
    for t in range(x.shape[1]):
        h = (
            torch.exp(dt[:, t, :, None] * a) * h
            + (dt[:, t] * x[:, t])[..., None] * b[:, t, None, :]
        )
        ys.append(torch.einsum("bdn,bn->bd", h, c[:, t]))
    return torch.stack(ys, dim=1) + x * d


def selective_scan_recurrent(
    x: Tensor, dt: Tensor, a: Tensor, b: Tensor, c: Tensor, d: Tensor
) -> Tensor:
    """Same as :func:`selective_scan_sequential`, fused for CPU: never builds (B, L, D, N)."""
    h = x.new_zeros(x.shape[0], x.shape[2], a.shape[1])
    dtx = dt * x
    ys = []
    for t in range(x.shape[1]):
        decay = torch.exp(dt[:, t, :, None] * a)
        h = torch.addcmul(dtx[:, t, :, None] * b[:, t, None, :], decay, h)
        ys.append(torch.bmm(h, c[:, t, :, None])[..., 0])
    return torch.stack(ys, dim=1) + x * d


_SCANS = {
    "recurrent": selective_scan_recurrent,
    "parallel": selective_scan_parallel,
    "sequential": selective_scan_sequential,
}


class MambaMixer(nn.Module):
    """The selective SSM mixer of a Mamba block. (B, L, h) -> (B, L, h)."""

    def __init__(
        self,
        hidden: int,
        d_state: int = 16,
        d_conv: int = 4,
        expand: int = 2,
        dt_rank: int | None = None,
        dt_min: float = 0.001,
        dt_max: float = 0.1,
        dt_init_floor: float = 1e-4,
        scan: str = "recurrent",
    ):
        super().__init__()
        if scan not in _SCANS:
            raise ModelConfigError(f"mamba scan={scan!r} is not one of {tuple(_SCANS)}")
        self.scan = scan
        inner = expand * hidden
        self.dt_rank = dt_rank or math.ceil(hidden / 16)
        self.d_state = d_state
        self.in_proj = nn.Linear(hidden, 2 * inner, bias=False)
        self.conv = CausalConv1d(inner, d_conv)
        self.x_proj = nn.Linear(inner, self.dt_rank + 2 * d_state, bias=False)
        self.dt_proj = nn.Linear(self.dt_rank, inner)
        self.A_log = nn.Parameter(
            torch.log(torch.arange(1, d_state + 1, dtype=torch.float32)).repeat(inner, 1)
        )
        self.D = nn.Parameter(torch.ones(inner))
        self.out_proj = nn.Linear(inner, hidden, bias=False)
        with torch.no_grad():
            std = self.dt_rank**-0.5
            self.dt_proj.weight.uniform_(-std, std)
            self.dt_proj.bias.copy_(init_dt_bias(inner, dt_min, dt_max, dt_init_floor))

    def forward(self, u: Tensor) -> Tensor:
        x, z = self.in_proj(u).chunk(2, dim=-1)
        x = F.silu(self.conv(x))
        dt, b, c = self.x_proj(x).split([self.dt_rank, self.d_state, self.d_state], dim=-1)
        dt = F.softplus(self.dt_proj(dt))
        y = _SCANS[self.scan](x, dt, -torch.exp(self.A_log), b, c, self.D)
        return self.out_proj(y * F.silu(z))


class MambaClassifier(PreNormStack):
    """Projection, a stack of Mamba blocks, pooling, LayerNorm + Linear head."""

    mixer_type = MambaMixer


def build(config) -> MambaClassifier:
    return MambaClassifier.from_config(config)
