"""Throughput of the NeME classifiers against a bare nn.LSTM of the same size, same run.

Run: ``.venv/bin/python benchmarks/bench_models.py [--seconds 3] [--hidden 64] [--window 32]``

Training: windows/s of forward + cross-entropy + backward + AdamW step at batch 256.
Inference: windows/s of a forward pass at batch 4096 under ``torch.inference_mode``.
Every architecture at h=64, layers=1, L=32, F=24 (and the reference variants of the scans);
the baseline is ``nn.LSTM(24, 64, batch_first=True)`` + ``nn.Linear(64, 7)`` on the last
step. Ratios are architecture / baseline (higher is faster). 2 threads.

The machine may be shared: every variant is measured in each of ``--rounds`` interleaved
rounds and the best rate is kept, so a burst of load elsewhere does not decide a ratio.
"""

from __future__ import annotations

import argparse
import time

import torch
from torch import nn

from neme.classifier.models import ModelConfig, build_model


class BareLSTM(nn.Module):
    def __init__(self, input_dim: int, hidden: int, classes: int):
        super().__init__()
        self.lstm = nn.LSTM(input_dim, hidden, batch_first=True)
        self.head = nn.Linear(hidden, classes)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.head(self.lstm(x)[0][:, -1])


def _rate(step, batch: int, seconds: float) -> float:
    step()  # warm-up
    step()
    n, start = 0, time.perf_counter()
    while (elapsed := time.perf_counter() - start) < seconds or n < 3:
        step()
        n += 1
    return n * batch / elapsed


def train_rate(
    model: nn.Module, window: int, features: int, seconds: float, batch: int = 256
) -> float:
    model.train()
    x = torch.randn(batch, window, features)
    y = torch.randint(0, 7, (batch,))
    opt = torch.optim.AdamW(model.parameters(), lr=1e-3)

    def step():
        opt.zero_grad(set_to_none=True)
        nn.functional.cross_entropy(model(x), y).backward()
        opt.step()

    return _rate(step, batch, seconds)


def infer_rate(
    model: nn.Module, window: int, features: int, seconds: float, batch: int = 4096
) -> float:
    model.eval()
    x = torch.randn(batch, window, features)

    def step():
        with torch.inference_mode():
            model(x)

    return _rate(step, batch, seconds)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=3.0, help="time per measurement")
    parser.add_argument("--hidden", type=int, default=64)
    parser.add_argument("--window", type=int, default=32)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--rounds", type=int, default=3, help="interleaved rounds (best kept)")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    h, L, F = args.hidden, args.window, 24
    torch.manual_seed(0)
    variants: list[tuple[str, nn.Module]] = [("bare nn.LSTM (baseline)", BareLSTM(F, h, 7))]
    for name, arch, options in [
        ("lstm", "lstm", {}),
        ("transformer", "transformer", {}),
        ("xlstm (mLSTM, parallel)", "xlstm", {}),
        ("xlstm (mLSTM, sequential ref)", "xlstm", {"mlstm_mode": "sequential"}),
        ("xlstm (sLSTM block)", "xlstm", {"pattern": "slstm"}),
        ("mamba (recurrent scan)", "mamba", {}),
        ("mamba (parallel scan)", "mamba", {"scan": "parallel"}),
        ("mamba (sequential ref)", "mamba", {"scan": "sequential"}),
        ("mamba2 (SSD chunked)", "mamba2", {}),
        ("mamba2 (sequential ref)", "mamba2", {"scan": "sequential"}),
    ]:
        variants.append(
            (
                name,
                build_model(
                    ModelConfig(arch, hidden=h, layers=1, window=L, options=options), seed=0
                ),
            )
        )
    best = {name: [0.0, 0.0] for name, _ in variants}
    for r in range(args.rounds):
        for name, model in variants:
            best[name][0] = max(best[name][0], train_rate(model, L, F, args.seconds))
            best[name][1] = max(best[name][1], infer_rate(model, L, F, args.seconds))
        print(f"  round {r + 1}/{args.rounds} done", flush=True)
    rows = [
        (name, sum(p.numel() for p in model.parameters()), *best[name]) for name, model in variants
    ]
    base_tr, base_inf = rows[0][2], rows[0][3]
    print(f"\nh={h} layers=1 L={L} F={F} threads={args.threads} torch {torch.__version__}")
    print(
        f"{'model':32s} {'params':>8s} {'train win/s':>12s} {'x LSTM':>7s} "
        f"{'infer win/s':>12s} {'x LSTM':>7s}"
    )
    for name, params, tr, inf in rows:
        print(
            f"{name:32s} {params:8d} {tr:12.0f} {tr / base_tr:7.2f} {inf:12.0f} "
            f"{inf / base_inf:7.2f}"
        )


if __name__ == "__main__":
    main()
