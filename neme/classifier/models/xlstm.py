"""xLSTM classifier (Beck et al. 2024), implemented from the paper in plain PyTorch.

Example:
    >>> import torch
    >>> from neme.classifier.models import ModelConfig, build_model
    >>> model = build_model(ModelConfig("xlstm", hidden=64, layers=3))   # blocks m, s, m
    >>> model(torch.zeros(8, 32, 24)).shape
    torch.Size([8, 7])

Blocks (residual, pre-LayerNorm, as in the paper's figures 9 and 10):

- **mLSTM block** (pre-up-projection): ``x + down(GN(o * mLSTM(q, k, v)) + skip * c) * SiLU(z))``
  where ``LN(x)`` is up-projected (factor ``proj_factor_m`` = 2) into an mLSTM branch and a gate
  branch ``z``; the mLSTM branch goes through a causal depthwise conv (kernel ``conv_kernel``)
  + SiLU (``c``), which gives q and k; v comes from the un-convolved branch; the input and
  forget gates are computed from (q, k, v) per head; the output gate ``o = sigmoid(W_o x)``
  from the un-convolved branch; ``GN`` is a per-head LayerNorm.
- **sLSTM block** (post-up-projection): ``x + GN(sLSTM(LN(x)))`` then ``x + FFN(LN(x))`` with
  a gated GELU feed-forward of width ``ffn_factor * h`` (4/3). Input and forget gates see a
  causal conv + SiLU of the input, z and o the input itself; recurrent weights are
  block-diagonal, one (d_head x 4 d_head) block per head (memory mixing within a head only).

The mLSTM recurrence (per head, d = head dim, keys scaled by 1/sqrt(d))::

    C_t = f_t C_{t-1} + i_t v_t k_t^T,   n_t = f_t n_{t-1} + i_t k_t,
    h_t = o_t * (C_t q_t) / max(|n_t^T q_t|, 1),
    i_t = exp(i~_t), f_t = sigmoid(f~_t),

stabilised with m_t = max(log f_t + m_{t-1}, i~_t) (states kept divided by exp(m_t), so the
floor 1 becomes exp(-m_t)). :func:`mlstm_parallel` is the paper's parallel (quadratic, L x L)
form, used for training and inference; :func:`mlstm_sequential` is the step-by-step
reference of the same recurrence. For L <= 64 the full parallel form is cheaper than a
chunkwise one, so no chunkwise kernel is provided.
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import nn

from neme.classifier.models.common import CausalConv1d, ModelConfigError, SequenceClassifier

#: Architecture options (``ModelConfig.options``) and their defaults.
DEFAULTS: dict = {
    "pattern": "alternate",  # "alternate" (m, s, m, ...), "mlstm", "slstm", or e.g. "mms"
    "heads": 4,  # mLSTM heads (must divide proj_factor_m * h)
    "slstm_heads": 4,  # sLSTM heads (must divide h)
    "proj_factor_m": 2.0,  # mLSTM block up-projection factor
    "ffn_factor": 4.0 / 3.0,  # sLSTM block feed-forward factor
    "conv_kernel": 4,  # causal depthwise conv kernel in both blocks
    "mlstm_mode": "parallel",  # "parallel" (L x L form) or "sequential" (reference loop)
    "pooling": "last",  # "last" or "mean"
}

_EPS = 1e-6


def mlstm_parallel(
    q: torch.Tensor, k: torch.Tensor, v: torch.Tensor, i_pre: torch.Tensor, f_pre: torch.Tensor
) -> torch.Tensor:
    """Stabilised parallel mLSTM: q, k, v (B, NH, L, d); gate pre-activations (B, NH, L).

    Returns h~ (B, NH, L, d) before the output gate. Equal to :func:`mlstm_sequential`.
    """
    length, d = q.shape[-2], q.shape[-1]
    cum = torch.cumsum(F.logsigmoid(f_pre), dim=-1)  # b_t = sum log f
    log_d = cum[..., :, None] - cum[..., None, :] + i_pre[..., None, :]  # b_t - b_s + i~_s
    causal = torch.ones(length, length, dtype=torch.bool, device=q.device).tril()
    log_d = log_d.masked_fill(~causal, float("-inf"))
    m = log_d.amax(dim=-1, keepdim=True)  # m_t, (.., L, 1)
    c = (q @ k.transpose(-1, -2)) * (torch.exp(log_d - m) / math.sqrt(d))
    n = torch.maximum(c.sum(dim=-1, keepdim=True).abs(), torch.exp(-m))
    return (c / (n + _EPS)) @ v


def mlstm_sequential(
    q: torch.Tensor, k: torch.Tensor, v: torch.Tensor, i_pre: torch.Tensor, f_pre: torch.Tensor
) -> torch.Tensor:
    """Step-by-step reference of :func:`mlstm_parallel` (matrix memory C, normaliser n, m)."""
    b, nh, length, d = q.shape
    c_mem = q.new_zeros(b, nh, d, d)
    n = q.new_zeros(b, nh, d)
    m = q.new_full((b, nh), float("-inf"))
    log_f = F.logsigmoid(f_pre)
    out = []
    for t in range(length):
        m_new = torch.maximum(log_f[..., t] + m, i_pre[..., t])
        f_s = torch.exp(log_f[..., t] + m - m_new)[..., None]
        i_s = torch.exp(i_pre[..., t] - m_new)[..., None]
        k_t = k[:, :, t] / math.sqrt(d)
        c_mem = f_s[..., None] * c_mem + (i_s * v[:, :, t])[..., :, None] * k_t[..., None, :]
        n = f_s * n + i_s * k_t
        q_t = q[:, :, t]
        num = (c_mem @ q_t[..., None])[..., 0]
        den = torch.maximum((n * q_t).sum(-1).abs(), torch.exp(-m_new))[..., None]
        out.append(num / (den + _EPS))
        m = m_new
    return torch.stack(out, dim=2)


class HeadwiseNorm(nn.Module):
    """LayerNorm within each head of a (..., NH * d) tensor (the paper's GN), learned scale."""

    def __init__(self, heads: int, dim: int):
        super().__init__()
        self.heads = heads
        self.weight = nn.Parameter(torch.ones(dim))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        shape = x.shape
        x = x.reshape(*shape[:-1], self.heads, shape[-1] // self.heads)
        return F.layer_norm(x, x.shape[-1:]).reshape(shape) * self.weight


class MLSTMBlock(nn.Module):
    """Residual pre-up-projection mLSTM block (paper Fig. 10). (B, L, h) -> (B, L, h)."""

    def __init__(
        self,
        hidden: int,
        heads: int = 4,
        proj_factor: float = 2.0,
        conv_kernel: int = 4,
        dropout: float = 0.0,
        mode: str = "parallel",
    ):
        super().__init__()
        inner = int(round(proj_factor * hidden))
        if inner % heads:
            raise ModelConfigError(
                f"xLSTM heads={heads} does not divide the mLSTM width "
                f"{inner} (= proj_factor_m * hidden)"
            )
        if mode not in ("parallel", "sequential"):
            raise ModelConfigError(f"mlstm_mode={mode!r} is not one of ('parallel', 'sequential')")
        self.heads, self.mode = heads, mode
        self.norm = nn.LayerNorm(hidden)
        self.up = nn.Linear(hidden, 2 * inner)
        self.conv = CausalConv1d(inner, conv_kernel)
        self.q, self.k, self.v = (nn.Linear(inner, inner) for _ in range(3))
        self.igate = nn.Linear(3 * inner, heads)
        self.fgate = nn.Linear(3 * inner, heads)
        self.ogate = nn.Linear(inner, inner)
        self.outnorm = HeadwiseNorm(heads, inner)
        self.skip = nn.Parameter(torch.ones(inner))
        self.down = nn.Linear(inner, hidden)
        self.dropout = nn.Dropout(dropout)
        with torch.no_grad():  # the paper's gate init: f open (bias 3..6), i ~ N(0, 0.1)
            for gate in (self.igate, self.fgate):
                gate.weight.zero_()
            self.fgate.bias.copy_(torch.linspace(3.0, 6.0, heads))
            self.igate.bias.normal_(0.0, 0.1)

    def _split(self, x: torch.Tensor) -> torch.Tensor:  # (B, L, NH*d) -> (B, NH, L, d)
        b, length, _ = x.shape
        return x.reshape(b, length, self.heads, -1).transpose(1, 2)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        b, length, _ = x.shape
        xm, z = self.up(self.norm(x)).chunk(2, dim=-1)
        xc = F.silu(self.conv(xm))
        q, k, v = self.q(xc), self.k(xc), self.v(xm)
        qkv = torch.cat([q, k, v], dim=-1)
        i_pre = self.igate(qkv).transpose(1, 2)  # (B, NH, L)
        f_pre = self.fgate(qkv).transpose(1, 2)
        cell = mlstm_parallel if self.mode == "parallel" else mlstm_sequential
        h = cell(self._split(q), self._split(k), self._split(v), i_pre, f_pre)
        h = h.transpose(1, 2).reshape(b, length, -1) * torch.sigmoid(self.ogate(xm))
        h = (self.outnorm(h) + self.skip * xc) * F.silu(z)
        return x + self.dropout(self.down(h))


def slstm_sequential(wx: torch.Tensor, r: torch.Tensor) -> torch.Tensor:
    """sLSTM recurrence. wx: (B, L, 4, NH, d) input pre-activations of (i, f, z, o);
    r: (NH, d, 4, d) block-diagonal recurrent weights. Returns h (B, L, NH, d).

    i_t = exp(i~), f_t = sigmoid(f~), stabilised with m_t = max(log f_t + m_{t-1}, i~_t);
    c_t = f c + i tanh(z~), n_t = f n + i, h_t = sigmoid(o~) c_t / n_t.
    """
    b, length, _, nh, d = wx.shape
    h = wx.new_zeros(b, nh, d)
    c = wx.new_zeros(b, nh, d)
    n = wx.new_zeros(b, nh, d)
    m = wx.new_full((b, nh, d), float("-inf"))
    out = []
    for t in range(length):
        pre = wx[:, t] + torch.einsum("bhd,hdge->bghe", h, r)
        i_t, f_t, z_t, o_t = pre.unbind(1)
        log_f = F.logsigmoid(f_t)
        m_new = torch.maximum(log_f + m, i_t)
        i_s, f_s = torch.exp(i_t - m_new), torch.exp(log_f + m - m_new)
        c = f_s * c + i_s * torch.tanh(z_t)
        n = f_s * n + i_s
        h = torch.sigmoid(o_t) * c / n
        m = m_new
        out.append(h)
    return torch.stack(out, dim=1)


class SLSTMBlock(nn.Module):
    """Residual post-up-projection sLSTM block (paper Fig. 9). (B, L, h) -> (B, L, h)."""

    def __init__(
        self,
        hidden: int,
        heads: int = 4,
        conv_kernel: int = 4,
        ffn_factor: float = 4.0 / 3.0,
        dropout: float = 0.0,
    ):
        super().__init__()
        if hidden % heads:
            raise ModelConfigError(f"xLSTM slstm_heads={heads} does not divide hidden={hidden}")
        self.heads = heads
        d = hidden // heads
        self.norm = nn.LayerNorm(hidden)
        self.conv = CausalConv1d(hidden, conv_kernel)
        self.w_if = nn.Linear(hidden, 2 * hidden)
        self.w_zo = nn.Linear(hidden, 2 * hidden)
        self.r = nn.Parameter(torch.empty(heads, d, 4, d).uniform_(-(d**-0.5), d**-0.5))
        self.outnorm = HeadwiseNorm(heads, hidden)
        ff = int(round(ffn_factor * hidden))
        self.ffn_norm = nn.LayerNorm(hidden)
        self.ffn_up = nn.Linear(hidden, 2 * ff)
        self.ffn_down = nn.Linear(ff, hidden)
        self.dropout = nn.Dropout(dropout)
        with torch.no_grad():
            self.w_if.bias[hidden:].copy_(torch.linspace(3.0, 6.0, hidden))  # forget gate open

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        b, length, hidden = x.shape
        xn = self.norm(x)
        i, f = self.w_if(F.silu(self.conv(xn))).chunk(2, dim=-1)
        z, o = self.w_zo(xn).chunk(2, dim=-1)
        wx = torch.stack([i, f, z, o], dim=2).reshape(b, length, 4, self.heads, -1)
        h = slstm_sequential(wx, self.r).reshape(b, length, hidden)
        x = x + self.dropout(self.outnorm(h))
        up, gate = self.ffn_up(self.ffn_norm(x)).chunk(2, dim=-1)
        return x + self.dropout(self.ffn_down(F.gelu(gate) * up))


def block_pattern(pattern: str, layers: int) -> str:
    """The block kinds, one letter per layer: ``"m"`` (mLSTM) or ``"s"`` (sLSTM)."""
    if pattern == "alternate":
        return "".join("ms"[i % 2] for i in range(layers))
    if pattern == "mlstm":
        return "m" * layers
    if pattern == "slstm":
        return "s" * layers
    if len(pattern) == layers and set(pattern) <= {"m", "s"}:
        return pattern
    raise ModelConfigError(
        f"xLSTM pattern={pattern!r} is not 'alternate', 'mlstm', 'slstm' or a "
        f"string of {layers} letters m/s (one per layer)"
    )


class XLSTMClassifier(SequenceClassifier):
    """Projection, a stack of mLSTM/sLSTM residual blocks, pooling, LayerNorm + Linear head."""

    def build_blocks(
        self,
        hidden: int,
        layers: int,
        dropout: float,
        pattern: str = "alternate",
        heads: int = 4,
        slstm_heads: int = 4,
        proj_factor_m: float = 2.0,
        ffn_factor: float = 4.0 / 3.0,
        conv_kernel: int = 4,
        mlstm_mode: str = "parallel",
    ) -> None:
        self.pattern = block_pattern(pattern, layers)
        self.blocks = nn.ModuleList(
            MLSTMBlock(hidden, heads, proj_factor_m, conv_kernel, dropout, mlstm_mode)
            if kind == "m"
            else SLSTMBlock(hidden, slstm_heads, conv_kernel, ffn_factor, dropout)
            for kind in self.pattern
        )


def build(config) -> XLSTMClassifier:
    return XLSTMClassifier.from_config(config)
