"""Mamba-2 classifier (Dao & Gu 2024): the SSD layer in plain PyTorch (CPU).

Example:
    >>> import torch
    >>> from neme.classifier.models import ModelConfig, build_model
    >>> model = build_model(ModelConfig("mamba2", hidden=64, layers=3))
    >>> model(torch.zeros(8, 32, 24)).shape
    torch.Size([8, 7])

Block: ``x + Mixer(RMSNorm(x))``. Mixer (d_inner = expand * h, expand 2; heads =
d_inner / ``headdim``, headdim 16; one B/C group): ``in_proj`` to (z, x, B, C, dt); causal
depthwise conv1d (kernel 4) + SiLU over (x, B, C); ``dt = softplus(dt + dt_bias)`` per head
with Mamba's dt-bias init; a scalar ``A = -exp(A_log)`` per head (A_log = log U(1, 16));

    h_t = exp(dt_t A) h_{t-1} + dt_t x_t B_t^T   (per head, h_t in R^{headdim x d_state}),
    y_t = h_t C_t + D x_t;

gated RMSNorm ``RMSNorm(y * SiLU(z))``; ``out_proj`` back to h.

Scans: :func:`ssd_chunked` (default) is the SSD algorithm: windows are cut into chunks of
``chunk_size`` (16) frames; inside a chunk the output is the quadratic, attention-like form
``(C B^T * exp(segsum(dt A))) X``; chunk states are passed between chunks by a (small)
recurrence of their decays. :func:`ssd_sequential` is the step-by-step reference.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from neme.classifier.models.common import (
    CausalConv1d,
    ModelConfigError,
    PreNormStack,
    RMSNorm,
    init_dt_bias,
)

#: Architecture options (``ModelConfig.options``) and their defaults.
DEFAULTS: dict = {
    "d_state": 16,  # SSM state size N
    "d_conv": 4,  # causal conv kernel
    "expand": 2,  # d_inner = expand * hidden
    "headdim": 16,  # heads = d_inner / headdim
    "chunk_size": 16,  # SSD chunk length
    "A_init_min": 1.0,  # A_log = log U(A_init_min, A_init_max)
    "A_init_max": 16.0,
    "dt_min": 0.001,  # dt init range (log-uniform)
    "dt_max": 0.1,
    "dt_init_floor": 1e-4,
    "norm": "rms",  # block pre-norm: "rms" or "layer"
    "scan": "chunked",  # "chunked" (SSD) or "sequential" (reference loop)
    "pooling": "last",  # "last" or "mean"
}


def segsum(x: Tensor) -> Tensor:
    """(..., T) -> (..., T, T) with [i, j] = x[j+1] + ... + x[i] for j <= i, -inf above the
    diagonal. Built from masked cumulative sums (no subtraction of large cumsums)."""
    t = x.shape[-1]
    x = x[..., :, None].expand(*x.shape, t)
    strict = torch.ones(t, t, dtype=torch.bool, device=x.device).tril(-1)
    out = torch.cumsum(x.masked_fill(~strict, 0.0), dim=-2)
    causal = torch.ones(t, t, dtype=torch.bool, device=x.device).tril()
    return out.masked_fill(~causal, float("-inf"))


def ssd_chunked(
    x: Tensor, dt: Tensor, a: Tensor, b: Tensor, c: Tensor, chunk_size: int = 16
) -> Tensor:
    """SSD scan. x: (B, L, H, P); dt: (B, L, H); a: (H,); b, c: (B, L, N) -> y (B, L, H, P)
    (without the D skip). Any L: the window is zero-padded to a multiple of ``chunk_size``
    at the end (padding cannot reach earlier frames)."""
    bs, length, heads, p = x.shape
    pad = (-length) % chunk_size
    if pad:
        x, dt = F.pad(x, (0, 0, 0, 0, 0, pad)), F.pad(dt, (0, 0, 0, pad))
        b, c = F.pad(b, (0, 0, 0, pad)), F.pad(c, (0, 0, 0, pad))
    nc, t = (length + pad) // chunk_size, chunk_size
    # layout (B, H, chunk, T, ...) so every product below is one batched matmul
    xs = (x * dt[..., None]).reshape(bs, nc, t, heads, p).permute(0, 3, 1, 2, 4).contiguous()
    ad = (dt * a).reshape(bs, nc, t, heads).permute(0, 3, 1, 2)  # dt_t A
    b, c = b.reshape(bs, 1, nc, t, -1), c.reshape(bs, 1, nc, t, -1)  # shared by heads
    cum = torch.cumsum(ad, dim=-1)  # (B, H, c, T)
    # 1. inside each chunk: (C B^T * decay mask) X
    y = ((c @ b.transpose(-1, -2)) * torch.exp(segsum(ad))) @ xs  # (B, H, c, T, P)
    # 2. the state each chunk leaves behind (from its own inputs): (B, H, c, P, N)
    states = (xs * torch.exp(cum[..., -1:] - cum)[..., None]).transpose(-1, -2) @ b
    # 3. pass states between chunks: state entering chunk z = sum_c decay(z, c) state_c
    n = states.shape[-1]
    states = torch.cat([torch.zeros_like(states[:, :, :1]), states], dim=2)
    chunk_decay = torch.exp(segsum(F.pad(cum[..., -1], (1, 0))))  # (B, H, c+1, c+1)
    states = (chunk_decay @ states.flatten(-2)).unflatten(-1, (p, n))[:, :, :-1]
    # 4. contribution of the incoming state to each frame of the chunk
    y = y + (c @ states.transpose(-1, -2)) * torch.exp(cum)[..., None]
    return y.permute(0, 2, 3, 1, 4).reshape(bs, nc * t, heads, p)[:, :length]


def ssd_sequential(
    x: Tensor, dt: Tensor, a: Tensor, b: Tensor, c: Tensor, chunk_size: int = 16
) -> Tensor:
    """Step-by-step reference of :func:`ssd_chunked` (``chunk_size`` is ignored)."""
    bs, length, heads, p = x.shape
    h = x.new_zeros(bs, heads, p, b.shape[-1])
    ys = []
    for t in range(length):
        h = (
            torch.exp(dt[:, t] * a)[..., None, None] * h
            + (dt[:, t, :, None] * x[:, t])[..., None] * b[:, t, None, None, :]
        )
        ys.append(torch.einsum("bhpn,bn->bhp", h, c[:, t]))
    return torch.stack(ys, dim=1)


class Mamba2Mixer(nn.Module):
    """The SSD mixer of a Mamba-2 block. (B, L, h) -> (B, L, h)."""

    def __init__(
        self,
        hidden: int,
        d_state: int = 16,
        d_conv: int = 4,
        expand: int = 2,
        headdim: int = 16,
        chunk_size: int = 16,
        A_init_min: float = 1.0,
        A_init_max: float = 16.0,
        dt_min: float = 0.001,
        dt_max: float = 0.1,
        dt_init_floor: float = 1e-4,
        scan: str = "chunked",
    ):
        super().__init__()
        inner = expand * hidden
        if inner % headdim:
            valid = [d for d in range(1, inner + 1) if inner % d == 0]
            raise ModelConfigError(
                f"mamba2 headdim={headdim} does not divide d_inner={inner} "
                f"(= expand * hidden); valid headdims: {valid}"
            )
        if scan not in ("chunked", "sequential"):
            raise ModelConfigError(f"mamba2 scan={scan!r} is not one of ('chunked', 'sequential')")
        self.inner, self.d_state, self.headdim = inner, d_state, headdim
        self.heads = inner // headdim
        self.chunk_size, self.scan = chunk_size, scan
        self.in_proj = nn.Linear(hidden, 2 * inner + 2 * d_state + self.heads, bias=False)
        self.conv = CausalConv1d(inner + 2 * d_state, d_conv)
        self.dt_bias = nn.Parameter(init_dt_bias(self.heads, dt_min, dt_max, dt_init_floor))
        self.A_log = nn.Parameter(
            torch.log(torch.empty(self.heads).uniform_(A_init_min, A_init_max))
        )
        self.D = nn.Parameter(torch.ones(self.heads))
        self.out_norm = RMSNorm(inner)
        self.out_proj = nn.Linear(inner, hidden, bias=False)

    def forward(self, u: Tensor) -> Tensor:
        bs, length, _ = u.shape
        z, xbc, dt = self.in_proj(u).split(
            [self.inner, self.inner + 2 * self.d_state, self.heads], dim=-1
        )
        x, b, c = F.silu(self.conv(xbc)).split([self.inner, self.d_state, self.d_state], dim=-1)
        dt = F.softplus(dt + self.dt_bias)
        x = x.reshape(bs, length, self.heads, self.headdim)
        scan = ssd_chunked if self.scan == "chunked" else ssd_sequential
        y = scan(x, dt, -torch.exp(self.A_log), b, c, self.chunk_size)
        y = (y + x * self.D[:, None]).reshape(bs, length, self.inner)
        return self.out_proj(self.out_norm(y * F.silu(z)))


class Mamba2Classifier(PreNormStack):
    """Projection, a stack of Mamba-2 blocks, pooling, LayerNorm + Linear head."""

    mixer_type = Mamba2Mixer


def build(config) -> Mamba2Classifier:
    return Mamba2Classifier.from_config(config)
