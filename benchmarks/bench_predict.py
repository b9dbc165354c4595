"""Benchmark: NeME prediction (causal sliding windows) vs a bare nn.LSTM forward.

Run: .venv/bin/python benchmarks/bench_predict.py [--frames 100000] [--hidden 64] [--window 32]

Both sides classify the same windows (one per frame of a random 24-feature recording): the
baseline is ``nn.LSTM(h, h)`` on pre-projected, contiguous (B, L, h) windows, the floor of
what an LSTM classifier costs; ``Predictor.predict_proba`` adds normalisation, padding, the
strided window view, the input projection, the head and the softmax. Prints windows/s of
each and the ratio (predict / baseline). The target is >= 50,000 windows/s for the LSTM
(h=64, L=32).
"""

from __future__ import annotations

import argparse
import tempfile
import time

import numpy as np
import torch
from torch import nn

from neme.classifier.models import ModelConfig, build_model, save_checkpoint
from neme.classifier.predict import Predictor
from neme.classifier.windows import Normalizer
from neme.recording import ACTION_NAMES


def best_of(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--frames", type=int, default=100_000)
    p.add_argument("--hidden", type=int, default=64)
    p.add_argument("--window", type=int, default=32)
    p.add_argument("--batch", type=int, default=1024)
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--threads", type=int, default=None, help="torch threads (default: torch's)")
    args = p.parse_args()
    if args.threads:
        torch.set_num_threads(args.threads)
    F, L, h, T = len(ACTION_NAMES), args.window, args.hidden, args.frames
    rng = np.random.default_rng(0)
    x = rng.normal(size=(T, F))
    config = ModelConfig("lstm", hidden=h, layers=1, window=L)
    model = build_model(config, seed=0)
    norm = Normalizer.fit(x)
    with tempfile.TemporaryDirectory() as d:
        save_checkpoint(
            d,
            model,
            config,
            {
                "features": list(ACTION_NAMES),
                "window": L,
                "normalisation": norm.to_dict(),
                "behaviours": [f"c{i}" for i in range(7)],
            },
        )
        predictor = Predictor.from_checkpoint(d, batch_size=args.batch)
        fast = Predictor.from_checkpoint(d, batch_size=args.batch, precision="bfloat16")
    predictor.predict_proba(x[: args.batch])  # warm-up
    t_pred = best_of(lambda: predictor.predict_proba(x), args.repeats)
    fast.predict_proba(x[: args.batch])
    t_fast = best_of(lambda: fast.predict_proba(x), args.repeats)
    err = float(np.abs(fast.predict_proba(x[:4096]) - predictor.predict_proba(x[:4096])).max())

    lstm = nn.LSTM(h, h, batch_first=True).eval()
    proj = torch.from_numpy(rng.normal(size=(T + L - 1, h)).astype(np.float32))
    windows = proj.unfold(0, L, 1).transpose(1, 2)

    def bare():
        with torch.inference_mode():
            for a in range(0, T, args.batch):
                lstm(windows[a : a + args.batch].contiguous())

    bare()
    t_bare = best_of(bare, args.repeats)
    print(f"LSTM h={h} L={L}, {T} windows, batch {args.batch}, {torch.get_num_threads()} threads")
    print(f"  predict_proba   {T / t_pred:>12,.0f} windows/s")
    print(f"  predict bf16    {T / t_fast:>12,.0f} windows/s  (max |p - p_fp32| = {err:.1e})")
    print(f"  bare nn.LSTM    {T / t_bare:>12,.0f} windows/s")
    print(f"  ratio predict / bare = {t_bare / t_pred:.2f}, bf16 / bare = {t_bare / t_fast:.2f}")
    best = T / min(t_pred, t_fast)
    print(
        f"  target >= 50,000 windows/s: {'met' if best >= 50_000 else 'NOT met'} "
        f"(best {best:,.0f}; the machine's other load counts: run it on an idle machine)"
    )


if __name__ == "__main__":
    main()
